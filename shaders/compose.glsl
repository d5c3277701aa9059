/* Every sample's outgoing radiance and the weighted light the film divides by the colours, as
 * Cycles composes its passes (twin: gi_addon/core/reflections.py shaded_radiance):
 *   combined = (DiffDir + DiffInd) · DiffCol + GlossDir + GlossInd + TransInd + Emission + Environment
 * (the glossy buffers already hold their colour; what the mirror pass found adds to them, the
 * sky to Glossy Direct, surfaces to Glossy Indirect; the clusters' diffuse light adds to Diffuse
 * Indirect). Diffuse light is kept multiplied by the
 * diffuse colour, so after filtering, Diffuse Direct = filtered(light · colour) / filtered(colour)
 * as in Cycles, and zero where no diffuse closure is. pass_params.transparent: Film > Transparent,
 * alpha = coverage and no world in Combined. */
void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy);
  bool covered = texelFetch(g_normal, p, 0).w > 0.5;
  vec3 color = texelFetch(shaded_diffuse_color, p, 0).rgb;
  vec3 direct = texelFetch(shaded_diffuse_direct, p, 0).rgb * color;
  vec3 indirect = (texelFetch(shaded_diffuse_indirect, p, 0).rgb + texelFetch(shaded_capture_diffuse, p, 0).rgb) * color;
  vec3 glossy_direct = texelFetch(shaded_glossy_direct, p, 0).rgb + texelFetch(shaded_mirror_direct, p, 0).rgb;
  vec3 glossy_indirect = texelFetch(shaded_glossy_indirect, p, 0).rgb +
                         texelFetch(shaded_mirror_indirect, p, 0).rgb;
  vec3 radiance = direct + indirect + glossy_direct + glossy_indirect + texelFetch(shaded_emission, p, 0).rgb +
                  texelFetch(shaded_transmission, p, 0).rgb;
  vec3 world = texelFetch(shaded_environment, p, 0).rgb;
  bool transparent = pass_params.transparent != 0;
  float holdout = covered ? texelFetch(shaded_emission, p, 0).w : 0.0;
  float coverage = covered || !transparent ? 1.0 : 0.0;
  out_combined = vec4(radiance + (transparent ? vec3(0.0) : world), coverage * (1.0 - holdout));
  out_diffuse_direct = vec4(direct, 0.0);
  out_diffuse_indirect = vec4(indirect, 0.0);
  out_glossy_direct = vec4(glossy_direct, 0.0);
  out_glossy_indirect = vec4(glossy_indirect, 0.0);
}
