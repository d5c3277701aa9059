/* One shadow-map test, shared by visibility.glsl and vpl_shadowed.glsl (twin: core/lights.py
 * shadow_compare). */

/* Bilinear percentage-closer test inside one face, so edges land between texels. */
float shadow_compare(vec2 uv, int layer, int size, float receiver, float bias)
{
  vec2 p = uv * float(size) - 0.5;
  ivec2 i0 = ivec2(floor(p));
  vec2 f = p - vec2(i0);
  float lit = 0.0;
  for (int j = 0; j < 2; j++) {
    for (int i = 0; i < 2; i++) {
      ivec2 t = clamp(i0 + ivec2(i, j), ivec2(0), ivec2(size - 1));
      float stored = texelFetch(shadow_maps, ivec3(t, layer), 0).r;
      float w = (i == 0 ? 1.0 - f.x : f.x) * (j == 0 ? 1.0 - f.y : f.y);
      lit += receiver <= stored + bias ? w : 0.0;
    }
  }
  return lit;
}
