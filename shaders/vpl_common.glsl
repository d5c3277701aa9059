/* What the VPL passes share (vpl_total, vpl_mask, vpl_gather; twin: gi_addon/core/vpl.py, same
 * names): one VPL's unoccluded contribution to a shaded sample, and the lobes it reaches.
 * VPL k: vpl_position (p, _), vpl_normal (n_p, _), vpl_intensity (I = Φ·ρ/π, _), vpl_glossy
 * (Φ·weight·F(n_p·ω_i), α; α = 0: no glossy part), vpl_towards (ω_i, _), one texel each in tables
 * TABLE_WIDTH wide (table_texel). Needs materials (brdf.glsl) and objects.glsl. */

/* VPL k's radiant intensity along the unit direction o leaving it (core/vpl.py emitted_towards). */
vec3 vpl_emitted(ivec2 t, vec3 np, vec3 o)
{
  float cos_o = dot(np, o);
  if (cos_o <= 0.0) {
    return vec3(0.0);
  }
  vec3 out_i = texelFetch(vpl_intensity, t, 0).rgb * cos_o;
  vec4 glossy = texelFetch(vpl_glossy, t, 0);
  if (glossy.a > 0.0) {
    vec3 wi = texelFetch(vpl_towards, t, 0).xyz;
    float cos_i = dot(np, wi);
    if (cos_i > 0.0) {
      float alpha = max(glossy.a, MIN_ALPHA);
      vec3 h = normalize(wi + o);
      float g2 = 1.0 / (1.0 + ggx_lambda(cos_i, alpha) + ggx_lambda(cos_o, alpha));
      out_i += glossy.rgb * (ggx_d(max(dot(np, h), 0.0), alpha) * g2 / (4.0 * max(cos_i, 1e-30)));
    }
  }
  return out_i;
}

struct VPLShading {
  vec3 albedo;                /* the sample's diffuse colour: what weighs its potential */
  int count;                  /* lobes the VPLs reach */
  Lobe lobes[MAX_LOBES];
  float alphas[MAX_LOBES];
};

/* The lobes a VPL lights: those of objects without a distance cube map (a capture brings theirs,
 * walls lit by VPLs included) rougher than `min_roughness` (sharper lobes would see a VPL as a
 * spike; the mirror pass gives them what they reflect). */
VPLShading vpl_shading(Sample g, float min_roughness)
{
  VPLShading s;
  s.albedo = material_diffuse(g.material, g, max(dot(g.n, g.v), 0.0));
  s.count = 0;
  for (int i = 0; i < MAX_LOBES; i++) { s.alphas[i] = MIN_ALPHA; }
  if (capture_state(g.object) != CAPTURE_NONE) {
    return s;
  }
  for (int i = 0; i < lobe_count(g.material); i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    if (lobe.roughness > min_roughness && s.count < MAX_LOBES) {
      lobe_apply_texture(lobe, g);
      s.lobes[s.count] = lobe;
      s.alphas[s.count] = max(lobe.roughness * lobe.roughness, MIN_ALPHA);
      s.count++;
    }
  }
  return s;
}

/* VPL k at sample g: diffuse light (before the colour, E/π) and glossy radiance, clamped at
 * d_clamp; `unclamped` is the potential without the clamp (what the clamp removes is measured). */
void vpl_contribution(int k, Sample g, VPLShading s, float d_clamp, out vec3 diffuse, out vec3 glossy,
                      out float potential, out float unclamped)
{
  ivec2 t = table_texel(k);
  vec3 p = texelFetch(vpl_position, t, 0).xyz;
  vec3 np = texelFetch(vpl_normal, t, 0).xyz;
  vec3 to = p - g.x;
  float d2 = dot(to, to);
  vec3 l = to * inversesqrt(max(d2, 1e-30));
  float cos_x = max(dot(g.n, l), 0.0);
  diffuse = vec3(0.0);
  glossy = vec3(0.0);
  potential = 0.0;
  unclamped = 0.0;
  if (cos_x <= 0.0 || dot(np, l) >= 0.0) {
    return;
  }
  float clamped_d2 = max(max(d2, d_clamp * d_clamp), 1e-30);
  vec3 emitted = vpl_emitted(t, np, -l) / clamped_d2;
  diffuse = emitted * (cos_x / PI);
  for (int i = 0; i < s.count; i++) {
    glossy += emitted * ggx_eval_cos(s.lobes[i], s.alphas[i], g.n, g.v, l);
  }
  potential = luminance(diffuse * s.albedo + glossy);
  unclamped = potential * clamped_d2 / max(d2, 1e-30);
}

/* PCG's output permutation of a point's index (core/vpl.py pixel_hash). */
uint pixel_hash(uint index)
{
  uint state = index * 747796405u + 2891336453u;
  uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  return (word >> 22u) ^ word;
}

/* A number in [0, 1) for the pair of a point (its index in the image's grid of points,
 * y · 65536 + x) and VPL k: 24 bits of hash(hash(index) + k) (core/vpl.py pair_uniform).
 * Which of the rest get a shadow ray. */
float pair_uniform(uint index, uint k)
{
  return float(pixel_hash(pixel_hash(index) + k) >> 8u) * (1.0 / 16777216.0);
}

/* The probability that a pair of the rest gets a shadow ray (core/vpl.py inclusion):
 * min(1, scale · potential / the point's total), scale = Quality.vpl_rest_rate × the VPLs a
 * point sees. */
float vpl_inclusion(float potential, float total, float scale)
{
  return total > 0.0 ? min(1.0, scale * potential / total) : 0.0;
}

/* The first table row of the VPLs the point `pixel` of this view sees. Interleaved sampling
 * (core/vpl.py interleaved, point_subset): interleave = (k, rows a subset, this view's first
 * point in the image's grid of points); the point (x, y) of that grid sees subset
 * (x mod k) + k (y mod k), rows [subset · rows, (subset + 1) · rows). k = 1: row 0. */
int vpl_first_row(ivec2 pixel, ivec4 interleave)
{
  int k = interleave.x;
  ivec2 global = pixel + interleave.zw;
  return (global.x % k + k * (global.y % k)) * interleave.y;
}
