"""Node programs (core/patterns.py, shaders/patterns.glsl): every node operation's GLSL held to its
numpy twin on random shading samples of three turned, scaled objects, and the twin's formulas
checked against values worked out by hand from Cycles' SVM code where a slip would hide (the
checker's parity, the brick hash, Mapping's rotation order, Map Range's modes)."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import patterns
from gi_addon.core.patterns import PATTERN_BASE, Program, Where
from gi_addon.core.quality import Quality
from gi_addon.gpu.shaders import library
from gi_addon.scene import Image, ObjectInfo, Scene, World
from glsl_evaluate import evaluate_glsl_in_context
from gpu_context import run_in_gpu_context

RNG = np.random.default_rng(77)
SAMPLES = 240          # shading samples per program


def _objects():
    out = []
    for i, (angles, scale, offset) in enumerate((((0.3, -0.5, 1.1), (1.5, 0.7, 2.0), (0.4, -1.0, 0.2)),
                                                 ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)),
                                                 ((-1.2, 0.4, 2.5), (0.5, 2.5, 1.2), (2.0, 0.5, -1.0)))):
        world_from_object = np.eye(4)
        world_from_object[:3, :3] = patterns.euler_matrix(np.array(angles)) @ np.diag(scale)
        world_from_object[:3, 3] = offset
        out.append(ObjectInfo(f"o{i}", 0, 0, np.zeros(3), np.zeros(3),
                              object_from_world=np.linalg.inv(world_from_object),
                              generated=(np.array([0.5, 0.25, 1.0]) * (i + 1), np.array([0.5, 0.4, 0.3]))))
    return out


OBJECTS = _objects()
IMAGE = Image("noise", np.concatenate([RNG.uniform(0, 3, (9, 13, 3)), RNG.uniform(0, 1, (9, 13, 1))],
                                      axis=2).astype(np.float32))
RAMP = Image("ramp", RNG.uniform(0, 1.5, (1, patterns.RAMP_TABLE_SIZE, 4)).astype(np.float32))
# A Curves node's table (RAMP_TABLE_SIZE + 1 entries, as Cycles bakes curves), image 2; its own
# generator, so the samples below stay what they were.
CURVE = Image("curve", np.cumsum(np.random.default_rng(7).uniform(-0.01, 0.03, (1, patterns.RAMP_TABLE_SIZE + 1, 4)),
                                 axis=1).astype(np.float32))
IMAGES = [IMAGE, RAMP, CURVE, Image("blackbody", patterns.blackbody_table().astype(np.float32).reshape(1, -1, 4))]


def _base(p: Program):
    """Varied inputs: object position P, Generated G, components of P, the UV's u."""
    P = p.add('coordinate', params=('OBJECT',))
    G = p.add('coordinate', params=('GENERATED',))
    x, y, z = (p.add('component', P, params=(k,)) for k in range(3))
    u = p.add('component', p.add('coordinate', params=('UV',)), params=(0,))
    return P, G, x, y, z, u


def _program(build) -> Program:
    p = Program()
    p.output = p.as_triple(build(p, *_base(p)))
    return p


