/* The 'shadow_maps' comparison (twin: core/vpl.py shadow_mapped): the table's rows [first, first + count) as point lights (those
 * of them the point sees: interleave.y rows from its first, vpl_first_row) with low-resolution
 * cube shadow maps (shadow_maps: six layers a VPL, as gpu/shadows.py renders them for lamps),
 * as GPU instant radiosity is usually done; each pair's light × its shadow-map test, added over
 * batches: out_diffuse = (Σ diffuse light × v, _), out_glossy = (Σ glossy radiance × v, _). */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    discard;
  }
  VPLShading s = vpl_shading(g, pass_params.min_roughness);
  int size = pass_params.resolution;
  float texel = 2.0 / float(size);
  vec3 diffuse = vec3(0.0), glossy = vec3(0.0);
  int row = vpl_first_row(pixel, pass_params.interleave);
  for (int j = 0; j < pass_params.count; j++) {
    int k = pass_params.first + j;
    if (k < row || k >= row + pass_params.interleave.y) {
      continue;
    }
    vec3 d, gl;
    float potential, unclamped;
    vpl_contribution(k, g, s, pass_params.clamp_distance, d, gl, potential, unclamped);
    if (potential <= 0.0) {
      continue;
    }
    vec3 point = texelFetch(vpl_position, table_texel(k), 0).xyz;
    vec3 to_vpl = point - g.x;
    float dist = length(to_vpl);
    vec3 w = to_vpl / max(dist, 1e-30);
    vec3 offset_normal = dot(g.ng, w) >= 0.0 ? g.ng : -g.ng;
    vec3 r = g.x + offset_normal * (1.5 * texel * dist) - point;
    vec2 uv;
    int face = cube_face_uv(r, uv);
    float receiver = length(r);
    float lit = shadow_compare(uv, 6 * j + face, size, receiver, texel * receiver);
    diffuse += d * lit;
    glossy += gl * lit;
  }
  out_diffuse = vec4(diffuse, 0.0);
  out_glossy = vec4(glossy, 0.0);
}
