/* Each point's diffuse radiance for bias compensation (twin: gi_addon/core/vpl.py
 * diffuse_radiance, point_extent): ρ (direct light + VPL light) and its patch area in w.
 * vpl_point_direct: the point's Diffuse Direct light (E/π, world light included); vpl_sum0: its
 * VPL diffuse light so far (the round before's compensation included), left out when
 * pass_params.indirect is 0 (light paths of one bounce: a hop more would be a second). */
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
  vec3 light = texelFetch(vpl_point_direct, p, 0).rgb + pass_params.indirect * texelFetch(vpl_sum0, p, 0).rgb;
  out_radiance = vec4(material_diffuse(g.material, g.uv) * light, area);
}
