/* A GGX lobe integrated over a spherical cap of the sky (twin: gi_addon/core/brdf.py, same
 * names; the derivation is in its docstring): the GGX mass of the half vectors that reflect v
 * into the cap, from the cap's polygon clipped at the horizon, mapped to half vectors and
 * stretched by 1/alpha in slope space, where Lambert's formula gives it exactly; times the
 * mean of B = G2 (v.h) / ((n.v)(n.h)) over the lobe's own fixed samples the cap holds and,
 * counting as POINTS_WEIGHT of them, the lobe-weighted mean over a few points of the cap. Needs
 * brdf.glsl (ggx_d, ggx_lambda, hammersley, ggx_sample_half) and lights.glsl (cap_irradiance). */

/* The lobe's directional albedo without Fresnel: ggx_albedo_lut (core/brdf.albedo_table; rows
 * alpha = i / (N - 1), columns cos v at cell centres) read bilinearly, clamped to them. */
float ggx_albedo(float alpha, float cos_v)
{
  float a = clamp(alpha * float(ALBEDO_SIZE - 1), 0.0, float(ALBEDO_SIZE - 1));
  float m = clamp(cos_v * float(ALBEDO_SIZE) - 0.5, 0.0, float(ALBEDO_SIZE - 1));
  int a0 = min(int(floor(a)), ALBEDO_SIZE - 2), m0 = min(int(floor(m)), ALBEDO_SIZE - 2);
  float fa = a - float(a0), fm = m - float(m0);
  float top = mix(texelFetch(ggx_albedo_lut, ivec2(m0, a0), 0).r, texelFetch(ggx_albedo_lut, ivec2(m0 + 1, a0), 0).r, fm);
  float bottom = mix(texelFetch(ggx_albedo_lut, ivec2(m0, a0 + 1), 0).r,
                     texelFetch(ggx_albedo_lut, ivec2(m0 + 1, a0 + 1), 0).r, fm);
  return mix(top, bottom, fa);
}

float ggx_bracket(float alpha, vec3 n, vec3 v, vec3 l)
{
  float nl = dot(n, l), nv = dot(n, v);
  if (nl <= 0.0 || nv <= 0.0) {
    return 0.0;
  }
  vec3 h = normalize(v + l);
  float g2 = 1.0 / (1.0 + ggx_lambda(nv, alpha) + ggx_lambda(nl, alpha));
  return g2 * dot(v, h) / (max(nv, 1e-4) * max(dot(n, h), 1e-4));
}

/* D(h) (n.h) / (4 v.h): the density over l of the directions the lobe reflects v to. */
float ggx_lobe_density(float alpha, vec3 n, vec3 v, vec3 l)
{
  if (dot(n, l) <= 0.0) {
    return 0.0;
  }
  vec3 h = normalize(v + l);
  float nh = max(dot(n, h), 0.0);
  return ggx_d(nh, alpha) * nh / (4.0 * max(abs(dot(v, h)), 1e-4));
}

/* The point of a cap (centre c, angular radius sigma) nearest the direction r. */
vec3 cap_nearest(vec3 c, float cos_s, float sin_s, vec3 r)
{
  float cos_rc = dot(r, c);
  if (cos_rc >= cos_s) {
    return r;
  }
  vec3 side = r - c * cos_rc;
  float len = length(side);
  return len > 1e-12 ? cos_s * c + sin_s * side / len : c;
}

/* The point of the horizon of n nearest c. */
vec3 horizon_middle(vec3 n, vec3 c)
{
  vec3 m = c - n * dot(c, n);
  if (length(m) > 1e-9) {
    return normalize(m);
  }
  vec3 t, b;
  orthonormal_basis(n, t, b);
  return t;
}

/* One edge's term of Lambert's formula, the angle from p to q times normalize(p x q): half
 * their sum over a polygon's edges is the integral of l over it (twin: core/brdf.py
 * lambert_edges). */
vec3 lambert_edge(vec3 p, vec3 q)
{
  vec3 c = cross(p, q);
  float s = length(c);
  return s > 1e-12 ? atan(s, dot(p, q)) / s * c : vec3(0.0);
}

/* Its share towards z. */
float lambert_edge_z(vec3 p, vec3 q)
{
  return lambert_edge(p, q).z;
}

