"""Node programs: the shader-node graph that drives a BSDF input, compiled for the GPU and
evaluated by its numpy twin, without bpy.

A material input fed by texture and converter nodes (Texture Coordinate, Mapping, Math, Mix,
Color Ramp, Brick, Checker, …) becomes a `Program`: a list of `Node`s in evaluation order, each
an operation on earlier nodes' values (a float or an RGB/XYZ triple) with its static settings.
`export/patterns.py` builds programs from Blender's node trees; here they are evaluated
per shading sample two ways that must agree: `glsl_programs` writes one GLSL function per program
(`vec3 pattern_<i>(Sample g)`, calling shaders/patterns.glsl) and the dispatcher `pattern_rgb`
that materials.glsl reads a texture index through; `evaluate` is the numpy twin (the CPU's light
paths read albedos with it). The node formulas are Cycles' SVM nodes
(intern/cycles/kernel/svm/math_util.h, mix.h, mapping.h, map_range.h, ramp.h, checker.h,
gradient.h, brick.h, fresnel.h), named after them; tests/test_patterns.py holds GLSL and numpy
together and both to Cycles' renders.

A texture index below `PATTERN_BASE` is an image (core/textures.py); `PATTERN_BASE + i` is
program i of `Scene.patterns`. Identical programs are one program (`PatternTable.add`), so a
material copied a hundred times compiles once.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .color import LUMINANCE_WEIGHTS
from . import textures

PATTERN_BASE = 1 << 16       # texture indices from here on are programs, below are images
FLT_EPSILON = float(np.finfo(np.float32).eps)
RAMP_TABLE_SIZE = 256        # Cycles bakes a Color Ramp or a curve into RAMP_TABLE_SIZE + 1 entries
                             # at i / RAMP_TABLE_SIZE (blender/util.h colorramp_to_array)

MATH_OPS = ('ADD', 'SUBTRACT', 'MULTIPLY', 'DIVIDE', 'MULTIPLY_ADD', 'POWER', 'LOGARITHM', 'SQRT',
            'INVERSE_SQRT', 'ABSOLUTE', 'EXPONENT', 'MINIMUM', 'MAXIMUM', 'LESS_THAN',
            'GREATER_THAN', 'SIGN', 'COMPARE', 'SMOOTH_MIN', 'SMOOTH_MAX', 'ROUND', 'FLOOR', 'CEIL',
            'TRUNC', 'FRACT', 'MODULO', 'FLOORED_MODULO', 'WRAP', 'SNAP', 'PINGPONG', 'SINE',
            'COSINE', 'TANGENT', 'ARCSINE', 'ARCCOSINE', 'ARCTANGENT', 'ARCTAN2', 'SINH', 'COSH',
            'TANH', 'RADIANS', 'DEGREES')
VECTOR_OPS = ('ADD', 'SUBTRACT', 'MULTIPLY', 'DIVIDE', 'MULTIPLY_ADD', 'CROSS_PRODUCT', 'PROJECT',
              'REFLECT', 'FACEFORWARD', 'SCALE', 'NORMALIZE', 'SNAP', 'FLOOR', 'CEIL', 'MODULO',
              'WRAP', 'FRACTION', 'ABSOLUTE', 'MINIMUM', 'MAXIMUM', 'SINE', 'COSINE', 'TANGENT',
              'POWER', 'SIGN', 'REFRACT')
VECTOR_VALUE_OPS = ('DOT_PRODUCT', 'DISTANCE', 'LENGTH')
BLEND_TYPES = ('MIX', 'ADD', 'MULTIPLY', 'SUBTRACT', 'SCREEN', 'DIVIDE', 'DIFFERENCE', 'EXCLUSION',
               'DARKEN', 'LIGHTEN', 'OVERLAY', 'DODGE', 'BURN', 'HUE', 'SATURATION', 'VALUE',
               'COLOR', 'SOFT_LIGHT', 'LINEAR_LIGHT')
MAPPING_TYPES = ('POINT', 'TEXTURE', 'VECTOR', 'NORMAL')
MAP_RANGE_TYPES = ('LINEAR', 'STEPPED', 'SMOOTHSTEP', 'SMOOTHERSTEP')
GRADIENT_TYPES = ('LINEAR', 'QUADRATIC', 'EASING', 'DIAGONAL', 'RADIAL', 'QUADRATIC_SPHERE',
                  'SPHERICAL')
COLOR_MODES = ('RGB', 'HSV', 'HSL')
COORDINATES = ('UV', 'GENERATED', 'OBJECT', 'NORMAL', 'REFLECTION', 'SHADING_NORMAL')
NORMAL_MAP_SPACES = ('TANGENT', 'OBJECT', 'WORLD', 'BLENDER_OBJECT', 'BLENDER_WORLD')

_CONSTANT_OPS = ('value', 'color')   # read from a program's constants table in GLSL
# What each operation yields: 'f' a float, 'v' a triple (colour or vector).
_FLOAT_OPS = {'value', 'math', 'mix_float', 'vector_value', 'luminance', 'average', 'component',
              'clamp', 'map_range', 'ramp_alpha', 'gradient', 'checker_fac', 'brick_fac',
              'image_alpha', 'fresnel', 'layer_weight', 'one_minus', 'noise_fac', 'wave',
              'white_noise_fac', 'magic_fac', 'float_curve', 'voronoi_fac', 'object_info_value'}


def glsl_constants() -> dict[str, int]:
    """The operation codes shaders/patterns.glsl switches on, by name (the constants header)."""
    out = {}
    for prefix, names in (("NODE_MATH_", MATH_OPS), ("NODE_VECTOR_", VECTOR_OPS),
                          ("NODE_VECTOR_VALUE_", VECTOR_VALUE_OPS), ("NODE_BLEND_", BLEND_TYPES),
                          ("NODE_MAPPING_", MAPPING_TYPES), ("NODE_MAP_RANGE_", MAP_RANGE_TYPES),
                          ("NODE_GRADIENT_", GRADIENT_TYPES), ("NODE_COLOR_", COLOR_MODES),
                          ("NODE_NORMAL_MAP_", NORMAL_MAP_SPACES), ("NODE_WAVE_", WAVE_DIRECTIONS),
                          ("NODE_VORONOI_", VORONOI_FEATURES), ("NODE_VORONOI_", VORONOI_METRICS),
                          ("NODE_NOISE_", NOISE_TYPES), ("NODE_ROTATE_", ROTATE_TYPES),
                          ("NODE_WAVE_PROFILE_", WAVE_PROFILES)):
        out.update({prefix + name: i for i, name in enumerate(names)})
    out.update({"PATTERN_" + name: i for i, name in enumerate(COORDINATES)})
    for seed in range(6):
        for axis, value in enumerate(random_float_offsets(float(seed), 4)):
            out[f"NOISE_OFFSET_{seed}_{'XYZW'[axis]}"] = float(value)
    for seed in range(3):
        out[f"NOISE_OFFSET1D_{seed}"] = float(random_float_offset(float(seed)))
    out["PATTERN_BASE"] = PATTERN_BASE
    return out


@dataclass(frozen=True)
class Node:
    """One operation: `op`, the earlier nodes it reads (`args`, indices into the program) and its
    static settings (`params`: mode names, numbers, an image index)."""
    op: str
    args: tuple = ()
    params: tuple = ()

    @property
    def is_float(self) -> bool:
        return self.op in _FLOAT_OPS


@dataclass
class Program:
    """Nodes in evaluation order; the program's value is node `output` as RGB. Built with `add`,
    which returns an existing node's index for an identical node."""
    nodes: list = field(default_factory=list)
    output: int = -1
    _index: dict = field(default_factory=dict, repr=False, compare=False)

    def add(self, op: str, *args: int, params: tuple = ()) -> int:
        node = Node(op, tuple(int(a) for a in args), tuple(params))
        if node not in self._index:
            self.nodes.append(node)
            self._index[node] = len(self.nodes) - 1
        return self._index[node]

    def value(self, v: float) -> int:
        return self.add('value', params=(float(v),))

    def color(self, rgb) -> int:
        return self.add('color', params=tuple(float(c) for c in rgb))

    def as_float(self, i: int, vector: bool = False) -> int:
        """Node i as a float, as Cycles converts: a colour by its luminance, a vector by the mean
        of its components."""
        if self.nodes[i].is_float:
            return i
        return self.add('average' if vector else 'luminance', i)

    def as_triple(self, i: int) -> int:
        return self.add('broadcast', i) if self.nodes[i].is_float else i

    def clamped(self, low: float, high: float | None = None) -> 'Program':
        """This program with its colour clamped to [low, high] (high None: only below), as
        Cycles clamps the Principled base colour (at 0 for the diffuse, at 1 for a metal's F0)."""
        program = Program()
        out = program.as_triple(program.include(self))
        scale = program.value(1.0)
        for op, bound in (('MAXIMUM', low), ('MINIMUM', high)):
            if bound is not None:
                out = program.add('vector', out, program.color((bound,) * 3), out, scale, params=(op,))
        program.output = out
        return program

    def include(self, other: Program) -> int:
        """Another program's nodes appended (shared ones once): the index of its output here."""
        mapping = {}
        for j, node in enumerate(other.nodes):
            mapping[j] = self.add(node.op, *(mapping[a] for a in node.args), params=node.params)
        return mapping[other.output]

    def key(self) -> tuple:
        return (tuple(self.nodes), self.output)

    def shape(self) -> tuple:
        """What the program's GLSL depends on: its nodes without their Value and RGB numbers,
        which the GLSL reads from the program's constants table (`constants`), so programs that
        differ only in those share one function, and editing a number compiles nothing."""
        return (tuple(Node(n.op, n.args, () if n.op in _CONSTANT_OPS else n.params)
                      for n in self.nodes), self.output)

    def constants(self) -> np.ndarray:
        """(k, 4) the numbers of its Value and RGB nodes in node order (a value in x)."""
        rows = [(tuple(n.params) + (0.0,) * 4)[:4] if n.op == 'color' else (n.params[0], 0.0, 0.0, 0.0)
                for n in self.nodes if n.op in _CONSTANT_OPS]
        return np.array(rows, np.float64).reshape(-1, 4)

    def uses(self, op: str) -> bool:
        return any(n.op == op for n in self.nodes)


# --- the node formulas (numpy twins of shaders/patterns.glsl) ---------------------------------

def safe_divide(a, b):
    """a / b, 0 where b is 0 (Cycles safe_divide)."""
    b = np.asarray(b, np.float64)
    return np.where(b != 0.0, np.asarray(a, np.float64) / np.where(b != 0.0, b, 1.0), 0.0)


def _fmod(a, b):
    """C's fmodf: the remainder with the sign of a (GLSL's mod floors instead)."""
    return a - b * np.trunc(safe_divide(a, b))


def wrap(value, high, low):
    """Cycles wrapf(value, max, min): value wrapped into [min, max), min for an empty range."""
    span = high - low
    return np.where(span != 0.0, value - span * np.floor(safe_divide(value - low, span)), low)


def _safe_pow(a, b):
    """Cycles safe_powf: 0 for a negative base with a fractional exponent, pow(0, y) = 0 for y != 0."""
    a, b = np.broadcast_arrays(np.asarray(a, np.float64), np.asarray(b, np.float64))
    integer = b == np.trunc(b)
    with np.errstate(all="ignore"):
        magnitude = np.power(np.abs(a), b)
    odd = integer & (np.mod(np.abs(b), 2.0) == 1.0)
    signed = np.where((a < 0.0) & odd, -magnitude, magnitude)
    out = np.where((a < 0.0) & ~integer, 0.0, signed)
    out = np.where(b == 0.0, 1.0, np.where(a == 0.0, 0.0, out))
    return out


def _smooth_min(a, b, k):
    h = safe_divide(np.maximum(k - np.abs(a - b), 0.0), k)
    return np.where(k != 0.0, np.minimum(a, b) - h * h * h * k * (1.0 / 6.0), np.minimum(a, b))


def node_math(op: str, a, b, c):
    """The Math node (Cycles svm_math)."""
    a, b, c = (np.asarray(x, np.float64) for x in (a, b, c))
    with np.errstate(all="ignore"):
        if op == 'ADD': return a + b
        if op == 'SUBTRACT': return a - b
        if op == 'MULTIPLY': return a * b
        if op == 'DIVIDE': return safe_divide(a, b)
        if op == 'MULTIPLY_ADD': return a * b + c
        if op == 'POWER': return _safe_pow(a, b)
        if op == 'LOGARITHM':
            ok = (a > 0.0) & (b > 0.0)
            return np.where(ok, safe_divide(np.log(np.where(ok, a, 1.0)), np.log(np.where(ok, b, 2.0))), 0.0)
        if op == 'SQRT': return np.where(a > 0.0, np.sqrt(np.maximum(a, 0.0)), 0.0)
        if op == 'INVERSE_SQRT': return np.where(a > 0.0, 1.0 / np.sqrt(np.where(a > 0.0, a, 1.0)), 0.0)
        if op == 'ABSOLUTE': return np.abs(a)
        if op == 'EXPONENT': return np.exp(a)
        if op == 'MINIMUM': return np.minimum(a, b)
        if op == 'MAXIMUM': return np.maximum(a, b)
        if op == 'LESS_THAN': return (a < b).astype(np.float64)
        if op == 'GREATER_THAN': return (a > b).astype(np.float64)
        if op == 'SIGN': return np.sign(a)
        if op == 'COMPARE': return (np.abs(a - b) <= np.maximum(c, FLT_EPSILON)).astype(np.float64)
        if op == 'SMOOTH_MIN': return _smooth_min(a, b, c)
        if op == 'SMOOTH_MAX': return -_smooth_min(-a, -b, c)
        if op == 'ROUND': return np.floor(a + 0.5)
        if op == 'FLOOR': return np.floor(a)
        if op == 'CEIL': return np.ceil(a)
        if op == 'TRUNC': return np.trunc(a)
        if op == 'FRACT': return a - np.floor(a)
        if op == 'MODULO': return np.where(b != 0.0, _fmod(a, b), 0.0)
        if op == 'FLOORED_MODULO': return np.where(b != 0.0, a - np.floor(safe_divide(a, b)) * b, 0.0)
        if op == 'WRAP': return wrap(a, b, c)
        if op == 'SNAP': return np.floor(safe_divide(a, b)) * b
        if op == 'PINGPONG':
            x = safe_divide(a - b, b * 2.0)
            return np.where(b != 0.0, np.abs((x - np.floor(x)) * b * 2.0 - b), 0.0)
        if op == 'SINE': return np.sin(a)
        if op == 'COSINE': return np.cos(a)
        if op == 'TANGENT': return np.tan(a)
        if op == 'ARCSINE': return np.arcsin(np.clip(a, -1.0, 1.0))
        if op == 'ARCCOSINE': return np.arccos(np.clip(a, -1.0, 1.0))
        if op == 'ARCTANGENT': return np.arctan(a)
        if op == 'ARCTAN2': return np.arctan2(a, b)
        if op == 'SINH': return np.sinh(a)
        if op == 'COSH': return np.cosh(a)
        if op == 'TANH': return np.tanh(a)
        if op == 'RADIANS': return a * (np.pi / 180.0)
        if op == 'DEGREES': return a * (180.0 / np.pi)
    raise ValueError(f"unknown math operation {op!r}")