def _cases() -> dict[str, Program]:
    cases = {}
    for op in patterns.MATH_OPS:
        cases[f"math {op}"] = _program(lambda p, P, G, x, y, z, u, op=op: p.add('math', x, y, z, params=(op, False)))
    cases["math clamped"] = _program(lambda p, P, G, x, y, z, u: p.add('math', x, y, z, params=('MULTIPLY', True)))
    for op in patterns.VECTOR_OPS:
        cases[f"vector {op}"] = _program(lambda p, P, G, x, y, z, u, op=op: p.add(
            'vector', P, G, p.add('coordinate', params=('NORMAL',)), z, params=(op,)))
    for op in patterns.VECTOR_VALUE_OPS:
        cases[f"vector {op}"] = _program(lambda p, P, G, x, y, z, u, op=op: p.add('vector_value', P, G, params=(op,)))
    for kind in patterns.BLEND_TYPES:
        cases[f"blend {kind}"] = _program(lambda p, P, G, x, y, z, u, kind=kind: p.add(
            'mix_color', u, p.add('vector', G, P, P, x, params=('FRACTION',)), G, params=(kind, True, False)))
    cases["blend clamped result"] = _program(lambda p, P, G, x, y, z, u: p.add(
        'mix_color', u, P, G, params=('ADD', False, True)))
    for kind in patterns.MAPPING_TYPES:
        cases[f"mapping {kind}"] = _program(lambda p, P, G, x, y, z, u, kind=kind: p.add(
            'mapping', P, G, p.add('combine', u, y, z), p.add('combine', x, p.value(0.7), y), params=(kind,)))
    for kind in patterns.MAP_RANGE_TYPES:
        for clamp in (False, True):
            cases[f"map range {kind} {clamp}"] = _program(lambda p, P, G, x, y, z, u, kind=kind, clamp=clamp: p.add(
                'map_range', x, p.value(-0.5), y, p.value(0.2), p.value(1.5), p.value(4.0), params=(kind, clamp)))
    cases["map range reversed"] = _program(lambda p, P, G, x, y, z, u: p.add(
        'map_range', x, p.value(1.0), p.value(-1.0), z, p.value(1.5), p.value(3.0), params=('SMOOTHSTEP', False)))
    for kind in ('MINMAX', 'RANGE'):
        cases[f"clamp {kind}"] = _program(lambda p, P, G, x, y, z, u, kind=kind: p.add('clamp', x, y, z, params=(kind,)))
    for interpolate in (False, True):
        cases[f"ramp {interpolate}"] = _program(lambda p, P, G, x, y, z, u, i=interpolate: p.add('ramp', u, params=(1, i)))
        cases[f"ramp alpha {interpolate}"] = _program(lambda p, P, G, x, y, z, u, i=interpolate: p.add('ramp_alpha', x, params=(1, i)))
    for extrapolate in (False, True):
        cases[f"rgb curves {extrapolate}"] = _program(lambda p, P, G, x, y, z, u, e=extrapolate: p.add(
            'curves', u, P, params=(2, -0.5, 1.5, e)))
        cases[f"float curve {extrapolate}"] = _program(lambda p, P, G, x, y, z, u, e=extrapolate: p.add(
            'float_curve', p.add('clamp', u, p.value(0.0), p.value(1.0), params=('MINMAX',)), x,
            params=(2, -1.0, 0.8, e)))
    cases["curves of one x"] = _program(lambda p, P, G, x, y, z, u: p.add('curves', p.value(0.6), G, params=(2, 0.3, 0.3, True)))
    # Voronoi: (dimensions, feature, metric, normalize, output), detail, smoothness, exponent.
    for settings, detail, smooth, exponent in (
            ((3, 'F1', 'EUCLIDEAN', False, 'Distance'), 0.0, 1.0, 0.5),
            ((3, 'F1', 'EUCLIDEAN', False, 'Color'), 0.0, 1.0, 0.5),
            ((3, 'F1', 'MANHATTAN', True, 'Position'), 2.5, 1.0, 0.5),
            ((3, 'F1', 'CHEBYCHEV', False, 'Distance'), 1.0, 1.0, 0.5),
            ((3, 'F1', 'MINKOWSKI', True, 'Distance'), 0.0, 1.0, 1.7),
            ((3, 'F2', 'EUCLIDEAN', True, 'Distance'), 1.5, 1.0, 0.5),
            ((3, 'F2', 'EUCLIDEAN', False, 'Color'), 0.0, 1.0, 0.5),
            ((3, 'SMOOTH_F1', 'EUCLIDEAN', True, 'Distance'), 0.0, 0.6, 0.5),
            ((3, 'SMOOTH_F1', 'EUCLIDEAN', False, 'Color'), 1.3, 1.0, 0.5),
            ((3, 'DISTANCE_TO_EDGE', 'EUCLIDEAN', True, 'Distance'), 2.4, 1.0, 0.5),
            ((3, 'N_SPHERE_RADIUS', 'EUCLIDEAN', False, 'Radius'), 0.0, 1.0, 0.5),
            ((2, 'F1', 'EUCLIDEAN', False, 'Color'), 0.0, 1.0, 0.5),
            ((2, 'F2', 'MANHATTAN', True, 'Position'), 1.0, 1.0, 0.5),
            ((2, 'SMOOTH_F1', 'EUCLIDEAN', False, 'Distance'), 0.0, 0.8, 0.5),
            ((2, 'DISTANCE_TO_EDGE', 'EUCLIDEAN', False, 'Distance'), 0.0, 1.0, 0.5),
            ((2, 'N_SPHERE_RADIUS', 'EUCLIDEAN', False, 'Radius'), 0.0, 1.0, 0.5)):
        op = 'voronoi' if settings[4] in ('Color', 'Position') else 'voronoi_fac'
        cases[f"voronoi {settings} {detail}"] = _program(lambda p, P, G, x, y, z, u, s=settings, d=detail, sm=smooth, e=exponent, op=op: p.add(
            op, P, p.value(0.0), p.value(1.7), p.value(d), p.value(0.6), p.value(2.1), p.value(sm),
            p.value(e), p.add('clamp', u, p.value(0.0), p.value(1.0), params=('MINMAX',)), params=s))
    for kind in patterns.MAP_RANGE_TYPES:
        for clamp in (False, True):
            cases[f"map range vector {kind} {clamp}"] = _program(lambda p, P, G, x, y, z, u, kind=kind, clamp=clamp: p.add(
                'map_range_vector', P, p.color((-0.5, 0.2, 0.0)), G, p.color((0.2, 1.0, -0.3)),
                p.color((1.5, -0.4, 2.0)), p.color((4.0, 0.0, 2.0)), params=(kind, clamp)))
    for kind in patterns.ROTATE_TYPES:
        for invert in (False, True):
            cases[f"vector rotate {kind} {invert}"] = _program(lambda p, P, G, x, y, z, u, kind=kind, inv=invert: p.add(
                'vector_rotate', P, p.color((0.3, -0.2, 0.1)), G, p.add('combine', u, y, z), x, params=(kind, inv)))
    cases["vector rotate zero axis"] = _program(lambda p, P, G, x, y, z, u: p.add(
        'vector_rotate', P, G, p.color((0.0, 0.0, 0.0)), G, x, params=('AXIS_ANGLE', False)))
    cases["blackbody"] = _program(lambda p, P, G, x, y, z, u: p.add(
        'blackbody', p.add('math', x, p.value(3500.0), p.value(5000.0), params=('MULTIPLY_ADD', False)), params=(3,)))
    for output in ('Position', 'Normal', 'True Normal', 'Incoming'):
        cases[f"geometry {output}"] = _program(lambda p, P, G, x, y, z, u, o=output: p.add('geometry', params=(o,)))
    cases["image"] = _program(lambda p, P, G, x, y, z, u: p.add('image', P, params=(0, False)))
    cases["image unassociated"] = _program(lambda p, P, G, x, y, z, u: p.add('image', G, params=(0, True)))
    cases["image alpha"] = _program(lambda p, P, G, x, y, z, u: p.add('image_alpha', G, params=(0,)))
    cases["checker"] = _program(lambda p, P, G, x, y, z, u: p.add('checker', P, G, p.color((0.1, 0.9, 0.3)), p.value(2.5)))
    cases["checker fac"] = _program(lambda p, P, G, x, y, z, u: p.add('checker_fac', G, G, G, p.value(3.0)))
    for kind in patterns.GRADIENT_TYPES:
        cases[f"gradient {kind}"] = _program(lambda p, P, G, x, y, z, u, kind=kind: p.add('gradient', P, params=(kind,)))
    for settings in ((0.5, 2, 1.0, 2), (0.3, 3, 0.6, 2), (0.0, 1, 1.0, 1)):
        for op in ('brick', 'brick_fac'):
            cases[f"{op} {settings}"] = _program(lambda p, P, G, x, y, z, u, s=settings, op=op: p.add(
                op, P, G, p.color((0.8, 0.2, 0.1)), p.color((0.2, 0.2, 0.25)), p.value(2.0),
                p.value(0.04), p.add('clamp', u, p.value(0.0), p.value(1.0), params=('MINMAX',)),
                y, p.value(0.5), p.value(0.25), params=s))
    for normalize, dims, kind in ((False, 3, 'FBM'), (True, 3, 'FBM'), (True, 2, 'FBM'), (False, 3, 'MULTIFRACTAL'),
                                  (False, 2, 'HYBRID_MULTIFRACTAL'), (False, 3, 'HYBRID_MULTIFRACTAL'),
                                  (False, 3, 'RIDGED_MULTIFRACTAL'), (False, 2, 'HETERO_TERRAIN'),
                                  (False, 3, 'HETERO_TERRAIN'), (True, 1, 'FBM'), (False, 1, 'RIDGED_MULTIFRACTAL'),
                                  (True, 4, 'FBM'), (False, 4, 'HYBRID_MULTIFRACTAL')):
        for op in ('noise', 'noise_fac'):
            cases[f"{op} {normalize} {dims}D {kind}"] = _program(lambda p, P, G, x, y, z, u, n=normalize, op=op, d=dims, k=kind: p.add(
                op, P, p.add('math', y, p.value(2.3), z, params=('MULTIPLY_ADD', False)), p.value(1.7),
                p.add('math', u, p.value(3.0), u, params=('MULTIPLY', False)),
                p.value(0.55), p.value(2.0), p.value(0.7), p.value(1.3),
                p.add('math', y, p.value(0.3), y, params=('MULTIPLY', False)), params=(n, d, k)))
    # White noise hashes its input's float bits: fed integers (snapped coordinates, as artists
    # use it for a colour per tile), float32 and float64 agree to the bit.
    def snapped(p, P, u, z):
        cells = p.add('vector', p.add('vector', P, p.color((4.0, 4.0, 4.0)), P, z, params=('MULTIPLY',)),
                      P, P, z, params=('FLOOR',))
        w = p.add('math', p.add('math', u, p.value(5.0), u, params=('MULTIPLY', False)), u, u,
                  params=('FLOOR', False))
        return cells, w
    # (at depth 10 each turn amplifies the float32 round-off by the distortion: a mild one)
    for depth in (0, 2, 10):
        for op in ('magic', 'magic_fac'):
            cases[f"{op} {depth}"] = _program(lambda p, P, G, x, y, z, u, d=depth, op=op: p.add(
                op, P, p.value(0.8), p.add('math', u, p.value(2.0 if d < 10 else 0.6), u,
                                           params=('MULTIPLY', False)), params=(d,)))
    for dimensions in (1, 2, 3, 4):
        for op in ('white_noise', 'white_noise_fac'):
            cases[f"{op} {dimensions}D"] = _program(lambda p, P, G, x, y, z, u, d=dimensions, op=op: p.add(
                op, *snapped(p, P, u, z), params=(d,)))
    for rings, direction, profile in ((False, 'X', 'SIN'), (False, 'DIAGONAL', 'SAW'), (True, 'Z', 'TRI'),
                                      (True, 'SPHERICAL', 'SIN')):
        cases[f"wave {rings} {direction} {profile}"] = _program(
            lambda p, P, G, x, y, z, u, r=rings, d=direction, pr=profile: p.add(
                'wave', P, p.value(0.3), p.add('math', u, p.value(2.0), u, params=('MULTIPLY', False)),
                p.value(2.5), p.value(1.5), p.value(0.5), y, params=(r, d, pr)))
    cases["hue saturation"] = _program(lambda p, P, G, x, y, z, u: p.add(
        'hue_saturation', x, p.value(1.3), y, u, G))
    cases["gamma"] = _program(lambda p, P, G, x, y, z, u: p.add('gamma', P, y))
    cases["bright contrast"] = _program(lambda p, P, G, x, y, z, u: p.add('bright_contrast', G, x, y))
    cases["invert"] = _program(lambda p, P, G, x, y, z, u: p.add('invert', u, G))
    cases["luminance"] = _program(lambda p, P, G, x, y, z, u: p.add('luminance', P))
    cases["average"] = _program(lambda p, P, G, x, y, z, u: p.add('average', G))
    for mode in patterns.COLOR_MODES:
        cases[f"to rgb {mode}"] = _program(lambda p, P, G, x, y, z, u, m=mode: p.add(
            'to_rgb', p.add('vector', G, G, G, x, params=('FRACTION',)), params=(m,)))
        cases[f"from rgb {mode}"] = _program(lambda p, P, G, x, y, z, u, m=mode: p.add(
            'from_rgb', p.add('vector', G, G, G, x, params=('ABSOLUTE',)), params=(m,)))
    cases["fresnel"] = _program(lambda p, P, G, x, y, z, u: p.add('fresnel', p.add('math', u, p.value(2.0), u, params=('ADD', False))))
    for output in ('Fresnel', 'Facing'):
        cases[f"layer weight {output}"] = _program(lambda p, P, G, x, y, z, u, o=output: p.add(
            'layer_weight', p.add('math', u, p.value(0.0), u, params=('FRACT', False)), params=(o,)))
    for invert in (False, True):
        cases[f"bump {invert}"] = _program(lambda p, P, G, x, y, z, u, inv=invert: p.add(
            'bump', p.value(0.8), p.value(0.3), p.value(0.5), p.add('coordinate', params=('SHADING_NORMAL',)),
            params=(PATTERN_BASE + len(HEIGHTS) - 1, inv)))
    for space in patterns.NORMAL_MAP_SPACES:
        cases[f"normal map {space}"] = _program(lambda p, P, G, x, y, z, u, sp=space: p.add(
            'normal_map', p.add('math', u, p.value(1.5), u, params=('MULTIPLY', False)),
            p.add('vector', G, G, G, x, params=('FRACTION',)), params=(sp,)))
    for kind in patterns.COORDINATES:
        cases[f"coordinate {kind}"] = _program(lambda p, P, G, x, y, z, u, k=kind: p.add('coordinate', params=(k,)))
    return cases


