/* Shadow maps: distance from a sample point on a light (cube atlas), or depth along the
 * direction light travels (orthographic map for the sun and world directions).
 * MATERIAL_OPACITY: a surface with an opacity program keeps a texel where its opacity is above
 * the texel's hash, as the G-buffer keeps its samples (gbuffer.glsl). */
#ifdef VERTEX
void main()
{
  world_position = position;
#ifdef MATERIAL_OPACITY
  texcoord = uv;
  ids = index;
#endif
  gl_Position = clip_from_world * vec4(position, 1.0);
}
#else
void main()
{
#ifdef MATERIAL_OPACITY
  int material = int(ids.x + 0.5);
  int opacity_program = int(floor(texelFetch(material_table, ivec2(HOLDOUT_TEXEL, material), 0).w + 0.5));
  if (opacity_program >= 0) {
    Sample a;
    a.covered = true;
    a.x = world_position; a.n = a.ng = a.v = vec3(0.0, 0.0, 1.0);
    a.material = material; a.object = int(ids.y + 0.5); a.uv = texcoord;
    a.dpdx = a.dpdy = vec3(0.0); a.duvdx = a.duvdy = vec2(0.0);
    a.backfacing = false; a.tangent = vec4(0.0);
    if (pattern_rgb(opacity_program, a).x <= alpha_hash(gl_FragCoord.xy, 1u)) {
      discard;
    }
  }
#endif
  if (origin.w < 0.5) {
    out_depth = vec4(length(world_position - origin.xyz), 0.0, 0.0, 0.0);
  }
  else {
    out_depth = vec4(dot(world_position - origin.xyz, travel.xyz), 0.0, 0.0, 0.0);
  }
}
#endif
