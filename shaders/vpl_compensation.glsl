/* Screen-space bias compensation's geometry (vpl_radiance.glsl, vpl_compensate.glsl; twin:
 * gi_addon/core/vpl.py point_extent, ring_tap, compensation_reach): how large a patch each point
 * of the grid of points (vpl_point_position, vpl_point_normal) stands for, and where a point's
 * taps lie. Needs vpl_filter.glsl. */

/* The step from point p to its neighbour along `axis`: the next point if it is the same surface
 * (points_alike ≥ ALIKE_STEP), else the one before; false if neither. */
bool point_step(ivec2 p, vec4 x, vec3 n, ivec2 axis, ivec2 size, out vec3 step)
{
  for (int sign = 1; sign >= -1; sign -= 2) {
    ivec2 q = p + sign * axis;
    if (neighbour_alike(x, n, q, size) >= ALIKE_STEP) {
      step = texelFetch(vpl_point_position, q, 0).xyz - x.xyz;
      return true;
    }
  }
  step = vec3(0.0);
  return false;
}

/* Point p's patch area (|step_x × step_y|; the square of the one step it has; 0 with none) and
 * spacing (the shorter step; 0 with none). */
void point_extent(ivec2 p, ivec2 size, out float area, out float spacing)
{
  area = 0.0;
  spacing = 0.0;
  vec4 n = texelFetch(vpl_point_normal, p, 0);
  if (n.w <= 0.5) {
    return;
  }
  vec4 x = texelFetch(vpl_point_position, p, 0);
  vec3 sx, sy;
  bool fx = point_step(p, x, n.xyz, ivec2(1, 0), size, sx);
  bool fy = point_step(p, x, n.xyz, ivec2(0, 1), size, sy);
  float lx = length(sx), ly = length(sy);
  if (fx && fy) {
    area = length(cross(sx, sy));
    spacing = min(lx, ly);
  }
  else if (fx) {
    area = lx * lx;
    spacing = lx;
  }
  else if (fy) {
    area = ly * ly;
    spacing = ly;
  }
}

/* The grid distance (points) d_c spans at a point of `spacing`: REACH_SCALE d_c / spacing, at
 * most COMPENSATION_REACH; 0 where the spacing is unknown. */
float compensation_reach(float spacing, float d_clamp)
{
  return spacing > 0.0 ? min(REACH_SCALE * d_clamp / spacing, float(COMPENSATION_REACH)) : 0.0;
}

/* Tap m of ring k of a point whose d_c spans `reach` points: its grid offset, and the grid area
 * it stands for (0 where reach does not exceed the core). */
ivec2 ring_tap(float reach, int k, int m, out float area)
{
  float span = max(reach, COMPENSATION_CORE) / COMPENSATION_CORE;
  float inner = COMPENSATION_CORE * pow(span, float(k) / float(COMPENSATION_RINGS));
  float outer = COMPENSATION_CORE * pow(span, float(k + 1) / float(COMPENSATION_RINGS));
  float r = sqrt(0.5 * (inner * inner + outer * outer));
  area = reach > COMPENSATION_CORE ? PI * (outer * outer - inner * inner) / float(COMPENSATION_ANGLES) : 0.0;
  float theta = 2.0 * PI * (float(m) + fract(float(k) * GOLDEN)) / float(COMPENSATION_ANGLES);
  return ivec2(floor(r * cos(theta) + 0.5), floor(r * sin(theta) + 0.5));
}