def _height() -> Program:
    """A smooth height of the object position, for Bump (program 0 of the table)."""
    p = Program()
    P = p.add('coordinate', params=('OBJECT',))
    x, y = (p.add('component', P, params=(k,)) for k in range(2))
    p.output = p.as_triple(p.add('math', p.add('math', x, p.value(3.0), x, params=('MULTIPLY', False)),
                                 p.value(0.0), y, params=('SINE', False)))
    return p


HEIGHTS = [_height()]
CASES = _cases()
NAMES = list(CASES)


def _unit_rows(n):
    v = RNG.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _samples(n):
    x = RNG.uniform(-2.0, 2.0, (n, 3))
    normal = RNG.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    v = RNG.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    normal *= np.sign(np.sum(normal * v, axis=1, keepdims=True))
    uv = RNG.uniform(-1.5, 2.5, (n, 2))
    obj = RNG.integers(0, len(OBJECTS), n)
    # Differentials across a sample in the surface's plane, a few hundredths long.
    dpdx = np.cross(normal, _unit_rows(n)) * 0.03
    dpdy = np.cross(normal, dpdx) * 1.3
    duv = RNG.uniform(-0.02, 0.02, (n, 4))
    tangent = np.concatenate([np.cross(normal, _unit_rows(n)), np.where(RNG.random((n, 1)) < 0.5, -1.0, 1.0)], axis=1)
    return Where(uv, x, normal, v, obj, dpdx, dpdy, duv[:, :2], duv[:, 2:], RNG.random(n) < 0.3, tangent)


