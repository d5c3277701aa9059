/* Direct light of one emitter (pass_params.emitter) at every sample of a view: unoccluded irradiance
 * (lights.glsl) times the light's visible fraction from its shadow samples (visibility.glsl).
 * out_diffuse: irradiance / π (the light of Cycles' Diffuse Direct, before its colour);
 * out_glossy: glossy radiance with the lobes' colour: a point light's lobe at its direction; an
 * extended light's lobe integrated over the cap of the sky the light subtends (emitter_cap; the
 * clusters' ggx_cap_integral, caps.glsl), the Fresnel at the direction it returns; a mirror's
 * the light's radiance where the reflected ray meets it. A mesh light (core/mesh_lights.py)
 * lights the lobes of objects without a distance cube map only. */

/* A convex polygon (vertices relative to the viewer) as the cap of its solid angle about the
 * mean direction of its solid angle: sin²σ, and the direction up to its sign (twin:
 * core/glossy_lights.py polygon_cap). */
float polygon_cap(vec3 rel[MASS_VERTICES], int k, out vec3 mean)
{
  vec3 o = rel[0] / max(length(rel[0]), 1e-30);
  float omega = 0.0;
  for (int i = 1; i + 1 < k; i++) {
    vec3 a = rel[i] / max(length(rel[i]), 1e-30);
    vec3 b = rel[i + 1] / max(length(rel[i + 1]), 1e-30);
    float triple = dot(o, cross(a, b));
    float denom = 1.0 + dot(o, a) + dot(a, b) + dot(b, o);
    omega += (triple == 0.0 && denom == 0.0) ? 0.0 : 2.0 * atan(triple, denom);
  }
  omega = min(abs(omega), 2.0 * PI);
  vec3 f = vec3(0.0);
  for (int i = 0; i < k; i++) {
    f += lambert_edge(rel[i] / max(length(rel[i]), 1e-30),
                      rel[(i + 1) % k] / max(length(rel[(i + 1) % k]), 1e-30));
  }
  float len = length(f);
  mean = f / max(len, 1e-30);
  float t = omega / (2.0 * PI);
  return len > 1e-12 ? clamp(t * (2.0 - t), 0.0, 1.0) : 0.0;
}

/* An area light's cap from its polygon (light_shape's, relative to the receiver): its
 * direction, towards the light's centre d (the centre's direction for a receiver in the
 * light's plane), and sin²σ (twin: core/glossy_lights.py area_cap). */
vec3 area_cap(vec3 rel[MASS_VERTICES], int k, vec3 d, out float sin2_s)
{
  vec3 mean;
  sin2_s = polygon_cap(rel, k, mean);
  return sin2_s > 0.0 ? (dot(mean, d) > 0.0 ? mean : -mean) : d / max(length(d), 1e-15);
}

/* A sun's or a sized point or spot light's cap of the sky seen from x: its centre direction,
 * sin²σ and the radiance inside it (twin: core/glossy_lights.py emitter_cap; an area light's
 * is area_cap's). */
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
  sin2_s = e.radius * e.radius / (dist2 + e.radius * e.radius);
  radiance = spot_attenuation(e, -c) * e.emission;
  return c;
}

/* An area light as the lobe integrates over it, from x: its polygon relative to x (a rectangle's
 * corners, an ellipse's ELLIPSE_VERTICES-gon of its area; the count returned), POLYGON_GRID²
 * points of it of equal area, relative to x, and its plane's normal (twin:
 * core/glossy_lights.py light_shape). */
int light_shape(Emitter e, vec3 x, out vec3 rel[MASS_VERTICES], out vec3 grid[POLYGON_GRID * POLYGON_GRID],
                out vec3 facing)
{
  vec3 centre = e.position - x;
  int k = 4;
  if (e.ellipse) {
    k = ELLIPSE_VERTICES;
    float scale = sqrt(2.0 * PI / (float(k) * sin(2.0 * PI / float(k))));
    for (int i = 0; i < ELLIPSE_VERTICES; i++) {
      float phi = 2.0 * PI * float(i) / float(k);
      rel[i] = centre + scale * (cos(phi) * e.axis_u + sin(phi) * e.axis_v);
    }
  }
  else {
    rel[0] = centre - e.axis_u - e.axis_v;
    rel[1] = centre + e.axis_u - e.axis_v;
    rel[2] = centre + e.axis_u + e.axis_v;
    rel[3] = centre - e.axis_u + e.axis_v;
  }
  for (int i = 0; i < POLYGON_GRID; i++) {
    for (int j = 0; j < POLYGON_GRID; j++) {
      vec3 spot;
      if (e.ellipse) {
        float radius = sqrt((float(i) + 0.5) / float(POLYGON_GRID));
        float theta = 2.0 * PI * (float(j) + 0.5 * float(i % 2) + 0.5) / float(POLYGON_GRID);
        spot = radius * (cos(theta) * e.axis_u + sin(theta) * e.axis_v);
      }
      else {
        spot = (2.0 * (float(i) + 0.5) / float(POLYGON_GRID) - 1.0) * e.axis_u +
               (2.0 * (float(j) + 0.5) / float(POLYGON_GRID) - 1.0) * e.axis_v;
      }
      grid[i * POLYGON_GRID + j] = centre + spot;
    }
  }
  facing = cross(e.axis_u, e.axis_v);
  facing = facing / max(length(facing), 1e-30);
  return k;
}

/* The lobe integrated over an extended emitter, without Fresnel, and the direction to take the
 * Fresnel at: an area light over its shape, spheres and suns over their cap, a narrow cap as
 * the lobe at its centre (twin: core/glossy_lights.py emitter_glossy, is_point_cap). */
vec3 emitter_glossy(Emitter e, vec3 x, vec3 n, vec3 v, float alpha, out vec3 rep)
{
  float s2;
  vec3 radiance, c;
  bool area = e.kind == KIND_POLYGON;
  vec3 rel[MASS_VERTICES];
  vec3 grid[POLYGON_GRID * POLYGON_GRID];
  vec3 facing;
  int k = 0;
  if (area) {      /* the polygon once, for its cap and its integral */
    k = light_shape(e, x, rel, grid, facing);
    c = area_cap(rel, k, e.position - x, s2);
    radiance = spot_attenuation(e, -c) * e.emission;
  }
  else {
    c = emitter_cap(e, x, s2, radiance);
  }
  float sigma = sqrt(s2);
  if (sigma < TINY_CAP || (!area && sigma < POINT_CAP * alpha)) {
    rep = c;
    float nc = dot(n, c);
    return ggx_lobe_density(alpha, n, v, c) * ggx_bracket(alpha, n, v, c) / max(nc, 1e-4) *
           cap_irradiance(nc, s2) * radiance;
  }
  LobeSamples samples = lobe_samples(alpha, n, v);
  if (area) {
    return ggx_polygon_integral(alpha, n, v, rel, k, grid, facing, samples, rep) * radiance;
  }
  return ggx_cap_integral(alpha, n, v, c, s2, false, samples, rep) * radiance;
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
