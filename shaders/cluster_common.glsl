/* What the cluster passes share (clusters.glsl, cluster_resolve.glsl; twin: core/clusters.py):
 * the localized solid angle and the lobes the clusters shade. Needs materials (brdf.glsl) and
 * objects.glsl. */

/* Localized solid angle of a cluster showing a projected area seen from distance r*. */
float localized_solid_angle(float area, float distance_from_x, bool disc)
{
  float a = max(area, 0.0);
  float r2 = max(distance_from_x * distance_from_x, 1e-30);
  if (!disc) {
    return min(a / r2, 2.0 * PI);
  }
  return 2.0 * PI * (1.0 - inversesqrt(1.0 + a / (PI * r2)));
}

/* The lobes the clusters shade at a sample, their share folded into their weight (the same
 * order in cluster_resolve.glsl). */
int cluster_lobes(Sample g, out Lobe lobes[MAX_LOBES], out float alphas[MAX_LOBES])
{
  int count = 0;
  for (int i = 0; i < lobe_count(g.material); i++) {
    Lobe lobe = lobe_fetch(g.material, i, max(dot(g.n, g.v), 0.0));
    float share = 1.0 - capture_mirror_share(g.object, lobe.roughness);
    if (share > 0.0 && count < MAX_LOBES) {
      lobe_apply_texture(lobe, g);
      lobe.weight *= share;
      lobes[count] = lobe;
      alphas[count] = max(lobe.roughness * lobe.roughness, MIN_ALPHA);
      count++;
    }
  }
  return count;
}

