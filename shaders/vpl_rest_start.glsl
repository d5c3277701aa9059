/* The gather's six sums before its first batch (vpl_gather.glsl): zero but for the rest's light,
 * which starts as the totals' (vpl_total.glsl: vpl_sum0 = (Σ diffuse, _), vpl_sum1 = (Σ glossy,
 * _)), every pair's, and loses each significant pair's as the gather finds them. */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  out_traced_diffuse = vec4(0.0);
  out_traced_glossy = vec4(0.0);
  out_rest_diffuse = vec4(texelFetch(vpl_sum0, p, 0).rgb, 0.0);
  out_rest_glossy = vec4(texelFetch(vpl_sum1, p, 0).rgb, 0.0);
  out_sampled_seen = vec4(0.0);
  out_sampled = vec4(0.0);
}
