/* Adaptive shading, step 1: each pixel's kind from its ss × ss samples (twin:
 * gi_addon/core/shading_rate.py classify). One fragment a pixel of the view's pixel grid;
 * pass_params.grid = (ss, ox, oy, 0): pixel (i, j) holds the view's samples
 * [i·ss − ox, (i+1)·ss − ox) × [j·ss − oy, …); pass_params.size = the view's samples (w, h).
 * RATE_EMPTY: no sample sees a surface; RATE_COHERENT: every sample sees the representative's
 * (ss/2, ss/2) object and material, with normals within RATE_NORMAL_COS, on its plane within
 * RATE_PLANE_TOL, with its glossy and transmission colours within RATE_COLOR_TOL and its
 * mirrored view direction within RATE_LOBE_SPREAD · α of the representative's (α the material's
 * sharpest lobe's, sharpest_alpha);
 * RATE_EDGE: the rest, and pixels the view cuts. Written: (kind, the object all samples that
 * see a surface see or -1 for several or none, 0, 1) (twin: pixel_objects). */
/* The sharpest GGX α of a material's lobes of some weight and its refraction (RATE_NO_LOBE
 * without any; twin: sharpest_alpha). */
float sharpest_alpha(int material)
{
  float alpha = RATE_NO_LOBE;
  int count = int(texelFetch(material_table, ivec2(1, material), 0).w + 0.5);
  for (int l = 0; l < count; l++) {
    vec4 a = texelFetch(material_table, ivec2(LOBE_OFFSET + LOBE_STRIDE * l, material), 0);
    if (max(max(a.r, a.g), a.b) > 0.0) {
      alpha = min(alpha, a.w * a.w);
    }
  }
  vec4 r = texelFetch(material_table, ivec2(REFRACTION_TEXEL + 1, material), 0);
  if (texelFetch(material_table, ivec2(REFRACTION_TEXEL + 3, material), 0).w > 0.5) {
    alpha = min(alpha, r.w * r.w);
  }
  return alpha;
}

vec3 mirrored(vec3 n, vec2 view)
{
  vec3 v = oct_decode(view);
  return 2.0 * dot(n, v) * n - v;
}

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  int ss = pass_params.grid.x;
  ivec2 base = pixel * ss - pass_params.grid.yz;
  ivec2 size = pass_params.size.xy;
  ivec2 rep = base + ivec2(ss / 2);
  bool whole = all(greaterThanEqual(base, ivec2(0))) && all(lessThanEqual(base + ivec2(ss), size));
  bool rep_inside = all(greaterThanEqual(rep, ivec2(0))) && all(lessThan(rep, size));
  vec4 rn = vec4(0.0), rg = vec4(0.0), rx = vec4(0.0);
  vec3 rc = vec3(0.0), rt = vec3(0.0), rr = vec3(0.0);
  float limit = -2.0;
  if (rep_inside) {
    rn = texelFetch(g_normal, rep, 0);
    rg = texelFetch(g_geometric, rep, 0);
  }
  if (whole) {
    rx = texelFetch(g_position, rep, 0);
    rc = texelFetch(shaded_glossy_color, rep, 0).rgb;
    rt = texelFetch(shaded_transmission_color, rep, 0).rgb;
    rr = mirrored(rn.xyz, texelFetch(g_uv, rep, 0).zw);
    if (rn.w > 0.5) {
      float alpha = sharpest_alpha(int(rn.w - 0.5));
      limit = alpha >= RATE_NO_LOBE ? -2.0 : cos(min(RATE_LOBE_SPREAD * alpha, 3.0));
    }
  }
  float scale = RATE_COLOR_TOL * (max(max(max(rc.r, rc.g), max(rc.b, rt.r)), max(rt.g, rt.b)) + 0.01);
  bool any_covered = false, all_covered = true, same = true, one_object = true;
  float object = -1.0;
  for (int sy = 0; sy < ss; sy++) {
    for (int sx = 0; sx < ss; sx++) {
      ivec2 p = base + ivec2(sx, sy);
      if (any(lessThan(p, ivec2(0))) || any(greaterThanEqual(p, size))) {
        continue;
      }
      vec4 n = texelFetch(g_normal, p, 0);
      bool covered = n.w > 0.5;
      any_covered = any_covered || covered;
      all_covered = all_covered && covered;
      if (!covered) {
        continue;
      }
      vec4 ng = texelFetch(g_geometric, p, 0);
      float id = floor(ng.w - 0.5);
      one_object = one_object && (object < 0.0 || id == object);
      object = id;
      if (!whole) {
        continue;
      }
      vec3 d = texelFetch(g_position, p, 0).xyz - rx.xyz;
      vec3 c = texelFetch(shaded_glossy_color, p, 0).rgb;
      vec3 t = texelFetch(shaded_transmission_color, p, 0).rgb;
      vec3 dc = max(abs(c - rc), abs(t - rt));
      same = same && n.w == rn.w && ng.w == rg.w && dot(n.xyz, rn.xyz) >= RATE_NORMAL_COS &&
             dot(ng.xyz, rg.xyz) >= RATE_NORMAL_COS && abs(dot(d, rg.xyz)) <= RATE_PLANE_TOL * length(d) &&
             max(max(dc.r, dc.g), dc.b) <= scale &&
             dot(mirrored(n.xyz, texelFetch(g_uv, p, 0).zw), rr) >= limit;
    }
  }
  int kind = !any_covered ? RATE_EMPTY : (whole && all_covered && same ? RATE_COHERENT : RATE_EDGE);
  out_kind = vec4(float(kind), one_object ? object : -1.0, 0.0, 1.0);
}
