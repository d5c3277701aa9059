/* The clusters' light from what clusters.glsl summed over all of one capture's clusters
 * (shaded_cluster_lobe0..2, shaded_cluster_diffuse; twin: core/clusters.py
 * glossy_light and diffuse_light): each lobe's sum of weight x Fresnel x integral x radiance,
 * and, normalized (pass_params.normalized), times its directional albedo (caps.glsl ggx_albedo)
 * over its integral across the caps of the clusters and the sky, so caps that overlap or leave
 * gaps neither add nor lose light; the diffuse light likewise over the caps' irradiance (the
 * hemisphere's is pi), or, not normalized, that irradiance / pi. Into Glossy Indirect
 * (out_glossy) and the diffuse light (out_diffuse). Needs clusters.glsl (cluster_lobes). */
void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  if (int(texelFetch(g_geometric, pixel, 0).w + 0.5) != pass_params.object + 1) {
    discard;
  }
  Sample g = gbuffer_fetch(pixel);
  Lobe lobes[MAX_LOBES];
  float alphas[MAX_LOBES];
  int count = cluster_lobes(g, lobes, alphas);
  bool normalized = pass_params.normalized != 0;
  vec4 sums[MAX_LOBES];
  sums[0] = texelFetch(shaded_cluster_lobe0, pixel, 0);
  sums[1] = texelFetch(shaded_cluster_lobe1, pixel, 0);
  sums[2] = texelFetch(shaded_cluster_lobe2, pixel, 0);
  float nv = clamp(dot(g.n, g.v), 0.0, 1.0);
  vec3 glossy = vec3(0.0);
  for (int i = 0; i < count; i++) {
    if (!normalized) {
      glossy += sums[i].rgb;
    }
    else if (sums[i].a > 0.0) {
      glossy += sums[i].rgb * (ggx_albedo(alphas[i], nv) / sums[i].a);
    }
  }
  vec4 light = texelFetch(shaded_cluster_diffuse, pixel, 0);
  vec3 diffuse = normalized ? (light.a > 0.0 ? light.rgb / light.a : vec3(0.0)) : light.rgb * INV_PI;
  out_glossy = vec4(glossy, 0.0);
  out_diffuse = vec4(diffuse, 0.0);
}
