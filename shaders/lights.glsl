/* Unoccluded irradiance from Blender's lights (twin: gi_addon/core/lights.py, same names).
 * Emitter kinds KIND_* and POLYGON_VERTICES come from the generated header.
 * Light table: a RGBA32F texture, one row per emitter:
 *   0: position.xyz, kind      1: direction.xyz, radius
 *   2: axis_u.xyz, ellipse     3: axis_v.xyz, spot_cos_half
 *   4: emission.rgb, spot_smooth_inv
 *   5: two_sided, mesh (a mesh light: core/mesh_lights.py), its first entry in light_link_table
 *      (light linking: one texel an object, x = 1 where it lights it; -1: it lights all) */
/* A polygon clipped at a horizon gains at most one vertex per crossing: room to spare. */
#define MAX_CLIPPED (POLYGON_VERTICES + 4)

struct Emitter {
  int kind;
  vec3 position, direction, axis_u, axis_v, emission;
  float radius, spot_cos_half, spot_smooth_inv;
  bool ellipse, two_sided, mesh;
  int link;
};

Emitter emitter_fetch(sampler2D table, int index)
{
  Emitter e;
  vec4 t0 = texelFetch(table, ivec2(0, index), 0);
  vec4 t1 = texelFetch(table, ivec2(1, index), 0);
  vec4 t2 = texelFetch(table, ivec2(2, index), 0);
  vec4 t3 = texelFetch(table, ivec2(3, index), 0);
  vec4 t4 = texelFetch(table, ivec2(4, index), 0);
  vec4 t5 = texelFetch(table, ivec2(5, index), 0);
  e.position = t0.xyz; e.kind = int(t0.w + 0.5);
  e.direction = t1.xyz; e.radius = t1.w;
  e.axis_u = t2.xyz; e.ellipse = t2.w > 0.5;
  e.axis_v = t3.xyz; e.spot_cos_half = t3.w;
  e.emission = t4.rgb; e.spot_smooth_inv = t4.w;
  e.two_sided = t5.x > 0.5; e.mesh = t5.y > 0.5; e.link = int(floor(t5.z + 0.5));
  return e;
}

float spot_attenuation(Emitter e, vec3 to_receiver)
{
  if (e.spot_cos_half < -1.0) {
    return 1.0;
  }
  float cos_g = dot(to_receiver, e.direction);
  if (e.spot_smooth_inv == 0.0) {
    return cos_g > e.spot_cos_half ? 1.0 : 0.0;
  }
  return smoothstep(0.0, 1.0, (cos_g - e.spot_cos_half) * e.spot_smooth_inv);
}

/* Lambert's polygon irradiance, clipped at the horizon of (x, n); vertices relative to x. */
float polygon_irradiance(vec3 n, vec3 rel[POLYGON_VERTICES], int count)
{
  vec3 poly[MAX_CLIPPED];
  int m = 0;
  for (int i = 0; i < count; i++) {
    vec3 a = rel[i];
    vec3 b = rel[(i + 1) % count];
    float ha = dot(a, n), hb = dot(b, n);
    if (ha >= 0.0 && m < MAX_CLIPPED) { poly[m++] = a; }
    if ((ha >= 0.0) != (hb >= 0.0) && m < MAX_CLIPPED) { poly[m++] = a + (b - a) * (ha / (ha - hb)); }
  }
  if (m < 3) {
    return 0.0;
  }
  float e = 0.0;
  for (int i = 0; i < m; i++) {
    vec3 a = normalize(poly[i]);
    vec3 b = normalize(poly[(i + 1) % m]);
    vec3 c = cross(a, b);
    float s = length(c);
    if (s < 1e-12) { continue; }
    /* atan2 keeps the edge angle accurate for tiny, distant polygons where acos loses it. */
    e += atan(s, dot(a, b)) * dot(c / s, n);
  }
  return abs(0.5 * e);
}