WHERE = _samples(SAMPLES * len(CASES))
INDEX = np.repeat(np.arange(len(CASES)), SAMPLES) + len(HEIGHTS)
PROGRAMS = HEIGHTS + [CASES[n] for n in NAMES]


def _scene() -> Scene:
    return Scene(np.zeros((0, 3, 3), np.float32), np.zeros((0, 3, 3), np.float32),
                 np.zeros((0, 3, 2), np.float32), np.zeros(0, np.int32), np.zeros(0, np.int32),
                 [], OBJECTS, [], World(), None, IMAGES + patterns.constant_tables(PROGRAMS),
                 patterns=PROGRAMS)


@pytest.fixture(scope="module")
def gpu_values():
    def run():
        from gi_addon.gpu.resources import SceneResources
        resources = SceneResources(_scene(), Quality())
        textures = {k: resources.textures()[k] for k in ("object_table", "image_table", "image_atlas")}
        source = library("common.glsl", "fresnel.glsl", "images.glsl", defines={"FRESNEL_MODEL": 0},
                         patterns=patterns.glsl_programs(PROGRAMS, len(IMAGES)))
        body = ("Sample g; g.covered = true; g.x = x; g.n = n; g.ng = n; g.v = v; g.material = 0;"
                " g.object = int(obj + 0.5); g.uv = duv.xy; g.duvdx = duv.zw; g.duvdy = uvy.xy;"
                " g.dpdx = dx; g.dpdy = dy; g.backfacing = uvy.z > 0.5; g.tangent = tan;"
                " return vec4(pattern_rgb(PATTERN_BASE + int(k + 0.5), g), 0.0);")
        f32 = lambda a: np.asarray(a, np.float32)
        return evaluate_glsl_in_context(source, body, {
            "x": f32(WHERE.position), "n": f32(WHERE.normal), "v": f32(WHERE.towards_viewer),
            "duv": f32(np.concatenate([WHERE.uv, WHERE.duvdx], axis=1)),
            "uvy": f32(np.concatenate([WHERE.duvdy, WHERE.backfacing[:, None]], axis=1)),
            "dx": f32(WHERE.dpdx), "dy": f32(WHERE.dpdy), "tan": f32(WHERE.tangent),
            "obj": WHERE.object.astype(np.float32), "k": INDEX.astype(np.float32)}, textures)[:, :3]
    return run_in_gpu_context(run)


