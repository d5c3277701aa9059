/* The Monte Carlo reference for rough lobes: many GGX samples a pixel, each found in the full
 * capture by the mirror search (mirror_search.glsl), so its error against the clusters is the
 * clusters' own, apart from the capture's. Half vectors are drawn from D(h)(n.h) with a fixed
 * Hammersley set turned by a per-pixel hash; a sample reflecting v to l above the horizon counts
 * F(v.h) G2 (v.h) / ((n.v)(n.h)) times the radiance of the surface the search finds (the sky: 0,
 * the world pass gives it). With pass_params.diffuse, cosine-distributed samples give the
 * diffuse lobe's light the same way. pass_params.samples = (first, count, total): a draw adds
 * samples [first, first + count) of `total`, so a long reference is many short draws. */

uint hash_u(uint x)
{
  x ^= x >> 16; x *= 0x7feb352du; x ^= x >> 15; x *= 0x846ca68bu; x ^= x >> 16;
  return x;
}

vec2 sample_point(int i, int total, ivec2 pixel)
{
  uint h = hash_u(uint(pixel.x) * 1973u + uint(pixel.y) * 9277u + 26699u);
  vec2 shift = vec2(float(h & 0xffffu), float(h >> 16)) / 65536.0;
  vec2 p = hammersley(i, total);
  return fract(p + shift);
}

vec3 found_radiance(vec3 x, vec3 l)
{
  vec3 dir;
  return mirror_search(x - pass_params.origin.xyz, l, dir) ? vec3(0.0) : cube_radiance(dir);
}

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  if (int(texelFetch(g_geometric, pixel, 0).w + 0.5) != pass_params.object + 1) {
    discard;
  }
  Sample g = gbuffer_fetch(pixel);
  float nv = dot(g.n, g.v);
  vec3 t, b;
  orthonormal_basis(g.n, t, b);
  int first = pass_params.samples.x, count = pass_params.samples.y, total = pass_params.samples.z;
  vec3 glossy = vec3(0.0), light = vec3(0.0);
  for (int i = 0; i < lobe_count(g.material); i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    float share = 1.0 - capture_mirror_share(g.object, lobe.roughness);
    if (share <= 0.0 || nv <= 0.0) {
      continue;
    }
    lobe_apply_texture(lobe, g);
    float alpha = max(lobe.roughness * lobe.roughness, MIN_ALPHA);
    for (int k = first; k < first + count; k++) {
      vec3 hl = ggx_sample_half(alpha, sample_point(k, total, pixel));
      vec3 h = t * hl.x + b * hl.y + g.n * hl.z;
      vec3 l = reflect(-g.v, h);
      float bracket = ggx_bracket(alpha, g.n, g.v, l);
      if (bracket <= 0.0) {
        continue;
      }
      vec3 f = lobe_fresnel(lobe, clamp(dot(g.v, h), 0.0, 1.0));
      glossy += share * lobe.weight * f * bracket * found_radiance(g.x, l);
    }
  }
  if (pass_params.diffuse != 0) {
    for (int k = first; k < first + count; k++) {
      vec2 xi = sample_point(k, total, pixel);
      float r = sqrt(xi.x), phi = 2.0 * PI * xi.y;
      vec3 l = t * (r * cos(phi)) + b * (r * sin(phi)) + g.n * sqrt(max(1.0 - xi.x, 0.0));
      light += found_radiance(g.x, l);   /* cosine samples: E / pi is their mean radiance */
    }
  }
  out_glossy = vec4(glossy / float(total), 0.0);
  out_diffuse = vec4(light / float(total), 0.0);
}
