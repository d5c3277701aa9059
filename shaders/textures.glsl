/* Image textures of materials and the world (twin: gi_addon/core/world.py).
 * Up to MAX_IMAGES images are bound as image0..image7; the world has a uniform colour or an
 * equirectangular map, its irradiance as 9 spherical-harmonic coefficients already convolved
 * with the clamped cosine (Ramamoorthi & Hanrahan 2001), and ROUGH_LEVELS prefiltered maps for
 * glossy reflections, stacked vertically in world_rough. */
#define ROUGH_LEVELS 4

vec3 image_rgb(int index, vec2 uv)
{
  vec2 st = fract(uv);
  if (index < 0) { return vec3(1.0); }
  if (index == 0) { return texture(image0, st).rgb; }
  if (index == 1) { return texture(image1, st).rgb; }
  if (index == 2) { return texture(image2, st).rgb; }
  if (index == 3) { return texture(image3, st).rgb; }
  if (index == 4) { return texture(image4, st).rgb; }
  if (index == 5) { return texture(image5, st).rgb; }
  if (index == 6) { return texture(image6, st).rgb; }
  return texture(image7, st).rgb;
}

void lobe_apply_texture(inout Lobe lobe, vec2 uv)
{
  if (lobe.texture >= 0) {
    vec3 c = image_rgb(lobe.texture, uv);
    if (lobe.mode == FRESNEL_F82) { lobe.param_a *= c; }
    else { lobe.weight *= c; }
  }
}

vec3 world_direction_to_map(vec3 d)
{
  return transpose(mat3(world_rotation)) * d;
}

vec3 world_radiance(vec3 d)
{
  if (world_color.w < 0.5) {
    return world_color.rgb;
  }
  return texture(world_map, equirect_uv(world_direction_to_map(d))).rgb * world_color.rgb;
}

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
  return texture(world_rough, vec2(uv.x, v)).rgb;
}

vec3 world_radiance_rough(vec3 r, float roughness)
{
  if (world_color.w < 0.5) {
    return world_color.rgb;
  }
  float level = clamp(roughness, 0.0, 1.0) * float(ROUGH_LEVELS);
  vec2 uv = equirect_uv(world_direction_to_map(r));
  int lo = int(floor(level));
  float f = level - float(lo);
  vec3 a = lo == 0 ? world_radiance(r) : world_rough_level(uv, lo) * world_color.rgb;
  vec3 b = world_rough_level(uv, min(lo + 1, ROUGH_LEVELS)) * world_color.rgb;
  return mix(a, b, f);
}

/* One G-buffer sample (gbuffer.glsl, or CPU-made hits): position, normals facing the viewer,
 * direction to the viewer, material, object and UV. covered is false where the world shows. */
struct Sample {
  bool covered;
  vec3 x, n, ng, v;
  int material, object;
  vec2 uv;
};

Sample gbuffer_fetch(ivec2 pixel)
{
  Sample s;
  vec4 gn = texelFetch(g_normal, pixel, 0);
  vec4 gg = texelFetch(g_geometric, pixel, 0);
  vec4 guv = texelFetch(g_uv, pixel, 0);
  s.covered = gn.w > 0.5;
  s.x = texelFetch(g_position, pixel, 0).xyz;
  s.n = gn.xyz;
  s.ng = gg.xyz;
  s.v = oct_decode(guv.zw);
  s.material = int(gn.w - 0.5);
  s.object = int(gg.w - 0.5);
  s.uv = guv.xy;
  return s;
}

int lobe_count(int material)
{
  return int(texelFetch(material_table, ivec2(1, material), 0).w + 0.5);
}

/* The roughness up to which an object's lobes reflect its distance cube map (mirror.glsl), or
 * -1 where the object has no capture: one texel per object in object_table. */
float capture_roughness(int object)
{
  vec4 o = texelFetch(object_table, ivec2(0, object), 0);
  return o.x > 0.5 ? o.y : -1.0;
}
