/* The roughness up to which an object's lobes reflect its distance cube map (mirror.glsl), or -1
 * where the object has none: one texel per object in object_table (gpu/resources.py). */
float capture_roughness(int object)
{
  vec4 o = texelFetch(object_table, table_texel(object), 0);
  return o.x > 0.5 ? o.y : -1.0;
}
