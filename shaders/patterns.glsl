/* The shader nodes that node programs call (twin: core/patterns.py, one function each, named
 * as there; the formulas are Cycles' SVM nodes). Generated programs (core/patterns.py
 * glsl_programs) follow this file and define pattern_rgb(index, g). Operation codes (NODE_*)
 * and texture coordinates (PATTERN_UV, …) come from the constants header. */

/* An object's rows in object_table after its capture state (twin: core/patterns.py
 * object_rows): object_from_world's three rows, then Generated's scale and offset. */
vec4 pattern_object_row(int object, int row)
{
  return texelFetch(object_table, table_texel(object * OBJECT_TEXELS + 1 + row), 0);
}

/* An object's object_from_world, rotation and scale (the translation in the rows' w). */
mat3 pattern_object_from_world(int object)
{
  return transpose(mat3(pattern_object_row(object, 0).xyz, pattern_object_row(object, 1).xyz,
                        pattern_object_row(object, 2).xyz));
}

vec3 pattern_coordinate(int kind, Sample g)
{
  if (kind == PATTERN_UV) {
    return vec3(g.uv, 0.0);
  }
  if (kind == PATTERN_SHADING_NORMAL) {
    return g.n;
  }
  if (kind == PATTERN_REFLECTION) {
    return 2.0 * dot(g.n, g.v) * g.n - g.v;
  }
  mat3 object_from_world = pattern_object_from_world(g.object);
  if (kind == PATTERN_NORMAL) {
    /* Back to object space by world_from_object's transpose. */
    vec3 n = transpose(inverse(object_from_world)) * g.n;
    float len = length(n);
    return len > 0.0 ? n / len : vec3(0.0);
  }
  vec3 local = object_from_world * g.x + vec3(pattern_object_row(g.object, 0).w,
                                             pattern_object_row(g.object, 1).w,
                                             pattern_object_row(g.object, 2).w);
  if (kind == PATTERN_OBJECT) {
    return local;
  }
  return local * pattern_object_row(g.object, 3).xyz + pattern_object_row(g.object, 4).xyz;
}

/* Entry j of a program's constants table: image `table` of the atlas, one row (twin:
 * core/patterns.py constant_tables). */
vec4 pattern_constant(int table, int j)
{
  vec4 rect = texelFetch(image_table, table_texel(table), 0);
  return texelFetch(image_atlas, ivec2(rect.xy + 0.5) + ivec2(j, 0), 0);
}

float safe_divide(float a, float b) { return b != 0.0 ? a / b : 0.0; }
vec3 safe_divide(vec3 a, vec3 b)
{
  return vec3(safe_divide(a.x, b.x), safe_divide(a.y, b.y), safe_divide(a.z, b.z));
}

/* C's fmodf (GLSL's mod floors). */
float c_fmod(float a, float b) { return a - b * trunc(safe_divide(a, b)); }

float node_wrap(float value, float high, float low)
{
  float span = high - low;
  return span != 0.0 ? value - span * floor(safe_divide(value - low, span)) : low;
}

float node_safe_pow(float a, float b)
{
  if (b == 0.0) {
    return 1.0;
  }
  if (a == 0.0) {
    return 0.0;
  }
  if (a < 0.0) {
    if (b != trunc(b)) {
      return 0.0;
    }
    float magnitude = pow(-a, b);
    return mod(abs(b), 2.0) == 1.0 ? -magnitude : magnitude;
  }
  return pow(a, b);
}

float node_smooth_min(float a, float b, float k)
{
  if (k == 0.0) {
    return min(a, b);
  }
  float h = max(k - abs(a - b), 0.0) / k;
  return min(a, b) - h * h * h * k * (1.0 / 6.0);
}

float node_math(int op, float a, float b, float c)
{
  switch (op) {
    case NODE_MATH_ADD: return a + b;
    case NODE_MATH_SUBTRACT: return a - b;
    case NODE_MATH_MULTIPLY: return a * b;
    case NODE_MATH_DIVIDE: return safe_divide(a, b);
    case NODE_MATH_MULTIPLY_ADD: return a * b + c;
    case NODE_MATH_POWER: return node_safe_pow(a, b);
    case NODE_MATH_LOGARITHM: return (a > 0.0 && b > 0.0) ? safe_divide(log(a), log(b)) : 0.0;
    case NODE_MATH_SQRT: return a > 0.0 ? sqrt(a) : 0.0;
    case NODE_MATH_INVERSE_SQRT: return a > 0.0 ? inversesqrt(a) : 0.0;
    case NODE_MATH_ABSOLUTE: return abs(a);
    case NODE_MATH_EXPONENT: return exp(a);
    case NODE_MATH_MINIMUM: return min(a, b);
    case NODE_MATH_MAXIMUM: return max(a, b);
    case NODE_MATH_LESS_THAN: return a < b ? 1.0 : 0.0;
    case NODE_MATH_GREATER_THAN: return a > b ? 1.0 : 0.0;
    case NODE_MATH_SIGN: return sign(a);
    case NODE_MATH_COMPARE: return abs(a - b) <= max(c, 1.1920929e-7) ? 1.0 : 0.0;
    case NODE_MATH_SMOOTH_MIN: return node_smooth_min(a, b, c);
    case NODE_MATH_SMOOTH_MAX: return -node_smooth_min(-a, -b, c);
    case NODE_MATH_ROUND: return floor(a + 0.5);
    case NODE_MATH_FLOOR: return floor(a);
    case NODE_MATH_CEIL: return ceil(a);
    case NODE_MATH_TRUNC: return trunc(a);
    case NODE_MATH_FRACT: return a - floor(a);
    case NODE_MATH_MODULO: return b != 0.0 ? c_fmod(a, b) : 0.0;
    case NODE_MATH_FLOORED_MODULO: return b != 0.0 ? a - floor(safe_divide(a, b)) * b : 0.0;
    case NODE_MATH_WRAP: return node_wrap(a, b, c);
    case NODE_MATH_SNAP: return floor(safe_divide(a, b)) * b;
    case NODE_MATH_PINGPONG: {
      if (b == 0.0) {
        return 0.0;
      }
      float x = (a - b) / (b * 2.0);
      return abs((x - floor(x)) * b * 2.0 - b);
    }
    case NODE_MATH_SINE: return sin(a);
    case NODE_MATH_COSINE: return cos(a);
    case NODE_MATH_TANGENT: return tan(a);
    case NODE_MATH_ARCSINE: return asin(clamp(a, -1.0, 1.0));
    case NODE_MATH_ARCCOSINE: return acos(clamp(a, -1.0, 1.0));
    case NODE_MATH_ARCTANGENT: return atan(a);
    case NODE_MATH_ARCTAN2: return atan(a, b);
    case NODE_MATH_SINH: return sinh(a);
    case NODE_MATH_COSH: return cosh(a);
    case NODE_MATH_TANH: return tanh(a);
    case NODE_MATH_RADIANS: return a * (PI / 180.0);
    case NODE_MATH_DEGREES: return a * (180.0 / PI);
  }
  return 0.0;
}

vec3 node_safe_normalize(vec3 v)
{
  float len = length(v);
  return len > 0.0 ? v / len : vec3(0.0);
}