def _twin_inputs():
    """The samples as the GPU sees them (float32), so both sides start from the same numbers."""
    f = lambda a: np.asarray(a, np.float32).astype(np.float64)
    w = WHERE
    return Where(f(w.uv), f(w.position), f(w.normal), f(w.towards_viewer), w.object, f(w.dpdx),
                 f(w.dpdy), f(w.duvdx), f(w.duvdy), w.backfacing, f(w.tangent))


NUMPY = patterns.texture_rgb(IMAGES, PROGRAMS, PATTERN_BASE + INDEX, _twin_inputs(), OBJECTS)


@pytest.mark.parametrize("name", NAMES)
def test_node_glsl_matches_numpy_twin(gpu_values, name):
    k = NAMES.index(name)
    rows = INDEX == k + len(HEIGHTS)
    got, want = gpu_values[rows], NUMPY[rows]
    finite = np.isfinite(want).all(axis=1) & (np.abs(want) < 1e6).all(axis=1)
    assert finite.mean() > 0.9, f"{name}: the twin's values are mostly not finite"
    close = np.all(np.abs(got - want) <= 2e-4 + 2e-4 * np.abs(want), axis=1)
    # Floors, parity and hash inputs may fall either side of an edge in float32: a few samples.
    assert close[finite].mean() >= 0.97, (name, close[finite].mean(), got[~close][:3], want[~close][:3])