/* The lobe's stretched half vector of the point a fraction f along the chord a -> b, projected
 * onto the sphere (ggx_polygon_mass). */
vec3 mass_point(vec3 a, vec3 b, float f, vec3 v, vec3 t, vec3 bt, vec3 n, float alpha)
{
  vec3 h = normalize(v + normalize(mix(a, b, f)));
  return normalize(vec3(dot(h, t) / alpha, dot(h, bt) / alpha, dot(h, n)));
}

/* The most vertices of a polygon whose GGX mass is taken (a cap's, a light's rectangle). */
#define MASS_VERTICES CAP_VERTICES

/* The GGX mass of the half vectors reflecting v into a convex spherical polygon (k unit
 * vertices, either winding, about c), n.l > 0, each edge mapped in `subdivisions` pieces
 * (twin: core/brdf.py ggx_polygon_mass). */
float ggx_polygon_mass(float alpha, vec3 n, vec3 v, vec3 poly[MASS_VERTICES], int k, vec3 c,
                       int subdivisions)
{
  /* Clipped at the horizon; where it leaves the upper side, the middle of the horizon's arc
   * inside it follows (the short way to where it comes back; the horizon point nearest c where
   * the two are opposite), so the closing horizon edge is two arcs of less than 90 degrees. */
  vec3 ends = vec3(0.0);
  for (int i = 0; i < k; i++) {
    vec3 a = poly[i];
    vec3 b = poly[(i + 1) % k];
    float ha = dot(a, n) + HORIZON_EPS, hb = dot(b, n) + HORIZON_EPS;
    if ((ha >= 0.0) != (hb >= 0.0)) { ends += a + (b - a) * (ha / (ha - hb)); }
  }
  ends -= n * dot(ends, n);
  vec3 mid = length(ends) > 1e-6 ? ends / length(ends) : horizon_middle(n, c);
  vec3 clipped[MASS_VERTICES + 3];
  int m = 0;
  bool kept = false;
  for (int i = 0; i < k; i++) {
    vec3 a = poly[i];
    vec3 b = poly[(i + 1) % k];
    /* A vertex on the horizon up to rounding (a hemisphere's) counts as above it. */
    float ha = dot(a, n) + HORIZON_EPS, hb = dot(b, n) + HORIZON_EPS;
    if (ha >= 0.0 && m < MASS_VERTICES + 3) { clipped[m++] = a; kept = true; }
    if ((ha >= 0.0) != (hb >= 0.0)) {
      if (m < MASS_VERTICES + 3) { clipped[m++] = a + (b - a) * (ha / (ha - hb)); }
      if (ha >= 0.0 && m < MASS_VERTICES + 3) { clipped[m++] = mid; }
    }
  }
  if (!kept) {
    return 0.0;
  }
  vec3 t, bt;
  orthonormal_basis(n, t, bt);
  float e = 0.0;
  int whole = 1 << MASS_REFINE_ROUNDS;
  int fine = subdivisions * whole;
  for (int i = 0; i < m; i++) {
    vec3 a = clipped[i];
    vec3 b = clipped[(i + 1) % m];
    /* Depth first over the edge's pieces, in fine steps: a piece whose ends lie further apart
     * than MASS_REFINE_ANGLE is halved, at most MASS_REFINE_ROUNDS times. */
    vec3 p0 = mass_point(a, b, 0.0, v, t, bt, n, alpha);
    int at = 0, len = whole;
    while (at < fine) {
      vec3 p1 = mass_point(a, b, float(at + len) / float(fine), v, t, bt, n, alpha);
      if (len > 1 && dot(p0, p1) < MASS_REFINE_COS) {
        len /= 2;
        continue;
      }
      e += lambert_edge_z(p0, p1);
      p0 = p1;
      at += len;
      while (len < whole && at % (2 * len) == 0) {
        len *= 2;
      }
    }
  }
  return clamp(abs(0.5 * e) * INV_PI, 0.0, 1.0);
}

