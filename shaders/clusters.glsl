/* Glossy and diffuse light from one capture's clusters (twin: gi_addon/core/clusters.py, same
 * names): each cluster is a small area light, a disc at c = o + direction * distance. Seen from
 * the shaded point x it is a cap of the sky of its localized solid angle (or, not localized, of
 * its own solid angle in its own direction, the classic view), clipped at the horizon. The lobes
 * the mirror pass leaves to the clusters (all but the mirror share, objects.glsl) integrate their
 * GGX over each cap (caps.glsl); the diffuse lobe takes the caps' irradiance. Light that a
 * surface reflected first: Cycles' Glossy Indirect (colour included) and Diffuse Indirect (before
 * the diffuse colour). Clusters of sky alone (solid angle 0) give no light: the world pass gives
 * the sky.
 * A draw takes the clusters [pass_params.first, pass_params.last) and adds, per lobe the clusters
 * shade (in material order, out_lobe0..2), its weight x Fresnel x integral x radiance
 * (rgb) and its integral over the caps of the clusters and of the regions' sky (a), and for the
 * diffuse lobe (out_diffuse) the caps' irradiance x radiance (rgb) and their irradiance with the
 * sky's (a); cluster_resolve.glsl makes the light of the sums. (Batches, because Mesa's llvmpipe
 * stops a loop nest after about 65 000 iterations, without a word.)
 * pass_params.options = (solid-angle form: 0 point, 1 disc; localized; oriented; point
 * integration), pass_params.diffuse: whether the diffuse lobe takes the clusters' light. */

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  if (int(texelFetch(g_geometric, pixel, 0).w + 0.5) != pass_params.object + 1) {
    discard;
  }
  Sample g = gbuffer_fetch(pixel);
  bool disc = pass_params.options.x != 0, localized = pass_params.options.y != 0;
  bool oriented = pass_params.options.z != 0, point_integration = pass_params.options.w != 0;
  bool diffuse = pass_params.diffuse != 0 && any(greaterThan(material_base(g.material, g), vec3(0.0)));
  Lobe lobes[MAX_LOBES];
  float alphas[MAX_LOBES];
  int count = cluster_lobes(g, lobes, alphas);
  if (count == 0 && !diffuse) {
    discard;
  }
  LobeSamples samples[MAX_LOBES];
  for (int i = 0; i < count; i++) {
    samples[i] = lobe_samples(alphas[i], g.n, g.v);
  }
  vec3 origin = pass_params.origin.xyz;
  vec4 sums[MAX_LOBES];
  for (int i = 0; i < MAX_LOBES; i++) { sums[i] = vec4(0.0); }
  vec4 light = vec4(0.0);
  for (int k = pass_params.first; k < pass_params.last; k++) {
    /* The region's sky, infinitely far: it holds part of the lobes and the hemisphere. */
    vec4 sky = texelFetch(cluster_sky, ivec2(k, 0), 0);
    if (sky.w > 0.0) {
      float cos_sky = clamp(1.0 - min(sky.w, 2.0 * PI) / (2.0 * PI), 0.0, 1.0);
      float s2_sky = 1.0 - cos_sky * cos_sky;
      if (diffuse) {
        light.a += cap_irradiance(dot(g.n, sky.xyz), s2_sky);
      }
      for (int i = 0; i < count; i++) {
        vec3 rep;
        sums[i].a += ggx_cap_integral(alphas[i], g.n, g.v, sky.xyz, s2_sky, point_integration, samples[i], rep);
      }
    }
    vec4 d = texelFetch(cluster_direction, ivec2(k, 0), 0);
    if (d.w <= 0.0) {
      continue;
    }
    vec4 rad = texelFetch(cluster_radiance, ivec2(k, 0), 0);
    vec3 l;
    float omega;
    if (localized) {
      vec3 to_c = origin + d.xyz * rad.w - g.x;
      float dist = length(to_c);
      l = to_c / max(dist, 1e-30);
      float area = oriented ? -dot(l, texelFetch(cluster_area, ivec2(k, 0), 0).xyz) : d.w * rad.w * rad.w;
      omega = localized_solid_angle(area, dist, disc);
    }
    else {
      l = d.xyz;
      omega = min(d.w, 2.0 * PI);
    }
    float cos_sigma = clamp(1.0 - omega / (2.0 * PI), 0.0, 1.0);
    float s2 = 1.0 - cos_sigma * cos_sigma;
    if (s2 <= 0.0) {
      continue;
    }
    if (diffuse) {
      float e = cap_irradiance(dot(g.n, l), s2);
      light += e * vec4(rad.rgb, 1.0);
    }
    for (int i = 0; i < count; i++) {
      vec3 rep;
      float value = ggx_cap_integral(alphas[i], g.n, g.v, l, s2, point_integration, samples[i], rep);
      if (value > 0.0) {
        vec3 h = normalize(g.v + rep);
        vec3 f = lobes[i].weight * lobe_fresnel(lobes[i], clamp(dot(g.v, h), 0.0, 1.0));
        sums[i] += value * vec4(f * rad.rgb, 1.0);
      }
    }
  }
  out_lobe0 = sums[0];
  out_lobe1 = sums[1];
  out_lobe2 = sums[2];
  out_diffuse = light;
}
