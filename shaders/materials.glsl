/* The material table (gpu/resources.py material_rows), one row of MATERIAL_TEXELS texels a
 * material:
 *   0: diffuse.rgb, diffuse texture      1: emission.rgb, lobe count
 *   LOBE_OFFSET + LOBE_STRIDE·l + 0: weight.rgb, roughness   +1: param_a.rgb, Fresnel mode
 *                                 + 2: param_b.rgb, texture    +3..+6: fitted-Fresnel parameters
 *                                   (+3.w the weight texture, +4.w the roughness texture,
 *                                   +5.w whether the lobe lies under the coat)
 *                                 + LOBE_ENERGY: Fms.rgb, Multiscatter GGX (1) or not (0)
 *                                 + LOBE_ENERGY + 1..4: (1 - E) / E at cos_v = j / 15
 *                                 + LOBE_BLEND..+3: the Fresnel's mean blend s at cos_v = j / 15
 *   HOLDOUT_TEXEL: x = the Holdout shader's weight, y = the emission's image (-1 none; then
 *                  texel 1 holds the emission itself, else what multiplies its image),
 *                  z = the normal's node program, w = the opacity's (-1 none; read by
 *                  gbuffer.glsl and shadow.glsl)
 *   LAYER_TEXEL..+3: the diffuse's layering curve at cos_v = j / 15
 *   COAT_TEXEL: tint.rgb, weight   +1: IOR, diffuse coated, emission coated, has a coat
 *           +2..+5: the coat's attenuation curve at cos_v = j / 15
 *   REFRACTION_TEXEL: weight.rgb, IOR   +1: tint.rgb, roughness   +2: reflection tint.rgb,
 *           under the coat   +3: tinted F0.rgb, whether the material refracts (glass) */

/* A curve of LAYER_SAMPLES values at cos_v = j / (N - 1) in 4 texels of a material's row from
 * `first`, read linearly (twin: core/layering.py attenuation_at). */
float material_curve(int material, int first, float cos_v)
{
  float x = clamp(cos_v, 0.0, 1.0) * float(LAYER_SAMPLES - 1);
  int i = min(int(floor(x)), LAYER_SAMPLES - 2);
  float f = x - float(i);
  vec4 a = texelFetch(material_table, ivec2(first + i / 4, material), 0);
  vec4 b = texelFetch(material_table, ivec2(first + (i + 1) / 4, material), 0);
  return mix(a[i % 4], b[(i + 1) % 4], f);
}

/* What the material's coat leaves of what lies under it towards a viewer at cos_v: its
 * attenuation curve times its tint along the refracted path, mix(1, tint^(1 / cos_t), weight)
 * (twin: core/layering.py coat_factor). */
vec3 coat_factor(int material, float cos_v)
{
  vec4 a = texelFetch(material_table, ivec2(COAT_TEXEL, material), 0);
  float eta = texelFetch(material_table, ivec2(COAT_TEXEL + 1, material), 0).x;
  float c = clamp(cos_v, 0.0, 1.0);
  float cos_t = max(sqrt(max(1.0 - (1.0 - c * c) / (eta * eta), 0.0)), 1e-6);
  vec3 tint = vec3(1.0) + a.w * (pow(max(a.rgb, vec3(0.0)), vec3(1.0 / cos_t)) - vec3(1.0));
  return material_curve(material, COAT_TEXEL + 2, cos_v) * tint;
}

/* Whether the coat lies over the diffuse (y) and the emission (z) of a material (0 or 1). */
vec4 coat_flags(int material)
{
  return texelFetch(material_table, ivec2(COAT_TEXEL + 1, material), 0);
}

/* Lobe l of a material as a viewer at cos_v sees it: Multiscatter GGX's lobe is the single-
 * scattering one times 1 + Fms (1 - E) / E (twin: core/layering.py multiscatter_scale); a lobe
 * under the coat is weighted by what the coat leaves (coat_factor). */
