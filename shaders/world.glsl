/* Light from the world on surfaces: diffuse from its irradiance (order-2 spherical harmonics,
 * exact for a uniform world) and glossy from the world radiance around the reflected direction,
 * both times the world's visible fraction from the world shadow directions. Lobes that reflect
 * the object's distance cube map (mirror.glsl) get the world from there instead. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  vec4 gn = texelFetch(g_normal, pixel, 0);
  if (gn.w < 0.5) {
    discard;
  }
  vec3 x = texelFetch(g_position, pixel, 0).xyz;
  vec3 n = gn.xyz;
  int material = int(gn.w - 0.5);
  float captured = capture_roughness(int(texelFetch(g_geometric, pixel, 0).w - 0.5));
  vec2 acc = texelFetch(visibility, pixel, 0).rg;
  float visible = use_shadows != 0 ? (acc.y > 0.0 ? acc.x / acc.y : 1.0) : 1.0;
  out_diffuse = vec4(world_irradiance(n) * INV_PI * visible, 0.0);

  vec3 v = gbuffer_view(pixel);
  vec3 r = reflect(-v, n);
  float nv = max(dot(n, v), 0.0);
  vec2 uv = texelFetch(g_uv, pixel, 0).xy;
  int lobe_count = int(texelFetch(material_table, ivec2(1, material), 0).w + 0.5);
  vec3 glossy = vec3(0.0);
  for (int i = 0; i < lobe_count; i++) {
    Lobe lobe = lobe_fetch(material_table, material, i);
    if (lobe.roughness <= captured) {
      continue;
    }
    lobe_apply_texture(lobe, uv);
    glossy += lobe.weight * lobe_fresnel(lobe, nv) * world_radiance_rough(r, lobe.roughness);
  }
  out_glossy = vec4(glossy * visible, 0.0);
}