float ggx_cap_mass(float alpha, vec3 n, vec3 v, vec3 c, float cos_s, float sin_s)
{
  /* The cap's polygon, its tangent-plane radius scaled so it keeps the disc's area. */
  float scale = sqrt(2.0 * PI / (float(CAP_VERTICES) * sin(2.0 * PI / float(CAP_VERTICES))));
  float norm = inversesqrt(max(cos_s * cos_s + scale * scale * sin_s * sin_s, 1e-30));
  float cos_sp = cos_s * norm, sin_sp = scale * sin_s * norm;
  vec3 u, w;
  orthonormal_basis(c, u, w);
  vec3 poly[MASS_VERTICES];
  for (int i = 0; i < CAP_VERTICES; i++) {
    float phi = 2.0 * PI * float(i) / float(CAP_VERTICES);
    poly[i] = cos_sp * c + sin_sp * (cos(phi) * u + sin(phi) * w);
  }
  return ggx_polygon_mass(alpha, n, v, poly, CAP_VERTICES, c, CAP_SUBDIVISIONS);
}

/* The point of the great-circle arc from a to b nearest r (all unit). */
vec3 arc_nearest(vec3 a, vec3 b, vec3 r)
{
  vec3 w = cross(a, b);
  w = w / max(length(w), 1e-30);
  vec3 p = r - w * dot(r, w);
  p = p / max(length(p), 1e-30);
  bool on_arc = dot(cross(a, p), w) >= 0.0 && dot(cross(p, b), w) >= 0.0;
  return on_arc ? p : (dot(a, r) >= dot(b, r) ? a : b);
}

/* Whether the unit direction l lies inside a convex spherical polygon (either winding). */
bool polygon_holds(vec3 poly[MASS_VERTICES], int k, vec3 l)
{
  bool positive = true, negative = true;
  for (int i = 0; i < k; i++) {
    float side = dot(cross(poly[i], poly[(i + 1) % k]), l);
    positive = positive && side >= 0.0;
    negative = negative && side <= 0.0;
  }
  return positive || negative;
}

/* The point of a convex spherical polygon nearest the unit direction r. */
vec3 polygon_nearest(vec3 poly[MASS_VERTICES], int k, vec3 r)
{
  if (polygon_holds(poly, k, r)) {
    return r;
  }
  vec3 best = poly[0];
  float closest = -2.0;
  for (int i = 0; i < k; i++) {
    vec3 p = arc_nearest(poly[i], poly[(i + 1) % k], r);
    if (dot(p, r) > closest) { closest = dot(p, r); best = p; }
  }
  return best;
}

/* The lobe's LOBE_SAMPLES fixed samples at a shaded point: directions l and their B (0 below
 * the horizon). They depend on the point only, so every cap of it shares them. */
struct LobeSamples {
  vec3 l[LOBE_SAMPLES];
  float b[LOBE_SAMPLES];
};

LobeSamples lobe_samples(float alpha, vec3 n, vec3 v)
{
  LobeSamples s;
  vec3 t, bt;
  orthonormal_basis(n, t, bt);
  for (int i = 0; i < LOBE_SAMPLES; i++) {
    vec3 hl = ggx_sample_half(alpha, hammersley(i, LOBE_SAMPLES));
    vec3 h = t * hl.x + bt * hl.y + n * hl.z;
    s.l[i] = 2.0 * dot(v, h) * h - v;
    s.b[i] = ggx_bracket(alpha, n, v, s.l[i]);
  }
  return s;
}

/* Integral over the cap (centre c, sin^2 sigma) of D G2 / (4 n.v) dl, without Fresnel, and the
 * direction to take the Fresnel at. point_integration: the comparison, the lobe at the centre
 * times the cap's irradiance. */
