/* Fresnel reflectance of metals (complex IOR n + ik): the exact formula and its approximations.
 *
 * GLSL twins of gi_addon/core/fresnel.py (DESIGN.md, section I); the formulas, their sources and
 * their derivations are in the docstrings there. Each numpy name carries the prefix `fresnel_`
 * here (exact -> fresnel_exact, schlick -> fresnel_schlick, lazanyi -> fresnel_lazanyi,
 * lazanyi_compensation -> fresnel_lazanyi_compensation, lazanyi_compensated ->
 * fresnel_lazanyi_compensated, f82_tint_b -> fresnel_f82_tint_b, f82 -> fresnel_f82,
 * f82_tint -> fresnel_f82_tint, fitted -> fresnel_fitted). Every function has a float version and
 * a vec3 (per RGB channel) version. cos_theta is clamped into [0, 1]; results are in [0, 1] and
 * finite in float32 for n in [0, 1e3], k in [0, 1e2].
 */

/* Below this n the conductor formula meets 0/0 at normal incidence; F changes by < 1e-5. */
#define FRESNEL_N_MIN 1e-6

/* Exact unpolarised conductor Fresnel (pbrt-v4 FrComplex), written with real numbers as Cycles'
 * fresnel_conductor_polarized does: u + iv = eta cos_t = sqrt(eta^2 - sin^2), principal root. */
float fresnel_exact(float cos_theta, float n, float k)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  n = max(n, FRESNEL_N_MIN);
  k = max(k, 0.0);
  /* (n^2 - k^2 - 1) + c^2 rather than n^2 - k^2 - sin^2: exact c^2 for n = 1, k = 0, where the
   * rounding of 1 - c^2 in float32 would turn "no interface" into a mirror at grazing. */
  float t1 = (n * n - k * k - 1.0) + c * c;
  float nk = n * k;
  float t2 = sqrt(t1 * t1 + 4.0 * nk * nk);
  /* Take the larger of u^2, v^2 from the sum and the other from u v = n k, so neither suffers the
   * cancellation of t2 - |t1|. */
  float u, v;
  if (t1 >= 0.0) {
    u = sqrt(0.5 * (t2 + t1));
    v = (u > 0.0) ? nk / u : 0.0;
  }
  else {
    v = sqrt(0.5 * (t2 - t1));
    u = (v > 0.0) ? nk / v : 0.0;
  }
  float rs_num = (c - u) * (c - u) + v * v;
  float rs_den = (c + u) * (c + u) + v * v;
  /* r_par multiplied through by eta: (eta^2 c - (u + iv)) / (eta^2 c + (u + iv)). */
  float a = (n * n - k * k) * c;
  float b = 2.0 * nk * c;
  float rp_num = (a - u) * (a - u) + (b - v) * (b - v);
  float rp_den = (a + u) * (a + u) + (b + v) * (b + v);
  /* Both denominators vanish only at n = 1, k = 0, grazing: F = 0, its limit along theta. */
  float rs = (rs_den > 0.0) ? rs_num / rs_den : 0.0;
  float rp = (rp_den > 0.0) ? rp_num / rp_den : 0.0;
  return clamp(0.5 * (rs + rp), 0.0, 1.0);
}

vec3 fresnel_exact(float cos_theta, vec3 n, vec3 k)
{
  return vec3(fresnel_exact(cos_theta, n.x, k.x),
              fresnel_exact(cos_theta, n.y, k.y),
              fresnel_exact(cos_theta, n.z, k.z));
}

/* Schlick 1994: F0 + (1 - F0)(1 - c)^5. */
float fresnel_schlick(float cos_theta, float f0)
{
  float s = 1.0 - clamp(cos_theta, 0.0, 1.0);
  float s2 = s * s;
  return clamp(f0 + (1.0 - f0) * (s2 * s2 * s), 0.0, 1.0);
}

vec3 fresnel_schlick(float cos_theta, vec3 f0)
{
  float s = 1.0 - clamp(cos_theta, 0.0, 1.0);
  float s2 = s * s;
  return clamp(f0 + (1.0 - f0) * (s2 * s2 * s), 0.0, 1.0);
}

/* Lazanyi & Szirmay-Kalos 2005: [(n-1)^2 + 4n(1-c)^5 + k^2] / [(n+1)^2 + k^2]. */
float fresnel_lazanyi(float cos_theta, float n, float k)
{
  float s = 1.0 - clamp(cos_theta, 0.0, 1.0);
  float s2 = s * s;
  n = max(n, FRESNEL_N_MIN);
  k = max(k, 0.0);
  float k2 = k * k;
  return clamp(((n - 1.0) * (n - 1.0) + 4.0 * n * (s2 * s2 * s) + k2) /
               ((n + 1.0) * (n + 1.0) + k2), 0.0, 1.0);
}

vec3 fresnel_lazanyi(float cos_theta, vec3 n, vec3 k)
{
  float s = 1.0 - clamp(cos_theta, 0.0, 1.0);
  float s2 = s * s;
  n = max(n, vec3(FRESNEL_N_MIN));
  k = max(k, vec3(0.0));
  vec3 k2 = k * k;
  return clamp(((n - 1.0) * (n - 1.0) + 4.0 * n * (s2 * s2 * s) + k2) /
               ((n + 1.0) * (n + 1.0) + k2), 0.0, 1.0);
}

