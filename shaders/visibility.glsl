/* The visible fraction of one light from all its shadow samples, in one pass: out.xy = (Σ w·v, Σ w)
 * with w a sample's unoccluded weight and v its shadow-map test, so the light's visible fraction
 * is their ratio (core/lights.py; twin of shadow_compare: core/lights.py shadow_compare). For
 * the world (pass_params.glossy), out.zw holds the same sums weighted by the first lobe's
 * reflection lobe instead of the cosine, so a glossy reflection of the floor is not lit by the
 * sky above it: exp(κ (r·d − 1)), κ = 1 / (2α²) as the prefiltered world maps use
 * (core/world.py), at most WORLD_LOBE_DENSITY × count so some directions always fall inside.
 * shadow_maps holds one map per layer (a point sample's cube map: six, in OpenGL's face order),
 * shadow_table one row per map (gpu/shadows.py): its point, the direction its light travels
 * and its weight, and for a direction the rows x, y of its orthographic frame, that frame's
 * half size, whether it is the direction's last (scene-wide) cascade, the tangent of the cone
 * the direction stands for (a wide sun's share of its cap; 0: none) and the depth no blocker is
 * nearer than: a cone's test is a soft shadow (shadow_compare_cone). */

void main()
{
  Sample g = gbuffer_fetch(ivec2(gl_FragCoord.xy));
  if (!g.covered) {
    discard;
  }
  vec3 x = g.x, n = g.n, ng = g.ng;
  int size = pass_params.resolution;
  float texel = 2.0 / float(size);
  vec2 acc = vec2(0.0), lobe_acc = vec2(0.0);
  vec3 r = reflect(-g.v, n);
  float kappa = 0.0;
  if (pass_params.glossy != 0 && lobe_count(g.material) > 0) {
    float alpha = max(lobe_fetch(g.material, 0, 1.0).roughness * lobe_fetch(g.material, 0, 1.0).roughness,
                      MIN_ALPHA);
    kappa = min(1.0 / (2.0 * alpha * alpha), WORLD_LOBE_DENSITY * float(pass_params.count));
  }
  if (pass_params.directional == 0) {
    /* Point samples on a light: cube atlases of distances. */
    Emitter e = emitter_fetch(light_table, pass_params.emitter);
    /* The spot cone is one factor for all samples: it does not change their ratio. */
    float spot = spot_attenuation(e, normalize(x - e.position));
    for (int s = 0; s < pass_params.count; s++) {
      vec3 point = texelFetch(shadow_table, ivec2(0, s), 0).xyz;
      vec3 to_light = point - x;
      float dist = length(to_light);
      vec3 w = to_light / max(dist, 1e-30);
      float weight = max(dot(n, w), 0.0) / max(dist * dist, 1e-30);
      if (e.kind == KIND_POLYGON) {
        float facing = dot(-w, e.direction);
        weight *= e.two_sided ? abs(facing) : max(facing, 0.0);
      }
      weight *= spot;
      if (weight <= 0.0) {
        continue;  /* a sample behind the receiver or the light adds nothing: skip its test */
      }
      vec3 offset_normal = dot(ng, w) >= 0.0 ? ng : -ng;
      vec3 d = x + offset_normal * (1.5 * texel * dist) - point;
      vec2 uv;
      int face = cube_face_uv(d, uv);
      float receiver = length(d);
      acc += weight * vec2(shadow_compare(uv, 6 * s + face, size, receiver, texel * receiver), 1.0);
    }
  }
  else {
    /* Directions: orthographic maps, each direction's cascades finest first (row 4.y = 1 marks
     * its last); travel = the direction the light moves along. A receiver is tested in the
     * finest of its direction's frames that holds it, off the frame's edges; outside them all
     * (the camera sees no such receiver) it is lit. */
    bool tested = false;
    float rotation = pixel_rotation(gl_FragCoord.xy);
    for (int s = 0; s < pass_params.count; s++) {
      vec4 frame = texelFetch(shadow_table, ivec2(4, s), 0);
      bool last = frame.y > 0.5;   /* the direction's coarsest frame */
      if (tested) {
        tested = !last;   /* skip this direction's coarser frames */
        continue;
      }
      vec3 centre = texelFetch(shadow_table, ivec2(0, s), 0).xyz;
      vec4 travel = texelFetch(shadow_table, ivec2(1, s), 0);
      vec4 row_x = texelFetch(shadow_table, ivec2(2, s), 0);
      vec4 row_y = texelFetch(shadow_table, ivec2(3, s), 0);
      float radius = frame.x;
      vec3 from_light = -travel.xyz;
      float ortho_texel = texel * radius;
      vec3 offset_normal = dot(ng, from_light) >= 0.0 ? ng : -ng;
      vec4 xo = vec4(x + offset_normal * (1.5 * ortho_texel), 1.0);
      vec2 uv = vec2(dot(row_x, xo), dot(row_y, xo)) * 0.5 + 0.5;
      float margin = CASCADE_MARGIN / float(size);
      bool inside = all(greaterThan(uv, vec2(margin))) && all(lessThan(uv, vec2(1.0 - margin)));
      if (!inside && !last) {
        continue;   /* a finer frame that does not hold this receiver: try the next */
      }
      float weight = max(dot(n, from_light), 0.0) * travel.w;
      float lobe_weight = pass_params.glossy != 0 ? exp(kappa * (dot(r, from_light) - 1.0)) * travel.w : 0.0;
      float receiver = dot(xo.xyz - centre, travel.xyz);
      float vis = (weight <= 0.0 && lobe_weight <= 0.0) ? 0.0 :   /* adds nothing: skip its test */
                  (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) ? 1.0 :
                  frame.z > 0.0 ? shadow_compare_cone(uv, s, size, receiver, ortho_texel, ortho_texel,
                                                      frame.z, frame.w, rotation,
                                                      receiver_slope(ng, normalize(row_x.xyz), normalize(row_y.xyz),
                                                                     travel.xyz, ortho_texel)) :
                  shadow_compare(uv, s, size, receiver, ortho_texel);
      acc += weight * vec2(vis, 1.0);
      lobe_acc += lobe_weight * vec2(vis, 1.0);
      tested = !last;
    }
  }
  out_visible = vec4(acc, lobe_acc);
}