float ggx_cap_integral(float alpha, vec3 n, vec3 v, vec3 c, float sin2_s, bool point_integration,
                       LobeSamples samples, out vec3 rep)
{
  float s2 = clamp(sin2_s, 0.0, 1.0);
  float sin_s = sqrt(s2), cos_s = sqrt(1.0 - s2);
  if (point_integration) {
    rep = c;
    float nc = dot(n, c);
    return ggx_lobe_density(alpha, n, v, c) * ggx_bracket(alpha, n, v, c) / max(nc, 1e-4) *
           cap_irradiance(nc, s2);
  }
  vec3 r = reflect(-v, n);
  rep = cap_nearest(c, cos_s, sin_s, r);
  /* Beyond the lobe's reach the cap holds none of it (core/brdf.py lobe_reach). */
  if (atan(length(cross(c, r)), dot(c, r)) - atan(sin_s, cos_s) > 2.0 * atan(LOBE_REACH * alpha)) {
    return 0.0;
  }
  vec3 u, w;
  orthonormal_basis(c, u, w);
  float ring = CAP_RING_RADIUS * atan(sin_s, cos_s);
  float total = 0.0, sum = 0.0;
  for (int i = 0; i < CAP_RING + 3; i++) {
    vec3 p;
    if (i == 0) { p = rep; }
    else if (i == 1) { p = c; }
    else if (i == 2) { p = cap_nearest(c, cos_s, sin_s, n); }
    else {
      float phi = 2.0 * PI * float(i - 3) / float(CAP_RING);
      p = cos(ring) * c + sin(ring) * (cos(phi) * u + sin(phi) * w);
    }
    float weight = ggx_lobe_density(alpha, n, v, p);
    total += weight;
    sum += weight * ggx_bracket(alpha, n, v, p);
  }
  float near = total > 0.0 ? sum / total : 0.0;
  float weight_near = total > 0.0 ? POINTS_WEIGHT : 0.0;
  float held = 0.0, held_sum = 0.0;
  for (int i = 0; i < LOBE_SAMPLES; i++) {
    if (dot(samples.l[i], c) >= cos_s && samples.b[i] > 0.0) {
      held += 1.0;
      held_sum += samples.b[i];
    }
  }
  float mean = held + weight_near > 0.0 ? (held_sum + weight_near * near) / (held + weight_near) : 0.0;
  return mean > 0.0 ? ggx_cap_mass(alpha, n, v, c, cos_s, sin_s) * mean : 0.0;
}

/* Integral over a convex planar light seen from the shaded point of D G2 / (4 n.v) dl, without
 * Fresnel, and the direction to take the Fresnel at: its polygon (k <= MASS_VERTICES vertices
 * relative to the point), POLYGON_GRID² points of it of equal area (relative too) and its
 * plane's normal; its GGX mass times B's mean from the lobe samples inside it and the points
 * (twin: core/brdf.py ggx_polygon_integral). */
float ggx_polygon_integral(float alpha, vec3 n, vec3 v, vec3 rel[MASS_VERTICES], int k,
                           vec3 grid[POLYGON_GRID * POLYGON_GRID], vec3 facing,
                           LobeSamples samples, out vec3 rep)
{
  vec3 poly[MASS_VERTICES];
  vec3 c = vec3(0.0);
  for (int i = 0; i < k; i++) {
    poly[i] = rel[i] / max(length(rel[i]), 1e-30);
    c += poly[i];
  }
  c = c / max(length(c), 1e-30);
  vec3 r = reflect(-v, n);
  rep = polygon_nearest(poly, k, r);
  /* Beyond the lobe's reach the polygon holds none of it (core/brdf.py lobe_reach). */
  if (acos(clamp(dot(rep, r), -1.0, 1.0)) > 2.0 * atan(LOBE_REACH * alpha)) {
    return 0.0;
  }
  float total = 0.0, sum = 0.0, squares = 0.0;
  for (int i = 0; i < POLYGON_GRID * POLYGON_GRID; i++) {
    float dist2 = max(dot(grid[i], grid[i]), 1e-30);
    vec3 l = grid[i] * inversesqrt(dist2);
    float w = ggx_lobe_density(alpha, n, v, l) * abs(dot(l, facing)) / dist2;
    total += w;
    squares += w * w;
    sum += w * ggx_bracket(alpha, n, v, l);
  }
  float mass = ggx_polygon_mass(alpha, n, v, poly, k, c, POLYGON_SUBDIVISIONS);
  float grid_mean = total > 0.0 ? sum / total : 0.0;
  /* The grid's effective number of points, times the share of the lobe's mass it found. */
  float found = clamp(total / max(mass, 1e-30), 0.0, 1.0);
  float grid_count = total > 0.0 ? total * total / max(squares, 1e-30) * found : 0.0;
  float held = 0.0, held_sum = 0.0;
  for (int i = 0; i < LOBE_SAMPLES; i++) {
    if (polygon_holds(poly, k, samples.l[i]) && samples.b[i] > 0.0) {
      held += 1.0;
      held_sum += samples.b[i];
    }
  }
  float mean = held + grid_count > 0.0 ? (held_sum + grid_count * grid_mean) / (held + grid_count) : 0.0;
  return mass * mean;
}
