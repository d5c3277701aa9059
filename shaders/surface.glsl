/* Per-pixel surface colours and what needs no light: Diffuse Color, Glossy Color (the lobes'
 * reflectance at the viewing angle), Emission, and Environment for pixels that see the world. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  vec4 gn = texelFetch(g_normal, pixel, 0);
  if (gn.w < 0.5) {
    vec4 p = world_from_clip * vec4((gl_FragCoord.xy / viewport_size) * 2.0 - 1.0, 1.0, 1.0);
    vec3 dir = eye.w > 0.5 ? eye_forward.xyz : normalize(p.xyz / p.w - eye.xyz);
    out_diffuse_color = vec4(0.0);
    out_glossy_color = vec4(0.0);
    out_emission = vec4(0.0);
    out_environment = vec4(world_radiance(dir), 1.0);
    return;
  }
  vec3 x = texelFetch(g_position, pixel, 0).xyz;
  vec3 n = gn.xyz;
  int material = int(gn.w - 0.5);
  vec2 uv = texelFetch(g_uv, pixel, 0).xy;
  vec4 m0 = texelFetch(material_table, ivec2(0, material), 0);
  vec4 m1 = texelFetch(material_table, ivec2(1, material), 0);
  vec3 albedo = m0.rgb * image_rgb(int(floor(m0.w + 0.5)), uv);
  vec3 v = gbuffer_view(pixel);
  float nv = max(dot(n, v), 0.0);
  vec3 glossy_color = vec3(0.0);
  int lobe_count = int(m1.w + 0.5);
  for (int i = 0; i < lobe_count; i++) {
    Lobe lobe = lobe_fetch(material_table, material, i);
    lobe_apply_texture(lobe, uv);
    glossy_color += lobe.weight * lobe_fresnel(lobe, nv);
  }
  out_diffuse_color = vec4(albedo, 1.0);
  out_glossy_color = vec4(glossy_color, 1.0);
  out_emission = vec4(m1.rgb, 1.0);
  out_environment = vec4(0.0);
}