vec3 node_vector_math(int op, vec3 a, vec3 b, vec3 c, float scale)
{
  switch (op) {
    case NODE_VECTOR_ADD: return a + b;
    case NODE_VECTOR_SUBTRACT: return a - b;
    case NODE_VECTOR_MULTIPLY: return a * b;
    case NODE_VECTOR_DIVIDE: return safe_divide(a, b);
    case NODE_VECTOR_MULTIPLY_ADD: return a * b + c;
    case NODE_VECTOR_CROSS_PRODUCT: return cross(a, b);
    case NODE_VECTOR_PROJECT: {
      float len2 = dot(b, b);
      return len2 != 0.0 ? b * (dot(a, b) / len2) : vec3(0.0);
    }
    case NODE_VECTOR_REFLECT: {
      vec3 n = node_safe_normalize(b);
      return a - 2.0 * dot(n, a) * n;
    }
    case NODE_VECTOR_FACEFORWARD: return dot(c, b) < 0.0 ? a : -a;
    case NODE_VECTOR_SCALE: return a * scale;
    case NODE_VECTOR_NORMALIZE: return node_safe_normalize(a);
    case NODE_VECTOR_SNAP: return floor(safe_divide(a, b)) * b;
    case NODE_VECTOR_FLOOR: return floor(a);
    case NODE_VECTOR_CEIL: return ceil(a);
    case NODE_VECTOR_MODULO:
      return vec3(b.x != 0.0 ? c_fmod(a.x, b.x) : 0.0, b.y != 0.0 ? c_fmod(a.y, b.y) : 0.0,
                  b.z != 0.0 ? c_fmod(a.z, b.z) : 0.0);
    case NODE_VECTOR_WRAP:
      return vec3(node_wrap(a.x, b.x, c.x), node_wrap(a.y, b.y, c.y), node_wrap(a.z, b.z, c.z));
    case NODE_VECTOR_FRACTION: return a - floor(a);
    case NODE_VECTOR_ABSOLUTE: return abs(a);
    case NODE_VECTOR_MINIMUM: return min(a, b);
    case NODE_VECTOR_MAXIMUM: return max(a, b);
    case NODE_VECTOR_SINE: return sin(a);
    case NODE_VECTOR_COSINE: return cos(a);
    case NODE_VECTOR_TANGENT: return tan(a);
    case NODE_VECTOR_POWER:
      return vec3(node_safe_pow(a.x, b.x), node_safe_pow(a.y, b.y), node_safe_pow(a.z, b.z));
    case NODE_VECTOR_SIGN: return sign(a);
    case NODE_VECTOR_REFRACT: {
      vec3 n = node_safe_normalize(b);
      float d = dot(n, a);
      float k = 1.0 - scale * scale * (1.0 - d * d);
      return k < 0.0 ? vec3(0.0) : scale * a - (scale * d + sqrt(k)) * n;
    }
  }
  return vec3(0.0);
}

float node_vector_value(int op, vec3 a, vec3 b)
{
  if (op == NODE_VECTOR_VALUE_DOT_PRODUCT) {
    return dot(a, b);
  }
  if (op == NODE_VECTOR_VALUE_DISTANCE) {
    return distance(a, b);
  }
  return length(a);
}

vec3 rgb_to_hsv(vec3 rgb)
{
  float cmax = max(rgb.r, max(rgb.g, rgb.b));
  float cmin = min(rgb.r, min(rgb.g, rgb.b));
  float delta = cmax - cmin;
  float s = cmax != 0.0 ? delta / cmax : 0.0;
  float h = 0.0;
  if (s != 0.0) {
    vec3 c = (vec3(cmax) - rgb) / delta;
    if (rgb.r == cmax) { h = c.b - c.g; }
    else if (rgb.g == cmax) { h = 2.0 + c.r - c.b; }
    else { h = 4.0 + c.g - c.r; }
    h /= 6.0;
    if (h < 0.0) { h += 1.0; }
  }
  return vec3(h, s, cmax);
}

vec3 hsv_to_rgb(vec3 hsv)
{
  float h = hsv.x, s = hsv.y, v = hsv.z;
  if (s == 0.0) {
    return vec3(v);
  }
  if (h == 1.0) { h = 0.0; }
  h *= 6.0;
  float i = floor(h);
  float f = h - i;
  float p = v * (1.0 - s), q = v * (1.0 - s * f), t = v * (1.0 - s * (1.0 - f));
  if (i == 0.0) return vec3(v, t, p);
  if (i == 1.0) return vec3(q, v, p);
  if (i == 2.0) return vec3(p, v, t);
  if (i == 3.0) return vec3(p, q, v);
  if (i == 4.0) return vec3(t, p, v);
  return vec3(v, p, q);
}

vec3 rgb_to_hsl(vec3 rgb)
{
  float cmax = max(rgb.r, max(rgb.g, rgb.b));
  float cmin = min(rgb.r, min(rgb.g, rgb.b));
  float l = 0.5 * (cmax + cmin);
  if (cmax == cmin) {
    return vec3(0.0, 0.0, l);
  }
  float d = cmax - cmin;
  float s = l > 0.5 ? d / (2.0 - cmax - cmin) : d / (cmax + cmin);
  float h;
  if (cmax == rgb.r) { h = (rgb.g - rgb.b) / d + (rgb.g < rgb.b ? 6.0 : 0.0); }
  else if (cmax == rgb.g) { h = (rgb.b - rgb.r) / d + 2.0; }
  else { h = (rgb.r - rgb.g) / d + 4.0; }
  return vec3(h / 6.0, s, l);
}

float node_hue_to_rgb(float p, float q, float t)
{
  if (t < 0.0) { t += 1.0; }
  if (t > 1.0) { t -= 1.0; }
  if (t < 1.0 / 6.0) return p + (q - p) * 6.0 * t;
  if (t < 1.0 / 2.0) return q;
  if (t < 2.0 / 3.0) return p + (q - p) * (2.0 / 3.0 - t) * 6.0;
  return p;
}

vec3 hsl_to_rgb(vec3 hsl)
{
  float h = hsl.x, s = hsl.y, l = hsl.z;
  if (s == 0.0) {
    return vec3(l);
  }
  float q = l < 0.5 ? l * (1.0 + s) : l + s - l * s;
  float p = 2.0 * l - q;
  return vec3(node_hue_to_rgb(p, q, h + 1.0 / 3.0), node_hue_to_rgb(p, q, h),
              node_hue_to_rgb(p, q, h - 1.0 / 3.0));
}

vec3 node_to_rgb(int mode, vec3 c)
{
  return mode == NODE_COLOR_HSV ? hsv_to_rgb(c) : mode == NODE_COLOR_HSL ? hsl_to_rgb(c) : c;
}

vec3 node_from_rgb(int mode, vec3 c)
{
  return mode == NODE_COLOR_HSV ? rgb_to_hsv(c) : mode == NODE_COLOR_HSL ? rgb_to_hsl(c) : c;
}

vec3 node_blend(int kind, float t, vec3 c1, vec3 c2)
{
  float tm = 1.0 - t;
  switch (kind) {
    case NODE_BLEND_MIX: return tm * c1 + t * c2;
    case NODE_BLEND_ADD: return c1 + t * c2;
    case NODE_BLEND_MULTIPLY: return c1 * (tm + t * c2);
    case NODE_BLEND_SUBTRACT: return c1 - t * c2;
    case NODE_BLEND_SCREEN: return vec3(1.0) - (vec3(tm) + t * (vec3(1.0) - c2)) * (vec3(1.0) - c1);
    case NODE_BLEND_DIVIDE: {
      vec3 out_c = c1;
      for (int i = 0; i < 3; i++) {
        if (c2[i] != 0.0) { out_c[i] = tm * c1[i] + t * c1[i] / c2[i]; }
      }
      return out_c;
    }
    case NODE_BLEND_DIFFERENCE: return tm * c1 + t * abs(c1 - c2);
    case NODE_BLEND_EXCLUSION: return max(tm * c1 + t * (c1 + c2 - 2.0 * c1 * c2), vec3(0.0));
    case NODE_BLEND_DARKEN: return tm * c1 + t * min(c1, c2);
    case NODE_BLEND_LIGHTEN: return tm * c1 + t * max(c1, c2);
    case NODE_BLEND_OVERLAY: {
      vec3 out_c;
      for (int i = 0; i < 3; i++) {
        out_c[i] = c1[i] < 0.5 ? c1[i] * (tm + 2.0 * t * c2[i])
                               : 1.0 - (tm + 2.0 * t * (1.0 - c2[i])) * (1.0 - c1[i]);
      }
      return out_c;
    }
    case NODE_BLEND_DODGE: {
      vec3 out_c = c1;
      for (int i = 0; i < 3; i++) {
        if (c1[i] != 0.0) {
          float tmp = 1.0 - t * c2[i];
          out_c[i] = tmp <= 0.0 ? 1.0 : min(c1[i] / tmp, 1.0);
        }
      }
      return out_c;
    }
    case NODE_BLEND_BURN: {
      vec3 out_c;
      for (int i = 0; i < 3; i++) {
        float tmp = tm + t * c2[i];
        out_c[i] = tmp <= 0.0 ? 0.0 : clamp(1.0 - (1.0 - c1[i]) / tmp, 0.0, 1.0);
      }
      return out_c;
    }
    case NODE_BLEND_SOFT_LIGHT: {
      vec3 screen = vec3(1.0) - (vec3(1.0) - c2) * (vec3(1.0) - c1);
      return tm * c1 + t * ((vec3(1.0) - c1) * c2 * c1 + c1 * screen);
    }
    case NODE_BLEND_LINEAR_LIGHT: return c1 + t * (2.0 * c2 - vec3(1.0));
  }
  vec3 hsv = rgb_to_hsv(c1);
  vec3 hsv2 = rgb_to_hsv(c2);
  if (kind == NODE_BLEND_HUE) {
    return hsv2.y != 0.0 ? tm * c1 + t * hsv_to_rgb(vec3(hsv2.x, hsv.yz)) : c1;
  }
  if (kind == NODE_BLEND_COLOR) {
    return hsv2.y != 0.0 ? tm * c1 + t * hsv_to_rgb(vec3(hsv2.xy, hsv.z)) : c1;
  }
  if (kind == NODE_BLEND_SATURATION) {
    return hsv.y != 0.0 ? hsv_to_rgb(vec3(hsv.x, tm * hsv.y + t * hsv2.y, hsv.z)) : c1;
  }
  return hsv_to_rgb(vec3(hsv.xy, tm * hsv.z + t * hsv2.z));
}

