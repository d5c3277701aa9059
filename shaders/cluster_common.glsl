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
  /* 1 - 1/s as x / (s (1 + s)), s = sqrt(1 + x): 1 - inversesqrt(1 + x) is 0 below x ~ 1e-7 in
   * float32; x capped at 1e12 (the hemisphere to 1e-6; never inf / inf). */
  float x = min(a / (PI * r2), 1e12);
  float s = sqrt(1.0 + x);
  return 2.0 * PI * x / (s * (1.0 + s));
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

