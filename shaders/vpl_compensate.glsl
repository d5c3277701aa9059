/* Screen-space bias compensation (twin: gi_addon/core/vpl.py compensation, compensate): each
 * point's diffuse light vpl_sum0 plus what the clamp removed from the light its taps send,
 *   Σ_y L_y A_y w_y cos_x cos_y max(0, 1/max(d², A_y) − 1/d_c²) / π,
 * over the points within COMPENSATION_CORE (w 1) and COMPENSATION_RINGS rings out to the grid
 * distance d_c spans (ring_tap); vpl_radiance: each point's (L_y, A_y) (vpl_radiance.glsl).
 * Glossy radiance (vpl_sum1) passes through. */

vec3 compensation_tap(vec3 x, vec3 n, ivec2 q, float cell, float inv_dc2)
{
  ivec2 size = pass_params.size.xy;
  if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) {
    return vec3(0.0);
  }
  vec4 nq = texelFetch(vpl_point_normal, q, 0);
  if (nq.w <= 0.5) {
    return vec3(0.0);
  }
  vec3 t = texelFetch(vpl_point_position, q, 0).xyz - x;
  float d2 = dot(t, t);
  vec3 l = t * inversesqrt(max(d2, 1e-30));
  float cos_x = max(dot(n, l), 0.0);
  float cos_y = max(-dot(nq.xyz, l), 0.0);
  vec4 radiance = texelFetch(vpl_radiance, q, 0);
  float a = radiance.w;
  float g = cos_x * cos_y * max(1.0 / max(max(d2, a), 1e-30) - inv_dc2, 0.0) * a * cell;
  return radiance.rgb * g;
}

void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec4 light = texelFetch(vpl_sum0, p, 0);
  out_glossy = texelFetch(vpl_sum1, p, 0);
  out_diffuse = light;
  float area, spacing;
  point_extent(p, pass_params.size.xy, area, spacing);
  if (spacing <= 0.0) {
    return;
  }
  vec3 x = texelFetch(vpl_point_position, p, 0).xyz;
  vec3 n = texelFetch(vpl_point_normal, p, 0).xyz;
  float inv_dc2 = 1.0 / (pass_params.clamp_distance * pass_params.clamp_distance);
  float reach = compensation_reach(spacing, pass_params.clamp_distance);
  vec3 sum = vec3(0.0);
  for (int j = -2; j <= 2; j++) {
    for (int i = -2; i <= 2; i++) {
      if ((i != 0 || j != 0) && float(i * i + j * j) <= COMPENSATION_CORE * COMPENSATION_CORE) {
        sum += compensation_tap(x, n, p + ivec2(i, j), 1.0, inv_dc2);
      }
    }
  }
  if (reach > COMPENSATION_CORE) {
    for (int k = 0; k < COMPENSATION_RINGS; k++) {
      for (int m = 0; m < COMPENSATION_ANGLES; m++) {
        float cell;
        ivec2 offset = ring_tap(reach, k, m, cell);
        sum += compensation_tap(x, n, p + offset, cell, inv_dc2);
      }
    }
  }
  out_diffuse = vec4(light.rgb + sum / PI, light.w);
}
