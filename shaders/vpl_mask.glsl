/* The pairs that get a shadow ray, for VPLs [first, first + count) of the point's (from its first
 * row, vpl_first_row) (count <= VPL_BATCH, 24, so a float holds a bit per VPL exactly):
 * out_mask = (significant bits, sampled-rest bits, positive pairs, 0) (twin: core/vpl.py triage).
 * Significant: potential > threshold × the sample's total (any positive potential with
 * pass_params.brute_force); sampled rest: positive, not significant, and
 * pair_uniform(point, k) < vpl_inclusion (pass_params.rest_scale 0: none), the point's index in
 * the image's grid of points y · 65536 + x (pass_params.origin: this view's first point there).
 * out_mask.z counts the pairs of positive potential (what brute force traces). */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    out_mask = vec4(0.0);
    return;
  }
  VPLShading s = vpl_shading(g, pass_params.min_roughness);
  float total = texelFetch(vpl_total, pixel, 0).a;
  ivec2 global = pixel + pass_params.origin.xy;      /* the point in the image's grid of points */
  uint index = uint(global.y) * 65536u + uint(global.x);
  uint significant = 0u, sampled = 0u;
  int positive = 0;
  int row = vpl_first_row(pixel, pass_params.interleave);
  for (int j = 0; j < pass_params.count; j++) {
    int k = pass_params.first + j;
    vec3 d, gl;
    float potential, unclamped;
    vpl_contribution(row + k, g, s, pass_params.clamp_distance, d, gl, potential, unclamped);
    if (potential <= 0.0) {
      continue;
    }
    positive++;
    if (pass_params.brute_force != 0 || potential > pass_params.threshold * total) {
      significant |= 1u << uint(j);
    }
    else if (pass_params.rest_scale > 0.0 &&
             pair_uniform(index, uint(k)) < vpl_inclusion(potential, total, pass_params.rest_scale)) {
      sampled |= 1u << uint(j);
    }
  }
  out_mask = vec4(float(significant), float(sampled), float(positive), 0.0);
}
