/* The passes Cycles writes from one sample at the pixel centre, unfiltered: Depth (BACKGROUND_DEPTH
 * where the world shows) and the object seen (index + 1, 0 for the world). Twin:
 * gi_addon/core/film.py nearest_sample. */
void main()
{
  ivec2 q = ivec2(gl_FragCoord.xy) * pass_params.ss + pass_params.ss / 2;
  bool covered = texelFetch(g_normal, q, 0).w > 0.5;
  out_nearest = vec4(covered ? texelFetch(g_position, q, 0).w : BACKGROUND_DEPTH,
                     covered ? texelFetch(g_geometric, q, 0).w : 0.0, 0.0, 0.0);
}
