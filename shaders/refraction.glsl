/* Light through glass, for one captured refractive object (twin: gi_addon/core/refraction.py).
 * Each of its samples' camera rays, and its first partial reflection inside, is traced through
 * the object by its self map (refraction_search.glsl); each ray leaving is solved in its
 * environment capture (cube_map) as a mirror ray is (mirror_search.glsl): what it finds there,
 * or the sky, times the glass's weight and what its interfaces let through, is Cycles'
 * Transmission Indirect (out_transmission, with its colour). A rough glass (above the mirror
 * roughness) reads the capture's filtered levels about the hit (capture_levels.glsl) at its
 * roughness, and the world blurred as much. pass_params.origin = o. */

/* What a ray leaving the glass at p (relative to o) along t sees: the capture's surface the
 * search finds, or the sky; for a rough glass the capture's levels about it and the world
 * blurred as much. */
vec3 refraction_seen(vec3 p, vec3 t, float roughness)
{
  vec3 dir;
  bool sky = mirror_search(p, t, dir);
  vec3 seen = sky ? world_radiance(t) : cube_radiance(dir);
  if (roughness > pass_params.mirror_roughness && pass_params.levels != 0) {
    vec4 sharp = sky ? vec4(0.0) : vec4(cube_radiance(dir), 1.0);
    vec4 level = capture_level_lookup(capture_levels, cube_size(), dir, roughness, pass_params.mirror_roughness);
    level = mix(sharp, level, clamp(capture_level_of(roughness, pass_params.mirror_roughness), 0.0, 1.0));
    return level.rgb + (1.0 - level.a) * world_radiance_rough(t, roughness);
  }
  if (roughness > pass_params.mirror_roughness && sky) {
    return world_radiance_rough(t, roughness);
  }
  return seen;
}

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  if (int(texelFetch(g_geometric, pixel, 0).w + 0.5) != pass_params.object + 1) {
    discard;
  }
  Sample g = gbuffer_fetch(pixel);
  float nv = max(dot(g.n, g.v), 0.0);
  Refraction r = refraction_fetch(g.material, nv);
  if (!r.present) {
    discard;
  }
  vec3 p, t, p2, t2, w2;
  vec3 w = r.weight * refraction_trace(g.x - pass_params.origin.xyz, g.n, g.v, r, p, t, p2, t2, w2);
  w2 *= r.weight;
  if (all(equal(w + w2, vec3(0.0)))) {
    discard;
  }
  out_transmission = vec4(w * refraction_seen(p, t, r.roughness) + w2 * refraction_seen(p2, t2, r.roughness), 0.0);
}
