/* Direct light of one emitter (pass_params.emitter) at every sample of a view: unoccluded irradiance
 * (lights.glsl) times the light's visible fraction from its shadow samples (visibility.glsl).
 * out_diffuse: irradiance / π (the light of Cycles' Diffuse Direct, before its colour);
 * out_glossy: glossy radiance with the lobes' colour, from the GGX lobes evaluated at a
 * representative point on the light with the lobe widened by the light's size (Karis 2013, a
 * named approximation; twin: gi_addon/core/lights.py representative_direction). A mesh light
 * (core/mesh_lights.py) lights the lobes of objects without a distance cube map only. */

/* Point on the emitter closest to the reflected ray x + t·r, and the light's angular radius. */
vec3 representative_direction(Emitter e, vec3 x, vec3 r, out float size_over_dist)
{
  if (e.kind == KIND_DISTANT) {
    /* Turn the sun's centre towards r by at most its angular radius. */
    vec3 c = -e.direction;
    vec3 d = r - c * dot(r, c);
    float cos_rc = dot(r, c);
    size_over_dist = tan(e.radius);
    if (cos_rc >= cos(e.radius) || length(d) < 1e-8) {
      return cos_rc >= cos(e.radius) ? r : c;
    }
    return normalize(c * cos(e.radius) + normalize(d) * sin(e.radius));
  }
  vec3 c = e.position - x;
  float dist = length(c);
  if (e.kind == KIND_POINT) {
    size_over_dist = 0.0;
    return c / max(dist, 1e-30);
  }
  if (e.kind == KIND_POLYGON) {
    vec3 nl = e.direction;
    float denom = dot(r, nl);
    vec3 p = e.position;
    float lu = length(e.axis_u), lv = length(e.axis_v);
    if ((e.two_sided ? abs(denom) : -denom) > 1e-6) {
      float t = dot(e.position - x, nl) / denom;
      vec3 hit = x + r * max(t, 0.0) - e.position;
      vec2 ab = vec2(dot(hit, e.axis_u) / (lu * lu), dot(hit, e.axis_v) / (lv * lv));
      if (e.ellipse) {
        float m = length(ab);
        ab = m > 1.0 ? ab / m : ab;
      }
      else {
        ab = clamp(ab, vec2(-1.0), vec2(1.0));
      }
      p = e.position + ab.x * e.axis_u + ab.y * e.axis_v;
    }
    size_over_dist = sqrt(4.0 * lu * lv * (e.ellipse ? 0.25 * PI : 1.0) / PI) / max(dist, 1e-30);
    return normalize(p - x);
  }
  /* Disc facing the receiver. */
  vec3 w = c / max(dist, 1e-30);
  vec3 closest = r * max(dot(c, r), 0.0) - c;
  vec3 in_plane = closest - w * dot(closest, w);
  float m = length(in_plane);
  vec3 p = c + (m > e.radius ? in_plane * (e.radius / m) : in_plane);
  size_over_dist = e.radius / max(dist, 1e-30);
  return normalize(p);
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
  vec3 irradiance = unoccluded_irradiance(e, g.x, g.n);
  vec2 acc = texelFetch(visibility, pixel, 0).rg;
  /* No shadow samples (shadows off): fully visible; no weight at all: below every sample's horizon. */
  float visible = pass_params.use_shadows == 0 ? 1.0 : (acc.y > 0.0 ? acc.x / acc.y : 0.0);
  irradiance *= visible;
  out_diffuse = vec4(irradiance * INV_PI, 0.0);

  vec3 r = reflect(-g.v, g.n);
  /* An object with a distance cube map reflects emissive surfaces in it (mirror.glsl, the
   * clusters): a mesh light's highlight is for the others. */
  int count = e.mesh && capture_state(g.object) != CAPTURE_NONE ? 0 : lobe_count(g.material);
  vec3 glossy = vec3(0.0);
  if (count > 0 && (any(greaterThan(irradiance, vec3(0.0))) || visible > 0.0)) {
    float size_over_dist;
    vec3 l = representative_direction(e, g.x, r, size_over_dist);
    for (int i = 0; i < count; i++) {
      Lobe lobe = lobe_fetch(g.material, i);
      lobe_apply_texture(lobe, g.uv);
      float alpha = lobe.roughness * lobe.roughness;
      if (alpha <= SINGULAR_ALPHA) {
        glossy += lobe.weight * lobe_fresnel(lobe, max(dot(g.n, g.v), 0.0)) *
                  emitter_radiance_along(e, g.x, r) * visible;
        continue;
      }
      alpha = max(alpha, MIN_ALPHA);
      float widened = min(alpha + 0.5 * size_over_dist, 1.0);
      float norm = (alpha / widened) * (alpha / widened);
      float nl = max(dot(g.n, l), 1e-4);
      /* ggx_eval_cos holds cos(l); the irradiance holds it already. */
      glossy += ggx_eval_cos(lobe, widened, g.n, g.v, l) / nl * norm * irradiance;
    }
  }
  out_glossy = vec4(glossy, 0.0);
}
