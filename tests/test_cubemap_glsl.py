"""common.glsl's cube-atlas addressing and octahedral encoding held to their numpy twins
(core/cubemap.py, core/reflections.atlas_texel), extremes included."""
from __future__ import annotations

import numpy as np

from gi_addon.core import cubemap
from gi_addon.core.reflections import atlas_texel
from glsl_evaluate import evaluate_glsl
from gi_addon.gpu.shaders import library

RNG = np.random.default_rng(11)
LIBRARY = library("common.glsl")


def directions(count=4000):
    d = RNG.normal(size=(count, 3))
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    edges = np.array([[1, 1, 0], [1, 0, -1], [0, -1, 1], [1, 1, 1], [-1, -1, -1], [1e-7, 1, 0]])
    d = np.concatenate([d, axes, edges, axes + 1e-6 * RNG.normal(size=(6, 3))])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_octahedral_encoding_glsl_matches_numpy_and_round_trips():
    d = directions()
    got = evaluate_glsl(LIBRARY, "vec4(oct_encode(d), 0.0, 0.0)", {"d": d})[:, :2]
    np.testing.assert_allclose(got, cubemap.oct_encode(d), atol=2e-7)
    back = evaluate_glsl(LIBRARY, "vec4(oct_decode(p), 0.0)", {"p": cubemap.oct_encode(d)})[:, :3]
    np.testing.assert_allclose(back, cubemap.oct_decode(cubemap.oct_encode(d)), atol=1e-6)
    np.testing.assert_allclose(cubemap.oct_decode(cubemap.oct_encode(d)), d, atol=1e-12)
    assert np.all(np.abs(cubemap.oct_encode(d)) <= 1.0)


def test_cube_atlas_texel_glsl_matches_numpy():
    d = directions()
    size = 128
    got = evaluate_glsl(LIBRARY, f"vec4(vec2(cube_atlas_texel(d, {size})), 0.0, 0.0)", {"d": d})
    row, col = atlas_texel(d, size)
    # A direction exactly on a face edge may round to either face's texel in float32.
    same = (got[:, 1] == row) & (got[:, 0] == col)
    assert same.mean() > 0.998
    assert np.all((0 <= got[:, 0]) & (got[:, 0] < 6 * size) & (0 <= got[:, 1]) & (got[:, 1] < size))
