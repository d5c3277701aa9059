/* G-buffer of one view: world position and view depth, shading and geometric normals turned
 * to face the viewer (Blender shades both sides), material and object indices, UV and the
 * direction towards the viewer (octahedral). A capture leaves out its own object; a glass's
 * self map (gpu/captures.py self_map) draws it alone.
 * MOTION_BLUR: each corner is rasterized where it is at the view's time within the shutter,
 * moved by shutter.x of its way to one of the two other motion steps and shutter.y of its way
 * to the other (twin: core/blur.py corners_at), and shaded where it is at the frame, its
 * normals turned as much (normals_at).
 * MATERIAL_NORMALS: a material with a Bump or Normal Map node program turns the shading normal
 * by it here, so every pass shades with it; one with an opacity program (Alpha, Transparent
 * BSDF) keeps a sample where its opacity is above the sample's hash (patterns.glsl
 * alpha_hash), so the supersamples see through it in proportion. */
#ifdef VERTEX
void main()
{
  world_position = position;
  shading_normal = normal;
  geometric_normal = face_normal;
  texcoord = uv;
  ids = index;
#ifdef MATERIAL_TANGENTS
  corner_tangent = tangent;
#endif
#ifdef MOTION_BLUR
  gl_Position = clip_from_world * vec4(position + shutter.x * shift_a + shutter.y * shift_b, 1.0);
  shading_normal = normal + shutter.x * turn_a + shutter.y * turn_b;
  geometric_normal = face_normal + shutter.x * face_turn_a + shutter.y * face_turn_b;
#else
  gl_Position = clip_from_world * vec4(position, 1.0);
#endif
}
#else
void main()
{
  if (abs(ids.y - exclude_object) < 0.5 || (only_object > -0.5 && abs(ids.y - only_object) > 0.5)) {
    discard;
  }
  vec3 to_eye = eye.w > 0.5 ? -eye_forward.xyz : normalize(eye.xyz - world_position);
  vec3 ng = normalize(geometric_normal);
  float facing = dot(ng, to_eye) < 0.0 ? -1.0 : 1.0;
  vec3 ns = normalize(shading_normal) * facing;
  ng *= facing;
#ifdef MATERIAL_NORMALS
  /* The material's Bump or Normal Map (a node program, patterns.glsl), with the differentials
   * Bump reads its neighbouring heights by (taken before any branch). */
  vec3 dpdx = dFdx(world_position), dpdy = dFdy(world_position);
  vec2 duvdx = dFdx(texcoord), duvdy = dFdy(texcoord);
  int material = int(ids.x + 0.5);
  vec4 programs = texelFetch(material_table, ivec2(HOLDOUT_TEXEL, material), 0);
  int normal_program = int(floor(programs.z + 0.5));
  int opacity_program = int(floor(programs.w + 0.5));
  Sample g;
  g.covered = true;
  g.x = world_position; g.n = ns; g.ng = ng; g.v = to_eye;
  g.material = material; g.object = int(ids.y + 0.5); g.uv = texcoord;
  g.dpdx = dpdx; g.dpdy = dpdy; g.duvdx = duvdx; g.duvdy = duvdy;
  g.backfacing = facing < 0.0;
#ifdef MATERIAL_TANGENTS
  g.tangent = corner_tangent;
#else
  g.tangent = vec4(0.0);
#endif
  if (opacity_program >= 0 && pattern_rgb(opacity_program, g).x <= alpha_hash(gl_FragCoord.xy, 0u)) {
    discard;
  }
  if (normal_program >= 0) {
    vec3 n = node_safe_normalize(pattern_rgb(normal_program, g));
    ns = n == vec3(0.0) ? ns : n;
  }
#endif
  /* Cycles' Depth: distance along the camera axis, for perspective and orthographic alike. */
  float view_depth = dot(world_position - eye.xyz, eye_forward.xyz);
  out_position = vec4(world_position, view_depth);
  out_normal = vec4(ns, ids.x + 1.0);
  out_geometric = vec4(ng, ids.y + 1.0);
  out_uv = vec4(texcoord, oct_encode(to_eye));
}
#endif
