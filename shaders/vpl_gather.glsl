/* The VPLs [first, first + count)'s light (the point's, from its first row, vpl_first_row) with
 * the visibility the CPU traced, added over batches
 * (twin: core/vpl.py triaged_sum). vpl_bits = (significant, sampled rest, visible) bits.
 * out_traced_diffuse = (Σ traced diffuse × V, Σ sampled-rest potential × V),
 * out_traced_glossy = (Σ traced glossy × V, Σ sampled-rest potential),
 * out_rest_diffuse = (Σ untraced diffuse, Σ significant potential × V),
 * out_rest_glossy = (Σ untraced glossy, Σ significant potential). */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    discard;
  }
  VPLShading s = vpl_shading(g, pass_params.min_roughness);
  /* The words are whole numbers below 2^24, held exactly; adding 0.5 before the cast would round
   * those of bit 23 set to even (float spacing 1 there) and lose their bit 0. */
  vec4 bits = texelFetch(vpl_bits, pixel, 0);
  uint significant = uint(bits.x), sampled = uint(bits.y), visible = uint(bits.z);
  vec4 td = vec4(0.0), tg = vec4(0.0), rd = vec4(0.0), rg = vec4(0.0);
  int row = vpl_first_row(pixel, pass_params.interleave) + pass_params.first;
  for (int j = 0; j < pass_params.count; j++) {
    vec3 d, gl;
    float potential, unclamped;
    vpl_contribution(row + j, g, s, pass_params.clamp_distance, d, gl, potential, unclamped);
    uint bit = 1u << uint(j);
    float v = (visible & bit) != 0u ? 1.0 : 0.0;
    if ((significant & bit) != 0u) {
      td.rgb += d * v;
      tg.rgb += gl * v;
      rd.a += potential * v;
      rg.a += potential;
    }
    else if ((sampled & bit) != 0u) {
      td.rgb += d * v;
      tg.rgb += gl * v;
      td.a += potential * v;
      tg.a += potential;
    }
    else {
      rd.rgb += d;
      rg.rgb += gl;
    }
  }
  out_traced_diffuse = td;
  out_traced_glossy = tg;
  out_rest_diffuse = rd;
  out_rest_glossy = rg;
}
