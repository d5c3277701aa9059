/* Adaptive shading, step 4: which coherent pixels to light again at every sample (twin:
 * gi_addon/core/shading_rate.py refine). One fragment a pixel of the view's pixel grid;
 * pass_params.grid = (ss, ox, oy, 0); rate_slots
 * holds (first slot, kind, object, 0) a pixel. A pixel's light is the luminance of what the
 * light passes wrote at its representative sample; a coherent pixel is refined where, along x or
 * y with both neighbours coherent pixels of its object, |L(a) − 2 L(p) + L(b)| exceeds
 * RATE_LIGHT_TOL · (their mean + RATE_LIGHT_FLOOR). */
float pixel_light(ivec2 pixel)
{
  int ss = pass_params.grid.x;
  ivec2 p = pixel * ss - pass_params.grid.yz + ivec2(ss / 2);
  vec3 c = texelFetch(shaded_diffuse_direct, p, 0).rgb + texelFetch(shaded_glossy_direct, p, 0).rgb +
           texelFetch(shaded_mirror_direct, p, 0).rgb + texelFetch(shaded_mirror_indirect, p, 0).rgb +
           texelFetch(shaded_capture_diffuse, p, 0).rgb + texelFetch(shaded_transmission, p, 0).rgb;
  return luminance(c);
}

bool alike(ivec2 q, float object, ivec2 grid)
{
  if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, grid))) {
    return false;
  }
  vec4 s = texelFetch(rate_slots, q, 0);
  return int(s.y + 0.5) == RATE_COHERENT && s.z == object;
}

void main()
{
  ivec2 pixel = ivec2(gl_FragCoord.xy);
  ivec2 grid = textureSize(rate_slots, 0);
  vec4 me = texelFetch(rate_slots, pixel, 0);
  bool refine = false;
  if (int(me.y + 0.5) == RATE_COHERENT) {
    float l = pixel_light(pixel);
    for (int axis = 0; axis < 2; axis++) {
      ivec2 d = axis == 0 ? ivec2(0, 1) : ivec2(1, 0);
      if (alike(pixel - d, me.z, grid) && alike(pixel + d, me.z, grid)) {
        float la = pixel_light(pixel - d), lb = pixel_light(pixel + d);
        float mean = (la + l + lb) / 3.0;
        refine = refine || abs(la - 2.0 * l + lb) > RATE_LIGHT_TOL * (mean + RATE_LIGHT_FLOOR);
      }
    }
  }
  out_refine = vec4(refine ? 1.0 : 0.0, 0.0, 0.0, 1.0);
}
