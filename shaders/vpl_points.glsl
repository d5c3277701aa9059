/* The samples the VPL light is computed at: one per pass_params.stride × stride block of the
 * image's samples (blocks at multiples of the stride in the whole image, so a tile's points are
 * the image's: pass_params.origin.xy is the view's first sample in the image, .zw its first
 * block), its centre sample if that is covered, else the block's first covered one (in rows);
 * a copy of that sample's G-buffer, so the VPL passes read it as a G-buffer, and of its Diffuse
 * Direct light (shaded_diffuse_direct: what bias compensation's radiance starts from). */
void main()
{
  ivec2 block = (ivec2(gl_FragCoord.xy) + pass_params.origin.zw) * pass_params.stride - pass_params.origin.xy;
  ivec2 last = pass_params.size.xy - 1;
  ivec2 chosen = clamp(block + pass_params.stride / 2, ivec2(0), last);
  if (texelFetch(g_normal, chosen, 0).w <= 0.5) {
    for (int j = 0; j < pass_params.stride; j++) {
      for (int i = 0; i < pass_params.stride; i++) {
        ivec2 q = clamp(block + ivec2(i, j), ivec2(0), last);
        if (texelFetch(g_normal, chosen, 0).w <= 0.5 && texelFetch(g_normal, q, 0).w > 0.5) {
          chosen = q;
        }
      }
    }
  }
  out_position = texelFetch(g_position, chosen, 0);
  out_normal = texelFetch(g_normal, chosen, 0);
  out_geometric = texelFetch(g_geometric, chosen, 0);
  out_uv = texelFetch(g_uv, chosen, 0);
  out_direct = texelFetch(shaded_diffuse_direct, chosen, 0);
}
