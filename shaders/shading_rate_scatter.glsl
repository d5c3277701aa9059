/* Adaptive shading, step 3: every view sample takes the light its pixel's slot was shaded with
 * (a coherent pixel's one slot for all of its samples, an edge pixel's own slot per sample,
 * nothing on an empty pixel, and a pixel a second pass keeps untouched; twin: gi_addon/core/shading_rate.py scatter). pass_params.grid =
 * (ss, ox, oy, slots_width). */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  int ss = pass_params.grid.x;
  ivec2 q = p + pass_params.grid.yz;
  vec4 s = texelFetch(rate_slots, q / ss, 0);
  int kind = int(s.y + 0.5);
  int slot = int(s.x + 0.5);
  if (kind == RATE_EDGE) {
    ivec2 sub = q - (q / ss) * ss;
    slot += sub.y * ss + sub.x;
  }
  if (kind == RATE_KEEP) {
    discard;         /* a second pass leaves the pixel's first light */
  }
  if (kind == RATE_EMPTY) {
    out_diffuse_direct = out_glossy_direct = out_mirror_direct = out_mirror_indirect = vec4(0.0);
    out_capture_diffuse = out_transmission = vec4(0.0);
    return;
  }
  ivec2 c = ivec2(slot % pass_params.grid.w, slot / pass_params.grid.w);
  out_diffuse_direct = texelFetch(shaded_diffuse_direct, c, 0);
  out_glossy_direct = texelFetch(shaded_glossy_direct, c, 0);
  out_mirror_direct = texelFetch(shaded_mirror_direct, c, 0);
  out_mirror_indirect = texelFetch(shaded_mirror_indirect, c, 0);
  out_capture_diffuse = texelFetch(shaded_capture_diffuse, c, 0);
  out_transmission = texelFetch(shaded_transmission, c, 0);
}
