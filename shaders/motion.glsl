/* The Vector pass of one view's samples (Cycles' motion vectors without motion blur; twin:
 * gi_addon/core/motion.py surface_vectors). Each corner comes with where it was in the frame
 * before and will be in the frame after; a sample's point then is its triangle's corners then,
 * at the same (perspective-correct) barycentric coordinates. pass_params.raster_*: world to
 * raster (pixels, y up) of the camera in each frame. out_weight marks the samples that have a
 * vector: the film divides by it, as Cycles divides by its motion weight, so a pixel's vector
 * is the mean over the samples that see a surface (Cycles 5.0 writes none for the world). */
#ifdef VERTEX
void main()
{
  world_position = position;
  pre_position = pre;
  post_position = post;
  gl_Position = clip_from_world * vec4(position, 1.0);
}
#else
vec2 to_raster(mat4 m, vec3 p)
{
  vec4 h = m * vec4(p, 1.0);
  return h.xy / h.w;
}

void main()
{
  vec2 now = to_raster(pass_params.raster_now, world_position);
  out_motion = vec4(to_raster(pass_params.raster_pre, pre_position) - now,
                    now - to_raster(pass_params.raster_post, post_position));
  out_weight = vec4(1.0);
}
#endif
