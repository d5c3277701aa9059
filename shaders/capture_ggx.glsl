/* The GGX levels of a capture from its box pyramid (twin: gi_addon/core/capture_levels.py
 * capture_levels): each texel of level j, direction d, is the pyramid (capture_boxes) seen by the
 * level's lobe about d (n = v = d), over GGX_FILTER_SAMPLES Hammersley samples weighted by n.l,
 * each read at the pyramid level matching its share of the lobe (filtered importance sampling,
 * Krivanek & Colbert 2008). Level 0 is the pyramid's level 0. pass_params.face_size = S,
 * mirror_roughness = r_m. Needs brdf.glsl (ggx_d) and capture_levels.glsl. */

/* The pyramid at d and level of detail lod, linear between levels. */
vec4 box_lookup(vec3 d, float lod, int size)
{
  int top = 0;
  while (box_size(size, top) > 1) { top++; }
  lod = clamp(lod, 0.0, float(top));
  int lo = int(floor(lod));
  int hi = min(lo + 1, top);
  float f = lod - float(lo);
  vec4 a = atlas_bilinear(capture_boxes, box_offset(size, lo), box_size(size, lo), d);
  vec4 b = atlas_bilinear(capture_boxes, box_offset(size, hi), box_size(size, hi), d);
  return mix(a, b, f);
}

vec4 ggx_texel(ivec2 p, int size, float mirror_roughness)
{
  int j = 0, y0 = 0;
  while (j < CAPTURE_LEVELS && p.y >= y0 + level_size(size, j)) { y0 += level_size(size, j); j++; }
  int s = level_size(size, j);
  if (p.x >= 6 * s) {
    return vec4(0.0);
  }
  int face = p.x / s;
  ivec2 t = ivec2(p.x - face * s, p.y - y0);
  vec3 d = cube_face_direction(face, (vec2(t) + 0.5) / float(s));
  if (j == 0) {
    return atlas_bilinear(capture_boxes, 0, size, d);
  }
  float roughness = mirror_roughness + (1.0 - mirror_roughness) * float(j) / float(CAPTURE_LEVELS);
  float alpha = max(roughness * roughness, MIN_ALPHA);
  float omega_texel = 4.0 * PI / (6.0 * float(size * size));
  int top = 0;
  while (box_size(size, top) > 1) { top++; }
  vec3 tb, bb;
  orthonormal_basis(d, tb, bb);
  vec4 total = vec4(0.0);
  float weight = 0.0;
  for (int i = 0; i < GGX_FILTER_SAMPLES; i++) {
    vec2 xi = hammersley(i, GGX_FILTER_SAMPLES);
    vec3 hl = ggx_sample_half(alpha, xi);
    float cos_h = hl.z;
    vec3 h = tb * hl.x + bb * hl.y + d * cos_h;
    vec3 l = 2.0 * cos_h * h - d;
    float nl = dot(d, l);
    if (nl <= 0.0) {
      continue;
    }
    float pdf = ggx_d(cos_h, alpha) * 0.25;
    float lod = clamp(0.5 * log2(1.0 / (float(GGX_FILTER_SAMPLES) * pdf * omega_texel)) + 1.0, 0.0, float(top));
    total += nl * box_lookup(l, lod, size);
    weight += nl;
  }
  return total / max(weight, 1e-30);
}

void main()
{
  out_level = ggx_texel(ivec2(gl_FragCoord.xy), pass_params.face_size, pass_params.mirror_roughness);
}
