/* One shadow sample of one light, accumulated over all of a light's samples (additive):
 * out = (w·v, w) with w the sample's unoccluded weight and v its shadow-map test, so the visible
 * fraction of the light is their ratio (core/lights.py). */
float shadow_compare(vec2 uv, ivec2 tile_origin, int size, float receiver, float bias)
{
  /* Bilinear percentage-closer test inside one face, so edges land between texels. */
  vec2 p = uv * float(size) - 0.5;
  ivec2 i0 = ivec2(floor(p));
  vec2 f = p - vec2(i0);
  float lit = 0.0;
  for (int j = 0; j < 2; j++) {
    for (int i = 0; i < 2; i++) {
      ivec2 t = clamp(i0 + ivec2(i, j), ivec2(0), ivec2(size - 1));
      float stored = texelFetch(shadow_map, tile_origin + t, 0).r;
      float w = (i == 0 ? 1.0 - f.x : f.x) * (j == 0 ? 1.0 - f.y : f.y);
      lit += receiver <= stored + bias ? w : 0.0;
    }
  }
  return lit;
}

void main()
{
  Sample g = gbuffer_fetch(ivec2(gl_FragCoord.xy));
  if (!g.covered) {
    discard;
  }
  vec3 x = g.x, n = g.n, ng = g.ng;
  int size = int(sample_params.x + 0.5);
  float weight, vis;
  if (sample_point.w < 0.5) {
    /* Point sample on a light: cube atlas of distances. */
    vec3 to_light = sample_point.xyz - x;
    float dist = length(to_light);
    vec3 w = to_light / max(dist, 1e-30);
    weight = max(dot(n, w), 0.0) / max(dist * dist, 1e-30);
    Emitter e = emitter_fetch(light_table, int(sample_params.z + 0.5));
    if (e.kind == KIND_POLYGON) {
      weight *= max(dot(-w, e.direction), 0.0);
    }
    weight *= spot_attenuation(e, normalize(x - e.position));
    float texel = 2.0 / float(size);
    vec3 offset_normal = dot(ng, w) >= 0.0 ? ng : -ng;
    vec3 xo = x + offset_normal * (1.5 * texel * dist);
    vec3 d = xo - sample_point.xyz;
    vec2 uv;
    int face = cube_face_uv(d, uv);
    float receiver = length(d);
    vis = shadow_compare(uv, ivec2(face * size, 0), size, receiver, 1.0 * texel * receiver);
  }
  else {
    /* Direction: orthographic map; travel = direction the light moves along. */
    vec3 from_light = -travel.xyz;
    weight = max(dot(n, from_light), 0.0) * sample_params.y;
    float texel = 2.0 * sample_params.w / float(size);
    vec3 offset_normal = dot(ng, from_light) >= 0.0 ? ng : -ng;
    vec3 xo = x + offset_normal * (1.5 * texel);
    vec4 c = shadow_from_world * vec4(xo, 1.0);
    vec2 uv = c.xy * 0.5 + 0.5;
    float receiver = dot(xo - sample_point.xyz, travel.xyz);
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) {
      vis = 1.0;
    }
    else {
      vis = shadow_compare(uv, ivec2(0), size, receiver, texel);
    }
  }
  out_accum = vec4(weight * vis, weight, 0.0, 0.0);
}
