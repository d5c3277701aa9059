/* Which objects have a distance cube map (mirror.glsl), one texel per object in object_table
 * (gpu/resources.py set_object_captures): x = CAPTURE_NONE, CAPTURE_READY (the mirror pass
 * reflects its map for lobes up to roughness y) or CAPTURE_PENDING (it will get one, but a
 * first capture round is being made: the world pass gives those lobes the world instead, into
 * the mirror pass's buffers, which the next round replaces). */
int capture_state(int object)
{
  return int(texelFetch(object_table, table_texel(object), 0).x + 0.5);
}

/* The roughness up to which an object's lobes reflect its cube map, -1 without one. */
float capture_roughness(int object)
{
  vec4 o = texelFetch(object_table, table_texel(object), 0);
  return o.x > 0.5 ? o.y : -1.0;
}
