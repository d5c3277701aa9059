/* Each point's VPL light from the gather's sums (twin: core/vpl.py combine): the traced pairs'
 * light plus, with pass_params.mode 0 ('estimated'), the untraced rest's × an estimate of its
 * visibility; mode 1 ('dropped') leaves the rest out; mode 2 passes the unoccluded totals through
 * ('unshadowed'). The estimate is the sampled rest's potential-weighted visibility over the
 * points within pass_params.radius (each point samples other VPLs: interleaved, so its
 * neighbours' samples add up), weighted by how alike their surfaces are (points_alike); where
 * they sampled nothing, this point's significant pairs' visibility; else 1.
 * vpl_sum0..3 = the gather's (traced diffuse, Σ sampled pot·V), (traced glossy, Σ sampled pot),
 * (rest diffuse, Σ significant pot·V), (rest glossy, Σ significant pot). */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec4 td = texelFetch(vpl_sum0, p, 0), tg = texelFetch(vpl_sum1, p, 0);
  if (pass_params.mode == 2) {
    out_diffuse = vec4(td.rgb, 0.0);
    out_glossy = vec4(tg.rgb, 0.0);
    return;
  }
  vec4 rd = texelFetch(vpl_sum2, p, 0), rg = texelFetch(vpl_sum3, p, 0);
  vec3 diffuse = td.rgb, glossy = tg.rgb;
  if (pass_params.mode == 0) {
    vec4 x = texelFetch(vpl_point_position, p, 0);
    vec3 n = texelFetch(vpl_point_normal, p, 0).xyz;
    float seen = 0.0, weight = 0.0;
    int r = pass_params.radius;
    for (int j = -r; j <= r; j++) {
      for (int i = -r; i <= r; i++) {
        ivec2 q = p + ivec2(i, j);
        float w = neighbour_alike(x, n, q, pass_params.size.xy);
        if (w <= 0.0) {
          continue;
        }
        seen += w * texelFetch(vpl_sum0, q, 0).a;
        weight += w * texelFetch(vpl_sum1, q, 0).a;
      }
    }
    float ratio = weight > 0.0 ? seen / weight : (rg.a > 0.0 ? rd.a / rg.a : 1.0);
    diffuse += rd.rgb * ratio;
    glossy += rg.rgb * ratio;
  }
  out_diffuse = vec4(diffuse, 0.0);
  out_glossy = vec4(glossy, 0.0);
}
