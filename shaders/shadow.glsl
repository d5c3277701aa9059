/* Shadow maps: distance from a sample point on a light (cube atlas), or depth along the
 * direction light travels (orthographic map for the sun and world directions). */
#ifdef VERTEX
void main()
{
  world_position = position;
  gl_Position = clip_from_world * vec4(position, 1.0);
}
#else
void main()
{
  if (origin.w < 0.5) {
    out_depth = vec4(length(world_position - origin.xyz), 0.0, 0.0, 0.0);
  }
  else {
    out_depth = vec4(dot(world_position - origin.xyz, travel.xyz), 0.0, 0.0, 0.0);
  }
}
#endif
