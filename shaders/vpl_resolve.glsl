/* The VPL light of every sample (twin: core/vpl.py upsample), from the points it was computed
 * at (vpl_points.glsl; vpl_combine.glsl's light: vpl_sum0 diffuse, vpl_sum1 glossy), added to
 * Diffuse Indirect (light before the colour) and Glossy Indirect. At stride 1 a sample is its
 * own point; above, it takes the 2 × 2 points around it, weighted bilinearly × how alike their
 * surfaces are (points_alike); where none is alike, the most alike one. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  vec4 n = texelFetch(g_normal, pixel, 0);
  if (n.w <= 0.5) {
    discard;
  }
  int s = pass_params.stride;
  vec3 diffuse = vec3(0.0), glossy = vec3(0.0);
  if (s == 1) {
    diffuse = texelFetch(vpl_sum0, pixel, 0).rgb;
    glossy = texelFetch(vpl_sum1, pixel, 0).rgb;
  }
  else {
    vec4 x = texelFetch(g_position, pixel, 0);
    /* pass_params.origin: the view's first sample in the image (xy), its first block (zw). */
    vec2 f = (vec2(pixel + pass_params.origin.xy) + 0.5) / float(s) - 0.5 - vec2(pass_params.origin.zw);
    ivec2 base = ivec2(floor(f));
    vec2 t = f - vec2(base);
    float weight = 0.0, best = -1.0;
    ivec2 best_p = clamp(base, ivec2(0), pass_params.points.xy - 1);
    for (int j = 0; j < 2; j++) {
      for (int i = 0; i < 2; i++) {
        ivec2 p = clamp(base + ivec2(i, j), ivec2(0), pass_params.points.xy - 1);
        vec4 pn = texelFetch(vpl_point_normal, p, 0);
        if (pn.w <= 0.5) {
          continue;
        }
        float alike = points_alike(x, n.xyz, texelFetch(vpl_point_position, p, 0).xyz, pn.xyz);
        float w = (i == 0 ? 1.0 - t.x : t.x) * (j == 0 ? 1.0 - t.y : t.y) * alike;
        diffuse += w * texelFetch(vpl_sum0, p, 0).rgb;
        glossy += w * texelFetch(vpl_sum1, p, 0).rgb;
        weight += w;
        if (alike > best) {
          best = alike;
          best_p = p;
        }
      }
    }
    if (weight > 1e-6) {
      diffuse /= weight;
      glossy /= weight;
    }
    else if (best >= 0.0) {
      diffuse = texelFetch(vpl_sum0, best_p, 0).rgb;
      glossy = texelFetch(vpl_sum1, best_p, 0).rgb;
    }
  }
  out_diffuse = vec4(diffuse, 0.0);
  out_glossy = vec4(glossy, 0.0);
}
