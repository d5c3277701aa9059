/* Each point's diffuse radiance for bias compensation (twin: gi_addon/core/vpl.py
 * diffuse_radiance, point_extent): ρ (direct light + what the rounds before gave back) and its
 * patch area in w. vpl_point_direct: the point's Diffuse Direct light (E/π, world light
 * included); vpl_sum0: its VPL light with the rounds before's compensation, vpl_sum1: its VPL
 * light alone. The VPL light itself is not sent on: it is blurred over the interleaving block,
 * brightest where Cycles' light dips at a crease, and sent on it made the creases too bright
 * (bench/vpl.py). */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(p);
  if (!g.covered) {
    out_radiance = vec4(0.0);
    return;
  }
  float area, spacing;
  point_extent(p, pass_params.size.xy, area, spacing);
  vec3 given = texelFetch(vpl_sum0, p, 0).rgb - texelFetch(vpl_sum1, p, 0).rgb;
  vec3 light = texelFetch(vpl_point_direct, p, 0).rgb + given;
  /* Sent to other surfaces, not the viewer: the base colour, as the light paths' bounces
   * (cpu/vpl.py) use it. */
  out_radiance = vec4(material_base(g.material, g) * light, area);
}