Lobe lobe_fetch(int material, int l, float cos_v)
{
  Lobe lobe;
  int o = LOBE_OFFSET + LOBE_STRIDE * l;
  vec4 a = texelFetch(material_table, ivec2(o, material), 0);
  vec4 b = texelFetch(material_table, ivec2(o + 1, material), 0);
  vec4 c = texelFetch(material_table, ivec2(o + 2, material), 0);
  vec4 d = texelFetch(material_table, ivec2(o + 3, material), 0);
  vec4 e = texelFetch(material_table, ivec2(o + 4, material), 0);
  lobe.fit_f0 = d.rgb; lobe.weight_texture = int(floor(d.w + 0.5));
  lobe.fit_q1 = e.rgb; lobe.roughness_texture = int(floor(e.w + 0.5));
  vec4 q2 = texelFetch(material_table, ivec2(o + 5, material), 0);
  lobe.fit_q2 = q2.rgb;
  lobe.fit_q3 = texelFetch(material_table, ivec2(o + 6, material), 0).rgb;
  lobe.weight = a.rgb; lobe.roughness = a.w;
  lobe.param_a = b.rgb; lobe.mode = int(b.w + 0.5);
  lobe.param_b = c.rgb; lobe.texture = int(floor(c.w + 0.5));
  vec4 energy = texelFetch(material_table, ivec2(o + LOBE_ENERGY, material), 0);
  if (energy.w > 0.5) {
    lobe.weight *= 1.0 + energy.rgb * material_curve(material, o + LOBE_ENERGY + 1, cos_v);
  }
  if (q2.w > 0.5) {
    lobe.weight *= coat_factor(material, cos_v);
  }
  return lobe;
}

int lobe_count(int material)
{
  return int(texelFetch(material_table, ivec2(1, material), 0).w + 0.5);
}

/* A lobe's textures at the sample, each an image or a node program (pattern_rgb,
 * core/patterns.py): SpecularLobe.texture multiplies F0 (param_a) of an F82 lobe and the
 * weight of the others; weight_texture the weight; roughness_texture is the roughness (the
 * lobe's multiscatter and layering tables stay at its average). */
void lobe_apply_texture(inout Lobe lobe, Sample g)
{
  if (lobe.texture >= 0) {
    vec3 c = pattern_rgb(lobe.texture, g);
    if (lobe.mode == FRESNEL_F82) { lobe.param_a *= c; }
    else { lobe.weight *= c; }
  }
  if (lobe.weight_texture >= 0) {
    lobe.weight *= pattern_rgb(lobe.weight_texture, g);
  }
  if (lobe.roughness_texture >= 0) {
    lobe.roughness = clamp(pattern_rgb(lobe.roughness_texture, g).x, 0.0, 1.0);
  }
}

/* The share of the diffuse its specular layer leaves it towards a viewer at cos_v (1
 * throughout without a layer). */
float material_layering(int material, float cos_v)
{
  return material_curve(material, LAYER_TEXEL, cos_v);
}

/* The diffuse base colour and its texture at the sample, before any layer above it takes its
 * share. */
vec3 material_base(int material, Sample g)
{
  vec4 m0 = texelFetch(material_table, ivec2(0, material), 0);
  int texture_index = int(floor(m0.w + 0.5));
  return texture_index < 0 ? m0.rgb : m0.rgb * pattern_rgb(texture_index, g);
}

/* The diffuse colour seen from a viewer at cos_v: the base with its layering (and its coat's). */
vec3 material_diffuse(int material, Sample g, float cos_v)
{
  vec3 d = material_base(material, g) * material_layering(material, cos_v);
  return coat_flags(material).y > 0.5 ? d * coat_factor(material, cos_v) : d;
}

/* The emitted radiance at the sample: the colour, times its texture for a textured emission,
 * through the coat where it lies under one. */
vec3 material_emission(int material, Sample g)
{
  int texture_index = int(floor(texelFetch(material_table, ivec2(HOLDOUT_TEXEL, material), 0).y + 0.5));
  vec3 c = texelFetch(material_table, ivec2(1, material), 0).rgb;
  c = texture_index < 0 ? c : c * pattern_rgb(texture_index, g);
  return coat_flags(material).z > 0.5 ? c * coat_factor(material, max(dot(g.n, g.v), 0.0)) : c;
}

float material_holdout(int material)
{
  return texelFetch(material_table, ivec2(HOLDOUT_TEXEL, material), 0).x;
}

/* Cycles' albedo estimate of lobe l (bsdf_albedo), the lobe as lobe_fetch and
 * lobe_apply_texture give it, towards a viewer at cos_v: the Fresnel's mean over the lobe,
 * mix(F0, 1, s) with s from the lobe's curve (the tinted F0 of a dielectric, F0 of an F82
 * metal), the Fresnel at cos_v for a conductor, 1 for a Glossy BSDF (its weight is its colour),
 * times Multiscatter GGX's darkened weight, E (1 + Fms (1 - E) / E) (twin: core/layering.py
 * glossy_albedo). */
