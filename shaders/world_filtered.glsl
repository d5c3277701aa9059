/* The world convolved for surfaces (twin: gi_addon/core/world.py): its irradiance as 9
 * spherical-harmonic coefficients already convolved with the clamped cosine (Ramamoorthi &
 * Hanrahan 2001), and ROUGH_LEVELS prefiltered maps for glossy lobes, stacked vertically in
 * world_rough. Needs environment.glsl. */

vec3 world_irradiance(vec3 n)
{
  vec3 m = world_direction_to_map(n);
  float basis[9] = float[9](0.282095, 0.488603 * m.y, 0.488603 * m.z, 0.488603 * m.x,
                            1.092548 * m.x * m.y, 1.092548 * m.y * m.z,
                            0.315392 * (3.0 * m.z * m.z - 1.0), 1.092548 * m.x * m.z,
                            0.546274 * (m.x * m.x - m.y * m.y));
  vec3 e = vec3(0.0);
  for (int i = 0; i < 9; i++) {
    e += texelFetch(world_sh, ivec2(i, 0), 0).rgb * basis[i];
  }
  return max(e, vec3(0.0));
}

vec3 world_rough_level(vec2 uv, int level)
{
  /* Level l (1..ROUGH_LEVELS) occupies rows [(l-1)/L, l/L) of world_rough; stay half a texel
   * inside it so bilinear filtering never mixes two levels. */
  vec2 size = vec2(textureSize(world_rough, 0));
  float band = 1.0 / float(ROUGH_LEVELS);
  float half_texel = 0.5 / size.y;
  float v = clamp(uv.y * band, half_texel, band - half_texel) + float(level - 1) * band;
  /* Past the wrapped column on either side (gpu/resources.py), as world_map_uv does. */
  float inner = size.x - 2.0;
  return texture(world_rough, vec2((fract(uv.x) * inner + 1.0) / (inner + 2.0), v)).rgb;
}

/* The world seen by a lobe of `roughness` around r: the map itself at 0, the prefiltered levels
 * linearly interpolated above (twin: core/world.py world_radiance_rough). */
vec3 world_radiance_rough(vec3 r, float roughness)
{
  if (world_params.color.w < 0.5) {
    return world_params.color.rgb;
  }
  float level = clamp(roughness, 0.0, 1.0) * float(ROUGH_LEVELS);
  vec2 uv = equirect_uv(world_direction_to_map(r));
  int lo = int(floor(level));
  float f = level - float(lo);
  vec3 a = lo == 0 ? world_radiance(r) : world_rough_level(uv, lo) * world_params.color.rgb;
  vec3 b = world_rough_level(uv, min(lo + 1, ROUGH_LEVELS)) * world_params.color.rgb;
  return mix(a, b, f);
}
