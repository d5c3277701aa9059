/* The light of the pairs the CPU traced, VPLs [first, first + count) of the point's (from its
 * first row, vpl_first_row), count <= VPL_WORD_BITS × VPL_BATCH_WORDS, added over batches
 * (twin: core/vpl.py triaged_sum). vpl_bits holds three rows of words a point, vpl_mask.glsl's
 * layout (channel w bit j: VPL first + VPL_WORD_BITS w + j): at (x, y) the significant pairs, at
 * (x, y + h) the sampled rest, at (x, y + 2h) the visible ones among them (h: the points' rows).
 * Only those pairs are visited, bit by bit: the untraced rest's light is the totals' less the
 * significant pairs' (vpl_rest_start.glsl starts the rest sums at the totals).
 * out_traced_diffuse = (Σ significant diffuse × V, Σ significant potential × V),
 * out_traced_glossy = (Σ significant glossy × V, Σ significant potential),
 * out_rest_diffuse, out_rest_glossy: − Σ significant diffuse, glossy (the rest's light once added
 * to the totals; the sampled pairs among it stand for the whole rest),
 * out_sampled_seen = (Σ sampled radiance × V / π, 0), out_sampled = (Σ sampled radiance / π, 0),
 * a pair's radiance being its diffuse light × the point's colour + its glossy radiance (RGB:
 * vpl_combine.glsl estimates the rest's visibility channel by channel) and π its probability of
 * being sampled (vpl_inclusion, the point's total from vpl_total). */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    discard;
  }
  VPLShading s = vpl_shading(g, pass_params.min_roughness);
  int h = textureSize(vpl_bits, 0).y / 3;
  /* The words are whole numbers below 2^24, held exactly; adding 0.5 before the cast would round
   * those of bit 23 set to even (float spacing 1 there) and lose their bit 0. */
  vec4 significant_words = texelFetch(vpl_bits, pixel, 0);
  vec4 sampled_words = texelFetch(vpl_bits, pixel + ivec2(0, h), 0);
  vec4 visible_words = texelFetch(vpl_bits, pixel + ivec2(0, 2 * h), 0);
  vec4 td = vec4(0.0), tg = vec4(0.0);
  vec3 rd = vec3(0.0), rg = vec3(0.0), seen = vec3(0.0), weight = vec3(0.0);
  float total = texelFetch(vpl_total, pixel, 0).a;
  int row = vpl_first_row(pixel, pass_params.interleave) + pass_params.first;
  for (int w = 0; w < VPL_BATCH_WORDS; w++) {
    uint significant = uint(significant_words[w]), visible = uint(visible_words[w]);
    uint traced = significant | uint(sampled_words[w]);
    while (traced != 0u) {
      int j = findLSB(traced);
      uint bit = 1u << uint(j);
      traced &= ~bit;
      vec3 d, gl;
      float potential, unclamped;
      vpl_contribution(row + w * VPL_WORD_BITS + j, g, s, pass_params.clamp_distance, d, gl, potential,
                       unclamped);
      float v = (visible & bit) != 0u ? 1.0 : 0.0;
      if ((significant & bit) != 0u) {
        td.rgb += d * v;
        tg.rgb += gl * v;
        td.a += potential * v;
        tg.a += potential;
        rd -= d;
        rg -= gl;
        continue;
      }
      vec3 radiance = (d * s.albedo + gl) / vpl_inclusion(potential, total, pass_params.rest_scale);
      seen += radiance * v;
      weight += radiance;
    }
  }
  out_traced_diffuse = td;
  out_traced_glossy = tg;
  out_rest_diffuse = vec4(rd, 0.0);
  out_rest_glossy = vec4(rg, 0.0);
  out_sampled_seen = vec4(seen, 0.0);
  out_sampled = vec4(weight, 0.0);
}