vec3 lobe_albedo(int material, int l, Lobe lobe, float cos_v)
{
  int o = LOBE_OFFSET + LOBE_STRIDE * l;
  float s = material_curve(material, o + LOBE_BLEND, cos_v);
  vec3 r = vec3(1.0);
  if (lobe.mode == FRESNEL_DIELECTRIC) { r = lobe.param_b + (vec3(1.0) - lobe.param_b) * s; }
  else if (lobe.mode == FRESNEL_F82) { r = lobe.param_a + (vec3(1.0) - lobe.param_a) * s; }
  else if (lobe.mode == FRESNEL_CONDUCTOR) { r = lobe_fresnel(lobe, clamp(cos_v, 0.0, 1.0)); }
  if (texelFetch(material_table, ivec2(o + LOBE_ENERGY, material), 0).w > 0.5) {
    r /= 1.0 + material_curve(material, o + LOBE_ENERGY + 1, cos_v);
  }
  return lobe.weight * r;
}

/* Σ of a material's lobes' albedo estimates, textures applied: Cycles' Glossy Color. */
vec3 glossy_reflectance(int material, Sample g, float nv)
{
  vec3 sum = vec3(0.0);
  int count = lobe_count(material);
  for (int i = 0; i < count; i++) {
    Lobe lobe = lobe_fetch(material, i, nv);
    lobe_apply_texture(lobe, g);
    sum += lobe_albedo(material, i, lobe, nv);
  }
  return sum;
}

/* The real dielectric Fresnel at relative IOR eta, above and below 1 (1 past the critical angle)
 * (twin: core/layering.py fresnel_dielectric). */
float fresnel_dielectric_real(float cos_i, float eta)
{
  float c = abs(cos_i);
  float g2 = eta * eta - 1.0 + c * c;
  if (g2 <= 0.0) {
    return 1.0;
  }
  float g = sqrt(g2);
  float a = (g - c) / max(g + c, 1e-30);
  float b = (c * (g + c) - 1.0) / max(c * (g - c) + 1.0, 1e-30);
  return 0.5 * a * a * (1.0 + b * b);
}

/* 1 - F of a glass interface at relative IOR eta (the IOR entering, its inverse leaving): F =
 * F0' + (1 - F0') s, s the real Fresnel remapped from F0(eta) to 1 (twin: core/refraction.py
 * transmission). */
vec3 glass_transmission(float cos_i, float eta, vec3 f0_tinted)
{
  float f0 = (eta - 1.0) * (eta - 1.0) / ((eta + 1.0) * (eta + 1.0));
  float s = clamp((fresnel_dielectric_real(cos_i, eta) - f0) / max(1.0 - f0, 1e-12), 0.0, 1.0);
  return vec3(1.0) - (f0_tinted + (vec3(1.0) - f0_tinted) * s);
}

struct Refraction {
  vec3 weight;            /* the closure's weight, the coat's share taken towards the viewer */
  float ior;
  vec3 tint;              /* per interface crossed */
  float roughness;
  vec3 reflection_tint;   /* per internal reflection */
  vec3 f0;                /* the Fresnel's tinted F0 */
  bool present;
};

Refraction refraction_fetch(int material, float cos_v)
{
  Refraction r;
  vec4 a = texelFetch(material_table, ivec2(REFRACTION_TEXEL, material), 0);
  vec4 b = texelFetch(material_table, ivec2(REFRACTION_TEXEL + 1, material), 0);
  vec4 c = texelFetch(material_table, ivec2(REFRACTION_TEXEL + 2, material), 0);
  vec4 d = texelFetch(material_table, ivec2(REFRACTION_TEXEL + 3, material), 0);
  r.weight = a.rgb; r.ior = a.w; r.tint = b.rgb; r.roughness = b.w;
  r.reflection_tint = c.rgb; r.f0 = d.rgb; r.present = d.w > 0.5;
  if (c.w > 0.5) {
    r.weight *= coat_factor(material, cos_v);
  }
  return r;
}

/* Cycles' Transmission Color: the weight times what the first interface lets through, (1 - F)
 * at cos_v, times its tint (twin: core/refraction.py transmission_color). */
vec3 material_transmission_color(int material, float cos_v)
{
  Refraction r = refraction_fetch(material, cos_v);
  if (!r.present) {
    return vec3(0.0);
  }
  return r.weight * r.tint * glass_transmission(clamp(cos_v, 0.0, 1.0), r.ior, r.f0);
}
