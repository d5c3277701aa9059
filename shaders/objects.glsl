/* Which objects have a distance cube map, the first of each object's OBJECT_TEXELS texels in
 * object_table (gpu/resources.py set_object_captures): x = CAPTURE_NONE, CAPTURE_READY or CAPTURE_PENDING (it
 * will get one, but a first capture round is being made: the world pass gives the lobes that
 * will reflect it the world instead, into the mirror pass's buffers, which the next round
 * replaces); y = the mirror roughness, z = the roughness where the clusters take over wholly
 * (twin: core/reflections.py mirror_share). */
int capture_state(int object)
{
  return int(texelFetch(object_table, table_texel(object * OBJECT_TEXELS), 0).x + 0.5);
}

/* The share of a lobe of `roughness` that the mirror pass gives: 1 up to `limit`, 0 from `end`,
 * smoothly between (a step where end <= limit). */
float mirror_share(float roughness, float limit, float end)
{
  if (roughness <= limit) {
    return 1.0;
  }
  if (roughness >= end) {
    return 0.0;
  }
  float t = (roughness - limit) / (end - limit);
  return 1.0 - t * t * (3.0 - 2.0 * t);
}

/* That share for a lobe of an object, 0 for an object without a capture. */
float capture_mirror_share(int object, float roughness)
{
  vec4 o = texelFetch(object_table, table_texel(object * OBJECT_TEXELS), 0);
  return o.x > 0.5 ? mirror_share(roughness, o.y, o.z) : 0.0;
}
