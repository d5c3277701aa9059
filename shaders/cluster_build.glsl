/* One cluster of a distance cube map per fragment (twin: gi_addon/core/clusters.py
 * clusters_of_regions): the surface texels of its region (cluster_regions, one texel a cluster:
 * first atlas column, first row, width, height) summed into
 *   out_direction = (the solid-angle-weighted mean direction, normalised; the solid angle),
 *   out_radiance = (the solid-angle-weighted mean radiance; the root-mean-square distance),
 *   out_area = (the vector area of the surface shown, scaled so that seen from o it is
 *               solid angle x distance^2 again; 0),
 *   out_sky = (the mean direction of the region's sky texels, normalised; their solid angle).
 * cube_map: radiance, distance from o (SKY_DISTANCE for the sky); capture_ids.zw: the surface's
 * normal facing o, octahedral. A region of sky alone has solid angle 0. */
void main()
{
  int k = int(gl_FragCoord.x);
  int size = pass_params.face_size;
  ivec4 region = ivec4(texelFetch(cluster_regions, ivec2(k, 0), 0) + 0.5);
  float total = 0.0, r2 = 0.0;
  vec3 dir = vec3(0.0), radiance = vec3(0.0), area = vec3(0.0), sky_dir = vec3(0.0);
  float sky = 0.0;
  for (int y = region.y; y < region.y + region.w; y++) {
    for (int x = region.x; x < region.x + region.z; x++) {
      vec4 texel = texelFetch(cube_map, ivec2(x, y), 0);
      int face = x / size;
      ivec2 t = ivec2(x - face * size, y);
      vec3 d = cube_face_direction(face, (vec2(t) + 0.5) / float(size));
      float w = cube_texel_solid_angle(t, size);
      if (texel.a >= SKY_TEST) {
        sky += w;
        sky_dir += w * d;
        continue;
      }
      vec3 n = oct_decode(texelFetch(capture_ids, ivec2(x, y), 0).zw);
      float cos_n = dot(n, d);
      float dist2 = texel.a * texel.a;
      total += w;
      dir += w * d;
      r2 += w * dist2;
      radiance += w * texel.rgb;
      area += (cos_n <= 0.0 ? n : -n) * (w * dist2 / max(abs(cos_n), MIN_COS));
    }
  }
  out_sky = sky > 0.0 ? vec4(normalize(sky_dir), sky) : vec4(0.0);
  if (total <= 0.0) {
    out_direction = vec4(0.0);
    out_radiance = vec4(0.0);
    out_area = vec4(0.0);
    return;
  }
  dir = normalize(dir);
  float shown = r2;   /* solid angle x mean square distance */
  float towards_o = -dot(area, dir);
  area = towards_o > 1e-12 * shown ? area * (shown / towards_o) : -dir * shown;
  out_direction = vec4(dir, total);
  out_radiance = vec4(radiance / total, sqrt(r2 / total));
  out_area = vec4(area, 0.0);
}