def test_programs_vary_over_the_samples():
    """Not a comparison of constants: nearly every case takes many values over its samples."""
    flat = [n for n in NAMES if np.ptp(NUMPY[INDEX == NAMES.index(n) + len(HEIGHTS)], axis=0).max() < 1e-6]
    assert flat == [], flat


def test_checker_parity_and_scale_as_cycles():
    """Cycles svm_checker: ((|⌊x⌋| mod 2) == (|⌊y⌋| mod 2)) == (|⌊z⌋| mod 2) ⇒ 1; so (0.5, 0.5,
    0.5) is 0, one cell along x or z is 1, and cell −1 is like cell 1 (|⌊x⌋|), not a plain
    alternation through zero."""
    p = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.5, 0.5, 1.5], [-0.5, 0.5, 0.5], [-1.5, 0.5, 0.5]])
    assert patterns.node_checker(p).tolist() == [0.0, 1.0, 1.0, 1.0, 0.0]


def test_brick_noise_is_cycles_integer_hash():
    """brick_noise(n) of Cycles svm_brick: worked for n = 0 and n = 65537 from its integer
    steps ((n + 1013) & 0x7fffffff, then n ^ (n >> 13), then the cubic, masked)."""
    def by_hand(n):
        n = (n + 1013) & 0x7fffffff
        n = (n >> 13) ^ n
        nn = (n * (n * n * 60493 + 19990303) + 1376312589) & 0xffffffff & 0x7fffffff
        return 0.5 * float(np.float32(nn) / np.float32(1073741824.0))
    for n in (0, 65537, 123456789, (5 << 16) + 7):
        assert patterns.brick_noise(np.array([n]))[0] == pytest.approx(by_hand(n), abs=1e-7)


def test_mapping_rotation_is_z_after_y_after_x():
    """Euler XYZ as Blender applies it: a 90° turn about X, then Y: (0, 1, 0) → (0, 0, 1) → (1, 0, 0)."""
    out = patterns.node_mapping('POINT', np.array([[0.0, 1.0, 0.0]]), np.zeros(3),
                                np.array([np.pi / 2, np.pi / 2, 0.0]), np.ones(3))
    np.testing.assert_allclose(out[0], [1.0, 0.0, 0.0], atol=1e-12)
    back = patterns.node_mapping('TEXTURE', out, np.zeros(3), np.array([np.pi / 2, np.pi / 2, 0.0]), np.ones(3))
    np.testing.assert_allclose(back[0], [0.0, 1.0, 0.0], atol=1e-12)


