/* Reading a capture filtered for rough lobes (twin: gi_addon/core/capture_levels.py, same names).
 * Two stacks of cube atlases, level k in rows [offset, offset + size) and columns [0, 6 size):
 * the box pyramid (capture_boxes: face sizes S, S/2, ... 1) and the GGX levels (capture_levels:
 * level 0 the capture itself, level j the capture seen by a lobe of roughness
 * r_m + (1 - r_m) j / CAPTURE_LEVELS, face size max(S >> j, min(S, MIN_LEVEL_SIZE))). Texels hold
 * the surface radiance (the sky counts 0) and the surface fraction. */

int box_size(int size, int k) { return max(size >> k, 1); }

int box_offset(int size, int k)
{
  int y = 0;
  for (int i = 0; i < k; i++) { y += box_size(size, i); }
  return y;
}

int level_size(int size, int j) { return max(size >> j, min(size, MIN_LEVEL_SIZE)); }

int level_offset(int size, int j)
{
  int y = 0;
  for (int i = 0; i < j; i++) { y += level_size(size, i); }
  return y;
}

/* The fractional level a lobe of `roughness` reads: 0 up to the mirror roughness. */
float capture_level_of(float roughness, float mirror_roughness)
{
  float span = max(1.0 - mirror_roughness, 1e-6);
  return clamp((roughness - mirror_roughness) / span * float(CAPTURE_LEVELS), 0.0, float(CAPTURE_LEVELS));
}

/* What a lobe of `roughness` sees towards d (from o), linear between the levels about its own. */
vec4 capture_level_lookup(sampler2D levels, int size, vec3 d, float roughness, float mirror_roughness)
{
  float level = capture_level_of(roughness, mirror_roughness);
  int lo = int(floor(level));
  int hi = min(lo + 1, CAPTURE_LEVELS);
  float f = level - float(lo);
  vec4 a = atlas_bilinear(levels, level_offset(size, lo), level_size(size, lo), d);
  if (f <= 0.0) {
    return a;
  }
  return mix(a, atlas_bilinear(levels, level_offset(size, hi), level_size(size, hi), d), f);
}
