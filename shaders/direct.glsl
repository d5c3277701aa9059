/* Direct light of one emitter (pass_params.emitter) at every sample of a view: unoccluded irradiance
 * (lights.glsl) times the light's visible fraction from its shadow samples (visibility.glsl).
 * out_diffuse: irradiance / π (the light of Cycles' Diffuse Direct, before its colour);
 * out_glossy: glossy radiance with the lobes' colour: a point light's lobe at its direction; an
 * extended light's lobe integrated over the cap of the sky the light subtends (emitter_cap; the
 * clusters' ggx_cap_integral, caps.glsl), the Fresnel at the direction it returns; a mirror's
 * the light's radiance where the reflected ray meets it. A mesh light (core/mesh_lights.py)
 * lights the lobes of objects without a distance cube map only. */

/* An extended emitter as a cap of the sky seen from x: its centre direction, sin²σ and the
 * radiance inside it (twin: core/glossy_lights.py emitter_cap). */
vec3 emitter_cap(Emitter e, vec3 x, out float sin2_s, out vec3 radiance)
{
  if (e.kind == KIND_DISTANT) {
    float s = sin(min(max(e.radius, 1e-6), 0.5 * PI));
    sin2_s = s * s;
    radiance = e.emission / (PI * sin2_s);
    return -e.direction;
  }
  vec3 d = e.position - x;
  float dist2 = max(dot(d, d), 1e-30);
  vec3 c = d * inversesqrt(dist2);
  float rho2 = e.radius * e.radius;
  if (e.kind == KIND_POLYGON) {
    float area = 4.0 * length(e.axis_u) * length(e.axis_v) * (e.ellipse ? 0.25 * PI : 1.0);
    rho2 = area / PI * abs(dot(c, e.direction));
  }
  sin2_s = rho2 / (dist2 + rho2);
  radiance = spot_attenuation(e, -c) * e.emission;
  return c;
}

/* The lobe integrated over an extended emitter, without Fresnel, and the direction to take the
 * Fresnel at (twin: core/glossy_lights.py emitter_glossy). */
vec3 emitter_glossy(Emitter e, vec3 x, vec3 n, vec3 v, float alpha, out vec3 rep)
{
  /* An elongated rectangle in pieces about as long as wide (core/glossy_lights.py cap_pieces). */
  int count = 1;
  vec3 step = vec3(0.0);
  if (e.kind == KIND_POLYGON && !e.ellipse) {
    float lu = length(e.axis_u), lv = length(e.axis_v);
    count = int(clamp(floor(max(lu, lv) / max(min(lu, lv), 1e-30) + 0.5), 1.0, float(MAX_CAP_PIECES)));
    if (count > 1) {
      bool along_u = lu >= lv;
      step = (along_u ? e.axis_u : e.axis_v) / float(count);
      if (along_u) { e.axis_u = step; } else { e.axis_v = step; }
    }
  }
  LobeSamples samples = lobe_samples(alpha, n, v);
  vec3 centre = e.position, total = vec3(0.0);
  float best = -1.0;
  rep = n;
  for (int i = 0; i < count; i++) {
    e.position = centre + float(2 * i + 1 - count) * step;
    float s2;
    vec3 radiance;
    vec3 c = emitter_cap(e, x, s2, radiance);
    bool point = sqrt(s2) < POINT_CAP * alpha;
    vec3 piece_rep;
    float value = ggx_cap_integral(alpha, n, v, c, s2, point, samples, piece_rep);
    if (point) { piece_rep = c; }
    if (value > best) { best = value; rep = piece_rep; }
    total += value * radiance;
  }
  return total;
}

/* Radiance seen along the ray x + t·r if it hits the emitter, else 0 (mirror lobes). */
vec3 emitter_radiance_along(Emitter e, vec3 x, vec3 r)
{
  if (e.kind == KIND_POINT) {
    return vec3(0.0);
  }
  if (e.kind == KIND_DISTANT) {
    float h = max(e.radius, 1e-6);
    float s = sin(min(h, 0.5 * PI));
    return dot(r, -e.direction) >= cos(h) ? e.emission / (PI * s * s) : vec3(0.0);
  }
  vec3 c = e.position - x;
  if (e.kind == KIND_DISC) {
    float t = dot(c, r);
    return (t > 0.0 && length(c - r * t) <= e.radius) ? e.emission : vec3(0.0);
  }
  float denom = dot(r, e.direction);
  if ((e.two_sided ? abs(denom) : -denom) <= 1e-8) {
    return vec3(0.0);  /* parallel, or seeing a one-sided light's back */
  }
  float t = dot(c, e.direction) / denom;
  vec3 hit = x + r * t - e.position;
  float lu = length(e.axis_u), lv = length(e.axis_v);
  vec2 ab = vec2(dot(hit, e.axis_u) / (lu * lu), dot(hit, e.axis_v) / (lv * lv));
  bool inside = e.ellipse ? dot(ab, ab) <= 1.0 : all(lessThanEqual(abs(ab), vec2(1.0)));
  return (t > 0.0 && inside) ? e.emission : vec3(0.0);
}

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    discard;
  }
  Emitter e = emitter_fetch(light_table, pass_params.emitter);
  /* Light linking: an object outside the light's receivers gets none of it. */
  if (e.link >= 0 && texelFetch(light_link_table, table_texel(e.link + g.object), 0).x < 0.5) {
    discard;
  }
  vec3 unoccluded = unoccluded_irradiance(e, g.x, g.n);
  vec2 acc = texelFetch(visibility, pixel, 0).rg;
  /* No shadow samples (shadows off): fully visible; no weight at all: below every sample's horizon. */
  float visible = pass_params.use_shadows == 0 ? 1.0 : (acc.y > 0.0 ? acc.x / acc.y : 0.0);
  vec3 irradiance = unoccluded * visible;
  out_diffuse = vec4(irradiance * INV_PI, 0.0);

  vec3 r = reflect(-g.v, g.n);
  /* An object with a distance cube map reflects emissive surfaces in it (mirror.glsl, the
   * clusters): a mesh light's highlight is for the others. Behind a one-sided light or in a
   * light's plane nothing reaches the lobes either. */
  bool reached = visible > 0.0 && (e.kind == KIND_DISTANT || any(greaterThan(unoccluded, vec3(0.0))));
  int count = !reached || (e.mesh && capture_state(g.object) != CAPTURE_NONE) ? 0 : lobe_count(g.material);
  vec3 glossy = vec3(0.0);
  for (int i = 0; i < count; i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    lobe_apply_texture(lobe, g);
    float alpha = lobe.roughness * lobe.roughness;
    if (alpha <= SINGULAR_ALPHA) {
      glossy += lobe.weight * lobe_fresnel(lobe, max(dot(g.n, g.v), 0.0)) *
                emitter_radiance_along(e, g.x, r) * visible;
      continue;
    }
    alpha = max(alpha, MIN_ALPHA);
    if (e.kind == KIND_POINT) {
      /* ggx_eval_cos holds cos(l); the irradiance holds it already. */
      vec3 l = normalize(e.position - g.x);
      glossy += ggx_eval_cos(lobe, alpha, g.n, g.v, l) / max(dot(g.n, l), 1e-4) * irradiance;
      continue;
    }
    vec3 rep;
    vec3 light = emitter_glossy(e, g.x, g.n, g.v, alpha, rep);
    vec3 h = normalize(g.v + rep);
    glossy += lobe.weight * lobe_fresnel(lobe, clamp(dot(g.v, h), 0.0, 1.0)) * light * visible;
  }
  out_glossy = vec4(glossy, 0.0);
}
