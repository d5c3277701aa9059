/* One shadow-map test, shared by visibility.glsl and vpl_shadowed.glsl (twins: core/lights.py
 * shadow_compare, cone_shadow_compare, pixel_rotation). */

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

/* The angle a pixel's cone taps turn by: interleaved gradient noise (Jimenez 2014) times 2π. */
float pixel_rotation(vec2 pixel)
{
  return 6.283185307179586 * fract(52.9829189 * fract(0.06711056 * pixel.x + 0.00583715 * pixel.y));
}

/* Tap k of `count` on a Vogel disc turned by `rotation`, in the unit disc. */
vec2 vogel_tap(int k, int count, float rotation)
{
  float r = sqrt((float(k) + 0.5) / float(count));
  float a = float(k) * 2.399963229728653 + rotation;
  return r * vec2(cos(a), sin(a));
}

/* The depth change along `travel` per texel along the map's unit axes of the plane through a
 * receiver with normal n, each at most CONE_MAX_SLOPE per unit across. */
vec2 receiver_slope(vec3 n, vec3 axis_x, vec3 axis_y, vec3 travel, float texel_world)
{
  float nt = dot(n, travel);
  if (abs(nt) < 1e-6) {
    nt = nt < 0.0 ? -1e-6 : 1e-6;
  }
  vec2 g = -vec2(dot(n, axis_x), dot(n, axis_y)) / nt;
  return clamp(g, vec2(-CONE_MAX_SLOPE), vec2(CONE_MAX_SLOPE)) * texel_world;
}

/* One orthographic direction that stands for a cone of half-angle atan(spread): a
 * percentage-closer soft shadow (Fernando 2005). Blockers searched within
 * spread × (receiver − depth_min), the penumbra spread × (receiver − their mean depth) wide,
 * texel_world a texel's width in the world; each tap compares the receiver's plane's depth
 * there (slope: receiver_slope). */
float shadow_compare_cone(vec2 uv, int layer, int size, float receiver, float bias,
                          float texel_world, float spread, float depth_min, float rotation, vec2 slope)
{
  float tw = max(texel_world, 1e-30);
  float search = min(spread * max(receiver - depth_min, 0.0) / tw, CONE_MAX_TEXELS);
  float total = 0.0, found = 0.0;
  for (int k = -1; k < CONE_SEARCH_TAPS; k++) {
    vec2 offset = k < 0 ? vec2(0.0) : vogel_tap(k, CONE_SEARCH_TAPS, rotation);
    offset *= search;
    ivec2 t = clamp(ivec2(floor(uv * float(size) + offset)), ivec2(0), ivec2(size - 1));
    float stored = texelFetch(shadow_maps, ivec3(t, layer), 0).r;
    if (stored + bias < receiver + dot(offset, slope)) {
      total += stored;
      found += 1.0;
    }
  }
  if (found == 0.0) {
    return 1.0;
  }
  float blocker = total / found;
  float width = min(spread * max(receiver - blocker, 0.0) / tw, CONE_MAX_TEXELS);
  if (width < CONE_MIN_TEXELS) {
    return shadow_compare(uv, layer, size, receiver, bias);
  }
  float lit = 0.0;
  for (int k = 0; k < CONE_FILTER_TAPS; k++) {
    vec2 offset = vogel_tap(k, CONE_FILTER_TAPS, rotation) * width;
    lit += shadow_compare(uv + offset / float(size), layer, size, receiver + dot(offset, slope), bias);
  }
  return lit / float(CONE_FILTER_TAPS);
}
