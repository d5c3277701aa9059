/* Materials as the exporter reduces them (gi_addon/scene.py): Lambert + up to two GGX lobes +
 * emission (twin: gi_addon/core/brdf.py, same names).
 * Material table rows (RGBA32F, 16 texels a material; lobe l starts at texel 2 + 7l):
 *   0: diffuse.rgb, diffuse texture      1: emission.rgb, lobe count
 *   +0: weight.rgb, roughness            +1: param_a.rgb, fresnel mode
 *   +2: param_b.rgb, texture             +3..+6: the fitted model's f0, q1, q2, q3 (RGB) */
#define LOBE_STRIDE 7
#define FRESNEL_NONE 0
#define FRESNEL_DIELECTRIC 1
#define FRESNEL_CONDUCTOR 2
#define FRESNEL_F82 3
#define MIN_ALPHA 1e-3

struct Lobe {
  vec3 weight, param_a, param_b, fit_f0, fit_q1, fit_q2, fit_q3;
  float roughness;
  int mode, texture;
};

Lobe lobe_fetch(sampler2D table, int material, int l)
{
  Lobe lobe;
  int o = 2 + LOBE_STRIDE * l;
  vec4 a = texelFetch(table, ivec2(o, material), 0);
  vec4 b = texelFetch(table, ivec2(o + 1, material), 0);
  vec4 c = texelFetch(table, ivec2(o + 2, material), 0);
  lobe.fit_f0 = texelFetch(table, ivec2(o + 3, material), 0).rgb;
  lobe.fit_q1 = texelFetch(table, ivec2(o + 4, material), 0).rgb;
  lobe.fit_q2 = texelFetch(table, ivec2(o + 5, material), 0).rgb;
  lobe.fit_q3 = texelFetch(table, ivec2(o + 6, material), 0).rgb;
  lobe.weight = a.rgb; lobe.roughness = a.w;
  lobe.param_a = b.rgb; lobe.mode = int(b.w + 0.5);
  lobe.param_b = c.rgb; lobe.texture = int(floor(c.w + 0.5));
  return lobe;
}

/* Fresnel of a lobe at cos_theta with the render's Fresnel model (fresnel.glsl). */
vec3 lobe_fresnel(Lobe lobe, float cos_theta)
{
  if (lobe.mode == FRESNEL_NONE) {
    return vec3(1.0);
  }
  if (lobe.mode == FRESNEL_DIELECTRIC) {
    return fresnel_exact(cos_theta, vec3(lobe.param_a.x), vec3(0.0));
  }
  if (lobe.mode == FRESNEL_CONDUCTOR) {
    /* The render's Fresnel model (Quality.fresnel_model), fixed when the shader is built. */
#if FRESNEL_MODEL == 1
    return fresnel_schlick(cos_theta, fresnel_exact(1.0, lobe.param_a, lobe.param_b));
#elif FRESNEL_MODEL == 2
    return fresnel_lazanyi(cos_theta, lobe.param_a, lobe.param_b);
#elif FRESNEL_MODEL == 3
    return fresnel_lazanyi_compensated(cos_theta, lobe.param_a, lobe.param_b, 6.0);
#elif FRESNEL_MODEL == 4
    return fresnel_fitted(cos_theta, lobe.fit_f0, lobe.fit_q1, lobe.fit_q2, lobe.fit_q3);
#else
    return fresnel_exact(cos_theta, lobe.param_a, lobe.param_b);
#endif
  }
  return fresnel_f82_tint(cos_theta, lobe.param_a, lobe.param_b);
}

/* GGX normal distribution (Trowbridge–Reitz), alpha = roughness². */
float ggx_d(float cos_h, float alpha)
{
  float a2 = alpha * alpha;
  float d = cos_h * cos_h * (a2 - 1.0) + 1.0;
  return a2 / (PI * d * d);
}

/* Smith Λ for GGX. */
float ggx_lambda(float cos_theta, float alpha)
{
  float c2 = max(cos_theta * cos_theta, 1e-12);
  float t2 = (1.0 - c2) / c2;
  return 0.5 * (-1.0 + sqrt(1.0 + alpha * alpha * t2));
}

/* Specular BRDF value times cos(light): D G2 F / (4 cos_v), height-correlated Smith G2. */
vec3 ggx_eval_cos(Lobe lobe, float alpha, vec3 n, vec3 v, vec3 l)
{
  float nl = dot(n, l), nv = dot(n, v);
  if (nl <= 0.0 || nv <= 0.0) {
    return vec3(0.0);
  }
  vec3 h = normalize(v + l);
  float g2 = 1.0 / (1.0 + ggx_lambda(nv, alpha) + ggx_lambda(nl, alpha));
  vec3 f = lobe_fresnel(lobe, max(dot(v, h), 0.0));
  return lobe.weight * f * (ggx_d(max(dot(n, h), 0.0), alpha) * g2 / (4.0 * nv));
}
