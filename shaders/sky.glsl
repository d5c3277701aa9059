/* The G-buffer's background: before the geometry, every sample of a view (or of one cube face,
 * drawn in its viewport) is marked uncovered and given the direction it looks along, so the
 * surface pass can show the world there, whatever view the G-buffer holds. pass_params.eye.w = 1:
 * orthographic; pass_params.viewport = (size, origin) of the view in the G-buffer. */
void main()
{
  vec2 ndc = ((gl_FragCoord.xy - pass_params.viewport.zw) / pass_params.viewport.xy) * 2.0 - 1.0;
  vec4 p = pass_params.world_from_clip * vec4(ndc, 1.0, 1.0);
  vec3 dir = pass_params.eye.w > 0.5 ? pass_params.forward.xyz : normalize(p.xyz / p.w - pass_params.eye.xyz);
  out_position = vec4(0.0);
  out_normal = vec4(0.0);
  out_geometric = vec4(0.0);
  out_uv = vec4(0.0, 0.0, oct_encode(-dir));
}
