/* The mirror search in a distance cube map (twin: gi_addon/core/reflections.py search): cube_map
 * holds radiance RGB and the distance from the reference point in A (SKY_DISTANCE where the world
 * shows); a pass using it has pass_params.face_size, max_distance (the farthest stored distance)
 * and search = (method, MIN linear steps, MAX linear or iteration steps, secant steps). */

int cube_size() { return int(pass_params.face_size + 0.5); }

float stored_distance(vec3 d)
{
  return texelFetch(cube_map, cube_atlas_texel(d, cube_size()), 0).a;
}

float rho(vec3 p)
{
  return length(p) / max(stored_distance(p), 1e-30);
}

/* Radiance of direction d, bilinear within its face, clamped at the face's edges. */
vec3 cube_radiance(vec3 d)
{
  return atlas_bilinear(cube_map, 0, cube_size(), d).rgb;
}

float secant(float lo_d, float lo_r, float hi_d, float hi_r)
{
  float d = lo_d + (hi_d - lo_d) * (1.0 - lo_r) / max(hi_r - lo_r, 1e-6);
  return clamp(d, min(lo_d, hi_d), max(lo_d, hi_d));
}

/* The 2005 iteration from the parallax guess, with secant steps once bracketed. */
bool search_iteration(vec3 x, vec3 r, float rl, int steps, out vec3 dir)
{
  if (rl >= SKY_TEST) {
    rl = max(pass_params.max_distance, 1e-30);
  }
  float d = max(rl - dot(x, r), 0.0);
  float lo_d = 0.0, lo_r = -1.0, hi_d = 0.0, hi_r = -1.0;
  for (int i = 0; i < steps; i++) {
    float p = rho(x + r * d);
    if (p < 1.0) { lo_d = d; lo_r = p; }
    else { hi_d = d; hi_r = p; }
    d = (lo_r >= 0.0 && hi_r >= 0.0) ? secant(lo_d, lo_r, hi_d, hi_r) : max(d + rl * (1.0 - p), 0.0);
  }
  dir = x + r * d;
  return stored_distance(dir) >= SKY_TEST;
}

/* Secant steps inside a bracket; false when its end is still far from the stored surface (the
 * bracket straddles a depth edge: the ray passes behind what the map shows). sky_edge: the
 * bracket's near end is sky (never a hit; other rejected brackets stand in if nothing better). */
bool refine(vec3 x, vec3 r, float lo_d, float lo_r, float hi_d, float hi_r, int steps, out float d,
            out bool sky_edge)
{
  for (int i = 0; i < steps; i++) {
    /* rho of a sky texel says nothing about where the surface is: halve such a bracket. */
    float s = lo_r < SKY_RHO ? 0.5 * (lo_d + hi_d) : secant(lo_d, lo_r, hi_d, hi_r);
    float p = rho(x + r * s);
    if (p < 1.0) { lo_d = s; lo_r = p; }
    else { hi_d = s; hi_r = p; }
  }
  d = secant(lo_d, lo_r, hi_d, hi_r);
  sky_edge = lo_r < SKY_RHO;
  return abs(rho(x + r * d) - 1.0) <= HIT_TOLERANCE;
}

/* Linear search along d(t) = a·t / (1 - t·(1 - a/d_end)), then secant steps (GPU Gems 3, 17). */
bool search_linear_secant(vec3 x, vec3 r, int min_steps, int max_steps, int secant_steps, out vec3 dir)
{
  float len = length(x);
  float d_end = len + pass_params.max_distance;
  float a = max(len, MIN_START * d_end);
  float along = len > 0.0 ? abs(dot(x, r)) / len : 1.0;
  int count = int(floor(float(max_steps) + float(min_steps - max_steps) * along + 0.5));
  float prev_d = 0.0, prev_r = rho(x);
  if (prev_r >= 1.0) {
    dir = x;  /* x is behind the stored surface already (an object through a wall) */
    return stored_distance(dir) >= SKY_TEST;
  }
  float fallback = -1.0;
  for (int i = 1; i <= count; i++) {
    float t = float(i) / float(max(count, 1));
    float d = a * t / (1.0 - t * (1.0 - a / max(d_end, 1e-30)));
    float p = rho(x + r * d);
    if (prev_r < 1.0 && p >= 1.0) {
      float hit;
      bool sky_edge;
      if (refine(x, r, prev_d, prev_r, d, p, secant_steps, hit, sky_edge)) {
        dir = x + r * hit;
        return stored_distance(dir) >= SKY_TEST;
      }
      if (!sky_edge && fallback < 0.0) {
        fallback = hit;
      }
    }
    prev_d = d;
    prev_r = p;
  }
  if (fallback >= 0.0) {
    dir = x + r * fallback;
    return stored_distance(dir) >= SKY_TEST;
  }
  dir = r;
  return true;
}

/* Direction from o to look up the hit of the ray x + R·d (x relative to o); true for the sky. */
bool mirror_search(vec3 x, vec3 r, out vec3 dir)
{
  int method = pass_params.search.x;
  float rl = stored_distance(r);
  if (method == METHOD_CLASSIC) {
    dir = r;
    return rl >= SKY_TEST;
  }
  if (method == METHOD_PARALLAX) {
    if (rl >= SKY_TEST) {
      dir = r;
      return true;
    }
    dir = x + r * max(rl - dot(x, r), 0.0);
    return stored_distance(dir) >= SKY_TEST;
  }
  if (method == METHOD_ITERATION) {
    return search_iteration(x, r, rl, pass_params.search.z, dir);
  }
  return search_linear_secant(x, r, pass_params.search.y, pass_params.search.z, pass_params.search.w, dir);
}

