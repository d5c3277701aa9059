/* Per-pixel surface colours and what needs no light: Diffuse Color, Glossy Color (the lobes'
 * albedo estimates at the viewing angle), Transmission Color (a glass's), Emission (w: the Holdout weight, which compose.glsl takes
 * out of the alpha), and Environment for pixels that see the world. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    /* sky.glsl left the direction the sample looks along in its view direction. */
    out_diffuse_color = vec4(0.0);
    out_glossy_color = vec4(0.0);
    out_emission = vec4(0.0);
    out_environment = vec4(world_radiance(-g.v), 1.0);
    out_transmission_color = vec4(0.0);
    return;
  }
  out_diffuse_color = vec4(material_diffuse(g.material, g, max(dot(g.n, g.v), 0.0)), 1.0);
  out_glossy_color = vec4(glossy_reflectance(g.material, g, max(dot(g.n, g.v), 0.0)), 1.0);
  out_emission = vec4(material_emission(g.material, g), material_holdout(g.material));
  out_environment = vec4(0.0);
  out_transmission_color = vec4(material_transmission_color(g.material, max(dot(g.n, g.v), 0.0)), 1.0);
}
