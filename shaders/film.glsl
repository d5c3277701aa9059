/* The film, separably: one axis of Cycles' Blackman–Harris pixel filter over supersampled
 * buffers (twin: gi_addon/core/film.py _filter_axis). Output texel i along pass_params.axis
 * (0: x, 1: y) is image pixel i + pixel_origin: the normalised sum of image samples
 * (i + pixel_origin)·ss + t over the taps (t, weight) in film_taps, which this view holds from
 * image sample sample_origin on, extent of them. Samples past the view are past the image (a
 * tile holds a border as wide as the filter reaches), so they are left out and the weights
 * renormalised, as the twin does at the image's border. */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  int axis = pass_params.axis;
  int base = ((axis == 0 ? p.x : p.y) + pass_params.pixel_origin) * pass_params.ss -
             pass_params.sample_origin;
  vec4 acc = vec4(0.0);
  float norm = 0.0;
  for (int j = 0; j < pass_params.taps; j++) {
    vec2 tap = texelFetch(film_taps, ivec2(j, 0), 0).xy;
    int i = base + int(tap.x);
    if (i < 0 || i >= pass_params.extent) {
      continue;
    }
    ivec2 q = axis == 0 ? ivec2(i, p.y) : ivec2(p.x, i);
    acc += tap.y * texelFetch(film_input, q, 0);
    norm += tap.y;
  }
  out_filtered = acc / max(norm, 1e-30);
}
