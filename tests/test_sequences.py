"""The light paths' scrambled Halton points (gi_addon/core/sequences.py): uniform, even in every
leaped subsequence the VPL subsets and the captures take, and what they buy: the VPLs' light at
fixed points varies less from seed to seed than with random starts."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core.quality import Quality
from gi_addon.core.sequences import BASES, ScrambledHalton, Stream, smooth_at_least


@pytest.mark.parametrize("leap", [1, 4, 9, 16, 12, 10, 64])
def test_every_leaped_subsequence_fills_each_base_interval_equally(leap):
    """Points s + leap·t, t < b·5, of every dimension: exactly 5 in each of the b intervals
    [j/b, (j + 1)/b) of its base b (the first digit runs through all residues), for every offset s;
    and 25 in each of the 11·13 cells of the first two dimensions' product over 11·13·25 points."""
    h = ScrambledHalton(7)
    for s in (0, 3, leap - 1):
        for d, b in enumerate(BASES):
            x = h.points(s + leap * np.arange(5 * b), d, 1)[:, 0]
            assert np.array_equal(np.bincount((x * b).astype(int), minlength=b), np.full(b, 5)), (s, d)
    xy = h.points(leap * np.arange(11 * 13 * 25) + 1, 0, 2)
    cells = (xy[:, 0] * 11).astype(int) * 13 + (xy[:, 1] * 13).astype(int)
    assert np.array_equal(np.bincount(cells, minlength=143), np.full(143, 25))


def test_points_lie_in_the_unit_cube_depend_on_the_seed_and_streams_take_dimensions_in_turn():
    a, b = ScrambledHalton(1), ScrambledHalton(2)
    p = a.points(np.arange(10_000))
    assert p.shape == (10_000, len(BASES)) and p.min() >= 0.0 and p.max() < 1.0
    assert np.allclose(p.mean(axis=0), 0.5, atol=0.002)
    assert np.array_equal(p, ScrambledHalton(1).points(np.arange(10_000)))
    assert not np.allclose(p[:100], b.points(np.arange(100)))
    index = np.arange(40, 60)
    s = Stream(a, index)
    first, second, third = s.random((20, 4)), s.random(20), s.random((20, 2))
    assert np.array_equal(first, a.points(index, 0, 4)) and np.array_equal(second, a.points(index, 4, 1)[:, 0])
    assert np.array_equal(third, a.points(index, 5, 2))
    with pytest.raises(ValueError):
        s.random((20, 2))              # only 8 dimensions
    with pytest.raises(ValueError):
        Stream(a, index).random(19)


def test_the_smallest_seven_smooth_leap():
    assert [smooth_at_least(n) for n in (0, 1, 10, 11, 13, 17, 22, 23, 100, 121)] == \
        [1, 1, 10, 12, 14, 18, 24, 24, 100, 125]


def test_halton_starts_vary_the_vpls_light_less_from_seed_to_seed():
    """The diffuse room's first-bounce VPLs (1024), their unshadowed light at 64 fixed points in
    the room: over seeds 0-31 the mean light's spread (std / mean) with Halton starts is under
    0.7 of that with random starts. Measured (2026-12-23, each path with its own random numbers):
    1.6 % against 2.8 % (over seeds 0-5 alone, 1.6 % against 2.3 %: six seeds measure a spread
    to about ±30 %; the 4.4 % measured before with numpy's generator was such a draw)."""
    from mirror_measure import export_sample
    from gi_addon.core import vpl as vplmath
    from gi_addon.cpu import vpl as cpuvpl
    from gi_addon.cpu.raytrace import RayTracer
    scene = export_sample("diffuse_room", 16, 12)
    lo, hi = scene.bounds()
    rng = np.random.default_rng(0)
    x = lo + (hi - lo) * rng.uniform(0.2, 0.8, (64, 3))
    n = rng.normal(size=(64, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d_clamp = vplmath.clamp_distance(0.1, 0.5 * np.linalg.norm(hi - lo))
    spread = {}
    with RayTracer(scene, workers=0) as tracer:
        for sampling in ("halton", "random"):
            level = []
            for seed in range(32):
                v = cpuvpl.generate(scene, tracer, Quality(vpl_count=1024, vpl_seed=seed, vpl_sampling=sampling), 1)
                level.append(vplmath.diffuse_light(v, x, n, d_clamp).mean())
            spread[sampling] = np.std(level) / np.mean(level)
    assert spread["halton"] < 0.7 * spread["random"], spread
