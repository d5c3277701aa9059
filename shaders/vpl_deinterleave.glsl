/* Interleaved sampling's filter (twin: core/vpl.py deinterleave): each point's light averaged
 * over the points within k − 1 of it (k = pass_params.interleave), tent-weighted
 * (k − |i|)(k − |j|) so that each of the k² subsets of VPLs weighs the same, × how alike their
 * surfaces are (points_alike; the point itself weighs k²). vpl_sum0, vpl_sum1: vpl_combine.glsl's
 * diffuse light and glossy radiance. Points not covered pass theirs through. */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec4 n = texelFetch(vpl_point_normal, p, 0);
  if (n.w <= 0.5) {
    out_diffuse = texelFetch(vpl_sum0, p, 0);
    out_glossy = texelFetch(vpl_sum1, p, 0);
    return;
  }
  vec4 x = texelFetch(vpl_point_position, p, 0);
  int k = pass_params.interleave;
  vec3 diffuse = vec3(0.0), glossy = vec3(0.0);
  float weight = 0.0;
  for (int j = 1 - k; j < k; j++) {
    for (int i = 1 - k; i < k; i++) {
      ivec2 q = p + ivec2(i, j);
      float w = float((k - abs(i)) * (k - abs(j))) * neighbour_alike(x, n.xyz, q, pass_params.size.xy);
      if (w <= 0.0) {
        continue;
      }
      diffuse += w * texelFetch(vpl_sum0, q, 0).rgb;
      glossy += w * texelFetch(vpl_sum1, q, 0).rgb;
      weight += w;
    }
  }
  out_diffuse = vec4(diffuse / weight, 0.0);
  out_glossy = vec4(glossy / weight, 0.0);
}
