/* A shaded cube-map atlas packed into a distance cube map (twin: gi_addon/core/reflections.py
 * capture_from_samples): out_atlas = (outgoing radiance, distance from the reference point
 * pass_params.origin, SKY_DISTANCE where the world shows); out_ids = (object index + 1, 0 for the
 * sky; the same distance, 0 for the sky; the surface's normal, facing o, octahedral-encoded, 0
 * for the sky): the CPU reads it back to plan the next round, and the clusters' areas
 * (cluster_build.glsl) take the normals from it. */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  bool covered = texelFetch(g_normal, p, 0).w > 0.5;
  float dist = length(texelFetch(g_position, p, 0).xyz - pass_params.origin.xyz);
  out_atlas = vec4(texelFetch(shaded_combined, p, 0).rgb, covered ? dist : SKY_DISTANCE);
  vec2 normal = covered ? oct_encode(texelFetch(g_normal, p, 0).xyz) : vec2(0.0);
  out_ids = vec4(covered ? texelFetch(g_geometric, p, 0).w : 0.0, covered ? dist : 0.0, normal);
}