/* The emitter's shape seen from x, relative to x (see emitter_polygon in lights.py). */
int emitter_polygon(Emitter e, vec3 x, out vec3 rel[POLYGON_VERTICES])
{
  if (e.kind == KIND_POLYGON && !e.ellipse) {
    vec3 c = e.position - x;
    rel[0] = c - e.axis_u - e.axis_v;
    rel[1] = c + e.axis_u - e.axis_v;
    rel[2] = c + e.axis_u + e.axis_v;
    rel[3] = c - e.axis_u + e.axis_v;
    return 4;
  }
  float scale = sqrt(2.0 * PI / (float(POLYGON_VERTICES) * sin(2.0 * PI / float(POLYGON_VERTICES))));
  vec3 u, v;
  if (e.kind == KIND_POLYGON) {
    u = e.axis_u; v = e.axis_v;
  }
  else {
    orthonormal_basis(normalize(x - e.position), u, v);
    u *= e.radius; v *= e.radius;
  }
  for (int i = 0; i < POLYGON_VERTICES; i++) {
    float a = 2.0 * PI * float(i) / float(POLYGON_VERTICES);
    rel[i] = e.position - x + scale * (cos(a) * u + sin(a) * v);
  }
  return POLYGON_VERTICES;
}

/* Irradiance from a spherical cap of unit radiance, angular radius σ (sin²σ given), its centre θ
 * from the normal (Snyder 1996; twin: core/lights.py cap_irradiance). */
float cap_irradiance(float cos_theta, float sin2_sigma)
{
  float c = clamp(cos_theta, -1.0, 1.0);
  float s2 = clamp(sin2_sigma, 1e-12, 1.0);
  if (s2 < SMALL_CAP) {
    /* A small cap as a flat disc across the horizon: stable in float32 (see the twin). */
    float s = sqrt(s2);
    if (c <= -s) {
      return 0.0;
    }
    float u0 = clamp(-c, -s, s);
    float rest = sqrt(max(s2 - u0 * u0, 0.0));
    return max(c * (s2 * acos(clamp(u0 / s, -1.0, 1.0)) - u0 * rest) + (2.0 / 3.0) * rest * rest * rest, 0.0);
  }
  if (c * c >= s2) {
    return PI * s2 * max(c, 0.0);   /* wholly above (or below) the horizon */
  }
  float sin_t = sqrt(max(1.0 - c * c, 0.0));
  float x = sqrt(max(1.0 / s2 - 1.0, 0.0));
  float y = clamp(-x * c / max(sin_t, 1e-12), -1.0, 1.0);
  float root = sin_t * sqrt(1.0 - y * y);
  return max((c * acos(y) - x * root) * s2 + atan(root, x), 0.0);
}

/* A sun's irradiance: its emission (at normal incidence) × the cap's irradiance / (π sin²σ). */
vec3 sun_irradiance(Emitter e, vec3 n)
{
  float c = dot(n, -e.direction);
  if (e.radius <= 1e-6) {
    return max(c, 0.0) * e.emission;
  }
  float s2 = sin(min(e.radius, 0.5 * PI));
  s2 *= s2;
  return cap_irradiance(c, s2) / (PI * s2) * e.emission;
}

vec3 unoccluded_irradiance(Emitter e, vec3 x, vec3 n)
{
  if (e.kind == KIND_DISTANT) {
    return sun_irradiance(e, n);
  }
  vec3 to_light = e.position - x;
  float dist = length(to_light);
  vec3 w = to_light / max(dist, 1e-30);
  float irr;
  if (e.kind == KIND_POINT) {
    irr = max(dot(n, w), 0.0) / max(dist * dist, 1e-30);
  }
  else {
    vec3 rel[POLYGON_VERTICES];
    int count = emitter_polygon(e, x, rel);
    irr = polygon_irradiance(n, rel, count);
    if (e.kind == KIND_POLYGON) {
      float height = dot(-to_light, e.direction);
      /* Nothing behind a one-sided light, nothing in its plane (see the twin). */
      if ((!e.two_sided && height <= 0.0) ||
          abs(height) <= IN_PLANE * (length(e.axis_u) + length(e.axis_v))) {
        irr = 0.0;
      }
    }
  }
  return irr * spot_attenuation(e, -w) * e.emission;
}