def _normalize(v):
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(length > 0.0, v / np.where(length > 0.0, length, 1.0), 0.0)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def node_vector_math(op: str, a, b, c, scale):
    """The Vector Math node's vector results (Cycles svm_vector_math)."""
    a, b, c = (np.asarray(x, np.float64) for x in (a, b, c))
    scale = np.asarray(scale, np.float64)[..., None]
    with np.errstate(all="ignore"):
        if op == 'ADD': return a + b
        if op == 'SUBTRACT': return a - b
        if op == 'MULTIPLY': return a * b
        if op == 'DIVIDE': return safe_divide(a, b)
        if op == 'MULTIPLY_ADD': return a * b + c
        if op == 'CROSS_PRODUCT': return np.cross(a, b)
        if op == 'PROJECT':
            len2 = _dot(b, b)[..., None]
            return np.where(len2 != 0.0, b * safe_divide(_dot(a, b)[..., None], len2), 0.0)
        if op == 'REFLECT':
            n = _normalize(b)
            return a - 2.0 * _dot(n, a)[..., None] * n
        if op == 'FACEFORWARD': return np.where((_dot(c, b) < 0.0)[..., None], a, -a)
        if op == 'SCALE': return a * scale
        if op == 'NORMALIZE': return _normalize(a)
        if op == 'SNAP': return np.floor(safe_divide(a, b)) * b
        if op == 'FLOOR': return np.floor(a)
        if op == 'CEIL': return np.ceil(a)
        if op == 'MODULO': return np.where(b != 0.0, _fmod(a, b), 0.0)
        if op == 'WRAP': return wrap(a, b, c)
        if op == 'FRACTION': return a - np.floor(a)
        if op == 'ABSOLUTE': return np.abs(a)
        if op == 'MINIMUM': return np.minimum(a, b)
        if op == 'MAXIMUM': return np.maximum(a, b)
        if op == 'SINE': return np.sin(a)
        if op == 'COSINE': return np.cos(a)
        if op == 'TANGENT': return np.tan(a)
        if op == 'POWER': return _safe_pow(a, b)
        if op == 'SIGN': return np.sign(a)
        if op == 'REFRACT':
            n = _normalize(b)
            eta = scale
            d = _dot(n, a)[..., None]
            k = 1.0 - eta * eta * (1.0 - d * d)
            return np.where(k < 0.0, 0.0, eta * a - (eta * d + np.sqrt(np.maximum(k, 0.0))) * n)
    raise ValueError(f"unknown vector operation {op!r}")


def node_vector_value(op: str, a, b):
    """The Vector Math node's float results."""
    if op == 'DOT_PRODUCT': return _dot(a, b)
    if op == 'DISTANCE': return np.linalg.norm(a - b, axis=-1)
    if op == 'LENGTH': return np.linalg.norm(a, axis=-1)
    raise ValueError(f"unknown vector operation {op!r}")


def rgb_to_hsv(rgb):
    """Cycles rgb_to_hsv: hue in [0, 1), saturation, value (the largest channel)."""
    rgb = np.asarray(rgb, np.float64)
    cmax, cmin = rgb.max(axis=-1), rgb.min(axis=-1)
    delta = cmax - cmin
    s = np.where(cmax != 0.0, safe_divide(delta, cmax), 0.0)
    c = safe_divide(cmax[..., None] - rgb, delta[..., None])
    h = np.where(rgb[..., 0] == cmax, c[..., 2] - c[..., 1],
                 np.where(rgb[..., 1] == cmax, 2.0 + c[..., 0] - c[..., 2], 4.0 + c[..., 1] - c[..., 0]))
    h = h / 6.0
    h = np.where(h < 0.0, h + 1.0, h)
    return np.stack([np.where(s != 0.0, h, 0.0), s, cmax], axis=-1)


def hsv_to_rgb(hsv):
    """Cycles hsv_to_rgb (hue 1 is hue 0)."""
    hsv = np.asarray(hsv, np.float64)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    h = np.where(h == 1.0, 0.0, h) * 6.0
    i = np.floor(h)
    f = h - i
    p, q, t = v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f))
    choices = [np.stack(x, axis=-1) for x in ((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v))]
    out = np.stack((v, p, q), axis=-1)
    for k in range(4, -1, -1):
        out = np.where((i == k)[..., None], choices[k], out)
    return np.where((s != 0.0)[..., None], out, np.stack((v, v, v), axis=-1))


def rgb_to_hsl(rgb):
    """Cycles rgb_to_hsl."""
    rgb = np.asarray(rgb, np.float64)
    cmax, cmin = rgb.max(axis=-1), rgb.min(axis=-1)
    l = 0.5 * (cmax + cmin)
    d = cmax - cmin
    s = np.where(l > 0.5, safe_divide(d, 2.0 - cmax - cmin), safe_divide(d, cmax + cmin))
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    h = np.where(cmax == r, safe_divide(g - b, d) + np.where(g < b, 6.0, 0.0),
                 np.where(cmax == g, safe_divide(b - r, d) + 2.0, safe_divide(r - g, d) + 4.0))
    same = cmax == cmin
    return np.stack([np.where(same, 0.0, h / 6.0), np.where(same, 0.0, s), l], axis=-1)


def _hue_to_rgb(p, q, t):
    t = np.where(t < 0.0, t + 1.0, np.where(t > 1.0, t - 1.0, t))
    return np.where(t < 1 / 6, p + (q - p) * 6.0 * t, np.where(
        t < 1 / 2, q, np.where(t < 2 / 3, p + (q - p) * (2 / 3 - t) * 6.0, p)))


def hsl_to_rgb(hsl):
    """Cycles hsl_to_rgb."""
    hsl = np.asarray(hsl, np.float64)
    h, s, l = hsl[..., 0], hsl[..., 1], hsl[..., 2]
    q = np.where(l < 0.5, l * (1.0 + s), l + s - l * s)
    p = 2.0 * l - q
    out = np.stack([_hue_to_rgb(p, q, h + 1 / 3), _hue_to_rgb(p, q, h), _hue_to_rgb(p, q, h - 1 / 3)], axis=-1)
    return np.where((s == 0.0)[..., None], l[..., None], out)


def node_blend(kind: str, t, c1, c2):
    """The Mix node's colour blend modes (Cycles svm_mix_* in mix.h), t the factor."""
    c1, c2 = np.asarray(c1, np.float64), np.asarray(c2, np.float64)
    t = np.asarray(t, np.float64)[..., None]
    tm = 1.0 - t
    with np.errstate(all="ignore"):
        if kind == 'MIX': return tm * c1 + t * c2
        if kind == 'ADD': return c1 + t * c2
        if kind == 'MULTIPLY': return c1 * (tm + t * c2)
        if kind == 'SUBTRACT': return c1 - t * c2
        if kind == 'SCREEN': return 1.0 - (tm + t * (1.0 - c2)) * (1.0 - c1)
        if kind == 'DIVIDE': return np.where(c2 != 0.0, tm * c1 + t * safe_divide(c1, c2), c1)
        if kind == 'DIFFERENCE': return tm * c1 + t * np.abs(c1 - c2)
        if kind == 'EXCLUSION': return np.maximum(tm * c1 + t * (c1 + c2 - 2.0 * c1 * c2), 0.0)
        if kind == 'DARKEN': return tm * c1 + t * np.minimum(c1, c2)
        if kind == 'LIGHTEN': return tm * c1 + t * np.maximum(c1, c2)
        if kind == 'OVERLAY':
            return np.where(c1 < 0.5, c1 * (tm + 2.0 * t * c2), 1.0 - (tm + 2.0 * t * (1.0 - c2)) * (1.0 - c1))
        if kind == 'DODGE':
            tmp = 1.0 - t * c2
            return np.where(c1 != 0.0, np.where(tmp <= 0.0, 1.0, np.minimum(safe_divide(c1, tmp), 1.0)), c1)
        if kind == 'BURN':
            tmp = tm + t * c2
            return np.where(tmp <= 0.0, 0.0, np.clip(1.0 - safe_divide(1.0 - c1, tmp), 0.0, 1.0))
        if kind == 'SOFT_LIGHT':
            screen = 1.0 - (1.0 - c2) * (1.0 - c1)
            return tm * c1 + t * ((1.0 - c1) * c2 * c1 + c1 * screen)
        if kind == 'LINEAR_LIGHT': return c1 + t * (2.0 * c2 - 1.0)
        if kind in ('HUE', 'SATURATION', 'VALUE', 'COLOR'):
            hsv, hsv2 = rgb_to_hsv(c1), rgb_to_hsv(c2)
            coloured = (hsv2[..., 1] != 0.0)[..., None]
            if kind == 'HUE':
                changed = hsv.copy()
                changed[..., 0] = hsv2[..., 0]
                return np.where(coloured, tm * c1 + t * hsv_to_rgb(changed), c1)
            if kind == 'COLOR':
                changed = hsv.copy()
                changed[..., :2] = hsv2[..., :2]
                return np.where(coloured, tm * c1 + t * hsv_to_rgb(changed), c1)
            if kind == 'SATURATION':
                changed = hsv.copy()
                changed[..., 1] = tm[..., 0] * hsv[..., 1] + t[..., 0] * hsv2[..., 1]
                return np.where((hsv[..., 1] != 0.0)[..., None], hsv_to_rgb(changed), c1)
            changed = hsv.copy()
            changed[..., 2] = tm[..., 0] * hsv[..., 2] + t[..., 0] * hsv2[..., 2]
            return hsv_to_rgb(changed)
    raise ValueError(f"unknown blend type {kind!r}")


