/* A G-buffer sample (struct Sample, common.glsl) fetched from the G-buffer targets. */

Sample gbuffer_fetch(ivec2 pixel)
{
  Sample s;
  vec4 gn = texelFetch(g_normal, pixel, 0);
  vec4 gg = texelFetch(g_geometric, pixel, 0);
  vec4 guv = texelFetch(g_uv, pixel, 0);
  s.covered = gn.w > 0.5;
  s.x = texelFetch(g_position, pixel, 0).xyz;
  s.n = gn.xyz;
  s.ng = gg.xyz;
  s.v = oct_decode(guv.zw);
  s.material = int(gn.w - 0.5);
  s.object = int(gg.w - 0.5);
  s.uv = guv.xy;
  s.dpdx = s.dpdy = vec3(0.0);
  s.duvdx = s.duvdy = vec2(0.0);
  s.backfacing = false;
  s.tangent = vec4(0.0);
  return s;
}
