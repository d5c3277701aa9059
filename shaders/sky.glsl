/* The G-buffer's background: before the geometry, every sample of a view (or of one cube face,
 * drawn in its viewport) is marked uncovered and given the direction it looks along, so the
 * surface pass can show the world there, whatever view the G-buffer holds. */
void main()
{
  vec2 ndc = ((gl_FragCoord.xy - viewport_origin) / viewport_size) * 2.0 - 1.0;
  vec4 p = world_from_clip * vec4(ndc, 1.0, 1.0);
  vec3 dir = eye.w > 0.5 ? eye_forward.xyz : normalize(p.xyz / p.w - eye.xyz);
  out_position = vec4(0.0);
  out_normal = vec4(0.0);
  out_geometric = vec4(0.0);
  out_uv = vec4(0.0, 0.0, oct_encode(-dir));
}
