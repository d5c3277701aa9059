/* Each point's VPL light from the gather's sums (twin: core/vpl.py combine): the traced pairs'
 * light plus, with pass_params.mode 0 ('estimated'), the untraced rest's × an estimate of its
 * visibility; mode 1 ('dropped') leaves the rest out; mode 2 passes the unoccluded totals through
 * ('unshadowed'). The estimate is the sampled rest's visibility over the points within
 * pass_params.radius, channel by channel (Σ radiance × V / Σ radiance: the rest's VPLs differ in
 * colour, and which of them are hidden changes the colour of what is left), each point weighted
 * by how alike its surface is (points_alike; each point samples other VPLs: interleaved, so its
 * neighbours' samples add up); in a channel where they sampled nothing, this point's significant
 * pairs' potential-weighted visibility; else 1.
 * vpl_sum0..5 = the gather's (traced diffuse, Σ significant pot·V), (traced glossy, Σ
 * significant pot), (rest diffuse, 0), (rest glossy, 0), (Σ sampled radiance·V, 0), (Σ sampled
 * radiance, 0). The rest's light is the totals less the significant pairs' (vpl_gather.glsl):
 * rounding may leave it a little below 0 where every pair is significant, so it is held at 0. */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec4 td = texelFetch(vpl_sum0, p, 0), tg = texelFetch(vpl_sum1, p, 0);
  if (pass_params.mode == 2) {
    out_diffuse = vec4(td.rgb, 0.0);
    out_glossy = vec4(tg.rgb, 0.0);
    return;
  }
  vec3 diffuse = td.rgb, glossy = tg.rgb;
  if (pass_params.mode == 0) {
    vec4 x = texelFetch(vpl_point_position, p, 0);
    vec3 n = texelFetch(vpl_point_normal, p, 0).xyz;
    vec3 seen = vec3(0.0), weight = vec3(0.0);
    int r = pass_params.radius;
    for (int j = -r; j <= r; j++) {
      for (int i = -r; i <= r; i++) {
        ivec2 q = p + ivec2(i, j);
        float w = neighbour_alike(x, n, q, pass_params.size.xy);
        if (w <= 0.0) {
          continue;
        }
        seen += w * texelFetch(vpl_sum4, q, 0).rgb;
        weight += w * texelFetch(vpl_sum5, q, 0).rgb;
      }
    }
    float fallback = tg.a > 0.0 ? td.a / tg.a : 1.0;
    vec3 ratio = mix(vec3(fallback), seen / max(weight, vec3(1e-30)), greaterThan(weight, vec3(0.0)));
    diffuse += max(texelFetch(vpl_sum2, p, 0).rgb, vec3(0.0)) * ratio;
    glossy += max(texelFetch(vpl_sum3, p, 0).rgb, vec3(0.0)) * ratio;
  }
  out_diffuse = vec4(diffuse, 0.0);
  out_glossy = vec4(glossy, 0.0);
}
