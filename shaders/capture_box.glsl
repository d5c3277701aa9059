/* The box pyramid of a capture (twin: gi_addon/core/capture_levels.py box_pyramid): each texel
 * of level k the solid-angle-weighted mean of the level-0 texels of cube_map it covers (rgb the
 * surface radiance, the sky counting 0; a the surface fraction). pass_params.face_size = S.
 * Needs capture_levels.glsl. */

vec4 box_texel(ivec2 p, int size)
{
  /* Which box level this row is in, and the level-0 texels its texel covers. */
  int k = 0, y0 = 0;
  while (k < 16 && p.y >= y0 + box_size(size, k)) { y0 += box_size(size, k); k++; }
  int s = box_size(size, k);
  if (p.x >= 6 * s) {
    return vec4(0.0);
  }
  int face = p.x / s;
  ivec2 t = ivec2(p.x - face * s, p.y - y0);
  int b = size / s;
  float total = 0.0;
  vec4 sum = vec4(0.0);
  for (int v = t.y * b; v < (t.y + 1) * b; v++) {
    for (int u = t.x * b; u < (t.x + 1) * b; u++) {
      vec4 texel = texelFetch(cube_map, ivec2(face * size + u, v), 0);
      float w = cube_texel_solid_angle(ivec2(u, v), size);
      bool surface = texel.a < SKY_TEST;
      total += w;
      sum += w * (surface ? vec4(texel.rgb, 1.0) : vec4(0.0));
    }
  }
  return sum / max(total, 1e-30);
}

void main()
{
  out_level = box_texel(ivec2(gl_FragCoord.xy), pass_params.face_size);
}
