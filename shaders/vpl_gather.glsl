/* The VPLs [first, first + count)'s light (the point's, from its first row, vpl_first_row) with
 * the visibility the CPU traced, added over batches
 * (twin: core/vpl.py triaged_sum). vpl_bits = (significant, sampled rest, visible) bits.
 * out_traced_diffuse = (Σ significant diffuse × V, Σ significant potential × V),
 * out_traced_glossy = (Σ significant glossy × V, Σ significant potential),
 * out_rest_diffuse = (Σ the rest's diffuse, 0), out_rest_glossy = (Σ the rest's glossy, 0), the
 * sampled pairs among them (they stand for the whole rest),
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
  /* The words are whole numbers below 2^24, held exactly; adding 0.5 before the cast would round
   * those of bit 23 set to even (float spacing 1 there) and lose their bit 0. */
  vec4 bits = texelFetch(vpl_bits, pixel, 0);
  uint significant = uint(bits.x), sampled = uint(bits.y), visible = uint(bits.z);
  vec4 td = vec4(0.0), tg = vec4(0.0);
  vec3 rd = vec3(0.0), rg = vec3(0.0), seen = vec3(0.0), weight = vec3(0.0);
  float total = texelFetch(vpl_total, pixel, 0).a;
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
      td.a += potential * v;
      tg.a += potential;
      continue;
    }
    rd += d;
    rg += gl;
    if ((sampled & bit) != 0u) {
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
