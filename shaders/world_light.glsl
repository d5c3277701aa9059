/* Light from the world on surfaces: diffuse from its irradiance (order-2 spherical harmonics,
 * exact for a uniform world) and glossy from the world radiance around the reflected direction,
 * times the world's visible fraction from the world shadow directions (for glossy lobes, the
 * fraction seen around the reflected direction): Cycles' Diffuse and Glossy Direct. The share of
 * a lobe that reflects the object's distance cube map (mirror.glsl; objects.glsl) gets the world
 * from there instead; while that map is still being made (CAPTURE_PENDING), it gets it here,
 * into the mirror pass's buffer (out_mirror), which the next capture round replaces. */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  Sample g = gbuffer_fetch(pixel);
  if (!g.covered) {
    discard;
  }
  bool pending = capture_state(g.object) == CAPTURE_PENDING;
  vec4 acc = texelFetch(visibility, pixel, 0);
  float visible = pass_params.use_shadows != 0 ? (acc.y > 0.0 ? acc.x / acc.y : 1.0) : 1.0;
  /* The reflection lobe's own visible fraction (visibility.glsl), the cosine's where no world
   * direction falls in the lobe. */
  float glossy_visible = pass_params.use_shadows != 0 && acc.w > 0.0 ? acc.z / acc.w : visible;
  /* Without it (Quality.glossy_world_occlusion off) the lobes see the cosine's fraction. */
  out_diffuse = vec4(world_irradiance(g.n) * INV_PI * visible, 0.0);

  vec3 r = reflect(-g.v, g.n);
  float nv = max(dot(g.n, g.v), 0.0);
  int count = lobe_count(g.material);
  vec3 glossy = vec3(0.0), mirror = vec3(0.0);
  for (int i = 0; i < count; i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    float share = capture_mirror_share(g.object, lobe.roughness);
    if (share >= 1.0 && !pending) {
      continue;
    }
    lobe_apply_texture(lobe, g);
    vec3 light = lobe.weight * lobe_fresnel(lobe, nv) * world_radiance_rough(r, lobe.roughness);
    glossy += (1.0 - share) * light;
    if (pending) { mirror += share * light; }
  }
  out_glossy = vec4(glossy * glossy_visible, 0.0);
  out_mirror = vec4(mirror * glossy_visible, 0.0);
}
