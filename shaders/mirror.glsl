/* Mirror reflections of one captured object (twin: gi_addon/core/reflections.py).
 * The object's distance cube map (cube_map: radiance RGB, distance from the reference point in
 * A, SKY_DISTANCE where the world shows) is searched for the true hit of each pixel's reflection
 * ray x + R·d; the lobes sharp enough to see it add their mirror share (objects.glsl) of their
 * Fresnel-weighted radiance from it. What they find on a surface is light that scattered
 * there first: Cycles' Glossy Indirect (out_indirect); the sky they see is Glossy Direct
 * (out_direct). Lobes between the mirror roughness and Glossy Blend Roughness read the map's
 * filtered levels (capture_levels.glsl) about the hit, for their mirror share: the search's hit
 * moves smoothly into the clusters' light as the roughness grows. pass_params.origin = reference
 * point o; the search's parameters: mirror_search.glsl; levels: whether capture_levels holds the
 * map's levels. */

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  /* Most samples show another object: tell from the object id alone, before the whole fetch
   * (the id is 0 where the world shows). */
  if (int(texelFetch(g_geometric, pixel, 0).w + 0.5) != pass_params.object + 1) {
    discard;
  }
  Sample g = gbuffer_fetch(pixel);
  float nv = max(dot(g.n, g.v), 0.0);
  int count = lobe_count(g.material);
  /* Lobes up to the mirror roughness see the map sharp; rougher ones with a mirror share (up to
   * Glossy Blend Roughness) read its filtered levels at what the search finds. */
  vec3 reflectance = vec3(0.0);
  vec3 blend_weight[MAX_LOBES];
  float blend_roughness[MAX_LOBES];
  int blended = 0;
  for (int i = 0; i < count; i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    float share = capture_mirror_share(g.object, lobe.roughness);
    if (share > 0.0) {
      lobe_apply_texture(lobe, g);
      vec3 w = share * lobe.weight * lobe_fresnel(lobe, nv);
      if (lobe.roughness <= pass_params.mirror_roughness || pass_params.levels == 0) {
        reflectance += w;
      }
      else if (blended < MAX_LOBES) {
        blend_weight[blended] = w;
        blend_roughness[blended] = lobe.roughness;
        blended++;
      }
    }
  }
  if (all(equal(reflectance, vec3(0.0))) && blended == 0) {
    discard;
  }
  vec3 r = reflect(-g.v, g.n);
  vec3 dir;
  bool sky = mirror_search(g.x - pass_params.origin.xyz, r, dir);
  vec3 direct = sky ? reflectance * world_radiance(r) : vec3(0.0);
  vec3 indirect = sky ? vec3(0.0) : reflectance * cube_radiance(dir);
  /* What the search found, as a level lookup sees it: radiance and surface coverage. */
  vec4 sharp = sky ? vec4(0.0) : vec4(cube_radiance(dir), 1.0);
  for (int i = 0; i < blended; i++) {
    /* What the lobe sees about the hit: surfaces (indirect) and, for the rest, the world; from
     * the sharp hit at the mirror roughness to the first filtered level, so nothing jumps there. */
    vec4 seen = capture_level_lookup(capture_levels, cube_size(), dir, blend_roughness[i],
                                     pass_params.mirror_roughness);
    seen = mix(sharp, seen, clamp(capture_level_of(blend_roughness[i], pass_params.mirror_roughness), 0.0, 1.0));
    indirect += blend_weight[i] * seen.rgb;
    direct += blend_weight[i] * (1.0 - seen.a) * world_radiance_rough(r, blend_roughness[i]);
  }
  out_direct = vec4(direct, 0.0);
  out_indirect = vec4(indirect, 0.0);
}
