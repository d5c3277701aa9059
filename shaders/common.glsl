/* Maths every program shares, and the cube-atlas addressing (twin: gi_addon/core/cubemap.py).
 * A cube map is stored as an atlas of six square faces side by side, in the order
 * +X, -X, +Y, -Y, +Z, -Z, each oriented as OpenGL orients cube-map faces. Constants shared with
 * Python come from the generated header in front of every program (gi_addon/gpu/shaders.py). */
#define PI 3.14159265358979
#define INV_PI 0.318309886183791

int cube_face_uv(vec3 d, out vec2 uv)
{
  vec3 a = abs(d);
  int face;
  float sc, tc, ma;
  if (a.x >= a.y && a.x >= a.z) {
    ma = a.x;
    if (d.x > 0.0) { face = 0; sc = -d.z; tc = -d.y; }
    else { face = 1; sc = d.z; tc = -d.y; }
  }
  else if (a.y >= a.z) {
    ma = a.y;
    if (d.y > 0.0) { face = 2; sc = d.x; tc = d.z; }
    else { face = 3; sc = d.x; tc = -d.z; }
  }
  else {
    ma = a.z;
    if (d.z > 0.0) { face = 4; sc = d.x; tc = -d.y; }
    else { face = 5; sc = -d.x; tc = -d.y; }
  }
  uv = 0.5 * (vec2(sc, tc) / max(ma, 1e-30) + 1.0);
  return face;
}

/* Texel of a cube atlas of face size `size` holding direction d. */
ivec2 cube_atlas_texel(vec3 d, int size)
{
  vec2 uv;
  int face = cube_face_uv(d, uv);
  ivec2 t = clamp(ivec2(floor(uv * float(size))), ivec2(0), ivec2(size - 1));
  return ivec2(face * size + t.x, t.y);
}

/* Unit direction through face coordinates uv in [0, 1]^2 of a face (cube_face_uv inverted). */
vec3 cube_face_direction(int face, vec2 uv)
{
  float s = 2.0 * uv.x - 1.0, t = 2.0 * uv.y - 1.0;
  vec3 d;
  if (face == 0) { d = vec3(1.0, -t, -s); }
  else if (face == 1) { d = vec3(-1.0, -t, s); }
  else if (face == 2) { d = vec3(s, 1.0, t); }
  else if (face == 3) { d = vec3(s, -1.0, -t); }
  else if (face == 4) { d = vec3(s, -t, 1.0); }
  else { d = vec3(-s, -t, -1.0); }
  return normalize(d);
}

/* Exact solid angle of texel (i, j) of a face of `size` texels a side: the corner integral
 * atan(xy / sqrt(x^2 + y^2 + 1)) over the texel's square on the unit cube. */
float cube_corner_angle(float x, float y)
{
  return atan(x * y, sqrt(x * x + y * y + 1.0));
}

float cube_texel_solid_angle(ivec2 texel, int size)
{
  float step = 2.0 / float(size);
  vec2 lo = vec2(texel) * step - 1.0;
  vec2 hi = lo + step;
  return cube_corner_angle(hi.x, hi.y) - cube_corner_angle(lo.x, hi.y) -
         cube_corner_angle(hi.x, lo.y) + cube_corner_angle(lo.x, lo.y);
}

/* Two unit vectors orthogonal to unit w (Duff et al. 2017). */
void orthonormal_basis(vec3 w, out vec3 t, out vec3 b)
{
  float s = w.z >= 0.0 ? 1.0 : -1.0;
  float a = -1.0 / (s + w.z);
  float c = w.x * w.y * a;
  t = vec3(1.0 + s * w.x * w.x * a, s * c, -s * w.x);
  b = vec3(c, s + w.y * w.y * a, -w.y);
}

/* Equirectangular lookup direction -> uv, Cycles' direction_to_equirectangular: +X looks at the
 * image's centre, +Y a quarter to its left (twin: core/world.py). */
vec2 equirect_uv(vec3 d)
{
  float u = (atan(d.y, d.x) - PI) / (-2.0 * PI);
  /* The polar angle from atan rather than acos: llvmpipe's acos is good to 1.6e-4 rad only. */
  float v = 1.0 - atan(length(d.xy), d.z) / PI;
  return vec2(u, v);
}

/* Octahedral encoding of unit vectors (Cigolle et al. 2014; twin: core/cubemap.py). The G-buffer
 * keeps each sample's direction towards the viewer this way, so any set of samples, camera or
 * CPU-traced hits, can be shaded with its own view direction. */
vec2 oct_encode(vec3 d)
{
  vec3 a = abs(d);
  vec2 p = d.xy / max(a.x + a.y + a.z, 1e-30);
  if (d.z < 0.0) {
    p = (1.0 - abs(p.yx)) * vec2(p.x >= 0.0 ? 1.0 : -1.0, p.y >= 0.0 ? 1.0 : -1.0);
  }
  return p;
}

vec3 oct_decode(vec2 p)
{
  vec3 d = vec3(p, 1.0 - abs(p.x) - abs(p.y));
  if (d.z < 0.0) {
    d.xy = (1.0 - abs(d.yx)) * vec2(d.x >= 0.0 ? 1.0 : -1.0, d.y >= 0.0 ? 1.0 : -1.0);
  }
  return normalize(d);
}

float luminance(vec3 c)
{
  return dot(c, vec3(0.2126, 0.7152, 0.0722));
}

/* Texel of a one-texel-per-row table laid out TABLE_WIDTH wide (gpu/resources.py table_rows). */
ivec2 table_texel(int index)
{
  return ivec2(index % TABLE_WIDTH, index / TABLE_WIDTH);
}

/* A cube atlas (rows from y0, faces s wide) at direction d: bilinear within the face, clamped at
 * its edges (twin: core/reflections.py fetch_bilinear). */
vec4 atlas_bilinear(sampler2D atlas, int y0, int s, vec3 d)
{
  vec2 uv;
  int face = cube_face_uv(d, uv);
  vec2 f = uv * float(s) - 0.5;
  vec2 i0 = floor(f);
  vec2 w = f - i0;
  ivec2 a = clamp(ivec2(i0), ivec2(0), ivec2(s - 1));
  ivec2 b = clamp(ivec2(i0) + 1, ivec2(0), ivec2(s - 1));
  int base = face * s;
  vec4 c00 = texelFetch(atlas, ivec2(base + a.x, y0 + a.y), 0);
  vec4 c10 = texelFetch(atlas, ivec2(base + b.x, y0 + a.y), 0);
  vec4 c01 = texelFetch(atlas, ivec2(base + a.x, y0 + b.y), 0);
  vec4 c11 = texelFetch(atlas, ivec2(base + b.x, y0 + b.y), 0);
  return mix(mix(c00, c10, w.x), mix(c01, c11, w.x), w.y);
}

/* One G-buffer sample (gbuffer.glsl, or CPU-made hits): position, normals facing the viewer,
 * direction to the viewer, material, object and UV. covered is false where the world shows.
 * While the G-buffer is drawn (and only then: elsewhere they are 0 and false) the position's
 * and UV's differentials across the sample and whether the surface is seen from behind, for
 * a material's Bump and Normal Map (patterns.glsl). */
struct Sample {
  bool covered;
  vec3 x, n, ng, v;
  int material, object;
  vec2 uv;
  vec3 dpdx, dpdy;
  vec2 duvdx, duvdy;
  bool backfacing;
  vec4 tangent;        /* object-space tangent and bitangent sign (tangent-space Normal Map) */
};