/* a = [F_S(c_bar) - F(c_bar)] / [c_bar (1 - c_bar)^alpha], c_bar = 1 / (1 + alpha): once per
 * material. */
float fresnel_lazanyi_compensation(float n, float k, float alpha)
{
  float c_bar = 1.0 / (1.0 + alpha);
  return (fresnel_lazanyi(c_bar, n, k) - fresnel_exact(c_bar, n, k)) /
         (c_bar * pow(1.0 - c_bar, alpha));
}

vec3 fresnel_lazanyi_compensation(vec3 n, vec3 k, float alpha)
{
  float c_bar = 1.0 / (1.0 + alpha);
  return (fresnel_lazanyi(c_bar, n, k) - fresnel_exact(c_bar, n, k)) /
         (c_bar * pow(1.0 - c_bar, alpha));
}

/* F_S(c) - a c (1 - c)^alpha, a from fresnel_lazanyi_compensation (alpha > 0). */
float fresnel_lazanyi_compensated(float cos_theta, float n, float k, float alpha, float a)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  return clamp(fresnel_lazanyi(c, n, k) - a * c * pow(1.0 - c, alpha), 0.0, 1.0);
}

vec3 fresnel_lazanyi_compensated(float cos_theta, vec3 n, vec3 k, float alpha, vec3 a)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  return clamp(fresnel_lazanyi(c, n, k) - a * (c * pow(1.0 - c, alpha)), 0.0, 1.0);
}

float fresnel_lazanyi_compensated(float cos_theta, float n, float k, float alpha)
{
  return fresnel_lazanyi_compensated(
      cos_theta, n, k, alpha, fresnel_lazanyi_compensation(n, k, alpha));
}

vec3 fresnel_lazanyi_compensated(float cos_theta, vec3 n, vec3 k, float alpha)
{
  return fresnel_lazanyi_compensated(
      cos_theta, n, k, alpha, fresnel_lazanyi_compensation(n, k, alpha));
}

/* Cycles fresnel_f82tint_B: B = F_Schlick(1/7) * 7 / (6/7)^6 * (1 - tint); once per material. */
float fresnel_f82_tint_b(float f0, float tint)
{
  const float f = 6.0 / 7.0;
  const float f5 = (f * f) * (f * f) * f;
  return (f0 + (1.0 - f0) * f5) * (7.0 / (f5 * f)) * (1.0 - tint);
}

vec3 fresnel_f82_tint_b(vec3 f0, vec3 tint)
{
  const float f = 6.0 / 7.0;
  const float f5 = (f * f) * (f * f) * f;
  return (f0 + (1.0 - f0) * f5) * (7.0 / (f5 * f)) * (1.0 - tint);
}

/* Cycles fresnel_f82: clamp(F0 + (1 - F0) s^5 - B c s^6, 0, 1), s = 1 - c. */
float fresnel_f82(float cos_theta, float f0, float b)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  float s = 1.0 - c;
  float s5 = (s * s) * (s * s) * s;
  return clamp(f0 + (1.0 - f0) * s5 - b * c * s5 * s, 0.0, 1.0);
}

vec3 fresnel_f82(float cos_theta, vec3 f0, vec3 b)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  float s = 1.0 - c;
  float s5 = (s * s) * (s * s) * s;
  return clamp(f0 + (1.0 - f0) * s5 - b * (c * s5 * s), 0.0, 1.0);
}

float fresnel_f82_tint(float cos_theta, float f0, float tint)
{
  return fresnel_f82(cos_theta, f0, fresnel_f82_tint_b(f0, tint));
}

vec3 fresnel_f82_tint(float cos_theta, vec3 f0, vec3 tint)
{
  return fresnel_f82(cos_theta, f0, fresnel_f82_tint_b(f0, tint));
}

/* Our fitted model: F = f0 + s^5 [(1 - f0) + c (q1 + c (q2 + c q3))], params = (f0, q1, q2, q3)
 * from gi_addon.core.fresnel.fit (minimax over the angle, once per material). */
float fresnel_fitted(float cos_theta, vec4 params)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  float s = 1.0 - c;
  float s5 = (s * s) * (s * s) * s;
  float grazing = (1.0 - params.x) + c * (params.y + c * (params.z + c * params.w));
  return clamp(params.x + s5 * grazing, 0.0, 1.0);
}

/* RGB: each argument holds one parameter for the three channels (numpy params[:, j]). */
vec3 fresnel_fitted(float cos_theta, vec3 f0, vec3 q1, vec3 q2, vec3 q3)
{
  float c = clamp(cos_theta, 0.0, 1.0);
  float s = 1.0 - c;
  float s5 = (s * s) * (s * s) * s;
  vec3 grazing = (1.0 - f0) + c * (q1 + c * (q2 + c * q3));
  return clamp(f0 + s5 * grazing, 0.0, 1.0);
}
