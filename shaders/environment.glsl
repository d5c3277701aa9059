/* The world's radiance by direction (twin: gi_addon/core/world.py world_radiance): a uniform
 * colour (world_params.color.w = 0), or an equirectangular map times the strength, rotated by
 * the world's mapping (world_params.rotation = world_from_texture). world_map carries one wrapped
 * column on either side (gpu/resources.py), so bilinear filtering crosses the u seam. */

vec3 world_direction_to_map(vec3 d)
{
  return transpose(mat3(world_params.rotation)) * d;
}

vec2 world_map_uv(vec3 d)
{
  vec2 uv = equirect_uv(world_direction_to_map(d));
  float inner = float(textureSize(world_map, 0).x - 2);
  return vec2((fract(uv.x) * inner + 1.0) / (inner + 2.0), uv.y);
}

vec3 world_radiance(vec3 d)
{
  if (world_params.color.w < 0.5) {
    return world_params.color.rgb;
  }
  return texture(world_map, world_map_uv(d)).rgb * world_params.color.rgb;
}
