/* Every sample's unoccluded VPL light over its VPLs [pass_params.first, pass_params.last) (from
 * its first row, vpl_first_row), added
 * over batches (twin: core/vpl.py diffuse_pairs, glossy_pairs, potentials):
 * out_diffuse = (Σ diffuse light, Σ potential), out_glossy = (Σ glossy radiance, Σ potential the
 * clamp removed), out_pairs = (the pairs of positive potential: brute force's shadow rays, 0, 0,
 * 0). The totals are what the triage compares each pair with, where the untraced rest's light
 * starts (vpl_rest_start.glsl), and the light of the 'unshadowed' comparison. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    discard;
  }
  VPLShading s = vpl_shading(g, pass_params.min_roughness);
  vec4 diffuse = vec4(0.0), glossy = vec4(0.0);
  float pairs = 0.0;
  int row = vpl_first_row(pixel, pass_params.interleave);
  for (int k = pass_params.first; k < pass_params.last; k++) {
    vec3 d, gl;
    float potential, unclamped;
    vpl_contribution(row + k, g, s, pass_params.clamp_distance, d, gl, potential, unclamped);
    diffuse += vec4(d, potential);
    glossy += vec4(gl, unclamped - potential);
    pairs += potential > 0.0 ? 1.0 : 0.0;
  }
  out_diffuse = diffuse;
  out_glossy = glossy;
  out_pairs = vec4(pairs, 0.0, 0.0, 0.0);
}
