/* The way through a glass object by its self map (twin: gi_addon/core/refraction.py): self_map
 * holds, per cube texel seen from the reference point o, the object's own surface's outward
 * normal (rgb) and its distance from o (a). A pass using it has pass_params.self_size (S),
 * self_max_distance and search (its .z linear steps, .w secant steps). */

int self_size() { return int(pass_params.self_size + 0.5); }

vec4 self_texel(vec3 d)
{
  return texelFetch(self_map, cube_atlas_texel(d, self_size()), 0);
}

float self_rho(vec3 p)
{
  return length(p) / max(self_texel(p).a, 1e-30);
}

/* The object's outward normal in direction d: bilinear within the face, but the nearest
 * texel's across an edge of the object (twin: core/refraction.py self_normal). */
vec3 self_normal(vec3 d)
{
  vec3 b = atlas_bilinear(self_map, 0, self_size(), d).rgb;
  vec3 near = self_texel(d).rgb;
  b /= max(length(b), 1e-30);
  near /= max(length(near), 1e-30);
  return dot(b, near) < REFRACTION_EDGE_COS ? near : b;
}

/* Bent by the relative IOR eta = n_from / n_to; past the critical angle, reflected (total). */
vec3 refract_or_reflect(vec3 d, vec3 n, float eta, out bool total)
{
  float c = -dot(d, n);
  float k = 1.0 - eta * eta * (1.0 - c * c);
  total = k < 0.0;
  return total ? d + 2.0 * c * n : eta * d + (eta * c - sqrt(max(k, 0.0))) * n;
}

float refraction_secant(float lo_s, float lo_r, float hi_s, float hi_r)
{
  float s = lo_s + (hi_s - lo_s) * (1.0 - lo_r) / max(hi_r - lo_r, 1e-6);
  return clamp(s, min(lo_s, hi_s), max(lo_s, hi_s));
}

/* The ray parameter where x + t·s (relative to o) leaves the stored surface: a linear search
 * from inside (the samples before the ray is inside skipped), then secant steps; 0 if it never
 * gets inside, the search's end if it never gets out. */
float refraction_exit(vec3 x, vec3 t)
{
  int steps = pass_params.search.z;
  float len = 2.0 * max(pass_params.self_max_distance, 1e-30);
  float lo_s = 0.0, lo_r = -1.0, hi_s = 0.0, hi_r = 0.0;
  bool inside = false, hit = false;
  for (int i = 1; i <= steps && !hit; i++) {
    float s = len * (REFRACTION_START + (1.0 - REFRACTION_START) * float(i - 1) / float(max(steps - 1, 1)));
    float r = self_rho(x + t * s);
    if (inside && r >= 1.0) { hit = true; hi_s = s; hi_r = r; }
    else if (r < 1.0) { lo_s = s; lo_r = r; inside = true; }
  }
  if (!hit) {
    return inside ? len : 0.0;
  }
  for (int i = 0; i < pass_params.search.w; i++) {
    float s = refraction_secant(lo_s, lo_r, hi_s, hi_r);
    float r = self_rho(x + t * s);
    if (r < 1.0) { lo_s = s; lo_r = r; }
    else { hi_s = s; hi_r = r; }
  }
  return refraction_secant(lo_s, lo_r, hi_s, hi_r);
}

/* From p inside (relative to o) along t with throughput w: where the ray leaves (p), the
 * direction it leaves along (t_out) and its throughput (w); its partial reflection back inside
 * where it left: direction t_back, throughput w_back. False: lost inside. */
bool refraction_leave(inout vec3 p, vec3 t, inout vec3 w, Refraction r, out vec3 t_out, out vec3 t_back,
                      out vec3 w_back)
{
  t_out = t_back = w_back = vec3(0.0);
  for (int i = 0; i <= REFRACTION_BOUNCES; i++) {
    vec3 q = p + t * refraction_exit(p, t);
    vec3 m = self_normal(q);
    m = dot(m, t) < 0.0 ? -m : m;
    bool total;
    vec3 t2 = refract_or_reflect(t, -m, r.ior, total);
    p = q;
    if (!total) {
      vec3 through = glass_transmission(dot(m, t), 1.0 / r.ior, r.f0);
      t_back = t - 2.0 * dot(m, t) * m;
      w_back = w * (vec3(1.0) - through) * r.reflection_tint;
      w *= through * r.tint;
      t_out = t2;
      return true;
    }
    w *= r.reflection_tint;
    t = t2;
  }
  return false;
}

/* The camera's ray through the glass from x (relative to o, normal n facing the viewer v), and
 * its first partial reflection inside, each followed to where it leaves: exit points p, p2
 * (relative to o), directions t, t2, throughputs (returned, and w2; 0 where lost inside). */
vec3 refraction_trace(vec3 x, vec3 n, vec3 v, Refraction r, out vec3 p, out vec3 t, out vec3 p2,
                      out vec3 t2, out vec3 w2)
{
  bool total;
  vec3 t1 = refract_or_reflect(-v, n, 1.0 / r.ior, total);
  vec3 w = glass_transmission(dot(n, v), r.ior, r.f0) * r.tint;
  p = x;
  vec3 back, w_back, unused_t, unused_w;
  if (!refraction_leave(p, t1, w, r, t, back, w_back)) {
    p2 = p; t2 = t; w2 = vec3(0.0);
    return vec3(0.0);
  }
  p2 = p;
  w2 = w_back;
  if (!refraction_leave(p2, back, w2, r, t2, unused_t, unused_w)) {
    w2 = vec3(0.0);
  }
  return w;
}
