/* The comparison methods that read a capture's filtered levels for rough lobes (twin:
 * gi_addon/core/capture_levels.py): 'prefiltered', the classic probe, looks the levels up at the
 * reflected direction as if the surroundings were infinitely far; 'parallax' where the reflected
 * ray leaves a proxy box (pass_params.box_lo, box_hi: the box of everything the capture shows),
 * as box-projected probes do. Each lobe's share left to these (all but the mirror share,
 * objects.glsl) takes the surfaces the lookup sees, times the lobe's directional albedo
 * (caps.glsl ggx_albedo) and its Fresnel at n.v (the split sum's second factor), into Glossy
 * Indirect. pass_params.parallax selects the second. */

/* Direction from o to where x + t r leaves the box (x inside; otherwise r). */
vec3 parallax_direction(vec3 x, vec3 r, vec3 origin, vec3 lo, vec3 hi)
{
  if (any(lessThan(x, lo)) || any(greaterThan(x, hi))) {
    return r;
  }
  vec3 t_hi = (hi - x) / r, t_lo = (lo - x) / r;
  vec3 t = vec3(r.x > 0.0 ? t_hi.x : (r.x < 0.0 ? t_lo.x : 1e30),
                r.y > 0.0 ? t_hi.y : (r.y < 0.0 ? t_lo.y : 1e30),
                r.z > 0.0 ? t_hi.z : (r.z < 0.0 ? t_lo.z : 1e30));
  vec3 d = x + r * max(min(min(t.x, t.y), t.z), 0.0) - origin;
  float len = length(d);
  return len > 1e-12 ? d / len : r;
}

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  if (int(texelFetch(g_geometric, pixel, 0).w + 0.5) != pass_params.object + 1) {
    discard;
  }
  Sample g = gbuffer_fetch(pixel);
  vec3 r = reflect(-g.v, g.n);
  vec3 origin = pass_params.origin.xyz;
  vec3 dir = pass_params.parallax != 0 ?
             parallax_direction(g.x, r, origin, pass_params.box_lo.xyz, pass_params.box_hi.xyz) : r;
  vec3 glossy = vec3(0.0);
  for (int i = 0; i < lobe_count(g.material); i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    float share = 1.0 - capture_mirror_share(g.object, lobe.roughness);
    if (share <= 0.0) {
      continue;
    }
    lobe_apply_texture(lobe, g);
    float alpha = max(lobe.roughness * lobe.roughness, MIN_ALPHA);
    float albedo = ggx_albedo(alpha, clamp(dot(g.n, g.v), 0.0, 1.0));
    vec3 f = lobe_fresnel(lobe, clamp(dot(g.n, g.v), 0.0, 1.0));
    vec4 seen = capture_level_lookup(capture_levels, pass_params.face_size, dir, lobe.roughness,
                                     pass_params.mirror_roughness);
    glossy += share * lobe.weight * f * albedo * seen.rgb;
  }
  out_glossy = vec4(glossy, 0.0);
  out_diffuse = vec4(0.0);
}