def test_map_range_modes_by_hand():
    v = np.array([0.25])
    assert patterns.node_map_range('LINEAR', v, 0, 1, 2, 4, 4)[0] == pytest.approx(2.5)
    assert patterns.node_map_range('STEPPED', v, 0, 1, 0, 1, 4)[0] == pytest.approx(0.25)  # ⌊0.25·5⌋/4
    assert patterns.node_map_range('SMOOTHSTEP', v, 0, 1, 0, 1, 0)[0] == pytest.approx(0.15625)
    assert patterns.node_map_range('SMOOTHERSTEP', v, 0, 1, 0, 1, 0)[0] == pytest.approx(0.103515625)
    assert patterns.node_map_range('LINEAR', v, 1, 1, 2, 4, 4)[0] == 0.0   # empty source range


def test_programs_differing_in_numbers_share_one_function():
    """Two checkers of other colours and scales: two programs, one shape, one GLSL function;
    their numbers in their constants tables."""
    a, b = _cases()["checker"], _cases()["checker"]
    b.nodes[[n.op for n in b.nodes].index('color')] = patterns.Node('color', (), (0.5, 0.5, 0.5))
    assert a.key() != b.key() and a.shape() == b.shape()
    assert patterns.shape_ids([a, b]) == [0, 0]
    source = patterns.glsl_programs([a, b])
    assert source.count("vec3 pattern_shape_") == 1 and "0.1" not in source.split("pattern_rgb")[0]


def test_perlin_hash_is_lookup3():
    """hash_uint3 of Cycles (Jenkins lookup3 final mix): values worked in plain Python integers."""
    def by_hand(x, y, z):
        m = 0xFFFFFFFF
        rot = lambda v, k: ((v << k) | (v >> (32 - k))) & m
        a = b = c = (0xdeadbeef + (3 << 2) + 13) & m
        c, b, a = (c + z) & m, (b + y) & m, (a + x) & m
        for one, two, k in (("c", "b", 14), ("a", "c", 11), ("b", "a", 25), ("c", "b", 16),
                            ("a", "c", 4), ("b", "a", 14), ("c", "b", 24)):
            v = {"a": a, "b": b, "c": c}
            v[one] = ((v[one] ^ v[two]) - rot(v[two], k)) & m
            a, b, c = v["a"], v["b"], v["c"]
        return c
    for x, y, z in ((0, 0, 0), (1, 2, 3), (-1, 5, -7), (123456, -654321, 42)):
        assert int(patterns.hash_uint3(np.array([x]), np.array([y]), np.array([z]))[0]) == \
            by_hand(x & 0xFFFFFFFF, y & 0xFFFFFFFF, z & 0xFFFFFFFF)


def test_alpha_hash_glsl_matches_numpy_and_is_uniform():
    frag = np.stack(np.meshgrid(np.arange(64) + 0.5, np.arange(48) + 0.5), axis=-1).reshape(-1, 2)
    want = {salt: patterns.alpha_hash(frag, salt) for salt in (0, 1)}

    def run():
        from gi_addon.gpu.resources import SceneResources
        resources = SceneResources(_scene(), Quality())
        textures = {k: resources.textures()[k] for k in ("object_table", "image_table", "image_atlas")}
        source = library("common.glsl", "fresnel.glsl", "images.glsl", defines={"FRESNEL_MODEL": 0},
                         patterns=patterns.glsl_programs([]))
        return {salt: evaluate_glsl_in_context(source, f"alpha_hash(frag, {salt}u)",
                                               {"frag": frag.astype(np.float32)}, textures)[:, 0]
                for salt in (0, 1)}
    got = run_in_gpu_context(run)
    for salt in (0, 1):
        np.testing.assert_allclose(got[salt], want[salt], atol=1e-7)
    # Uniform: each tenth of [0, 1) holds about a tenth of the 3072 samples; the salts differ.
    counts = np.histogram(want[0], bins=10, range=(0.0, 1.0))[0]
    assert counts.min() > 250 and counts.max() < 370
    assert np.mean(np.abs(want[0] - want[1])) > 0.2


def test_identical_programs_are_one_program():
    table = patterns.PatternTable()
    a, b = CASES["checker"], _cases()["checker"]
    assert a is not b and table.add(a) == table.add(b) == PATTERN_BASE
    assert table.add(CASES["gamma"]) == PATTERN_BASE + 1
