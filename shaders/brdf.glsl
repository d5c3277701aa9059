/* Materials as the exporter reduces them (gi_addon/scene.py): Lambert + up to MAX_LOBES GGX lobes
 * + emission; the GGX formulas and each lobe's Fresnel (twin: gi_addon/core/brdf.py, same names).
 * No textures are read here: materials.glsl fetches lobes from the material table. */

struct Lobe {
  vec3 weight, param_a, param_b, fit_f0, fit_q1, fit_q2, fit_q3;
  float roughness;
  int mode, texture, weight_texture, roughness_texture;
};

/* Fresnel of a lobe at cos_theta with the render's Fresnel model (fresnel.glsl):
 * none (Glossy BSDF) 1; dielectric (Principled specular) the exact formula with k = 0;
 * conductor n + ik by FRESNEL_MODEL, fixed when the program is built; F82-tint from F0 and tint. */
vec3 lobe_fresnel(Lobe lobe, float cos_theta)
{
  if (lobe.mode == FRESNEL_NONE) {
    return vec3(1.0);
  }
  if (lobe.mode == FRESNEL_DIELECTRIC) {
    /* Blended from the tinted F0 (param_b) to 1 as the real Fresnel goes from F0(eta) to 1. */
    float eta = lobe.param_a.x;
    float f0 = (eta - 1.0) * (eta - 1.0) / ((eta + 1.0) * (eta + 1.0));
    float s = clamp((fresnel_exact(cos_theta, vec3(eta), vec3(0.0)).x - f0) / max(1.0 - f0, 1e-12), 0.0, 1.0);
    return lobe.param_b + (vec3(1.0) - lobe.param_b) * s;
  }
  if (lobe.mode == FRESNEL_CONDUCTOR) {
#if FRESNEL_MODEL == FRESNEL_MODEL_SCHLICK
    return fresnel_schlick(cos_theta, fresnel_exact(1.0, lobe.param_a, lobe.param_b));
#elif FRESNEL_MODEL == FRESNEL_MODEL_LAZANYI
    return fresnel_lazanyi(cos_theta, lobe.param_a, lobe.param_b);
#elif FRESNEL_MODEL == FRESNEL_MODEL_LAZANYI_COMPENSATED
    return fresnel_lazanyi_compensated(cos_theta, lobe.param_a, lobe.param_b, 6.0);
#elif FRESNEL_MODEL == FRESNEL_MODEL_FITTED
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

/* Hammersley point i of count: ((i + 1/2) / count, the radical inverse of i in base 2). */
vec2 hammersley(int i, int count)
{
  return vec2((float(i) + 0.5) / float(count), float(bitfieldReverse(uint(i))) * 2.3283064365386963e-10);
}

/* A half vector in the normal's frame (z = n) drawn from D(h)(n.h) at the point xi of the
 * unit square. */
vec3 ggx_sample_half(float alpha, vec2 xi)
{
  float a2 = alpha * alpha;
  float cos_h = sqrt((1.0 - xi.x) / (1.0 + (a2 - 1.0) * xi.x));
  float sin_h = sqrt(max(1.0 - cos_h * cos_h, 0.0));
  float phi = 2.0 * PI * xi.y;
  return vec3(sin_h * cos(phi), sin_h * sin(phi), cos_h);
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
