/* The pairs that get a shadow ray, for VPLs [first, first + count) of the point's (from its first
 * row, vpl_first_row), count <= VPL_WORD_BITS × VPL_BATCH_WORDS (96): VPL first + VPL_WORD_BITS w + j
 * is bit j of word w (a float holds VPL_WORD_BITS, 24, bits exactly), out_significant's and
 * out_sampled's channel w (twin: core/vpl.py triage).
 * Significant: potential > threshold × the point's total (any positive potential with
 * pass_params.brute_force); sampled rest: positive, not significant, and
 * pair_uniform(point, k) < vpl_inclusion (pass_params.rest_scale 0: none), the point's index in
 * the image's grid of points y · 65536 + x (pass_params.origin: this view's first point there). */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  out_significant = vec4(0.0);
  out_sampled = vec4(0.0);
  if (!g.covered) {
    return;
  }
  VPLShading s = vpl_shading(g, pass_params.min_roughness);
  float total = texelFetch(vpl_total, pixel, 0).a;
  ivec2 global = pixel + pass_params.origin.xy;      /* the point in the image's grid of points */
  uint index = uint(global.y) * 65536u + uint(global.x);
  int row = vpl_first_row(pixel, pass_params.interleave);
  for (int w = 0; w * VPL_WORD_BITS < pass_params.count; w++) {
    uint significant = 0u, sampled = 0u;
    int bits = min(VPL_WORD_BITS, pass_params.count - w * VPL_WORD_BITS);
    for (int j = 0; j < bits; j++) {
      int k = pass_params.first + w * VPL_WORD_BITS + j;
      vec3 d, gl;
      float potential, unclamped;
      vpl_contribution(row + k, g, s, pass_params.clamp_distance, d, gl, potential, unclamped);
      if (potential <= 0.0) {
        continue;
      }
      if (pass_params.brute_force != 0 || potential > pass_params.threshold * total) {
        significant |= 1u << uint(j);
      }
      else if (pass_params.rest_scale > 0.0 &&
               pair_uniform(index, uint(k)) < vpl_inclusion(potential, total, pass_params.rest_scale)) {
        sampled |= 1u << uint(j);
      }
    }
    out_significant[w] = float(significant);
    out_sampled[w] = float(sampled);
  }
}