vec3 node_hue_saturation(float hue, float saturation, float value, float fac, vec3 color)
{
  vec3 hsv = rgb_to_hsv(color);
  hsv.x = fract(hsv.x + hue + 0.5);
  hsv.y = clamp(hsv.y * saturation, 0.0, 1.0);
  hsv.z *= value;
  return max(fac * hsv_to_rgb(hsv) + (1.0 - fac) * color, vec3(0.0));
}

vec3 node_gamma(vec3 color, float gamma)
{
  return vec3(color.r > 0.0 ? pow(color.r, gamma) : color.r,
              color.g > 0.0 ? pow(color.g, gamma) : color.g,
              color.b > 0.0 ? pow(color.b, gamma) : color.b);
}

float node_clamp(int range, float value, float low, float high)
{
  if (range != 0) {
    float a = min(low, high);
    high = max(low, high);
    low = a;
  }
  return min(max(value, low), high);
}

float node_smoothstep(float edge0, float edge1, float x)
{
  if (x < edge0) return 0.0;
  if (x >= edge1) return 1.0;
  float t = clamp(safe_divide(x - edge0, edge1 - edge0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

float node_smootherstep(float edge0, float edge1, float x)
{
  float t = clamp(safe_divide(x - edge0, edge1 - edge0), 0.0, 1.0);
  return t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
}

float node_map_range(int kind, float value, float from_min, float from_max, float to_min,
                     float to_max, float steps)
{
  if (from_max == from_min) {
    return 0.0;
  }
  float factor = safe_divide(value - from_min, from_max - from_min);
  if (kind == NODE_MAP_RANGE_STEPPED) {
    factor = steps > 0.0 ? floor(factor * (steps + 1.0)) / steps : 0.0;
  }
  else if (kind == NODE_MAP_RANGE_SMOOTHSTEP) {
    factor = from_min > from_max ? 1.0 - node_smoothstep(from_max, from_min, value)
                                 : node_smoothstep(from_min, from_max, value);
  }
  else if (kind == NODE_MAP_RANGE_SMOOTHERSTEP) {
    factor = from_min > from_max ? 1.0 - node_smootherstep(from_max, from_min, value)
                                 : node_smootherstep(from_min, from_max, value);
  }
  return to_min + factor * (to_max - to_min);
}

/* The Map Range node on vectors (twin: node_map_range_vector). */
vec3 node_map_range_vector(int kind, int clamped, vec3 value, vec3 from_min, vec3 from_max,
                           vec3 to_min, vec3 to_max, vec3 steps)
{
  vec3 factor = safe_divide(value - from_min, from_max - from_min);
  if (kind == NODE_MAP_RANGE_STEPPED) {
    factor = vec3(steps.x > 0.0 ? floor(factor.x * (steps.x + 1.0)) / steps.x : 0.0,
                  steps.y > 0.0 ? floor(factor.y * (steps.y + 1.0)) / steps.y : 0.0,
                  steps.z > 0.0 ? floor(factor.z * (steps.z + 1.0)) / steps.z : 0.0);
  }
  else if (kind == NODE_MAP_RANGE_SMOOTHSTEP || kind == NODE_MAP_RANGE_SMOOTHERSTEP) {
    vec3 f = clamp(factor, 0.0, 1.0);
    factor = kind == NODE_MAP_RANGE_SMOOTHSTEP ? (3.0 - 2.0 * f) * f * f
                                               : f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
    clamped = 0;
  }
  vec3 result = to_min + factor * (to_max - to_min);
  return clamped != 0 ? clamp(result, min(to_min, to_max), max(to_min, to_max)) : result;
}

mat3 node_euler(vec3 e)
{
  vec3 c = cos(e), s = sin(e);
  /* Rows of Rz·Ry·Rx, written as mat3's columns transposed. */
  return transpose(mat3(c.y * c.z, s.y * s.x * c.z - c.x * s.z, s.y * c.x * c.z + s.x * s.z,
                        c.y * s.z, s.y * s.x * s.z + c.x * c.z, s.y * c.x * s.z - s.x * c.z,
                        -s.y, c.y * s.x, c.y * c.x));
}

/* The Vector Rotate node (twin: node_vector_rotate; Cycles rotate_around_axis). */
vec3 node_vector_rotate(int kind, int invert, vec3 v, vec3 center, vec3 axis, vec3 rotation,
                        float angle)
{
  vec3 p = v - center;
  if (kind == NODE_ROTATE_EULER_XYZ) {
    mat3 m = node_euler(rotation);
    return (invert != 0 ? transpose(m) * p : m * p) + center;
  }
  if (kind == NODE_ROTATE_X_AXIS) axis = vec3(1.0, 0.0, 0.0);
  else if (kind == NODE_ROTATE_Y_AXIS) axis = vec3(0.0, 1.0, 0.0);
  else if (kind == NODE_ROTATE_Z_AXIS) axis = vec3(0.0, 0.0, 1.0);
  float len = length(axis);
  if (len == 0.0) {
    return v;
  }
  vec3 u = axis / len;
  float t = invert != 0 ? -angle : angle;
  float ct = cos(t), st = sin(t), k = 1.0 - ct;
  return vec3((ct + k * u.x * u.x) * p.x + (k * u.x * u.y - u.z * st) * p.y + (k * u.x * u.z + u.y * st) * p.z,
              (k * u.x * u.y + u.z * st) * p.x + (ct + k * u.y * u.y) * p.y + (k * u.y * u.z - u.x * st) * p.z,
              (k * u.x * u.z - u.y * st) * p.x + (k * u.y * u.z + u.x * st) * p.y + (ct + k * u.z * u.z) * p.z) + center;
}

vec3 node_mapping(int kind, vec3 v, vec3 location, vec3 rotation, vec3 scale)
{
  mat3 m = node_euler(rotation);
  if (kind == NODE_MAPPING_POINT) return m * (v * scale) + location;
  if (kind == NODE_MAPPING_TEXTURE) return safe_divide(transpose(m) * (v - location), scale);
  if (kind == NODE_MAPPING_VECTOR) return m * (v * scale);
  return node_safe_normalize(m * safe_divide(v, scale));
}

/* A baked Color Ramp: image `table` of the atlas, one row of entries (twin: ramp_lookup). */
vec4 node_ramp(int table, float f, int interpolate)
{
  vec4 rect = texelFetch(image_table, table_texel(table), 0);
  ivec2 origin = ivec2(rect.xy + 0.5);
  int size = max(int(rect.z + 0.5), 1);
  float x = clamp(isnan(f) ? 0.0 : f, 0.0, 1.0) * float(size - 1);
  int i = clamp(int(floor(x)), 0, size - 1);
  float t = x - float(i);
  vec4 a = texelFetch(image_atlas, origin + ivec2(i, 0), 0);
  if (interpolate != 0 && t > 0.0) {
    a = mix(a, texelFetch(image_atlas, origin + ivec2(min(i + 1, size - 1), 0), 0), t);
  }
  return a;
}

/* A baked curve's entry k (the Curves nodes' tables, laid out as a Color Ramp's). */
vec4 node_curve_entry(int table, int k)
{
  vec4 rect = texelFetch(image_table, table_texel(table), 0);
  return texelFetch(image_atlas, ivec2(rect.xy + 0.5) + ivec2(k, 0), 0);
}

/* A baked curve at relative position f (twin: curve_lookup): interpolated inside [0, 1]; outside,
 * with extrapolate, the end entry continued along its last step's slope (Cycles
 * rgb_ramp_lookup). */
vec4 node_curve_lookup(int table, float f, int extrapolate)
{
  int size = max(int(texelFetch(image_table, table_texel(table), 0).z + 0.5), 1);
  if (extrapolate != 0 && size > 1 && (f < 0.0 || f > 1.0)) {
    if (f < 0.0) {
      vec4 t0 = node_curve_entry(table, 0);
      return t0 + (t0 - node_curve_entry(table, 1)) * (-f) * float(size - 1);
    }
    vec4 t0 = node_curve_entry(table, size - 1);
    return t0 + (t0 - node_curve_entry(table, size - 2)) * (f - 1.0) * float(size - 1);
  }
  return node_ramp(table, f, 1);
}

/* RGB Curves and Vector Curves (twin: node_curves, Cycles svm_node_curves). */
vec3 node_curves(int table, float fac, vec3 color, float min_x, float max_x, int extrapolate)
{
  float span = max_x - min_x;
  vec3 rel = span != 0.0 ? (color - vec3(min_x)) / span : vec3(0.0);
  vec3 curved = vec3(node_curve_lookup(table, rel.x, extrapolate).x,
                     node_curve_lookup(table, rel.y, extrapolate).y,
                     node_curve_lookup(table, rel.z, extrapolate).z);
  return (1.0 - fac) * color + fac * curved;
}

/* Float Curve (twin: node_float_curve, Cycles svm_node_curve). */
float node_float_curve(int table, float fac, float v, float min_x, float max_x, int extrapolate)
{
  float span = max_x - min_x;
  float rel = span != 0.0 ? (v - min_x) / span : 0.0;
  return (1.0 - fac) * v + fac * node_curve_lookup(table, rel, extrapolate).x;
}

/* Blackbody (twin: blackbody_table, blackbody_position): the baked colours, even in 1/T. */
vec3 node_blackbody(int table, float temperature, float inverse_low, float inverse_high)
{
  float t = clamp(isnan(temperature) ? 1.0 / inverse_low : temperature, 1.0 / inverse_low,
                  1.0 / inverse_high);
  return node_ramp(table, (1.0 / t - inverse_low) / (inverse_high - inverse_low), 1).rgb;
}

float node_checker(vec3 p)
{
  p = (p + 0.000001) * 0.999999;
  ivec3 i = ivec3(abs(floor(p))) % 2;
  return ((i.x == i.y) == (i.z == 1)) ? 1.0 : 0.0;
}

float node_gradient(int kind, vec3 p)
{
  float g;
  if (kind == NODE_GRADIENT_LINEAR) { g = p.x; }
  else if (kind == NODE_GRADIENT_QUADRATIC) { float r = max(p.x, 0.0); g = r * r; }
  else if (kind == NODE_GRADIENT_EASING) { float r = clamp(p.x, 0.0, 1.0); g = r * r * (3.0 - 2.0 * r); }
  else if (kind == NODE_GRADIENT_DIAGONAL) { g = (p.x + p.y) * 0.5; }
  else if (kind == NODE_GRADIENT_RADIAL) { g = atan(p.y, p.x) / (2.0 * PI) + 0.5; }
  else {
    float r = max(0.999999 - length(p), 0.0);
    g = kind == NODE_GRADIENT_QUADRATIC_SPHERE ? r * r : r;
  }
  return clamp(g, 0.0, 1.0);
}

float node_brick_noise(uint n)
{
  n = (n + 1013u) & 0x7fffffffu;
  n = (n >> 13u) ^ n;
  uint nn = (n * (n * n * 60493u + 19990303u) + 1376312589u) & 0x7fffffffu;
  return 0.5 * (float(nn) / 1073741824.0);
}

/* (tint, mortar) at p = vector · scale (twin: node_brick). Row and brick numbers may be
 * negative: a remainder's test uses |n|, as GLSL leaves % of negatives undefined. */
vec2 node_brick(vec3 p, float mortar_size, float mortar_smooth, float bias, float brick_width,
                float row_height, float offset_amount, int offset_frequency, float squash_amount,
                int squash_frequency)
{
  int row = int(floor(safe_divide(p.y, row_height)));
  float offset = 0.0;
  if (offset_frequency != 0 && squash_frequency != 0) {
    brick_width *= (abs(row) % squash_frequency) != 0 ? 1.0 : squash_amount;
    offset = (abs(row) % offset_frequency) != 0 ? 0.0 : brick_width * offset_amount;
  }
  int brick = int(floor(safe_divide(p.x + offset, brick_width)));
  float x = p.x + offset - brick_width * float(brick);
  float y = p.y - row_height * float(row);
  float tint = clamp(node_brick_noise(uint((row << 16) + (brick & 0xFFFF))) + bias, 0.0, 1.0);
  float min_dist = min(min(x, y), min(brick_width - x, row_height - y));
  float mortar;
  if (min_dist >= mortar_size) { mortar = 0.0; }
  else if (mortar_smooth == 0.0) { mortar = 1.0; }
  else {
    float d = 1.0 - min_dist / mortar_size;
    float s = clamp(d / mortar_smooth, 0.0, 1.0);
    mortar = d < mortar_smooth ? s * s * (3.0 - 2.0 * s) : 1.0;
  }
  return vec2(tint, mortar);
}

vec3 node_brick_color(vec2 tint_mortar, vec3 color1, vec3 color2, vec3 mortar)
{
  vec3 c = tint_mortar.y != 1.0 ? (1.0 - tint_mortar.x) * color1 + tint_mortar.x * color2 : color1;
  return c * (1.0 - tint_mortar.y) + mortar * tint_mortar.y;
}

/* The sample moved `width` of its differential along x (axis 1) or y (2): where Bump reads
 * the heights beside it. */
Sample node_bump_shift(Sample g, float width, int axis)
{
  g.x += width * (axis == 1 ? g.dpdx : g.dpdy);
  g.uv += width * (axis == 1 ? g.duvdx : g.duvdy);
  return g;
}

vec3 node_bump(float strength, float distance, float filter_width, vec3 normal_in, float h_c,
               float h_x, float h_y, Sample g, int invert)
{
  vec3 rx = cross(g.dpdy, normal_in);
  vec3 ry = cross(normal_in, g.dpdx);
  float det = dot(g.dpdx, rx);
  vec3 surfgrad = (h_x - h_c) * rx + (h_y - h_c) * ry;
  float scale = invert != 0 ? -distance : distance;
  vec3 out_n = node_safe_normalize(filter_width * abs(det) * normal_in - scale * sign(det) * surfgrad);
  if (out_n == vec3(0.0)) {
    return normal_in;
  }
  strength = max(strength, 0.0);
  return normalize(strength * out_n + (1.0 - strength) * normal_in);
}

vec3 node_normal_map(int space, float strength, vec3 color, Sample g)
{
  vec3 n = 2.0 * (color - 0.5);
  if (space == NODE_NORMAL_MAP_TANGENT) {
    if (g.tangent.xyz == vec3(0.0)) {
      return g.n;
    }
    mat3 object_from_world = pattern_object_from_world(g.object);
    vec3 unturned = g.backfacing ? -g.n : g.n;
    vec3 normal = node_safe_normalize(transpose(inverse(object_from_world)) * unturned);
    vec3 b = g.tangent.w * cross(normal, g.tangent.xyz);
    vec3 local = node_safe_normalize(n.x * g.tangent.xyz + n.y * b + n.z * normal);
    vec3 world_n = node_safe_normalize(transpose(object_from_world) * local);
    world_n = g.backfacing ? -world_n : world_n;
    if (strength != 1.0) {
      world_n = node_safe_normalize(g.n + (world_n - g.n) * max(strength, 0.0));
    }
    return world_n == vec3(0.0) ? g.n : world_n;
  }
  if (space == NODE_NORMAL_MAP_BLENDER_OBJECT || space == NODE_NORMAL_MAP_BLENDER_WORLD) {
    n.yz = -n.yz;
  }
  if (space == NODE_NORMAL_MAP_OBJECT || space == NODE_NORMAL_MAP_BLENDER_OBJECT) {
    /* Object to world for normals: object_from_world transposed. */
    n = node_safe_normalize(transpose(pattern_object_from_world(g.object)) * n);
  }
  else {
    n = node_safe_normalize(n);
  }
  if (g.backfacing) {
    n = -n;
  }
  if (strength != 1.0) {
    n = node_safe_normalize(g.n + (n - g.n) * max(strength, 0.0));
  }
  return n == vec3(0.0) ? g.n : n;
}

/* Perlin noise as Cycles makes it (twin: core/patterns.py perlin_3d …): the lookup3 hash of
 * the lattice corners, improved Perlin gradients, fBm octaves. */
uint node_rot(uint x, int k) { return (x << uint(k)) | (x >> uint(32 - k)); }

/* The Magic texture (twin: core/patterns.py node_magic): sines and cosines of the coordinates,
 * each wrapped into +-2 pi first, turned into one another depth times. */
vec3 node_magic(int depth, vec3 p, float scale, float d)
{
  p = vec3(mod(abs(p.x), 2.0 * PI) * sign(p.x), mod(abs(p.y), 2.0 * PI) * sign(p.y),
           mod(abs(p.z), 2.0 * PI) * sign(p.z));
  float k = 5.0 * scale;
  float x = sin((p.x + p.y + p.z) * k);
  float y = cos((-p.x + p.y - p.z) * k);
  float z = -cos((-p.x - p.y + p.z) * k);
  if (depth > 0) {
    x *= d; y *= d; z *= d;
    for (int i = 1; i <= depth && i <= 10; i++) {
      if (i == 1) { y = -cos(x - y + z) * d; }
      else if (i == 2) { x = cos(x - y - z) * d; }
      else if (i == 3) { z = sin(-x - y - z) * d; }
      else if (i == 4) { x = -cos(-x + y - z) * d; }
      else if (i == 5) { y = -sin(-x + y + z) * d; }
      else if (i == 6) { y = -cos(-x + y + z) * d; }
      else if (i == 7) { x = cos(x + y + z) * d; }
      else if (i == 8) { z = sin(x + y - z) * d; }
      else if (i == 9) { x = -cos(-x - y + z) * d; }
      else { y = -sin(x - y + z) * d; }
    }
  }
  float s = d != 0.0 ? 2.0 * d : 1.0;
  return vec3(0.5) - vec3(x, y, z) / s;
}

float node_magic_fac(int depth, vec3 p, float scale, float d)
{
  vec3 c = node_magic(depth, p, scale, d);
  return (c.x + c.y + c.z) / 3.0;
}

/* --- The Voronoi texture, 2D and 3D (twin: core/patterns.py node_voronoi; Cycles svm/voronoi.h,
 * PCG hashes of the integer cells from util/hash.h). A 2D cell is (x, y, 0) with its own hash. */

ivec2 hash_pcg2d_i(ivec2 v)
{
  v = v * 1664525 + 1013904223;
  v.x += v.y * 1664525;
  v.y += v.x * 1664525;
  v = v ^ (v >> 16);
  v.x += v.y * 1664525;
  v.y += v.x * 1664525;
  return v & ivec2(0x7FFFFFFF);
}

ivec3 hash_pcg3d_i(ivec3 v)
{
  v = v * 1664525 + 1013904223;
  v.x += v.y * v.z;
  v.y += v.z * v.x;
  v.z += v.x * v.y;
  v = v ^ (v >> 16);
  v.x += v.y * v.z;
  v.y += v.z * v.x;
  v.z += v.x * v.y;
  return v & ivec3(0x7FFFFFFF);
}

vec3 voronoi_point_hash(int dims, ivec3 cell)
{
  if (dims == 2) {
    return vec3(vec2(hash_pcg2d_i(cell.xy)) * (1.0 / 2147483648.0), 0.0);
  }
  return vec3(hash_pcg3d_i(cell)) * (1.0 / 2147483648.0);
}

vec3 voronoi_cell_color(int dims, ivec3 cell)
{
  return vec3(hash_pcg3d_i(dims == 2 ? ivec3(cell.xy, 0) : cell)) * (1.0 / 2147483648.0);
}

float voronoi_distance(vec3 a, vec3 b, int metric, float e, bool bound)
{
  vec3 d = abs(a - b);
  if (metric == NODE_VORONOI_EUCLIDEAN) {
    float squared = dot(d, d);
    return bound ? squared : sqrt(squared);
  }
  if (metric == NODE_VORONOI_MANHATTAN) {
    return d.x + d.y + d.z;
  }
  if (metric == NODE_VORONOI_CHEBYCHEV) {
    return max(max(d.x, d.y), d.z);
  }
  float total = pow(d.x, e) + pow(d.y, e) + pow(d.z, e);
  return bound ? total : pow(total, 1.0 / e);
}

struct VoronoiOut {
  float distance;
  vec3 color;
  vec3 position;
  float radius;
  float w;
};

/* One octave: F1, F2 or Smooth F1 (voronoi_f1, voronoi_f2, voronoi_smooth_f1). */
VoronoiOut voronoi_octave(int dims, int feature, int metric, float e, float rand, float s, vec3 coord)
{
  vec3 cell_f = floor(coord);
  vec3 local = coord - cell_f;
  ivec3 cell = ivec3(cell_f);
  int reach_z = dims == 3 ? 1 : 0;
  VoronoiOut o;
  o.radius = 0.0;
  o.w = 0.0;
  if (feature == NODE_VORONOI_SMOOTH_F1) {
    float dist = 0.0;
    vec3 color = vec3(0.0), pos = vec3(0.0);
    float h = -1.0;
    for (int k = -2 * reach_z; k <= 2 * reach_z; k++) {
      for (int j = -2; j <= 2; j++) {
        for (int i = -2; i <= 2; i++) {
          ivec3 off = ivec3(i, j, k);
          vec3 point = vec3(off) + voronoi_point_hash(dims, cell + off) * rand;
          float dp = voronoi_distance(point, local, metric, e, false);
          if (h == -1.0) {
            h = 1.0;
          }
          else {
            float x = 0.5 + 0.5 * (dist - dp) / s;
            float t = clamp(x, 0.0, 1.0);
            h = x < 0.0 ? 0.0 : (x >= 1.0 ? 1.0 : (3.0 - 2.0 * t) * t * t);
          }
          float correction = s * h * (1.0 - h);
          dist = dist + (dp - dist) * h - correction;
          correction /= 1.0 + 3.0 * s;
          color = color + (voronoi_cell_color(dims, cell + off) - color) * h - correction;
          pos = pos + (point - pos) * h - correction;
        }
      }
    }
    o.distance = dist;
    o.color = color;
    o.position = cell_f + pos;
    if (dims == 2) {
      o.position.z = 0.0;
    }
    return o;
  }
  bool f2 = feature == NODE_VORONOI_F2;
  float best = 3.4e38, second = 3.4e38;
  ivec3 best_off = ivec3(0), second_off = ivec3(0);
  vec3 best_pos = vec3(0.0), second_pos = vec3(0.0);
  for (int k = -reach_z; k <= reach_z; k++) {
    for (int j = -1; j <= 1; j++) {
      for (int i = -1; i <= 1; i++) {
        ivec3 off = ivec3(i, j, k);
        vec3 point = vec3(off) + voronoi_point_hash(dims, cell + off) * rand;
        float dp = voronoi_distance(point, local, metric, e, !f2);
        if (dp < best) {
          second = best;
          second_off = best_off;
          second_pos = best_pos;
          best = dp;
          best_off = off;
          best_pos = point;
        }
        else if (dp < second) {
          second = dp;
          second_off = off;
          second_pos = point;
        }
      }
    }
  }
  if (f2) {
    o.distance = second;
    o.color = voronoi_cell_color(dims, cell + second_off);
    o.position = second_pos + cell_f;
  }
  else {
    o.distance = voronoi_distance(best_pos, local, metric, e, false);
    o.color = voronoi_cell_color(dims, cell + best_off);
    o.position = best_pos + cell_f;
  }
  if (dims == 2) {
    o.position.z = 0.0;
  }
  return o;
}

/* The feature point nearest the point `local` of `cell` (squared distance), and its cell offset:
 * where Distance to Edge and N-Sphere Radius start. */
vec3 voronoi_closest(int dims, float rand, ivec3 cell, vec3 local, out ivec3 closest_off)
{
  int reach_z = dims == 3 ? 1 : 0;
  vec3 closest = vec3(0.0);
  closest_off = ivec3(0);
  float best = 3.4e38;
  for (int k = -reach_z; k <= reach_z; k++) {
    for (int j = -1; j <= 1; j++) {
      for (int i = -1; i <= 1; i++) {
        ivec3 off = ivec3(i, j, k);
        vec3 point = vec3(off) + voronoi_point_hash(dims, cell + off) * rand;
        vec3 d = point - local;
        if (dot(d, d) < best) {
          best = dot(d, d);
          closest = point;
          closest_off = off;
        }
      }
    }
  }
  return closest;
}

/* voronoi_distance_to_edge */
float voronoi_edge(int dims, float rand, vec3 coord)
{
  vec3 cell_f = floor(coord);
  vec3 local = coord - cell_f;
  ivec3 cell = ivec3(cell_f);
  int reach_z = dims == 3 ? 1 : 0;
  ivec3 unused;
  vec3 closest = voronoi_closest(dims, rand, cell, local, unused) - local;
  float edge = 3.4e38;
  for (int k = -reach_z; k <= reach_z; k++) {
    for (int j = -1; j <= 1; j++) {
      for (int i = -1; i <= 1; i++) {
        ivec3 off = ivec3(i, j, k);
        vec3 v = vec3(off) + voronoi_point_hash(dims, cell + off) * rand - local;
        vec3 perpendicular = v - closest;
        if (dot(perpendicular, perpendicular) > 0.0001) {
          edge = min(edge, dot((closest + v) / 2.0, normalize(perpendicular)));
        }
      }
    }
  }
  return edge;
}

/* voronoi_n_sphere_radius */
float voronoi_radius(int dims, float rand, vec3 coord)
{
  vec3 cell_f = floor(coord);
  vec3 local = coord - cell_f;
  ivec3 cell = ivec3(cell_f);
  int reach_z = dims == 3 ? 1 : 0;
  ivec3 closest_off;
  vec3 closest = voronoi_closest(dims, rand, cell, local, closest_off);
  float best = 3.4e38;
  vec3 neighbour = vec3(0.0);
  for (int k = -reach_z; k <= reach_z; k++) {
    for (int j = -1; j <= 1; j++) {
      for (int i = -1; i <= 1; i++) {
        if (i == 0 && j == 0 && k == 0) {
          continue;
        }
        ivec3 off = ivec3(i, j, k) + closest_off;
        vec3 point = vec3(off) + voronoi_point_hash(dims, cell + off) * rand;
        vec3 d = closest - point;
        if (dot(d, d) < best) {
          best = dot(d, d);
          neighbour = point;
        }
      }
    }
  }
  return distance(neighbour, closest) / 2.0;
}

/* The node: its inputs clamped as Cycles clamps them, octaves added as fractal_voronoi_x_fx and
 * fractal_voronoi_distance_to_edge add them. */
VoronoiOut node_voronoi(int dims, int feature, int metric, int normalize, vec3 vector, float w,
                        float scale, float detail, float roughness, float lacunarity,
                        float smoothness, float e, float rand)
{
  detail = clamp(isnan(detail) ? 0.0 : detail, 0.0, 15.0);
  roughness = clamp(roughness, 0.0, 1.0);
  rand = clamp(rand, 0.0, 1.0);
  float s = clamp(smoothness / 2.0, 0.0, 0.5);
  vec3 coord = vector * scale;
  if (dims == 2) {
    coord.z = 0.0;
  }
  VoronoiOut o;
  o.distance = 0.0;
  o.color = vec3(0.0);
  o.position = vec3(0.0);
  o.radius = 0.0;
  o.w = 0.0;
  if (feature == NODE_VORONOI_N_SPHERE_RADIUS) {
    o.radius = voronoi_radius(dims, rand, coord);
    return o;
  }
  float half_cell = 0.5 + 0.5 * rand;
  bool zero_input = detail == 0.0 || roughness == 0.0;
  float remainder = detail - floor(detail);
  float amplitude = 1.0, octave_scale = 1.0;
  if (feature == NODE_VORONOI_DISTANCE_TO_EDGE) {
    float max_amplitude = half_cell, dist = 8.0;
    for (int i = 0; i <= 16; i++) {
      if (float(i) > ceil(detail)) {
        break;
      }
      float d = voronoi_edge(dims, rand, coord * octave_scale);
      if (zero_input) {
        dist = d;
        break;
      }
      float lerp_amplitude = max_amplitude + (half_cell / octave_scale - max_amplitude) * amplitude;
      float lerp_distance = dist + (min(dist, d / octave_scale) - dist) * amplitude;
      if (float(i) <= detail) {
        max_amplitude = lerp_amplitude;
        dist = lerp_distance;
        octave_scale *= lacunarity;
        amplitude *= roughness;
      }
      else if (remainder != 0.0) {
        max_amplitude = max_amplitude + (lerp_amplitude - max_amplitude) * remainder;
        dist = dist + (min(dist, lerp_distance) - dist) * remainder;
      }
    }
    o.distance = normalize != 0 ? dist / max_amplitude : dist;
    return o;
  }
  int chosen = (feature == NODE_VORONOI_SMOOTH_F1 && s == 0.0) ? NODE_VORONOI_F1 : feature;
  vec3 corner = dims == 2 ? vec3(half_cell, half_cell, 0.0) : vec3(half_cell);
  float max_distance = voronoi_distance(vec3(0.0), corner, metric, e, false) *
                       (feature == NODE_VORONOI_F2 ? 2.0 : 1.0);
  float max_amplitude = 0.0;
  for (int i = 0; i <= 16; i++) {
    if (float(i) > ceil(detail)) {
      break;
    }
    VoronoiOut octave = voronoi_octave(dims, chosen, metric, e, rand, s, coord * octave_scale);
    if (zero_input) {
      max_amplitude = 1.0;
      o = octave;
      break;
    }
    vec3 toward = o.position + (octave.position / octave_scale - o.position) * amplitude;
    if (float(i) <= detail) {
      max_amplitude += amplitude;
      o.distance += octave.distance * amplitude;
      o.color += octave.color * amplitude;
      o.position = toward;
      octave_scale *= lacunarity;
      amplitude *= roughness;
    }
    else if (remainder != 0.0) {
      max_amplitude += amplitude * remainder;
      o.distance += octave.distance * amplitude * remainder;
      o.color += octave.color * amplitude * remainder;
      o.position = o.position + (toward - o.position) * remainder;
    }
  }
  if (normalize != 0) {
    o.distance /= max_amplitude * max_distance;
    o.color /= max_amplitude;
  }
  o.position = vec3(scale != 0.0 ? o.position / scale : vec3(0.0));
  o.radius = 0.0;
  o.w = 0.0;
  return o;
}

/* lookup3 for one, two and four words (Cycles hash_uint, hash_uint2, hash_uint4). */
void node_hash_final(inout uint a, inout uint b, inout uint c)
{
  c ^= b; c -= node_rot(b, 14);
  a ^= c; a -= node_rot(c, 11);
  b ^= a; b -= node_rot(a, 25);
  c ^= b; c -= node_rot(b, 16);
  a ^= c; a -= node_rot(c, 4);
  b ^= a; b -= node_rot(a, 14);
  c ^= b; c -= node_rot(b, 24);
}

uint node_hash_uint(uint kx)
{
  uint a = 0xdeadbeefu + (1u << 2) + 13u;
  uint b = a, c = a;
  a += kx;
  node_hash_final(a, b, c);
  return c;
}

uint node_hash_uint2(uint kx, uint ky)
{
  uint a = 0xdeadbeefu + (2u << 2) + 13u;
  uint b = a, c = a;
  b += ky; a += kx;
  node_hash_final(a, b, c);
  return c;
}

uint node_hash_uint4(uint kx, uint ky, uint kz, uint kw)
{
  uint a = 0xdeadbeefu + (4u << 2) + 13u;
  uint b = a, c = a;
  a += kx; b += ky; c += kz;
  a -= c; a ^= node_rot(c, 4); c += b;
  b -= a; b ^= node_rot(a, 6); a += c;
  c -= b; c ^= node_rot(b, 8); b += a;
  a -= c; a ^= node_rot(c, 16); c += b;
  b -= a; b ^= node_rot(a, 19); a += c;
  c -= b; c ^= node_rot(b, 4); b += a;
  a += kw;
  node_hash_final(a, b, c);
  return c;
}

uint node_hash_uint3(uint kx, uint ky, uint kz)
{
  uint a = 0xdeadbeefu + (3u << 2) + 13u;
  uint b = a, c = a;
  c += kz; b += ky; a += kx;
  node_hash_final(a, b, c);
  return c;
}

float node_hash_unit(uint h) { return float(h) * (1.0 / 4294967295.0); }

/* The White Noise texture (twin: core/patterns.py node_white_noise): the hash of the input's
 * float bits; Color's green and blue with extra words, or in 4D the words reordered. */
vec3 node_white_noise_color(int dimensions, vec3 v, float w)
{
  uint x = floatBitsToUint(v.x), y = floatBitsToUint(v.y), z = floatBitsToUint(v.z);
  uint t = floatBitsToUint(w), one = floatBitsToUint(1.0), two = floatBitsToUint(2.0);
  if (dimensions == 1) {
    return vec3(node_hash_unit(node_hash_uint(t)), node_hash_unit(node_hash_uint2(t, one)),
                node_hash_unit(node_hash_uint2(t, two)));
  }
  if (dimensions == 2) {
    return vec3(node_hash_unit(node_hash_uint2(x, y)), node_hash_unit(node_hash_uint3(x, y, one)),
                node_hash_unit(node_hash_uint3(x, y, two)));
  }
  if (dimensions == 3) {
    return vec3(node_hash_unit(node_hash_uint3(x, y, z)), node_hash_unit(node_hash_uint4(x, y, z, one)),
                node_hash_unit(node_hash_uint4(x, y, z, two)));
  }
  return vec3(node_hash_unit(node_hash_uint4(x, y, z, t)), node_hash_unit(node_hash_uint4(z, x, t, y)),
              node_hash_unit(node_hash_uint4(t, z, y, x)));
}

float node_white_noise_value(int dimensions, vec3 v, float w)
{
  return node_white_noise_color(dimensions, v, w).x;
}

float node_grad3(uint hash, float x, float y, float z)
{
  uint h = hash & 15u;
  float u = h < 8u ? x : y;
  float vt = (h == 12u || h == 14u) ? x : z;
  float v = h < 4u ? y : vt;
  return ((h & 1u) != 0u ? -u : u) + ((h & 2u) != 0u ? -v : v);
}

float node_perlin_3d(vec3 p)
{
  vec3 cell = floor(p);
  vec3 f = p - cell;
  ivec3 i = ivec3(cell);
  vec3 w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
  float c[8];
  for (int k = 0; k < 8; k++) {
    ivec3 d = ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1);
    uvec3 corner = uvec3(i + d);
    c[k] = node_grad3(node_hash_uint3(corner.x, corner.y, corner.z), f.x - float(d.x),
                      f.y - float(d.y), f.z - float(d.z));
  }
  float bottom = mix(mix(c[0], c[1], w.x), mix(c[2], c[3], w.x), w.y);
  float top = mix(mix(c[4], c[5], w.x), mix(c[6], c[7], w.x), w.y);
  return mix(bottom, top, w.z);
}

float node_grad2(uint h, float x, float y)
{
  h &= 7u;
  float u = h < 4u ? x : y;
  float v = 2.0 * (h < 4u ? y : x);
  return ((h & 1u) != 0u ? -u : u) + ((h & 2u) != 0u ? -v : v);
}

float node_perlin_2d(vec2 p)
{
  vec2 cell = floor(p);
  vec2 f = p - cell;
  ivec2 i = ivec2(cell);
  vec2 w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
  float c[4];
  for (int k = 0; k < 4; k++) {
    ivec2 d = ivec2(k & 1, (k >> 1) & 1);
    uvec2 corner = uvec2(i + d);
    c[k] = node_grad2(node_hash_uint2(corner.x, corner.y), f.x - float(d.x), f.y - float(d.y));
  }
  return (1.0 - w.y) * (c[0] * (1.0 - w.x) + c[1] * w.x) + w.y * (c[2] * (1.0 - w.x) + c[3] * w.x);
}

float node_grad1(uint h, float x)
{
  h &= 15u;
  float g = 1.0 + float(h & 7u);
  return ((h & 8u) != 0u ? -g : g) * x;
}

float node_grad4(uint h, float x, float y, float z, float w)
{
  h &= 31u;
  float u = h < 24u ? x : y;
  float v = h < 16u ? y : z;
  float s = h < 8u ? z : w;
  return ((h & 1u) != 0u ? -u : u) + ((h & 2u) != 0u ? -v : v) + ((h & 4u) != 0u ? -s : s);
}

float node_perlin_1d(float x)
{
  float cell = floor(x);
  float f = x - cell;
  uint i = uint(int(cell));
  float t = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
  return mix(node_grad1(node_hash_uint(i), f), node_grad1(node_hash_uint(i + 1u), f - 1.0), t);
}

float node_perlin_4d(vec4 p)
{
  vec4 cell = floor(p);
  vec4 f = p - cell;
  ivec4 i = ivec4(cell);
  vec4 w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
  float c[16];
  for (int k = 0; k < 16; k++) {
    ivec4 d = ivec4(k & 1, (k >> 1) & 1, (k >> 2) & 1, (k >> 3) & 1);
    uvec4 corner = uvec4(i + d);
    c[k] = node_grad4(node_hash_uint4(corner.x, corner.y, corner.z, corner.w), f.x - float(d.x),
                      f.y - float(d.y), f.z - float(d.z), f.w - float(d.w));
  }
  for (int k = 0; k < 8; k++) {
    c[k] = mix(c[2 * k], c[2 * k + 1], w.x);
  }
  for (int k = 0; k < 4; k++) {
    c[k] = mix(c[2 * k], c[2 * k + 1], w.y);
  }
  for (int k = 0; k < 2; k++) {
    c[k] = mix(c[2 * k], c[2 * k + 1], w.z);
  }
  return mix(c[0], c[1], w.w);
}

/* Cycles snoise_1d … snoise_4d (twin: snoise): repeated every 100000, half a cell further from
 * 10⁶ on (its precision correction). A 1D point is p.x, a 2D one p.xy, a 3D one p.xyz. */
float node_snoise(int dims, vec4 p)
{
  vec4 correction = 0.5 * vec4(greaterThanEqual(abs(p), vec4(1000000.0)));
  p = vec4(c_fmod(p.x, 100000.0), c_fmod(p.y, 100000.0), c_fmod(p.z, 100000.0),
           c_fmod(p.w, 100000.0)) + correction;
  if (dims == 1) {
    return 0.2500 * node_perlin_1d(p.x);
  }
  if (dims == 2) {
    return 0.6616 * node_perlin_2d(p.xy);
  }
  return dims == 4 ? 0.8344 * node_perlin_4d(p) : 0.9820 * node_perlin_3d(p.xyz);
}

float node_snoise_3d(vec3 p)
{
  return node_snoise(3, vec4(p, 0.0));
}

/* Cycles' fractal noises (twin: noise_fractal). */
float node_noise_fractal(int dims, int type, vec4 p, float detail, float roughness,
                         float lacunarity, float offset, float gain, int normalize)
{
  int octaves = int(floor(detail));
  float rmd = detail - floor(detail);
  if (type == NODE_NOISE_FBM) {
    float fscale = 1.0, amp = 1.0, maxamp = 0.0, sum = 0.0;
    for (int i = 0; i <= 15; i++) {
      if (i > octaves) {
        break;
      }
      sum += node_snoise(dims, fscale * p) * amp;
      maxamp += amp;
      amp *= roughness;
      fscale *= lacunarity;
    }
    float plain = normalize != 0 ? 0.5 * sum / maxamp + 0.5 : sum;
    if (rmd == 0.0) {
      return plain;
    }
    float sum2 = sum + node_snoise(dims, fscale * p) * amp;
    float more = normalize != 0 ? 0.5 * sum2 / (maxamp + amp) + 0.5 : sum2;
    return mix(plain, more, rmd);
  }
  if (type == NODE_NOISE_MULTIFRACTAL) {
    float value = 1.0, pwr = 1.0;
    for (int i = 0; i <= 15; i++) {
      if (i > octaves) {
        break;
      }
      value *= pwr * node_snoise(dims, p) + 1.0;
      pwr *= roughness;
      p *= lacunarity;
    }
    return rmd != 0.0 ? value * (rmd * pwr * node_snoise(dims, p) + 1.0) : value;
  }
  if (type == NODE_NOISE_HETERO_TERRAIN) {
    float pwr = roughness;
    float value = offset + node_snoise(dims, p);
    p *= lacunarity;
    for (int i = 1; i <= 15; i++) {
      if (i > octaves) {
        break;
      }
      value += (node_snoise(dims, p) + offset) * pwr * value;
      pwr *= roughness;
      p *= lacunarity;
    }
    return rmd != 0.0 ? value + rmd * (node_snoise(dims, p) + offset) * pwr * value : value;
  }
  if (type == NODE_NOISE_HYBRID_MULTIFRACTAL) {
    float pwr = 1.0, value = 0.0, weight = 1.0;
    for (int i = 0; i <= 15; i++) {
      if (!(weight > 0.001) || i > octaves) {
        break;
      }
      weight = min(weight, 1.0);
      float signal = (node_snoise(dims, p) + offset) * pwr;
      pwr *= roughness;
      value += weight * signal;
      weight *= gain * signal;
      p *= lacunarity;
    }
    if (rmd != 0.0 && weight > 0.001) {
      value += rmd * min(weight, 1.0) * (node_snoise(dims, p) + offset) * pwr;
    }
    return value;
  }
  /* NODE_NOISE_RIDGED_MULTIFRACTAL */
  float pwr = roughness;
  float signal = offset - abs(node_snoise(dims, p));
  signal *= signal;
  float value = signal;
  for (int i = 1; i <= 15; i++) {
    if (i > octaves) {
      break;
    }
    p *= lacunarity;
    float weight = clamp(signal * gain, 0.0, 1.0);
    signal = offset - abs(node_snoise(dims, p));
    signal *= signal * weight;
    value += signal * pwr;
    pwr *= roughness;
  }
  return value;
}

float node_noise_fbm(vec3 p, float detail, float roughness, float lacunarity, int normalize)
{
  return node_noise_fractal(3, NODE_NOISE_FBM, vec4(p, 0.0), detail, roughness, lacunarity, 0.0,
                            1.0, normalize);
}

/* Noise offset `seed` (Cycles random_float_offset and random_float2/3/4_offset). */
vec4 node_noise_offset(int dims, int seed)
{
  if (dims == 1) {
    return vec4(seed == 0 ? NOISE_OFFSET1D_0 : seed == 1 ? NOISE_OFFSET1D_1 : NOISE_OFFSET1D_2,
                0.0, 0.0, 0.0);
  }
  if (seed == 0) return vec4(NOISE_OFFSET_0_X, NOISE_OFFSET_0_Y, NOISE_OFFSET_0_Z, NOISE_OFFSET_0_W);
  if (seed == 1) return vec4(NOISE_OFFSET_1_X, NOISE_OFFSET_1_Y, NOISE_OFFSET_1_Z, NOISE_OFFSET_1_W);
  if (seed == 2) return vec4(NOISE_OFFSET_2_X, NOISE_OFFSET_2_Y, NOISE_OFFSET_2_Z, NOISE_OFFSET_2_W);
  if (seed == 3) return vec4(NOISE_OFFSET_3_X, NOISE_OFFSET_3_Y, NOISE_OFFSET_3_Z, NOISE_OFFSET_3_W);
  if (seed == 4) return vec4(NOISE_OFFSET_4_X, NOISE_OFFSET_4_Y, NOISE_OFFSET_4_Z, NOISE_OFFSET_4_W);
  return vec4(NOISE_OFFSET_5_X, NOISE_OFFSET_5_Y, NOISE_OFFSET_5_Z, NOISE_OFFSET_5_W);
}

/* The Noise texture (twin: node_noise): (Fac, Color) as one vec4. Its point: W (1D), the
 * vector's x, y (2D), x, y, z (3D), or all four with W (4D), times scale. */
vec4 node_noise(int dims, int type, vec3 v, float w, float scale, float detail, float roughness,
                float lacunarity, float offset, float gain, float distortion, int normalize)
{
  vec4 p = dims == 1 ? vec4(w, 0.0, 0.0, 0.0) : vec4(v, dims == 4 ? w : 0.0);
  p *= scale;
  if (dims == 2) {
    p.z = 0.0;
  }
  if (distortion != 0.0) {
    vec4 moved = vec4(0.0);
    for (int k = 0; k < 4; k++) {
      if (k < dims) {
        moved[k] = node_snoise(dims, p + node_noise_offset(dims, k));
      }
    }
    p += distortion * moved;
  }
  detail = clamp(detail, 0.0, 15.0);
  roughness = max(roughness, 0.0);
  float value = node_noise_fractal(dims, type, p, detail, roughness, lacunarity, offset, gain, normalize);
  return vec4(value, value,
              node_noise_fractal(dims, type, p + node_noise_offset(dims, dims), detail, roughness,
                                 lacunarity, offset, gain, normalize),
              node_noise_fractal(dims, type, p + node_noise_offset(dims, dims + 1), detail, roughness,
                                 lacunarity, offset, gain, normalize));
}

/* A sample's threshold for hashed opacity: uniform in [0, 1), from the lookup3 hash of its
 * position in its target and a salt (twin: core/patterns.py alpha_hash). */
float alpha_hash(vec2 frag, uint salt)
{
  uvec2 p = uvec2(floor(frag));
  return float(node_hash_uint3(p.x, p.y, salt) >> 8u) / 16777216.0;
}

/* The Wave texture at p = vector · scale (twin: core/patterns.py node_wave). */
float node_wave(int rings, int direction, int profile, vec3 p, float distortion, float detail,
                float dscale, float droughness, float phase)
{
  p = (p + 0.000001) * 0.999999;
  float n;
  if (rings == 0) {
    n = direction == NODE_WAVE_DIAGONAL ? (p.x + p.y + p.z) * 10.0 : p[direction] * 20.0;
  }
  else {
    vec3 mask = direction == NODE_WAVE_X ? vec3(0.0, 1.0, 1.0) :
                direction == NODE_WAVE_Y ? vec3(1.0, 0.0, 1.0) :
                direction == NODE_WAVE_Z ? vec3(1.0, 1.0, 0.0) : vec3(1.0);
    n = length(p * mask) * 20.0;
  }
  n += phase;
  if (distortion != 0.0) {
    n += distortion * (node_noise_fbm(p * dscale, detail, droughness, 2.0, 1) * 2.0 - 1.0);
  }
  if (profile == NODE_WAVE_PROFILE_SIN) {
    return 0.5 + 0.5 * sin(n - 0.5 * PI);
  }
  n /= 2.0 * PI;
  if (profile == NODE_WAVE_PROFILE_SAW) {
    return n - floor(n);
  }
  return abs(n - floor(n + 0.5)) * 2.0;
}

vec3 node_unpremultiply(vec4 c)
{
  return (c.a > 0.0 && c.a < 1.0) ? c.rgb / c.a : c.rgb;
}

float node_fresnel(float ior, Sample g)
{
  return fresnel_exact(dot(g.n, g.v), max(ior, 1e-5), 0.0);
}

float node_layer_weight(int fresnel, float blend, Sample g)
{
  float cos_v = dot(g.n, g.v);
  if (fresnel != 0) {
    return fresnel_exact(cos_v, 1.0 / max(1.0 - blend, 1e-5), 0.0);
  }
  float f = abs(cos_v);
  if (blend != 0.5) {
    float b = clamp(blend, 0.0, 1.0 - 1e-5);
    f = pow(f, b < 0.5 ? 2.0 * b : 0.5 / (1.0 - b));
  }
  return 1.0 - f;
}
