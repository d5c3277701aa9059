/* How alike two points' surfaces are, for sharing VPL light between them (vpl_combine.glsl,
 * vpl_resolve.glsl, vpl_deinterleave.glsl; twin: core/vpl.py points_alike):
 * (n·n_q)^NORMAL_POWER (0 facing away) × exp(−(distance of q from x's tangent plane /
 * (PLANE_SCALE × x's view depth))²). x.w is the view depth (the G-buffer's), so the weight does
 * not depend on the scene's scale. */
#define NORMAL_POWER 8.0
#define PLANE_SCALE 0.02

float points_alike(vec4 x, vec3 n, vec3 q, vec3 nq)
{
  float plane = dot(n, q - x.xyz) / (PLANE_SCALE * max(abs(x.w), 1e-30));
  return pow(max(dot(n, nq), 0.0), NORMAL_POWER) * exp(-plane * plane);
}

/* How alike the point q of the grid of points (vpl_point_position, vpl_point_normal; size.x ×
 * size.y) is to the point (x, n): points_alike, 0 outside the grid and where no surface was seen. */
float neighbour_alike(vec4 x, vec3 n, ivec2 q, ivec2 size)
{
  if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) {
    return 0.0;
  }
  vec4 qn = texelFetch(vpl_point_normal, q, 0);
  if (qn.w <= 0.5) {
    return 0.0;
  }
  return points_alike(x, n, texelFetch(vpl_point_position, q, 0).xyz, qn.xyz);
}
