/* The passes Cycles writes from one sample at the pixel centre, unfiltered: Depth (BACKGROUND_DEPTH
 * where the world shows) and the object seen (index + 1, 0 for the world). Output texel p is
 * image pixel p + pixel_origin; the view's samples start at image sample sample_origin. Twin:
 * gi_addon/core/film.py nearest_sample. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy) + pass_params.pixel_origin.xy;
  ivec2 q = pixel * pass_params.ss + pass_params.ss / 2 - pass_params.sample_origin.xy;
  bool covered = texelFetch(g_normal, q, 0).w > 0.5;
  out_nearest = vec4(covered ? texelFetch(g_position, q, 0).w : BACKGROUND_DEPTH,
                     covered ? texelFetch(g_geometric, q, 0).w : 0.0, 0.0, 0.0);
}