def euler_matrix(euler):
    """Cycles euler_to_transform: Rz · Ry · Rx, (..., 3, 3)."""
    e = np.asarray(euler, np.float64)
    cx, cy, cz = np.cos(e[..., 0]), np.cos(e[..., 1]), np.cos(e[..., 2])
    sx, sy, sz = np.sin(e[..., 0]), np.sin(e[..., 1]), np.sin(e[..., 2])
    rows = [[cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz],
            [cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz],
            [-sy, cy * sx, cy * cx]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def node_mapping(kind: str, vector, location, rotation, scale):
    """The Mapping node (Cycles svm_mapping)."""
    m = euler_matrix(rotation)
    v, loc, s = (np.asarray(x, np.float64) for x in (vector, location, scale))
    if kind == 'POINT':
        return np.einsum('...ij,...j->...i', m, v * s) + loc
    if kind == 'TEXTURE':
        return safe_divide(np.einsum('...ji,...j->...i', m, v - loc), s)
    if kind == 'VECTOR':
        return np.einsum('...ij,...j->...i', m, v * s)
    if kind == 'NORMAL':
        return _normalize(np.einsum('...ij,...j->...i', m, safe_divide(v, s)))
    raise ValueError(f"unknown mapping type {kind!r}")


def _smoothstep(edge0, edge1, x):
    t = np.clip(safe_divide(x - edge0, edge1 - edge0), 0.0, 1.0)
    return np.where(x < edge0, 0.0, np.where(x >= edge1, 1.0, t * t * (3.0 - 2.0 * t)))


def _smootherstep(edge0, edge1, x):
    t = np.clip(safe_divide(x - edge0, edge1 - edge0), 0.0, 1.0)
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def node_map_range(kind: str, value, from_min, from_max, to_min, to_max, steps):
    """The Map Range node on floats (Cycles svm_node_map_range); 0 for an empty source range."""
    value, from_min, from_max, to_min, to_max, steps = (
        np.asarray(x, np.float64) for x in (value, from_min, from_max, to_min, to_max, steps))
    if kind == 'LINEAR':
        factor = safe_divide(value - from_min, from_max - from_min)
    elif kind == 'STEPPED':
        factor = safe_divide(value - from_min, from_max - from_min)
        factor = np.where(steps > 0.0, np.floor(factor * (steps + 1.0)) / np.where(steps > 0.0, steps, 1.0), 0.0)
    elif kind == 'SMOOTHSTEP':
        factor = np.where(from_min > from_max, 1.0 - _smoothstep(from_max, from_min, value),
                          _smoothstep(from_min, from_max, value))
    elif kind == 'SMOOTHERSTEP':
        factor = np.where(from_min > from_max, 1.0 - _smootherstep(from_max, from_min, value),
                          _smootherstep(from_min, from_max, value))
    else:
        raise ValueError(f"unknown map range type {kind!r}")
    return np.where(from_max != from_min, to_min + factor * (to_max - to_min), 0.0)


def node_map_range_vector(kind: str, clamp: bool, value, from_min, from_max, to_min, to_max, steps):
    """The Map Range node on vectors (Cycles svm_node_vector_map_range): per component, the
    smooth steps from the clamped linear factor, the result clamped to the target range (in
    either order) with Clamp, which the smooth steps ignore."""
    value, from_min, from_max, to_min, to_max, steps = (
        np.asarray(x, np.float64) for x in (value, from_min, from_max, to_min, to_max, steps))
    factor = safe_divide(value - from_min, from_max - from_min)
    if kind == 'STEPPED':
        factor = np.where(steps > 0.0, np.floor(factor * (steps + 1.0)) / np.where(steps > 0.0, steps, 1.0), 0.0)
    elif kind in ('SMOOTHSTEP', 'SMOOTHERSTEP'):
        f = np.clip(factor, 0.0, 1.0)
        factor = (3.0 - 2.0 * f) * f * f if kind == 'SMOOTHSTEP' else f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
        clamp = False
    result = to_min + factor * (to_max - to_min)
    if clamp:
        result = np.clip(result, np.minimum(to_min, to_max), np.maximum(to_min, to_max))
    return result


BLACKBODY_RANGE = (800.0, 12000.0)   # K: Cycles' Blackbody is constant below and above


@functools.lru_cache(maxsize=1)
def blackbody_table() -> np.ndarray:
    """(RAMP_TABLE_SIZE + 1, 4) linear Rec.709 colours of a black body, evenly spaced in 1/T over
    BLACKBODY_RANGE: Planck's law integrated against the CIE 1931 colour matching functions
    (core/spectral.py), scaled to a luminance of 1 and clamped at 0, as Cycles' Blackbody node
    returns them (it evaluates a fit of the same; measured: within 1 % of the colour's largest
    channel from 3000 K to 11000 K, 1.7 % at 2000 K, 6 % in red at 1000 K, where the light is
    all red; below 800 K Cycles holds a red of its own, 11 % above our 800 K colour)."""
    from . import spectral
    low, high = BLACKBODY_RANGE
    inverse = np.linspace(1.0 / low, 1.0 / high, RAMP_TABLE_SIZE + 1)
    wavelength = spectral.WAVELENGTH_NM[None, :] * 1e-9
    h, c, k = 6.62607015e-34, 2.99792458e8, 1.380649e-23
    with np.errstate(over="ignore"):
        radiance = 1.0 / (wavelength ** 5 * np.expm1(h * c * inverse[:, None] / (wavelength * k)))
    xyz = radiance @ spectral.cie1931_xyz(spectral.WAVELENGTH_NM)
    rgb = xyz @ spectral.XYZ_TO_REC709.T / xyz[:, 1:2]
    table = np.ones((RAMP_TABLE_SIZE + 1, 4))
    table[:, :3] = np.maximum(rgb, 0.0)
    return table


def blackbody_position(temperature):
    """Where a temperature falls in blackbody_table (0 at 800 K, 1 at 12000 K, in 1/T)."""
    low, high = BLACKBODY_RANGE
    t = np.clip(np.nan_to_num(np.asarray(temperature, np.float64), nan=low), low, high)
    return (1.0 / t - 1.0 / low) / (1.0 / high - 1.0 / low)


ROTATE_TYPES = ('AXIS_ANGLE', 'X_AXIS', 'Y_AXIS', 'Z_AXIS', 'EULER_XYZ')


def node_vector_rotate(kind: str, invert: bool, vector, center, axis, rotation, angle):
    """The Vector Rotate node (Cycles svm_node_vector_rotate): about an axis through center by
    angle (rotate_around_axis, a zero axis keeping the vector), or by an XYZ Euler rotation;
    inverted, the other way."""
    v, c = np.asarray(vector, np.float64), np.asarray(center, np.float64)
    if kind == 'EULER_XYZ':
        m = euler_matrix(rotation)
        op = '...ji,...j->...i' if invert else '...ij,...j->...i'
        return np.einsum(op, m, v - c) + c
    a = {'X_AXIS': (1.0, 0.0, 0.0), 'Y_AXIS': (0.0, 1.0, 0.0), 'Z_AXIS': (0.0, 0.0, 1.0)}.get(kind)
    a = np.broadcast_to(np.asarray(axis if a is None else a, np.float64), v.shape)
    length = np.sqrt(np.sum(a * a, axis=-1))
    unit = a / np.where(length != 0.0, length, 1.0)[..., None]
    t = -np.asarray(angle, np.float64) if invert else np.asarray(angle, np.float64)
    ct, st = np.cos(t), np.sin(t)
    p = v - c
    x, y, z = unit[..., 0], unit[..., 1], unit[..., 2]
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    k = 1.0 - ct
    r = np.stack([(ct + k * x * x) * px + (k * x * y - z * st) * py + (k * x * z + y * st) * pz,
                  (k * x * y + z * st) * px + (ct + k * y * y) * py + (k * y * z - x * st) * pz,
                  (k * x * z - y * st) * px + (k * y * z + x * st) * py + (ct + k * z * z) * pz], -1)
    return np.where((length != 0.0)[..., None], r + c, v)


def node_clamp(kind: str, value, low, high):
    """The Clamp node: Min Max, or Range (the bounds in either order)."""
    value, low, high = (np.asarray(x, np.float64) for x in (value, low, high))
    if kind == 'RANGE':
        low, high = np.minimum(low, high), np.maximum(low, high)
    return np.minimum(np.maximum(value, low), high)


def ramp_lookup(table, f, interpolate: bool):
    """A baked Color Ramp ((RAMP_TABLE_SIZE + 1) × 4) at factor f (Cycles rgb_ramp_lookup without
    extrapolation): f clamped to [0, 1], entries mixed linearly unless Constant."""
    table = np.asarray(table, np.float64)
    n = table.shape[0]
    x = np.clip(np.nan_to_num(np.asarray(f, np.float64), nan=0.0), 0.0, 1.0) * (n - 1)
    i = np.clip(np.floor(x).astype(np.int64), 0, n - 1)
    t = (x - i)[..., None]
    a = table[i]
    if not interpolate:
        return a
    b = table[np.minimum(i + 1, n - 1)]
    return np.where(t > 0.0, (1.0 - t) * a + t * b, a)


def curve_lookup(table, f, extrapolate: bool):
    """A baked curve (entries × 4) at relative position f (Cycles rgb_ramp_lookup and
    float_ramp_lookup with interpolation): f in [0, 1] as ramp_lookup reads it; outside, with
    `extrapolate` (the curve's Extend: Extrapolated), the end entry continued along the slope of
    its last step, else the end entry."""
    table = np.asarray(table, np.float64)
    f = np.asarray(f, np.float64)
    out = ramp_lookup(table, f, True)
    if not extrapolate or len(table) < 2:
        return out
    steps = len(table) - 1
    with np.errstate(invalid="ignore"):
        below, above = (f < 0.0)[..., None], (f > 1.0)[..., None]
    low = table[0] + (table[0] - table[1]) * (-f)[..., None] * steps
    high = table[-1] + (table[-1] - table[-2]) * (f - 1.0)[..., None] * steps
    return np.where(below, low, np.where(above, high, out))


def curve_position(value, min_x: float, max_x: float):
    """Where a value falls on a curve baked over [min_x, max_x] (Cycles svm_node_curves'
    relpos); a curve whose points share one x reads everything at 0."""
    span = max_x - min_x
    value = np.asarray(value, np.float64)
    return (value - min_x) / span if span != 0.0 else np.zeros_like(value)


def node_curves(table, fac, color, min_x: float, max_x: float, extrapolate: bool):
    """RGB Curves and Vector Curves (Cycles svm_node_curves): each channel through its own
    column of the baked table, mixed with the input by fac."""
    color = np.asarray(color, np.float64)
    position = curve_position(color, min_x, max_x)
    curved = np.stack([curve_lookup(table, position[..., c], extrapolate)[..., c] for c in range(3)], -1)
    fac = np.asarray(fac, np.float64)[..., None]
    return (1.0 - fac) * color + fac * curved


def node_float_curve(table, fac, value, min_x: float, max_x: float, extrapolate: bool):
    """Float Curve (Cycles svm_node_curve): the value through the baked curve (its first
    column), mixed with the input by fac."""
    value = np.asarray(value, np.float64)
    curved = curve_lookup(table, curve_position(value, min_x, max_x), extrapolate)[..., 0]
    return (1.0 - fac) * value + fac * curved


def node_checker(p):
    """The Checker texture's factor at p = vector · scale (Cycles svm_checker)."""
    p = (np.asarray(p, np.float64) + 0.000001) * 0.999999
    i = np.abs(np.floor(p)).astype(np.int64) % 2
    return ((i[..., 0] == i[..., 1]) == (i[..., 2] == 1)).astype(np.float64)


def node_gradient(kind: str, p):
    """The Gradient texture (Cycles svm_gradient), clamped into [0, 1] as its outputs are."""
    p = np.asarray(p, np.float64)
    x, y = p[..., 0], p[..., 1]
    if kind == 'LINEAR': g = x
    elif kind == 'QUADRATIC': g = np.maximum(x, 0.0) ** 2
    elif kind == 'EASING':
        r = np.clip(x, 0.0, 1.0)
        g = r * r * (3.0 - 2.0 * r)
    elif kind == 'DIAGONAL': g = (x + y) * 0.5
    elif kind == 'RADIAL': g = np.arctan2(y, x) / (2.0 * np.pi) + 0.5
    else:
        r = np.maximum(0.999999 - np.linalg.norm(p, axis=-1), 0.0)
        g = r * r if kind == 'QUADRATIC_SPHERE' else r
    return np.clip(g, 0.0, 1.0)


def brick_noise(n):
    """Cycles' integer hash of the Brick texture, n uint32: a value in [0, 1)."""
    n = np.asarray(n).astype(np.uint32)
    with np.errstate(over="ignore"):
        n = (n + np.uint32(1013)) & np.uint32(0x7fffffff)
        n = (n >> np.uint32(13)) ^ n
        nn = (n * (n * n * np.uint32(60493) + np.uint32(19990303)) + np.uint32(1376312589)) & np.uint32(0x7fffffff)
    return 0.5 * (nn.astype(np.float32) / np.float32(1073741824.0)).astype(np.float64)


def node_brick(p, mortar_size, mortar_smooth, bias, brick_width, row_height, offset_amount,
               offset_frequency: int, squash_amount, squash_frequency: int):
    """(tint, mortar) of the Brick texture at p = vector · scale (Cycles svm_brick)."""
    p = np.asarray(p, np.float64)
    mortar_size, mortar_smooth, bias, brick_width, row_height = (
        np.asarray(x, np.float64) for x in (mortar_size, mortar_smooth, bias, brick_width, row_height))
    row = np.floor(safe_divide(p[..., 1], row_height)).astype(np.int64)
    width = np.broadcast_to(brick_width, row.shape).astype(np.float64)
    offset = np.zeros(row.shape)
    if offset_frequency and squash_frequency:
        width = np.where(np.abs(row) % squash_frequency != 0, width, width * squash_amount)
        offset = np.where(np.abs(row) % offset_frequency != 0, 0.0, width * offset_amount)
    brick = np.floor(safe_divide(p[..., 0] + offset, width)).astype(np.int64)
    x = p[..., 0] + offset - width * brick
    y = p[..., 1] - row_height * row
    seed = ((row.astype(np.int64) << 16) + (brick & 0xFFFF)) & 0xFFFFFFFF
    tint = np.clip(brick_noise(seed) + bias, 0.0, 1.0)
    min_dist = np.minimum(np.minimum(x, y), np.minimum(width - x, row_height - y))
    d = 1.0 - safe_divide(min_dist, mortar_size)
    s = np.clip(safe_divide(d, mortar_smooth), 0.0, 1.0)
    smooth = np.where(d < mortar_smooth, s * s * (3.0 - 2.0 * s), 1.0)
    mortar = np.where(min_dist >= mortar_size, 0.0, np.where(mortar_smooth == 0.0, 1.0, smooth))
    return tint, mortar


def unpremultiply(rgba):
    """Cycles color_unpremultiply: colour over alpha where 0 < alpha < 1 (N, 4) → (N, 3)."""
    alpha = rgba[:, 3:4]
    partial = (alpha > 0.0) & (alpha < 1.0)
    return np.where(partial, rgba[:, :3] / np.where(partial, alpha, 1.0), rgba[:, :3])


# --- Perlin noise (Cycles kernel/svm/noise.h, fractal_noise.h, noisetex.h; util/hash.h) ---------

_U32 = np.uint32


def _rot(x, k: int):
    return (x << _U32(k)) | (x >> _U32(32 - k))


def _final(a, b, c):
    """Bob Jenkins' lookup3 final mix, on uint32 arrays (wrapping as C's uint)."""
    c = (c ^ b) - _rot(b, 14)
    a = (a ^ c) - _rot(c, 11)
    b = (b ^ a) - _rot(a, 25)
    c = (c ^ b) - _rot(b, 16)
    a = (a ^ c) - _rot(c, 4)
    b = (b ^ a) - _rot(a, 14)
    c = (c ^ b) - _rot(b, 24)
    return c


def _mix(a, b, c):
    """Bob Jenkins' lookup3 mix."""
    a = (a - c) ^ _rot(c, 4)
    c = c + b
    b = (b - a) ^ _rot(a, 6)
    a = a + c
    c = (c - b) ^ _rot(b, 8)
    b = b + a
    a = (a - c) ^ _rot(c, 16)
    c = c + b
    b = (b - a) ^ _rot(a, 19)
    a = a + c
    c = (c - b) ^ _rot(b, 4)
    b = b + a
    return a, b, c


def _lookup3(*keys):
    """Cycles hash_uint … hash_uint4: lookup3 of one to four uint32 words (arrays), the first
    three added to a, b, c (and mixed, before a fourth), then the final mix."""
    with np.errstate(over="ignore"):
        k = [np.asarray(key).astype(_U32) for key in keys]
        a = b = c = np.full(np.broadcast(*k).shape, 0xdeadbeef + (len(k) << 2) + 13, _U32)
        a = a + k[0]
        b = b + k[1] if len(k) > 1 else b
        c = c + k[2] if len(k) > 2 else c
        if len(k) == 4:
            a, b, c = _mix(a, b, c)
            a = a + k[3]
        return _final(a, b, c)


def hash_uint(kx):
    return _lookup3(kx)


def hash_uint2(kx, ky):
    return _lookup3(kx, ky)


def hash_uint3(kx, ky, kz):
    return _lookup3(kx, ky, kz)


def hash_uint4(kx, ky, kz, kw):
    return _lookup3(kx, ky, kz, kw)


def alpha_hash(frag, salt: int) -> np.ndarray:
    """The hashed-opacity threshold of samples at frag (N, 2) pixel positions: uniform in [0, 1)
    from the lookup3 hash of the pixel and a salt (0 the G-buffer, 1 the shadow maps)."""
    p = np.floor(np.asarray(frag, np.float64)).astype(np.int64)
    h = hash_uint3(p[:, 0], p[:, 1], np.full(len(p), salt))
    return (h >> _U32(8)).astype(np.float64) / 16777216.0


def random_float_offsets(seed: float, count: int = 3) -> np.ndarray:
    """Cycles random_float2/3/4_offset: 100 + 100 · hash_float2_to_float((seed, i)), i < count
    (the floats' bits hashed), the seed offsets of the noise's distortion and colour."""
    bits = lambda v: np.frombuffer(np.float32(v).tobytes(), np.uint32)[0]
    return np.array([100.0 + float(np.float32(hash_uint2(bits(seed), bits(float(i))))
                                   / np.float32(0xFFFFFFFF)) * 100.0 for i in range(count)])


def random_float_offset(seed: float) -> float:
    """Cycles random_float_offset (1D noise): 100 + 100 · hash_float_to_float(seed)."""
    bits = np.frombuffer(np.float32(seed).tobytes(), np.uint32)[0]
    return 100.0 + float(np.float32(hash_uint(bits)) / np.float32(0xFFFFFFFF)) * 100.0


def _grad1(h, x):
    h = h & _U32(15)
    g = 1.0 + (h & _U32(7)).astype(np.float64)
    return np.where(h & _U32(8), -g, g) * x


def _grad4(h, x, y, z, w):
    h = h & _U32(31)
    u = np.where(h < 24, x, y)
    v = np.where(h < 16, y, z)
    s = np.where(h < 8, z, w)
    return np.where(h & _U32(1), -u, u) + np.where(h & _U32(2), -v, v) + np.where(h & _U32(4), -s, s)


def _perlin(p, hashes, grad):
    """Perlin noise of any dimension d = p's last axis: the lattice corners (x fastest) hashed
    by `hashes`, their gradients by `grad`, mixed along x, then y, … by the faded fractions."""
    p = np.asarray(p, np.float64)
    d = p.shape[-1]
    cell = np.floor(p)
    f = p - cell
    i = cell.astype(np.int64)
    fade = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
    values = []
    for corner in range(1 << d):
        o = [(corner >> a) & 1 for a in range(d)]
        h = hashes(*(i[..., a] + o[a] for a in range(d)))
        values.append(grad(h, *(f[..., a] - o[a] for a in range(d))))
    for a in range(d):
        t = fade[..., a]
        values = [values[k] * (1.0 - t) + values[k + 1] * t for k in range(0, len(values), 2)]
    return values[0]


def perlin_1d(p):
    """Cycles perlin_1d (p (..., 1))."""
    return _perlin(p, hash_uint, _grad1)


def perlin_4d(p):
    """Cycles perlin_4d (p (..., 4))."""
    return _perlin(p, hash_uint4, _grad4)


def _grad3(h, x, y, z):
    h = h & _U32(15)
    u = np.where(h < 8, x, y)
    vt = np.where((h == 12) | (h == 14), x, z)
    v = np.where(h < 4, y, vt)
    return np.where(h & _U32(1), -u, u) + np.where(h & _U32(2), -v, v)


def perlin_3d(p):
    """Cycles perlin_3d: improved Perlin noise with the lookup3 hash of the lattice corners."""
    p = np.asarray(p, np.float64)
    cell = np.floor(p)
    f = p - cell
    i = cell.astype(np.int64)
    fade = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
    corners = []
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                h = hash_uint3(i[..., 0] + dx, i[..., 1] + dy, i[..., 2] + dz)
                corners.append(_grad3(h, f[..., 0] - dx, f[..., 1] - dy, f[..., 2] - dz))
    u, v, w = fade[..., 0], fade[..., 1], fade[..., 2]
    lerp = lambda a, b, t: a * (1.0 - t) + b * t
    bottom = lerp(lerp(corners[0], corners[1], u), lerp(corners[2], corners[3], u), v)
    top = lerp(lerp(corners[4], corners[5], u), lerp(corners[6], corners[7], u), v)
    return lerp(bottom, top, w)


def _grad2(h, x, y):
    h = h & _U32(7)
    u = np.where(h < 4, x, y)
    v = 2.0 * np.where(h < 4, y, x)
    return np.where(h & _U32(1), -u, u) + np.where(h & _U32(2), -v, v)


def perlin_2d(p):
    """Cycles perlin_2d: improved Perlin noise with the lookup3 hash of the lattice corners."""
    p = np.asarray(p, np.float64)
    cell = np.floor(p)
    f = p - cell
    i = cell.astype(np.int64)
    fade = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
    c = [_grad2(hash_uint2(i[..., 0] + dx, i[..., 1] + dy), f[..., 0] - dx, f[..., 1] - dy)
         for dy in (0, 1) for dx in (0, 1)]
    u, v = fade[..., 0], fade[..., 1]
    return (1.0 - v) * (c[0] * (1.0 - u) + c[1] * u) + v * (c[2] * (1.0 - u) + c[3] * u)


def snoise(p):
    """Cycles snoise_1d … snoise_4d by the last axis's size: Perlin noise repeated every 100000
    on each axis (half a cell further from 10⁶ on, Cycles' precision correction), scaled into
    [-1, 1]."""
    p = np.asarray(p, np.float64)
    p = np.fmod(p, 100000.0) + 0.5 * (np.abs(p) >= 1000000.0)
    d = p.shape[-1]
    if d == 1:
        return 0.2500 * perlin_1d(p)
    if d == 4:
        return 0.8344 * perlin_4d(p)
    return 0.6616 * perlin_2d(p) if d == 2 else 0.9820 * perlin_3d(p)


NOISE_TYPES = ('FBM', 'MULTIFRACTAL', 'HYBRID_MULTIFRACTAL', 'RIDGED_MULTIFRACTAL', 'HETERO_TERRAIN')


def noise_fractal(kind: str, p, detail, roughness, lacunarity, offset=0.0, gain=1.0,
                  normalize: bool = False):
    """Cycles' fractal noises (fractal_noise.h, 2D or 3D by p's last axis): fBm, multifractal,
    hybrid and ridged multifractal, hetero terrain; ⌊detail⌋ + 1 octaves and the fractional one
    (none for ridged), every input per sample."""
    shape = p.shape[:-1]
    arr = lambda v: np.broadcast_to(np.asarray(v, np.float64), shape)
    detail, roughness, lacunarity, offset, gain = map(arr, (detail, roughness, lacunarity, offset, gain))
    octaves = np.floor(detail).astype(np.int64)
    top = int(octaves.max(initial=0))
    rmd = detail - np.floor(detail)
    fractional = rmd != 0.0
    lac = lacunarity[..., None]
    if kind == 'FBM':
        fscale, amp = np.ones(shape), np.ones(shape)
        maxamp, total = np.zeros(shape), np.zeros(shape)
        for i in range(top + 1):
            on = i <= octaves
            t = snoise(fscale[..., None] * p)
            total = np.where(on, total + t * amp, total)
            maxamp = np.where(on, maxamp + amp, maxamp)
            amp = np.where(on, amp * roughness, amp)
            fscale = np.where(on, fscale * lacunarity, fscale)
        total2 = total + snoise(fscale[..., None] * p) * amp
        if normalize:
            plain = 0.5 * total / maxamp + 0.5
            more = 0.5 * total2 / (maxamp + amp) + 0.5
        else:
            plain, more = total, total2
        return np.where(fractional, plain * (1.0 - rmd) + more * rmd, plain)
    q = np.array(p, np.float64)
    if kind == 'MULTIFRACTAL':
        value, pwr = np.ones(shape), np.ones(shape)
        for i in range(top + 1):
            on = i <= octaves
            value = np.where(on, value * (pwr * snoise(q) + 1.0), value)
            pwr = np.where(on, pwr * roughness, pwr)
            q = np.where(on[..., None], q * lac, q)
        return np.where(fractional, value * (rmd * pwr * snoise(q) + 1.0), value)
    if kind == 'HETERO_TERRAIN':
        pwr = roughness.copy()
        value = offset + snoise(q)
        q = q * lac
        for i in range(1, top + 1):
            on = i <= octaves
            value = np.where(on, value + (snoise(q) + offset) * pwr * value, value)
            pwr = np.where(on, pwr * roughness, pwr)
            q = np.where(on[..., None], q * lac, q)
        return np.where(fractional, value + rmd * (snoise(q) + offset) * pwr * value, value)
    if kind == 'HYBRID_MULTIFRACTAL':
        pwr, value, weight = np.ones(shape), np.zeros(shape), np.ones(shape)
        alive = np.ones(shape, bool)
        for i in range(top + 1):
            alive &= (weight > 0.001) & (i <= octaves)
            w = np.minimum(weight, 1.0)
            signal = (snoise(q) + offset) * pwr
            value = np.where(alive, value + w * signal, value)
            weight = np.where(alive, w * gain * signal, weight)
            pwr = np.where(alive, pwr * roughness, pwr)
            q = np.where(alive[..., None], q * lac, q)
        last = fractional & (weight > 0.001)
        signal = (snoise(q) + offset) * pwr
        return np.where(last, value + rmd * np.minimum(weight, 1.0) * signal, value)
    # RIDGED_MULTIFRACTAL
    pwr = roughness.copy()
    signal = offset - np.abs(snoise(q))
    signal = signal * signal
    value = signal.copy()
    for i in range(1, top + 1):
        on = i <= octaves
        q = np.where(on[..., None], q * lac, q)
        weight = np.clip(signal * gain, 0.0, 1.0)
        s2 = offset - np.abs(snoise(q))
        s2 = s2 * s2 * weight
        signal = np.where(on, s2, signal)
        value = np.where(on, value + s2 * pwr, value)
        pwr = np.where(on, pwr * roughness, pwr)
    return value


def noise_fbm(p, detail, roughness, lacunarity, normalize: bool):
    """Cycles noise_fbm (2D or 3D by p's last axis)."""
    return noise_fractal('FBM', p, detail, roughness, lacunarity, normalize=normalize)


def _float_bits(x) -> np.ndarray:
    """A float's float32 bits as uint32 (Cycles __float_as_uint)."""
    return np.ascontiguousarray(np.asarray(x, np.float64).astype(np.float32)).view(np.uint32)


def _unit(h) -> np.ndarray:
    """Cycles uint_to_float_incl, in float32 as Cycles and GLSL compute it."""
    return (h.astype(np.float32) * np.float32(1.0 / 4294967295.0)).astype(np.float64)


def node_white_noise(dimensions: int, vector, w):
    """(Value, Color) of the White Noise texture (Cycles svm_node_tex_white_noise): the lookup3
    hash of the input's float bits; Color's green and blue hash the input with extra words (or
    its words reordered, in 4D), as hash_float*_to_float3."""
    v, w = np.asarray(vector, np.float64), np.asarray(w, np.float64)
    x, y, z, t = (_float_bits(k) for k in (v[:, 0], v[:, 1], v[:, 2], w))
    one, two = _float_bits(np.ones_like(w)), _float_bits(np.full_like(w, 2.0))
    if dimensions == 1:
        keys = [(t,), (t, one), (t, two)]
    elif dimensions == 2:
        keys = [(x, y), (x, y, one), (x, y, two)]
    elif dimensions == 3:
        keys = [(x, y, z), (x, y, z, one), (x, y, z, two)]
    else:
        keys = [(x, y, z, t), (z, x, t, y), (t, z, y, x)]
    hashes = {1: hash_uint, 2: hash_uint2, 3: hash_uint3, 4: hash_uint4}
    value, g, b = (_unit(hashes[len(k)](*k)) for k in keys)
    return value, np.stack([value, g, b], axis=-1)


def node_magic(depth: int, p, scale, distortion) -> np.ndarray:
    """(N, 3) the Magic texture (Cycles svm_magic): sines and cosines of the coordinates (each
    wrapped into ±2π first), turned into one another `depth` times, scaled by the distortion."""
    p = np.fmod(np.asarray(p, np.float64), 2.0 * np.pi)
    d = np.asarray(distortion, np.float64)
    k = 5.0 * np.asarray(scale, np.float64)
    x = np.sin((p[:, 0] + p[:, 1] + p[:, 2]) * k)
    y = np.cos((-p[:, 0] + p[:, 1] - p[:, 2]) * k)
    z = -np.cos((-p[:, 0] - p[:, 1] + p[:, 2]) * k)
    if depth > 0:
        x, y, z = x * d, y * d, z * d
        steps = (lambda x, y, z: (x, -np.cos(x - y + z), z), lambda x, y, z: (np.cos(x - y - z), y, z),
                 lambda x, y, z: (x, y, np.sin(-x - y - z)), lambda x, y, z: (-np.cos(-x + y - z), y, z),
                 lambda x, y, z: (x, -np.sin(-x + y + z), z), lambda x, y, z: (x, -np.cos(-x + y + z), z),
                 lambda x, y, z: (np.cos(x + y + z), y, z), lambda x, y, z: (x, y, np.sin(x + y - z)),
                 lambda x, y, z: (-np.cos(-x - y + z), y, z), lambda x, y, z: (x, -np.sin(x - y + z), z))
        changes = (1, 0, 2, 0, 1, 1, 0, 2, 0, 1)   # which component each step makes, then scales
        for step, axis in zip(steps[:depth], changes[:depth]):
            out = list(step(x, y, z))
            out[axis] = out[axis] * d
            x, y, z = out
    scale2 = np.where(d != 0.0, 2.0 * d, 1.0)
    return 0.5 - np.stack([x, y, z], axis=-1) / scale2[:, None]


def node_noise(p, w, scale, detail, roughness, lacunarity, offset, gain, distortion, normalize: bool,
               dimensions: int = 3, kind: str = 'FBM'):
    """(Fac, Color) of the Noise texture, 1D to 4D, any type (Cycles svm_node_tex_noise,
    noise_texture_1d … _4d): the vector (and W) times scale, each axis moved by distortion ×
    snoise at its seeded offset; Color's green and blue the same noise at the next two offsets."""
    vector = np.asarray(p, np.float64)
    w = np.broadcast_to(np.asarray(w, np.float64), vector.shape[:-1])
    full = np.concatenate([vector, w[..., None]], axis=-1) * np.asarray(scale, np.float64)[..., None]
    p = full[..., 3:4] if dimensions == 1 else full if dimensions == 4 else full[..., :dimensions]
    detail = np.clip(detail, 0.0, 15.0)
    roughness = np.maximum(roughness, 0.0)
    distortion = np.asarray(distortion, np.float64)
    offsets = [np.array([random_float_offset(float(k))]) if dimensions == 1 else
               random_float_offsets(float(k), dimensions) for k in range(dimensions + 2)]
    if np.any(distortion != 0.0):
        moved = np.stack([snoise(p + offsets[k]) for k in range(dimensions)], axis=-1)
        p = p + moved * distortion[..., None]
    select = lambda q: noise_fractal(kind, q, detail, roughness, lacunarity, offset, gain, normalize)
    value = select(p)
    color = np.stack([value, select(p + offsets[dimensions]), select(p + offsets[dimensions + 1])], axis=-1)
    return value, color


VORONOI_FEATURES = ('F1', 'F2', 'SMOOTH_F1', 'DISTANCE_TO_EDGE', 'N_SPHERE_RADIUS')
VORONOI_METRICS = ('EUCLIDEAN', 'MANHATTAN', 'CHEBYCHEV', 'MINKOWSKI')


def hash_pcg(cells: list) -> list:
    """Cycles hash_pcg2d_i / hash_pcg3d_i (PCG, Jarzynski and Olano 2020, in signed 32-bit
    integers that wrap) of integer cells: 2 or 3 int32 arrays, each result in [0, 2³¹)."""
    with np.errstate(over="ignore"):
        v = [np.asarray(c).astype(np.int32) * np.int32(1664525) + np.int32(1013904223) for c in cells]
        if len(v) == 2:
            x, y = v
            x = x + y * np.int32(1664525)
            y = y + x * np.int32(1664525)
            x, y = x ^ (x >> 16), y ^ (y >> 16)
            x = x + y * np.int32(1664525)
            y = y + x * np.int32(1664525)
            return [x & np.int32(0x7FFFFFFF), y & np.int32(0x7FFFFFFF)]
        x, y, z = v
        x = x + y * z
        y = y + z * x
        z = z + x * y
        x, y, z = x ^ (x >> 16), y ^ (y >> 16), z ^ (z >> 16)
        x = x + y * z
        y = y + z * x
        z = z + x * y
        return [x & np.int32(0x7FFFFFFF), y & np.int32(0x7FFFFFFF), z & np.int32(0x7FFFFFFF)]


def hash_int_to_float(cells: list) -> np.ndarray:
    """(N, d) Cycles hash_int2_to_float2 / hash_int3_to_float3: each PCG word as float32 × 2⁻³¹."""
    return np.stack([h.astype(np.float32) * np.float32(2.0 ** -31) for h in hash_pcg(cells)], -1).astype(np.float64)


def _voronoi_color(cells: list) -> np.ndarray:
    """A cell's colour: hash_int3_to_float3 (a 2D cell's with z = 0, hash_int2_to_float3)."""
    return hash_int_to_float(cells if len(cells) == 3 else [cells[0], cells[1], np.zeros_like(cells[0])])


def _voronoi_offsets(d: int, reach: int):
    """Cell offsets in Cycles' loop order (x innermost), each a tuple of d ints."""
    import itertools
    return [tuple(reversed(o)) for o in itertools.product(range(-reach, reach + 1), repeat=d)]


def _voronoi_cell(coord):
    """The cell of each point (N, d): its corner (float), the point within it, and the integer
    cell as d int32 arrays (Cycles' make_int of the floor)."""
    cell_f = np.floor(coord)
    return cell_f, coord - cell_f, [cell_f[:, i].astype(np.int64).astype(np.int32) for i in range(coord.shape[1])]


def voronoi_distance(a, b, metric: str, exponent, bound: bool = False):
    """Cycles voronoi_distance (and voronoi_distance_bound: the same order of distances, cheaper)
    between rows of (N, d)."""
    diff = np.abs(np.asarray(a) - np.asarray(b))
    if metric == 'EUCLIDEAN':
        squared = np.sum(diff * diff, axis=-1)
        return squared if bound else np.sqrt(squared)
    if metric == 'MANHATTAN':
        return np.sum(diff, axis=-1)
    if metric == 'CHEBYCHEV':
        return np.max(diff, axis=-1)
    e = np.asarray(exponent, np.float64)
    with np.errstate(all="ignore"):
        total = np.sum(np.power(diff, e[..., None]), axis=-1)
        return total if bound else np.power(total, 1.0 / e)


def _voronoi_octave(feature: str, metric: str, coord, exponent, randomness, smoothness):
    """One octave of Cycles' voronoi_f1 / voronoi_smooth_f1 / voronoi_f2 at coord (N, d):
    (distance, colour (N, 3), position (N, d))."""
    n, d = coord.shape
    cell_f, local, cell = _voronoi_cell(coord)
    rand = randomness[:, None]
    at = lambda off: [c + np.int32(o) for c, o in zip(cell, off)]
    if feature == 'SMOOTH_F1':
        s = smoothness
        dist, color, pos = np.zeros(n), np.zeros((n, 3)), np.zeros((n, d))
        first = True
        for off in _voronoi_offsets(d, 2):
            point = np.array(off, np.float64) + hash_int_to_float(at(off)) * rand
            dp = voronoi_distance(point, local, metric, exponent)
            if first:
                h = np.ones(n)
                first = False
            else:
                with np.errstate(all="ignore"):
                    x = 0.5 + 0.5 * (dist - dp) / s
                t = np.clip(x, 0.0, 1.0)
                h = np.where(x < 0.0, 0.0, np.where(x >= 1.0, 1.0, (3.0 - 2.0 * t) * t * t))
            correction = s * h * (1.0 - h)
            dist = dist + (dp - dist) * h - correction
            correction = correction / (1.0 + 3.0 * s)
            color = color + (_voronoi_color(at(off)) - color) * h[:, None] - correction[:, None]
            pos = pos + (point - pos) * h[:, None] - correction[:, None]
        return dist, color, cell_f + pos
    best = np.full(n, np.inf)
    second = np.full(n, np.inf)
    best_off, second_off = np.zeros((n, d), np.int64), np.zeros((n, d), np.int64)
    best_pos, second_pos = np.zeros((n, d)), np.zeros((n, d))
    for off in _voronoi_offsets(d, 1):
        point = np.array(off, np.float64) + hash_int_to_float(at(off)) * rand
        dp = voronoi_distance(point, local, metric, exponent, bound=(feature == 'F1'))
        closer = dp < best
        if feature == 'F2':
            runner = ~closer & (dp < second)
            second = np.where(closer, best, np.where(runner, dp, second))
            second_off = np.where(closer[:, None], best_off, np.where(runner[:, None], off, second_off))
            second_pos = np.where(closer[:, None], best_pos, np.where(runner[:, None], point, second_pos))
        best = np.where(closer, dp, best)
        best_off = np.where(closer[:, None], off, best_off)
        best_pos = np.where(closer[:, None], point, best_pos)
    if feature == 'F2':
        best, best_off, best_pos = second, second_off, second_pos
    else:
        best = voronoi_distance(best_pos, local, metric, exponent)
    color = _voronoi_color([c + o.astype(np.int32) for c, o in zip(cell, best_off.T)])
    return best, color, best_pos + cell_f


def _voronoi_closest(cell, local, rand):
    """The feature point nearest each point `local` of its `cell` (squared distance) and its cell
    offset: where Distance to Edge and N-Sphere Radius start."""
    n, d = local.shape
    best, closest, closest_off = np.full(n, np.inf), np.zeros((n, d)), np.zeros((n, d), np.int64)
    for off in _voronoi_offsets(d, 1):
        point = np.array(off, np.float64) + hash_int_to_float([c + np.int32(o) for c, o in zip(cell, off)]) * rand
        dp = np.sum((point - local) ** 2, axis=-1)
        closer = dp < best
        best = np.where(closer, dp, best)
        closest = np.where(closer[:, None], point, closest)
        closest_off = np.where(closer[:, None], np.array(off, np.int64), closest_off)
    return closest, closest_off


def _voronoi_edge(coord, randomness):
    """Cycles voronoi_distance_to_edge at coord (N, d)."""
    n, d = coord.shape
    cell_f, local, cell = _voronoi_cell(coord)
    rand = randomness[:, None]
    closest = _voronoi_closest(cell, local, rand)[0] - local
    edge = np.full(n, np.inf)
    for off in _voronoi_offsets(d, 1):
        v = np.array(off, np.float64) + hash_int_to_float([c + np.int32(o) for c, o in zip(cell, off)]) * rand - local
        perpendicular = v - closest
        length_sq = np.sum(perpendicular * perpendicular, axis=-1)
        far = length_sq > 0.0001
        with np.errstate(all="ignore"):
            unit = perpendicular / np.sqrt(length_sq)[:, None]
            along = np.sum((closest + v) / 2.0 * unit, axis=-1)
        edge = np.where(far, np.minimum(edge, along), edge)
    return edge


def _voronoi_radius(coord, randomness):
    """Cycles voronoi_n_sphere_radius at coord (N, d)."""
    n, d = coord.shape
    cell_f, local, cell = _voronoi_cell(coord)
    rand = randomness[:, None]
    closest, closest_off = _voronoi_closest(cell, local, rand)
    best, neighbour = np.full(n, np.inf), np.zeros((n, d))
    for off in _voronoi_offsets(d, 1):
        if not any(off):
            continue
        o = closest_off + np.array(off, np.int64)
        point = o + hash_int_to_float([c + k.astype(np.int32) for c, k in zip(cell, o.T)]) * rand
        dp = np.sum((closest - point) ** 2, axis=-1)
        closer = dp < best
        best = np.where(closer, dp, best)
        neighbour = np.where(closer[:, None], point, neighbour)
    return np.sqrt(np.sum((neighbour - closest) ** 2, axis=-1)) / 2.0


def node_voronoi(dimensions: int, feature: str, metric: str, normalize: bool, vector, w, scale,
                 detail, roughness, lacunarity, smoothness, exponent, randomness) -> dict:
    """The Voronoi texture (Cycles svm_node_tex_voronoi, 2D and 3D) at vector (N, 3): its
    Distance, Color, Position and Radius, fractal over Detail octaves as fractal_voronoi_x_fx and
    fractal_voronoi_distance_to_edge add them."""
    vector = np.asarray(vector, np.float64)
    n = len(vector)
    arr = lambda v: np.broadcast_to(np.asarray(v, np.float64), (n,)).copy()
    scale, detail, roughness, lacunarity = arr(scale), arr(detail), arr(roughness), arr(lacunarity)
    smoothness, exponent, randomness = arr(smoothness), arr(exponent), arr(randomness)
    detail = np.clip(np.nan_to_num(detail), 0.0, 15.0)
    roughness = np.clip(roughness, 0.0, 1.0)
    randomness = np.clip(randomness, 0.0, 1.0)
    smoothness = np.clip(smoothness / 2.0, 0.0, 0.5)
    coord = (vector * scale[:, None])[:, :dimensions]
    out = {"Distance": np.zeros(n), "Color": np.zeros((n, 3)), "Position": np.zeros((n, 3)),
           "Radius": np.zeros(n), "W": np.zeros(n)}
    if feature == 'N_SPHERE_RADIUS':
        out["Radius"] = _voronoi_radius(coord, randomness)
        return out
    half = 0.5 + 0.5 * randomness
    zero_input = (detail == 0.0) | (roughness == 0.0)
    octaves = int(np.ceil(detail.max())) if n else 0
    remainder = detail - np.floor(detail)
    amplitude, octave_scale = np.ones(n), np.ones(n)
    if feature == 'DISTANCE_TO_EDGE':
        max_distance = half
        max_amplitude, distance = max_distance.copy(), np.full(n, 8.0)
        done = np.zeros(n, bool)
        for i in range(octaves + 1):
            live = ~done & (i <= np.ceil(detail))
            d = _voronoi_edge(coord * octave_scale[:, None], randomness)
            first = live & zero_input
            distance = np.where(first, d, distance)
            done |= first
            live &= ~zero_input
            full = live & (i <= detail)
            nearer = np.minimum(distance, d / octave_scale)
            lerp_amplitude = max_amplitude + (max_distance / octave_scale - max_amplitude) * amplitude
            lerp_distance = distance + (nearer - distance) * amplitude
            part = live & ~full & (remainder != 0.0)
            max_amplitude = np.where(full, lerp_amplitude,
                                     np.where(part, max_amplitude + (lerp_amplitude - max_amplitude) * remainder, max_amplitude))
            distance = np.where(full, lerp_distance,
                                np.where(part, distance + (np.minimum(distance, lerp_distance) - distance) * remainder, distance))
            octave_scale = np.where(full, octave_scale * lacunarity, octave_scale)
            amplitude = np.where(full, amplitude * roughness, amplitude)
        out["Distance"] = distance / max_amplitude if normalize else distance
        return out
    corner = np.tile(half[:, None], (1, dimensions))
    max_distance = voronoi_distance(np.zeros((n, dimensions)), corner, metric, exponent) * (2.0 if feature == 'F2' else 1.0)
    if feature == 'SMOOTH_F1':
        chosen = np.where(smoothness != 0.0, 'SMOOTH_F1', 'F1')   # Cycles: smoothness 0 is F1
    max_amplitude = np.zeros(n)
    distance, color, position = np.zeros(n), np.zeros((n, 3)), np.zeros((n, dimensions))
    done = np.zeros(n, bool)
    for i in range(octaves + 1):
        live = ~done & (i <= np.ceil(detail))
        c = coord * octave_scale[:, None]
        if feature == 'SMOOTH_F1':
            smooth = _voronoi_octave('SMOOTH_F1', metric, c, exponent, randomness, smoothness)
            plain = _voronoi_octave('F1', metric, c, exponent, randomness, smoothness)
            pick = chosen == 'SMOOTH_F1'
            d, col, pos = (np.where(pick, smooth[0], plain[0]), np.where(pick[:, None], smooth[1], plain[1]),
                           np.where(pick[:, None], smooth[2], plain[2]))
        else:
            d, col, pos = _voronoi_octave(feature, metric, c, exponent, randomness, smoothness)
        first = live & zero_input
        max_amplitude = np.where(first, 1.0, max_amplitude)
        distance = np.where(first, d, distance)
        color = np.where(first[:, None], col, color)
        position = np.where(first[:, None], pos, position)
        done |= first
        live &= ~zero_input
        full = live & (i <= detail)
        part = live & ~full & (remainder != 0.0)
        a, r = amplitude, remainder
        scaled = pos / octave_scale[:, None]
        toward = position + (scaled - position) * a[:, None]
        max_amplitude = np.where(full, max_amplitude + a, np.where(part, max_amplitude + a * r, max_amplitude))
        distance = np.where(full, distance + d * a, np.where(part, distance + d * a * r, distance))
        color = np.where(full[:, None], color + col * a[:, None],
                         np.where(part[:, None], color + col * (a * r)[:, None], color))
        position = np.where(full[:, None], toward,
                            np.where(part[:, None], position + (toward - position) * r[:, None], position))
        octave_scale = np.where(full, octave_scale * lacunarity, octave_scale)
        amplitude = np.where(full, amplitude * roughness, amplitude)
    if normalize:
        with np.errstate(all="ignore"):
            distance = distance / (max_amplitude * max_distance)
            color = color / max_amplitude[:, None]
    out["Distance"], out["Color"] = distance, color
    out["Position"][:, :dimensions] = safe_divide(position, scale[:, None])
    return out


WAVE_DIRECTIONS = ('X', 'Y', 'Z', 'DIAGONAL', 'SPHERICAL')   # bands: X…DIAGONAL; rings: X, Y, Z, SPHERICAL
WAVE_PROFILES = ('SIN', 'SAW', 'TRI')


def node_wave(rings: bool, direction: str, profile: str, p, distortion, detail, dscale,
              droughness, phase):
    """The Wave texture (Cycles svm_wave) at p = vector · scale: bands along an axis or the
    diagonal, or rings around one (or a point), shifted by phase and by distortion × fBm noise,
    through a sine, saw or triangle profile."""
    p = (np.asarray(p, np.float64) + 0.000001) * 0.999999
    if not rings:
        n = p[:, 0] + p[:, 1] + p[:, 2] if direction == 'DIAGONAL' else p[:, 'XYZ'.index(direction)]
        n = n * (10.0 if direction == 'DIAGONAL' else 20.0)
    else:
        mask = {'X': (0, 1, 1), 'Y': (1, 0, 1), 'Z': (1, 1, 0)}.get(direction, (1, 1, 1))
        n = np.linalg.norm(p * np.array(mask, np.float64), axis=1) * 20.0
    n = n + phase
    distortion = np.asarray(distortion, np.float64)
    if np.any(distortion != 0.0):
        n = n + distortion * (noise_fbm(p * np.asarray(dscale, np.float64).reshape(-1, 1),
                                        detail, droughness, 2.0, True) * 2.0 - 1.0)
    if profile == 'SIN':
        return 0.5 + 0.5 * np.sin(n - 0.5 * np.pi)
    n = n / (2.0 * np.pi)
    if profile == 'SAW':
        return n - np.floor(n)
    return np.abs(n - np.floor(n + 0.5)) * 2.0


def node_layer_weight(output: str, blend, cos_v):
    """The Layer Weight node (Cycles svm_node_layer_weight) for a viewer at cos_v = n·v."""
    from .layering import fresnel_dielectric
    blend = np.asarray(blend, np.float64)
    if output == 'Fresnel':
        eta = 1.0 / np.maximum(1.0 - blend, 1e-5)
        return fresnel_dielectric(cos_v, eta)
    b = np.clip(blend, 0.0, 1.0 - 1e-5)
    b = np.where(b < 0.5, 2.0 * b, 0.5 / (1.0 - b))
    f = np.abs(cos_v)
    return 1.0 - np.where(blend != 0.5, f ** b, f)


# --- evaluation -------------------------------------------------------------------------------

@dataclass
class Where:
    """The shading samples a program is evaluated at: UV (N, 2), world position and normal (N, 3,
    the normal facing the viewer), the unit direction towards the viewer (N, 3) and the object
    index (N,) into Scene.objects; for Bump, the position's and UV's differentials across a
    sample (None: zero, where no neighbours are known; Bump then keeps its input normal) and
    whether the surface was seen from behind."""
    uv: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    towards_viewer: np.ndarray
    object: np.ndarray
    dpdx: np.ndarray | None = None
    dpdy: np.ndarray | None = None
    duvdx: np.ndarray | None = None
    duvdy: np.ndarray | None = None
    backfacing: np.ndarray | None = None
    tangent: np.ndarray | None = None   # (N, 4) object-space tangent and bitangent sign
    true_normal: np.ndarray | None = None   # (N, 3) the triangle's normal facing the viewer
                                            # (None: the shading normal)

    def take(self, rows) -> Where:
        pick = lambda a: None if a is None else a[rows]
        return Where(self.uv[rows], self.position[rows], self.normal[rows],
                     self.towards_viewer[rows], self.object[rows], pick(self.dpdx), pick(self.dpdy),
                     pick(self.duvdx), pick(self.duvdy), pick(self.backfacing), pick(self.tangent),
                     pick(self.true_normal))

    def shifted(self, axis: int, width) -> Where:
        """The samples moved `width` of their differential along x (axis 1) or y (2): where
        Bump reads its heights beside each sample (Cycles' bump offsets)."""
        dp = self.dpdx if axis == 1 else self.dpdy
        duv = self.duvdx if axis == 1 else self.duvdy
        w = np.asarray(width, np.float64).reshape(-1, 1)
        return Where(self.uv + (0.0 if duv is None else duv * w), self.position + (0.0 if dp is None else dp * w),
                     self.normal, self.towards_viewer, self.object, self.dpdx, self.dpdy,
                     self.duvdx, self.duvdy, self.backfacing, self.tangent, self.true_normal)

    @classmethod
    def at_uv(cls, uv) -> Where:
        """Samples that know only their UV (world origin, +Z facing the viewer, object 0)."""
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        n = len(uv)
        z = np.tile([0.0, 0.0, 1.0], (n, 1))
        return cls(uv, np.zeros((n, 3)), z, z, np.zeros(n, np.int64))


OBJECT_ROWS = 7    # object_rows' rows an object (objects.glsl reads them after its capture texel)


def object_rows(objects) -> np.ndarray:
    """(objects, OBJECT_ROWS, 4): object_from_world's three rows of the upper 3×4 (rotation/scale
    and translation), Generated's scale (w: the pass index) and offset, then Object Info's
    location (w: random) and colour (w: alpha), from ObjectInfo (the layout patterns.glsl
    reads)."""
    rows = np.zeros((max(len(objects), 1), OBJECT_ROWS, 4))
    rows[:, 0, 0] = rows[:, 1, 1] = rows[:, 2, 2] = 1.0
    rows[:, 3, :3] = 1.0
    rows[:, 6] = 1.0
    if not objects:
        return rows
    n = len(objects)
    identity = np.eye(4)
    matrices = [getattr(o, "object_from_world", None) for o in objects]
    rows[:n, :3] = np.array([identity if m is None else m for m in matrices])[:, :3, :4]
    spaces = [getattr(o, "generated", (np.ones(3), np.zeros(3))) for o in objects]
    rows[:n, 3, :3] = np.array([g[0] for g in spaces])
    rows[:n, 4, :3] = np.array([g[1] for g in spaces])
    rows[:n, 3, 3] = [float(getattr(o, "pass_index", 0)) for o in objects]
    locations = [getattr(o, "location", None) for o in objects]
    rows[:n, 5, :3] = np.array([np.zeros(3) if v is None else v for v in locations])
    rows[:n, 5, 3] = [float(getattr(o, "random", 0.0)) for o in objects]
    rows[:n, 6] = np.array([tuple(getattr(o, "color", (1.0, 1.0, 1.0, 1.0))) for o in objects])
    return rows


OBJECT_INFO = ('Location', 'Color', 'Alpha', 'Object Index', 'Random')


def node_object_info(output: str, where: Where, objects) -> np.ndarray:
    """Object Info (Cycles svm_node_object_info) of each sample's object: Location and Color
    (N, 3), Alpha, Object Index (the pass index) and Random (N,)."""
    rows = object_rows(objects)[np.asarray(where.object, np.int64)]
    return {'Location': rows[:, 5, :3], 'Color': rows[:, 6, :3], 'Alpha': rows[:, 6, 3],
            'Object Index': rows[:, 3, 3], 'Random': rows[:, 5, 3]}[output]


def _coordinates(kind: str, where: Where, objects) -> np.ndarray:
    if kind == 'SHADING_NORMAL':
        return np.asarray(where.normal, np.float64)
    if kind == 'UV':
        return np.concatenate([where.uv, np.zeros((len(where.uv), 1))], axis=1)
    if kind == 'REFLECTION':
        n, v = where.normal, where.towards_viewer
        return 2.0 * _dot(n, v)[:, None] * n - v
    rows = object_rows(objects)[np.asarray(where.object, np.int64)]
    m = rows[:, :3, :3]
    if kind == 'NORMAL':
        # Normals go back to object space by the transpose of world_from_object = (m⁻¹)ᵀ.
        world_from_object = np.linalg.inv(m)
        return _normalize(np.einsum('nji,nj->ni', world_from_object, where.normal))
    local = np.einsum('nij,nj->ni', m, where.position) + rows[:, :3, 3]
    if kind == 'OBJECT':
        return local
    if kind == 'GENERATED':
        return local * rows[:, 3, :3] + rows[:, 4, :3]
    raise ValueError(f"unknown texture coordinate {kind!r}")


def node_bump(strength, distance, filter_width, normal_in, h_c, h_x, h_y, where: Where, invert: bool):
    """The Bump node (Cycles svm_node_set_bump): the normal tilted by the height's differences
    h_x − h_c, h_y − h_c read filter_width of a differential beside the sample."""
    zero = np.zeros_like(where.position)
    dpdx = where.dpdx if where.dpdx is not None else zero
    dpdy = where.dpdy if where.dpdy is not None else zero
    rx, ry = np.cross(dpdy, normal_in), np.cross(normal_in, dpdx)
    det = _dot(dpdx, rx)
    surfgrad = (h_x - h_c)[:, None] * rx + (h_y - h_c)[:, None] * ry
    scale = -distance if invert else distance
    out = _normalize(filter_width[:, None] * np.abs(det)[:, None] * normal_in
                     - (scale * np.sign(det))[:, None] * surfgrad)
    zero_out = ~np.any(out != 0.0, axis=1)
    strength = np.maximum(strength, 0.0)[:, None]
    mixed = _normalize(strength * out + (1.0 - strength) * normal_in)
    return np.where(zero_out[:, None], normal_in, mixed)


def node_normal_map(space: str, strength, color, where: Where, objects) -> np.ndarray:
    """The Normal Map node (Cycles svm_node_normal_map): colour 2·(c − ½) a normal. Tangent
    space: in the frame of the corner tangents (object space), the object-space normal and
    their cross product by the bitangent sign, then to world space, reversed for a surface seen
    from behind; no tangent (no UV map): the shading normal. Object and world space (Blender's
    own flip its y and z): into world space, reversed from behind. Mixed towards the shading
    normal by strength."""
    n = 2.0 * (np.asarray(color, np.float64) - 0.5)
    rows = object_rows(objects)[np.asarray(where.object, np.int64)]
    if space == 'TANGENT':
        back = where.backfacing if where.backfacing is not None else np.zeros(len(n), bool)
        tangent = where.tangent if where.tangent is not None else np.zeros((len(n), 4))
        # The object-space normal of the (unturned) shading normal: world_from_objectᵀ · n.
        world_from_object = np.linalg.inv(rows[:, :3, :3])
        unturned = np.where(back[:, None], -where.normal, where.normal)
        normal = _normalize(np.einsum('nji,nj->ni', world_from_object, unturned))
        t = tangent[:, :3]
        b = tangent[:, 3:4] * np.cross(normal, t)
        local = _normalize(n[:, :1] * t + n[:, 1:2] * b + n[:, 2:3] * normal)
        out = _normalize(np.einsum('nji,nj->ni', rows[:, :3, :3], local))
        out = np.where(back[:, None], -out, out)
        strength = np.asarray(strength, np.float64)
        mixed = _normalize(where.normal + (out - where.normal) * np.maximum(strength, 0.0)[:, None])
        out = np.where((strength != 1.0)[:, None], mixed, out)
        has = np.any(t != 0.0, axis=1) & np.any(out != 0.0, axis=1)
        return np.where(has[:, None], out, where.normal)
    if space in ('BLENDER_OBJECT', 'BLENDER_WORLD'):
        n = n * np.array([1.0, -1.0, -1.0])
    if space in ('OBJECT', 'BLENDER_OBJECT'):
        # Object → world for normals: (world_from_object⁻¹)ᵀ = object_from_worldᵀ.
        n = _normalize(np.einsum('nji,nj->ni', rows[:, :3, :3], n))
    else:
        n = _normalize(n)
    if where.backfacing is not None:
        n = np.where(where.backfacing[:, None], -n, n)
    strength = np.asarray(strength, np.float64)
    mixed = _normalize(where.normal + (n - where.normal) * np.maximum(strength, 0.0)[:, None])
    n = np.where((strength != 1.0)[:, None], mixed, n)
    return np.where(np.any(n != 0.0, axis=1)[:, None], n, where.normal)


def evaluate(program: Program, where: Where, images, objects=(), programs=None) -> np.ndarray:
    """The program's RGB (N, 3) at the samples (`images`: Scene.images, for image and ramp
    nodes; `objects`: Scene.objects, for Object, Generated and Normal coordinates; `programs`:
    Scene.patterns, for the heights a Bump node reads)."""
    n = len(where.uv)
    values: list[np.ndarray] = []
    cos_v = _dot(where.normal, where.towards_viewer)

    def arg(k):
        return values[k]

    for node in program.nodes:
        a = [values[k] for k in node.args]
        p = node.params
        op = node.op
        if op == 'value':
            out = np.full(n, p[0])
        elif op == 'color':
            out = np.tile(np.asarray(p, np.float64), (n, 1))
        elif op == 'coordinate':
            out = _coordinates(p[0], where, objects)
        elif op == 'geometry':
            out = {'Position': where.position, 'Normal': where.normal, 'Incoming': where.towards_viewer,
                   'True Normal': where.normal if where.true_normal is None else where.true_normal}[p[0]]
            out = np.asarray(out, np.float64)
        elif op in ('object_info', 'object_info_value'):
            out = node_object_info(p[0], where, objects)
        elif op == 'broadcast':
            out = np.repeat(a[0][:, None], 3, axis=1)
        elif op == 'luminance':
            out = a[0] @ LUMINANCE_WEIGHTS
        elif op == 'average':
            out = a[0].mean(axis=1)
        elif op == 'component':
            out = a[0][:, p[0]]
        elif op == 'combine':
            out = np.stack(a, axis=1)
        elif op == 'to_rgb':
            out = hsv_to_rgb(a[0]) if p[0] == 'HSV' else hsl_to_rgb(a[0]) if p[0] == 'HSL' else a[0]
        elif op == 'from_rgb':
            out = rgb_to_hsv(a[0]) if p[0] == 'HSV' else rgb_to_hsl(a[0]) if p[0] == 'HSL' else a[0]
        elif op == 'math':
            out = node_math(p[0], *a)
            out = np.clip(out, 0.0, 1.0) if p[1] else out
        elif op == 'vector':
            out = node_vector_math(p[0], *a)
        elif op == 'vector_value':
            out = node_vector_value(p[0], *a)
        elif op == 'one_minus':
            out = 1.0 - a[0]
        elif op == 'multiply':
            out = a[0] * a[1]
        elif op == 'add':
            out = a[0] + a[1]
        elif op == 'mix_float':
            t = np.clip(a[0], 0.0, 1.0) if p[0] else a[0]
            out = (1.0 - t) * a[1] + t * a[2]
        elif op == 'mix_vector':
            t = np.clip(a[0], 0.0, 1.0) if p[0] else a[0]
            t = t if t.ndim == 2 else t[:, None]
            out = (1.0 - t) * a[1] + t * a[2]
        elif op == 'mix_color':
            t = np.clip(a[0], 0.0, 1.0) if p[1] else a[0]
            out = node_blend(p[0], t, a[1], a[2])
            out = np.clip(out, 0.0, 1.0) if p[2] else out
        elif op == 'invert':
            out = (1.0 - a[0][:, None]) * a[1] + a[0][:, None] * (1.0 - a[1])
        elif op == 'hue_saturation':
            hue, sat, val, fac, color = a
            hsv = rgb_to_hsv(color)
            hsv[:, 0] = np.mod(hsv[:, 0] + hue + 0.5, 1.0)
            hsv[:, 1] = np.clip(hsv[:, 1] * sat, 0.0, 1.0)
            hsv[:, 2] = hsv[:, 2] * val
            out = np.maximum(fac[:, None] * hsv_to_rgb(hsv) + (1.0 - fac[:, None]) * color, 0.0)
        elif op == 'gamma':
            with np.errstate(all="ignore"):
                out = np.where(a[0] > 0.0, np.power(np.maximum(a[0], 1e-30), a[1][:, None]), a[0])
        elif op == 'bright_contrast':
            color, bright, contrast = a
            out = np.maximum((1.0 + contrast[:, None]) * color + (bright - 0.5 * contrast)[:, None], 0.0)
        elif op == 'clamp':
            out = node_clamp(p[0], *a)
        elif op == 'map_range':
            out = node_map_range(p[0], *a)
            if p[1]:
                out = node_clamp('RANGE', out, a[3], a[4])
        elif op == 'mapping':
            out = node_mapping(p[0], *a)
        elif op == 'map_range_vector':
            out = node_map_range_vector(p[0], bool(p[1]), *a)
        elif op == 'vector_rotate':
            out = node_vector_rotate(p[0], bool(p[1]), *a)
        elif op == 'blackbody':
            out = ramp_lookup(images[p[0]].pixels[0], blackbody_position(a[0]), True)[:, :3]
        elif op in ('ramp', 'ramp_alpha'):
            rgba = ramp_lookup(images[p[0]].pixels[0], a[0], p[1])
            out = rgba[:, :3] if op == 'ramp' else rgba[:, 3]
        elif op in ('voronoi', 'voronoi_fac'):
            out = node_voronoi(*p[:4], *a)[p[4]]
        elif op == 'curves':
            out = node_curves(images[p[0]].pixels[0], a[0], a[1], p[1], p[2], p[3])
        elif op == 'float_curve':
            out = node_float_curve(images[p[0]].pixels[0], a[0], a[1], p[1], p[2], p[3])
        elif op in ('image', 'image_alpha'):
            rgba = textures.image_rgba(images, np.full(n, p[0]), a[0][:, :2])
            out = rgba[:, 3] if op == 'image_alpha' else unpremultiply(rgba) if p[1] else rgba[:, :3]
        elif op in ('checker', 'checker_fac'):
            f = node_checker(a[0] * a[3][:, None])
            out = f if op == 'checker_fac' else np.where(f[:, None] == 1.0, a[1], a[2])
        elif op == 'gradient':
            out = node_gradient(p[0], a[0])
        elif op in ('brick', 'brick_fac'):
            vector, c1, c2, mortar_color, scale, size, smooth, bias, width, height = a
            tint, mortar = node_brick(vector * scale[:, None], size, smooth, bias, width, height, *p)
            if op == 'brick_fac':
                out = mortar
            else:
                c = np.where((mortar != 1.0)[:, None], (1.0 - tint[:, None]) * c1 + tint[:, None] * c2, c1)
                out = c * (1.0 - mortar[:, None]) + mortar_color * mortar[:, None]
        elif op == 'fresnel':
            from .layering import fresnel_dielectric
            out = fresnel_dielectric(cos_v, np.maximum(a[0], 1e-5))
        elif op == 'layer_weight':
            out = node_layer_weight(p[0], a[0], cos_v)
        elif op == 'bump':
            height = programs[p[0] - PATTERN_BASE]
            h = [evaluate(height, w, images, objects, programs)[:, 0]
                 for w in (where, where.shifted(1, a[2]), where.shifted(2, a[2]))]
            out = node_bump(a[0], a[1], a[2], a[3], *h, where, p[1])
        elif op in ('noise', 'noise_fac'):
            fac, color = node_noise(*a, normalize=bool(p[0]), dimensions=int(p[1]), kind=p[2])
            out = fac if op == 'noise_fac' else color
        elif op in ('magic', 'magic_fac'):
            color = node_magic(p[0], a[0], a[1], a[2])
            out = color.mean(axis=-1) if op == 'magic_fac' else color
        elif op in ('white_noise', 'white_noise_fac'):
            value, color = node_white_noise(p[0], a[0], a[1])
            out = value if op == 'white_noise_fac' else color
        elif op == 'wave':
            vector, scale = a[0], a[1]
            out = node_wave(p[0], p[1], p[2], vector * scale[:, None], *a[2:])
        elif op == 'normal_map':
            out = node_normal_map(p[0], a[0], a[1], where, objects)
        else:
            raise ValueError(f"unknown node operation {op!r}")
        values.append(np.asarray(out, np.float64))
    result = values[program.output]
    if result.ndim == 1:
        result = np.repeat(result[:, None], 3, axis=1)
    return result


# --- GLSL -------------------------------------------------------------------------------------

def _literal(v) -> str:
    text = f"{float(v):.9g}"
    if text in ("inf", "-inf", "nan"):
        return "0.0"
    return text if any(c in text for c in ".en") else text + ".0"


def _glsl_expression(node: Node, t, slot: int = -1) -> str:
    """The GLSL of one node, t(k) naming node k's variable; a Value or RGB node reads entry
    `slot` of its program's constants table."""
    a = [t(k) for k in node.args]
    p = node.params
    op = node.op
    if op == 'value': return f"pattern_constant(table, {slot + 1}).x"
    if op == 'color': return f"pattern_constant(table, {slot + 1}).rgb"
    if op == 'coordinate': return f"pattern_coordinate(PATTERN_{p[0]}, g)"
    if op == 'geometry':
        return {'Position': "g.x", 'Normal': "g.n", 'Incoming': "g.v", 'True Normal': "g.ng"}[p[0]]
    if op == 'object_info':
        return f"pattern_object_row(g.object, {5 if p[0] == 'Location' else 6}).xyz"
    if op == 'object_info_value':
        row, k = {'Alpha': (6, 'w'), 'Object Index': (3, 'w'), 'Random': (5, 'w')}[p[0]]
        return f"pattern_object_row(g.object, {row}).{k}"
    if op == 'broadcast': return f"vec3({a[0]})"
    if op == 'luminance': return f"dot({a[0]}, vec3({', '.join(_literal(w) for w in LUMINANCE_WEIGHTS)}))"
    if op == 'average': return f"(({a[0]}).x + ({a[0]}).y + ({a[0]}).z) / 3.0"
    if op == 'component': return f"{a[0]}[{p[0]}]"
    if op == 'combine': return f"vec3({a[0]}, {a[1]}, {a[2]})"
    if op == 'to_rgb': return f"node_to_rgb(NODE_COLOR_{p[0]}, {a[0]})"
    if op == 'from_rgb': return f"node_from_rgb(NODE_COLOR_{p[0]}, {a[0]})"
    if op == 'math':
        e = f"node_math(NODE_MATH_{p[0]}, {a[0]}, {a[1]}, {a[2]})"
        return f"clamp({e}, 0.0, 1.0)" if p[1] else e
    if op == 'vector': return f"node_vector_math(NODE_VECTOR_{p[0]}, {a[0]}, {a[1]}, {a[2]}, {a[3]})"
    if op == 'vector_value': return f"node_vector_value(NODE_VECTOR_VALUE_{p[0]}, {a[0]}, {a[1]})"
    if op == 'one_minus': return f"1.0 - {a[0]}"
    if op == 'multiply': return f"{a[0]} * {a[1]}"
    if op == 'add': return f"{a[0]} + {a[1]}"
    if op in ('mix_float', 'mix_vector'):
        fac = f"clamp({a[0]}, 0.0, 1.0)" if p[0] else a[0]
        return f"mix({a[1]}, {a[2]}, {fac})"
    if op == 'mix_color':
        fac = f"clamp({a[0]}, 0.0, 1.0)" if p[1] else a[0]
        e = f"node_blend(NODE_BLEND_{p[0]}, {fac}, {a[1]}, {a[2]})"
        return f"clamp({e}, 0.0, 1.0)" if p[2] else e
    if op == 'invert': return f"mix({a[1]}, vec3(1.0) - {a[1]}, {a[0]})"
    if op == 'hue_saturation': return f"node_hue_saturation({', '.join(a)})"
    if op == 'gamma': return f"node_gamma({a[0]}, {a[1]})"
    if op == 'bright_contrast': return f"max((1.0 + {a[2]}) * {a[0]} + vec3({a[1]} - 0.5 * {a[2]}), vec3(0.0))"
    if op == 'clamp': return f"node_clamp({int(p[0] == 'RANGE')}, {a[0]}, {a[1]}, {a[2]})"
    if op == 'map_range':
        e = f"node_map_range(NODE_MAP_RANGE_{p[0]}, {', '.join(a)})"
        return f"node_clamp(1, {e}, {a[3]}, {a[4]})" if p[1] else e
    if op == 'mapping': return f"node_mapping(NODE_MAPPING_{p[0]}, {', '.join(a)})"
    if op == 'map_range_vector':
        return f"node_map_range_vector(NODE_MAP_RANGE_{p[0]}, {int(bool(p[1]))}, {', '.join(a)})"
    if op == 'blackbody':
        low, high = BLACKBODY_RANGE
        return f"node_blackbody({p[0]}, {a[0]}, {_literal(1.0 / low)}, {_literal(1.0 / high)})"
    if op == 'vector_rotate':
        return f"node_vector_rotate(NODE_ROTATE_{p[0]}, {int(bool(p[1]))}, {', '.join(a)})"
    if op == 'ramp': return f"node_ramp({p[0]}, {a[0]}, {int(bool(p[1]))}).rgb"
    if op == 'ramp_alpha': return f"node_ramp({p[0]}, {a[0]}, {int(bool(p[1]))}).a"
    if op in ('voronoi', 'voronoi_fac'):
        field = {'Distance': 'distance', 'Color': 'color', 'Position': 'position', 'Radius': 'radius', 'W': 'w'}[p[4]]
        return (f"node_voronoi({int(p[0])}, NODE_VORONOI_{p[1]}, NODE_VORONOI_{p[2]}, {int(bool(p[3]))}, "
                f"{', '.join(a)}).{field}")
    if op in ('curves', 'float_curve'):
        curve = f"{p[0]}, {a[0]}, {a[1]}, {_literal(p[1])}, {_literal(p[2])}, {int(bool(p[3]))}"
        return f"node_curves({curve})" if op == 'curves' else f"node_float_curve({curve})"
    if op == 'image':
        e = f"image_rgba({p[0]}, ({a[0]}).xy)"
        return f"node_unpremultiply({e})" if p[1] else f"{e}.rgb"
    if op == 'image_alpha': return f"image_rgba({p[0]}, ({a[0]}).xy).a"
    if op == 'checker': return f"(node_checker({a[0]} * {a[3]}) == 1.0 ? {a[1]} : {a[2]})"
    if op == 'checker_fac': return f"node_checker({a[0]} * {a[3]})"
    if op == 'gradient': return f"node_gradient(NODE_GRADIENT_{p[0]}, {a[0]})"
    if op in ('brick', 'brick_fac'):
        settings = f"{_literal(p[0])}, {int(p[1])}, {_literal(p[2])}, {int(p[3])}"
        e = f"node_brick({a[0]} * {a[4]}, {a[5]}, {a[6]}, {a[7]}, {a[8]}, {a[9]}, {settings})"
        if op == 'brick_fac':
            return f"{e}.y"
        return f"node_brick_color({e}, {a[1]}, {a[2]}, {a[3]})"
    if op == 'fresnel': return f"node_fresnel({a[0]}, g)"
    if op == 'layer_weight': return f"node_layer_weight({int(p[0] == 'Fresnel')}, {a[0]}, g)"
    if op == 'bump':
        # The height's own program, called directly (GLSL allows no recursion through the
        # dispatcher): its shape's function with its table.
        shape, table = _SHAPE_OF[p[0]]
        h = lambda where: f"pattern_shape_{shape}({where}, PATTERN_CONSTANTS + {table}).x"
        return (f"node_bump({a[0]}, {a[1]}, {a[2]}, {a[3]}, {h('g')}, "
                f"{h(f'node_bump_shift(g, {a[2]}, 1)')}, {h(f'node_bump_shift(g, {a[2]}, 2)')}, g, "
                f"{int(bool(p[1]))})")
    if op == 'normal_map': return f"node_normal_map(NODE_NORMAL_MAP_{p[0]}, {a[0]}, {a[1]}, g)"
    if op == 'wave':
        return (f"node_wave({int(bool(p[0]))}, NODE_WAVE_{p[1]}, NODE_WAVE_PROFILE_{p[2]}, "
                f"{a[0]} * {a[1]}, {', '.join(a[2:])})")
    if op in ('noise', 'noise_fac'):
        call = f"node_noise({int(p[1])}, NODE_NOISE_{p[2]}, {', '.join(a)}, {int(bool(p[0]))})"
        return f"{call}.x" if op == 'noise_fac' else f"{call}.yzw"
    if op == 'magic': return f"node_magic({int(p[0])}, {', '.join(a)})"
    if op == 'magic_fac': return f"node_magic_fac({int(p[0])}, {', '.join(a)})"
    if op == 'white_noise': return f"node_white_noise_color({int(p[0])}, {a[0]}, {a[1]})"
    if op == 'white_noise_fac': return f"node_white_noise_value({int(p[0])}, {a[0]}, {a[1]})"
    raise ValueError(f"unknown node operation {op!r}")


def glsl_program(program: Program, name: str) -> str:
    """`vec3 <name>(Sample g, int table)`: the program's shape as a GLSL function, reading its
    numbers from image `table` of the atlas (`constant_tables`)."""
    lines = [f"vec3 {name}(Sample g, int table)", "{"]
    slot = 0
    for i, node in enumerate(program.nodes):
        kind = "float" if node.is_float else "vec3"
        lines.append(f"  {kind} t{i} = {_glsl_expression(node, lambda k: f't{k}', slot)};")
        slot += node.op in _CONSTANT_OPS
    out = program.nodes[program.output]
    result = f"vec3(t{program.output})" if out.is_float else f"t{program.output}"
    lines += [f"  return {result};", "}"]
    return "\n".join(lines) + "\n"


def shape_ids(programs: list[Program]) -> list[int]:
    """Each program's shape number (programs of one shape share a GLSL function), in order of
    first use."""
    seen: dict = {}
    return [seen.setdefault(p.shape(), len(seen)) for p in programs]


def constant_tables(programs: list[Program]) -> list:
    """One-row images (scene.Image), one a program, that its GLSL reads: texel 0 holds its shape
    number, then its Value and RGB numbers. They go last in Scene.images."""
    from ..scene import Image
    out = []
    for i, (program, shape) in enumerate(zip(programs, shape_ids(programs))):
        rows = np.concatenate([[[shape, 0.0, 0.0, 0.0]], program.constants()]).astype(np.float32)
        out.append(Image(f"node program {i} constants", rows.reshape(1, -1, 4)))
    return out


_SHAPE_OF: dict = {}   # texture index → (shape, table offset), while glsl_programs writes


def _dispatch(shapes: list[int], depth: int) -> list[str]:
    """The shapes (sorted) chosen by `shape`, halving the list at each test (a balanced tree of
    ifs: Mesa's llvmpipe miscompiles a switch of some 80 cases or more)."""
    pad = "  " * depth
    if len(shapes) == 1:
        return [f"{pad}return pattern_shape_{shapes[0]}(g, table);"]
    half = len(shapes) // 2
    return ([f"{pad}if (shape < {shapes[half]}) {{"] + _dispatch(shapes[:half], depth + 1) +
            [f"{pad}}}"] + _dispatch(shapes[half:], depth))


def glsl_programs(programs: list[Program], tables_start: int = 0, used=None) -> str:
    """One GLSL function per program shape and `pattern_rgb(index, g)`, which materials.glsl
    reads a texture index through: an image below PATTERN_BASE; program index − PATTERN_BASE
    above, whose constants table is image tables_start + that (`constant_tables`, the last
    images of the scene) and names its shape. `used`: the texture indices this source must read
    (the shading passes' colours, or the G-buffer's normals; None: all), so a pass compiles only
    the shapes it can reach (and the heights their Bumps read)."""
    ids = shape_ids(programs)
    _SHAPE_OF.clear()
    _SHAPE_OF.update({PATTERN_BASE + i: (shape, i) for i, shape in enumerate(ids)})
    first = {}
    for i, shape in enumerate(ids):
        first.setdefault(shape, i)
    wanted = range(len(programs)) if used is None else \
        sorted({i - PATTERN_BASE for i in used if is_pattern(i)})
    reached, stack = set(), list(wanted)
    while stack:
        i = stack.pop()
        if ids[i] in reached:
            continue
        reached.add(ids[i])
        stack += [n.params[0] - PATTERN_BASE for n in programs[i].nodes if n.op == 'bump']
    dispatched = sorted({ids[i] for i in wanted})
    parts = [f"#define PATTERN_CONSTANTS {int(tables_start)}\n"] if programs else []
    parts += [glsl_program(programs[first[k]], f"pattern_shape_{k}") for k in sorted(reached)]
    body = ["vec3 pattern_rgb(int index, Sample g)", "{",
            "  if (index < PATTERN_BASE) {", "    return image_rgb(index, g.uv);", "  }"]
    if dispatched:
        body.append("  int table = PATTERN_CONSTANTS + index - PATTERN_BASE;")
        body.append("  int shape = int(pattern_constant(table, 0).x + 0.5);")
        body += _dispatch(dispatched, 1)
    else:
        body.append("  return vec3(1.0);")
    body += ["}"]
    _SHAPE_OF.clear()
    return "".join(parts) + "\n".join(body) + "\n"


# --- the scene's programs ---------------------------------------------------------------------

class PatternTable:
    """The scene's programs, each once (by its nodes): `add` gives its texture index."""

    def __init__(self):
        self.programs: list[Program] = []
        self._index: dict = {}

    def add(self, program: Program) -> int:
        key = program.key()
        if key not in self._index:
            self.programs.append(program)
            self._index[key] = len(self.programs) - 1
        return PATTERN_BASE + self._index[key]

    def program(self, index: int) -> Program:
        return self.programs[index - PATTERN_BASE]

    def _leaf(self, program: Program, index: int) -> int:
        """Texture index `index` as a node of `program`: a program's nodes, an image at the UV
        map, or 1 for -1."""
        if is_pattern(index):
            return program.include(self.program(index))
        if index >= 0:
            return program.add('image', program.add('coordinate', params=('UV',)), params=(index, False))
        return program.color((1.0, 1.0, 1.0))

    def _total(self, program: Program, terms) -> int:
        """Σ rgb · texture over terms of (rgb, texture index), as a node of `program`."""
        total = None
        for rgb, index in terms:
            term = program.add('multiply', program.color(rgb), self._leaf(program, index))
            total = term if total is None else program.add('add', total, term)
        return total

    def weighted_sum(self, terms) -> int:
        """The index of Σ rgb · texture over terms of (rgb, texture index): terms on different
        textures summed exactly (what Mix and Add Shader make of textured shaders)."""
        program = Program()
        program.output = self._total(program, terms)
        return self.add(program)

    def opacity(self, terms) -> int:
        """The index of a surface's opacity, 1 − luminance(Σ rgb · texture) clamped into [0, 1],
        over its Transparent BSDF terms (rgb, texture index)."""
        program = Program()
        total = self._total(program, terms)
        seen = program.add('clamp', program.add('one_minus', program.add('luminance', total)),
                           program.value(0.0), program.value(1.0), params=('MINMAX',))
        program.output = program.as_triple(seen)
        return self.add(program)

    def reciprocal(self, factor: int) -> int:
        """The index of 1 / program `factor` (0 where it is 0), as a grey triple."""
        program = Program()
        f = program.as_float(program.include(self.program(factor)))
        program.output = program.as_triple(
            program.add('math', program.value(1.0), f, f, params=('DIVIDE', False)))
        return self.add(program)

    def product(self, index: int, factor: int, invert: bool = False) -> int:
        """The index of texture `index` × program `factor` (× 1 − factor with invert): a Mix
        Shader's textured factor applied to one of its shaders' terms."""
        program = Program()
        f = program.include(self.program(factor))
        if invert:
            f = program.add('one_minus', f) if program.nodes[f].is_float else \
                program.add('add', program.color((1.0, 1.0, 1.0)),
                            program.add('multiply', program.color((-1.0, -1.0, -1.0)), f))
        program.output = f if index == -1 else program.add('multiply', self._leaf(program, index), f)
        return self.add(program)


def is_pattern(index: int) -> bool:
    return index >= PATTERN_BASE


def texture_rgb(images, patterns, index, where: Where, objects=()) -> np.ndarray:
    """RGB (N, 3) of texture index[i] at where[i]: an image at its UV, a program evaluated, 1
    for -1 (the numpy twin of materials.glsl pattern_rgb). patterns: Scene.patterns."""
    index = np.asarray(index, np.int64).reshape(-1)
    out = np.ones((index.size, 3))
    images_only = index < PATTERN_BASE
    if np.any(images_only):
        out[images_only] = textures.image_rgb(images, index[images_only], where.uv[images_only])
    for k in np.unique(index[~images_only]):
        sel = index == k
        out[sel] = evaluate(patterns[int(k) - PATTERN_BASE], where.take(sel), images, objects, patterns)
    return out


def sample_domain(count: int = 4096) -> Where:
    """Where a program's average is taken when no surface is at hand (the colour a constant
    input stands in for): UV over the unit square and positions over the unit cube around the
    origin, by the Halton sequence (bases 2, 3, 5), facing +Z, seen from +Z, object 0."""
    from .sequences import radical_inverse
    i = np.arange(count)
    uv = np.stack([radical_inverse(i, 2), radical_inverse(i, 3)], axis=1)
    position = np.stack([uv[:, 0], uv[:, 1], radical_inverse(i, 5)], axis=1) * 2.0 - 1.0
    z = np.tile([0.0, 0.0, 1.0], (count, 1))
    return Where(uv, position, z, z, np.zeros(count, np.int64))
