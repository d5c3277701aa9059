/* Per-pixel surface colours and what needs no light: Diffuse Color, Glossy Color (the lobes'
 * reflectance at the viewing angle), Emission, and Environment for pixels that see the world. */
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
    return;
  }
  vec4 m0 = texelFetch(material_table, ivec2(0, g.material), 0);
  vec4 m1 = texelFetch(material_table, ivec2(1, g.material), 0);
  vec3 albedo = m0.rgb * image_rgb(int(floor(m0.w + 0.5)), g.uv);
  float nv = max(dot(g.n, g.v), 0.0);
  vec3 glossy_color = vec3(0.0);
  int count = lobe_count(g.material);
  for (int i = 0; i < count; i++) {
    Lobe lobe = lobe_fetch(material_table, g.material, i);
    lobe_apply_texture(lobe, g.uv);
    glossy_color += lobe.weight * lobe_fresnel(lobe, nv);
  }
  out_diffuse_color = vec4(albedo, 1.0);
  out_glossy_color = vec4(glossy_color, 1.0);
  out_emission = vec4(m1.rgb, 1.0);
  out_environment = vec4(0.0);
}
