/* Material images, all in one atlas (image_atlas) with each image's rectangle (x, y, w, h in
 * texels) in image_table (gpu/resources.py). Filtered bilinearly by hand, wrapping at the image's
 * edges as Cycles' Image Texture does with its default Repeat extension; index < 0: no image. */

vec4 image_rgba(int index, vec2 uv)
{
  if (index < 0) {
    return vec4(1.0);
  }
  vec4 rect = texelFetch(image_table, table_texel(index), 0);
  ivec2 origin = ivec2(rect.xy + 0.5);
  ivec2 size = max(ivec2(rect.zw + 0.5), ivec2(1));
  vec2 p = fract(uv) * vec2(size) - 0.5;
  vec2 i0 = floor(p);
  vec2 f = p - i0;
  /* i0 is at least -1 (fract(uv) ≥ 0): wrap it without %, whose result for negative operands
   * GLSL leaves undefined (llvmpipe gives -1 % 5 = 0). */
  ivec2 a = ivec2(i0);
  ivec2 t0 = a + size * ivec2(lessThan(a, ivec2(0)));
  ivec2 t1 = (t0 + 1) % size;
  vec4 c00 = texelFetch(image_atlas, origin + ivec2(t0.x, t0.y), 0);
  vec4 c10 = texelFetch(image_atlas, origin + ivec2(t1.x, t0.y), 0);
  vec4 c01 = texelFetch(image_atlas, origin + ivec2(t0.x, t1.y), 0);
  vec4 c11 = texelFetch(image_atlas, origin + ivec2(t1.x, t1.y), 0);
  return mix(mix(c00, c10, f.x), mix(c01, c11, f.x), f.y);
}

vec3 image_rgb(int index, vec2 uv)
{
  return image_rgba(index, uv).rgb;
}

