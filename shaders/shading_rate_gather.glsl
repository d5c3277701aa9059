/* Adaptive shading, step 2: the compact G-buffer. Each slot (a fragment of the compact view)
 * copies the G-buffer targets of the view sample rate_samples names (twin:
 * gi_addon/core/shading_rate.py compact_layout); a slot naming none, (-1, -1), sees nothing. */
void main()
{
  vec2 at = texelFetch(rate_samples, ivec2(gl_FragCoord.xy), 0).xy;
  if (at.x < 0.0) {
    out_position = out_normal = out_geometric = out_uv = vec4(0.0);
    return;
  }
  ivec2 p = ivec2(at);
  out_position = texelFetch(g_position, p, 0);
  out_normal = texelFetch(g_normal, p, 0);
  out_geometric = texelFetch(g_geometric, p, 0);
  out_uv = texelFetch(g_uv, p, 0);
}
