"""The CPU ray tracer (gi_addon/cpu/raytrace.py) on scenes built in numpy: known hits on a quad,
max distance, shadow rays and point-to-point visibility, excluded objects, the same answers with
any worker count and chunking, degenerate input, cancellation, scale independence, and worker
processes that die or exit."""
from __future__ import annotations

import math
import os
import signal
import sys
import textwrap
import time

import numpy as np
import pytest

from gi_addon.cpu import reflections
from gi_addon.bulk import collector_paused
from gi_addon.cpu.raytrace import RayTracer, build_tree, shared_vertices
from gi_addon.scene import Material, ObjectInfo, Scene, World
from helpers import run_python


def triangle_scene(triangles, objects=None) -> Scene:
    """A Scene of triangles (T, 3, 3) with their object indices (default all 0)."""
    positions = np.asarray(triangles, np.float32).reshape(-1, 3, 3)
    count = len(positions)
    object_index = (np.zeros(count, np.int32) if objects is None
                    else np.asarray(objects, np.int32).reshape(count))
    normal = np.cross(positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    infos = []
    for obj in range(int(object_index.max()) + 1 if count else 0):
        tris = np.flatnonzero(object_index == obj)
        corners = positions[tris].reshape(-1, 3) if tris.size else np.zeros((1, 3))
        infos.append(ObjectInfo(f"object{obj}", int(tris[0]) if tris.size else 0, int(tris.size),
                                corners.min(axis=0), corners.max(axis=0)))
    return Scene(positions, np.repeat(normal[:, None], 3, axis=1).astype(np.float32),
                 np.zeros((count, 3, 2), np.float32), np.zeros(count, np.int32), object_index,
                 [Material("grey")], infos, [], World(), None)


def quad(centre, u, v):
    """Two triangles: (c−u−v, c+u−v, c+u+v) and (c−u−v, c+u+v, c−u+v)."""
    c, u, v = (np.asarray(x, np.float64) for x in (centre, u, v))
    return [[c - u - v, c + u - v, c + u + v], [c - u - v, c + u + v, c - u + v]]


def box(lo, hi):
    """The 12 triangles of the walls of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    tris = []
    for axis in range(3):
        u, v = np.zeros(3), np.zeros(3)
        u[(axis + 1) % 3], v[(axis + 2) % 3] = h[(axis + 1) % 3], h[(axis + 2) % 3]
        for side in (-1, 1):
            centre = c.copy()
            centre[axis] += side * h[axis]
            tris += quad(centre, u, v)
    return tris


def random_rays(count, seed, lo=-1.0, hi=1.0):
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, 3))
    return rng.uniform(lo, hi, (count, 3)), directions / np.linalg.norm(directions, axis=1, keepdims=True)


def cluttered_scene(seed=0, count=600) -> Scene:
    """A closed box [-2, 2]³ (object 0) around random triangles of objects 1 and 2."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.5, 1.5, (count, 1, 3))
    loose = centres + rng.normal(scale=0.2, size=(count, 3, 3))
    triangles = np.concatenate([np.array(box((-2, -2, -2), (2, 2, 2))), loose])
    objects = np.concatenate([np.zeros(12, int), 1 + np.arange(count) % 2])
    return triangle_scene(triangles, objects)


FLOOR = triangle_scene(quad((0, 0, 0), (1, 0, 0), (0, 1, 0)))


def test_hits_on_a_quad_at_known_distance_and_angle():
    height = 0.15
    origin = np.array([0.1, -0.2, height])
    angles = np.radians([0.0, 30.0, 60.0, 80.0])
    directions = np.stack([np.sin(angles), np.zeros(4), -np.cos(angles)], axis=1)
    with RayTracer(FLOOR, workers=0) as tracer:
        hits = tracer.closest_hits(np.tile(origin, (4, 1)), directions)
        # Non-unit directions are normalized: the same distances.
        scaled = tracer.closest_hits(np.tile(origin, (4, 1)), 3.0 * directions)
        away = tracer.closest_hits(origin[None], np.array([[0.0, 0.0, 1.0]]))
        below = tracer.closest_hits(np.array([[0.3, 0.4, -2.0]]), np.array([[0.0, 0.0, 1.0]]))
    assert hits.hit.all()
    np.testing.assert_allclose(hits.distance, height / np.cos(angles), rtol=1e-6)
    np.testing.assert_allclose(hits.position[:, 0], 0.1 + height * np.tan(angles), rtol=1e-6)
    np.testing.assert_allclose(hits.position[:, 1:], [[-0.2, 0.0]] * 4, atol=1e-7)
    # Below the diagonal (y < x): the quad's first triangle.
    assert hits.triangle.tolist() == [0, 0, 0, 0]
    np.testing.assert_array_equal(scaled.distance, hits.distance)
    assert not away.hit[0] and away.triangle[0] == -1 and away.distance[0] == math.inf
    assert away.position[0].tolist() == [0.0, 0.0, 0.0]
    # From behind: triangles are hit from either side; y > x is the second triangle.
    assert below.hit[0] and below.triangle[0] == 1
    np.testing.assert_allclose(below.distance[0], 2.0, rtol=1e-7)


def test_max_distance_is_respected():
    origins = np.array([[0.2, 0.3, 2.0], [-0.5, 0.1, 0.5], [0.0, 0.0, 1.0]])
    directions = np.array([[0.0, 0.0, -1.0], [0.6, 0.0, -0.8], [0.0, 0.0, -1.0]])
    distance = np.array([2.0, 0.625, 1.0])
    with RayTracer(FLOOR, workers=0) as tracer:
        for factor, expect in ((1 + 1e-5, True), (1 - 1e-5, False)):
            hits = tracer.closest_hits(origins, directions, distance * factor)
            assert hits.hit.tolist() == [expect] * 3, factor
            assert tracer.occluded(origins, directions, distance * factor).tolist() == [expect] * 3
        # A scalar max_distance, and one per ray.
        assert tracer.occluded(origins, directions, 1.5).tolist() == [False, True, True]
        mixed = tracer.closest_hits(origins, directions, distance * np.array([1.01, 0.99, 1.01]))
    assert mixed.hit.tolist() == [True, False, True]
    np.testing.assert_allclose(mixed.distance[[0, 2]], [2.0, 1.0], rtol=1e-7)
    assert mixed.distance[1] == math.inf


def test_occlusion_between_two_points_with_and_without_a_blocker():
    # A floor (object 0) and a 1 m square blocker at z = 0.5 (object 1).
    scene = triangle_scene(quad((0, 0, 0), (2, 0, 0), (0, 2, 0)) + quad((0, 0, 0.5), (0.5, 0, 0), (0, 0.5, 0)),
                           [0, 0, 1, 1])
    on_floor = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.1, 0.1, 0.0], [1.0, 1.0, 0.0]])
    above = np.array([[0.0, 0.0, 1.0], [1.5, 0.0, 1.0], [0.8, 0.8, 1.0], [-0.2, 0.1, 0.25]])
    with RayTracer(scene, workers=0) as tracer:
        blocked = tracer.occluded_between(on_floor, above)
        reverse = tracer.occluded_between(above, on_floor)
        unblocked = tracer.occluded_between(on_floor, above, exclude_object=1)
    # Straight up through the blocker; beside it; crossing z = 0.5 at (0.45, 0.45), inside its
    # corner; from (1, 1) to below its height (the floor point is on the floor, not hit).
    assert blocked.tolist() == [True, False, True, False]
    assert reverse.tolist() == blocked.tolist()
    assert not unblocked.any()


def test_exclude_object_gives_the_scene_without_it():
    scene = triangle_scene(quad((0, 0, 0), (1, 0, 0), (0, 1, 0)) + quad((0, 0, -1), (1, 0, 0), (0, 1, 0))
                           + quad((5, 0, 0), (1, 0, 0), (0, 1, 0)), [0, 0, 1, 1, 2, 2])
    origins = np.array([[0.3, -0.1, 1.0], [-0.3, 0.4, 1.0]])
    down = np.tile([0.0, 0.0, -1.0], (2, 1))
    with RayTracer(scene, workers=0) as tracer:
        full = tracer.closest_hits(origins, down)
        without_top = tracer.closest_hits(origins, down, exclude_object=0)
        without_bottom = tracer.closest_hits(origins, down, exclude_object=1)
        without_missing = tracer.closest_hits(origins, down, exclude_object=9)
        again = tracer.closest_hits(origins, down, exclude_object=0)
        shadow = tracer.occluded(origins, down, 1.5, exclude_object=0)
    assert full.triangle.tolist() == [0, 1] and full.distance.tolist() == [1.0, 1.0]
    assert without_top.triangle.tolist() == [2, 3] and without_top.distance.tolist() == [2.0, 2.0]
    assert without_bottom.triangle.tolist() == [0, 1]
    assert without_missing.triangle.tolist() == [0, 1]
    np.testing.assert_array_equal(again.triangle, without_top.triangle)
    assert not shadow.any()


def _all_answers(tracer, origins, directions, limits, a, b):
    hits = tracer.closest_hits(origins, directions)
    limited = tracer.closest_hits(origins, directions, limits, exclude_object=1)
    return {"hit": hits.hit, "triangle": hits.triangle, "distance": hits.distance,
            "position": hits.position, "limited triangle": limited.triangle,
            "limited distance": limited.distance,
            "occluded": tracer.occluded(origins, directions, limits),
            "occluded without 2": tracer.occluded(origins, directions, limits, exclude_object=2),
            "between": tracer.occluded_between(a, b)}


def test_answers_do_not_depend_on_workers_or_chunking():
    scene = cluttered_scene()
    origins, directions = random_rays(20000, seed=1, lo=-1.9, hi=1.9)
    directions[::997] = np.nan                       # degenerate rays among them
    limits = np.random.default_rng(2).uniform(0.0, 3.0, len(origins))
    a, b = random_rays(20000, seed=3, lo=-1.9, hi=1.9)[0], random_rays(20000, seed=4, lo=-1.9, hi=1.9)[0]
    with RayTracer(scene, workers=0) as tracer:
        want = _all_answers(tracer, origins, directions, limits, a, b)
    assert 0.3 < want["hit"].mean() and 0.1 < want["occluded"].mean() < 0.9
    for workers, chunk in ((0, 777), (1, 4096), (2, 1000), (2, 3333)):
        with RayTracer(scene, workers=workers, chunk_rays=chunk, min_pool_batch=1) as tracer:
            got = _all_answers(tracer, origins, directions, limits, a, b)
            assert tracer.pool_running == (workers > 0) and not tracer.warnings
        for key in want:
            np.testing.assert_array_equal(got[key], want[key],
                                          err_msg=f"{key}, {workers} workers, chunks of {chunk}")


def test_workers_inherit_their_trees_built_and_fork_again_for_a_new_one():
    """The workers never build a tree (Blender's TBB, inherited through fork, can hang one):
    they fork with the trees built here, and a call needing a tree they lack builds it here and
    forks them again; answers as in-process."""
    scene = cluttered_scene()
    origins, directions = random_rays(4000, seed=5, lo=-1.9, hi=1.9)
    with RayTracer(scene, workers=0) as tracer:
        want = [tracer.closest_hits(origins, directions, exclude_object=k).triangle for k in (-1, 1)]
    with RayTracer(scene, workers=2, min_pool_batch=1) as tracer:
        tracer.start()
        first = tracer.worker_pids
        assert tracer._pool.keys == {-1} and len(first) == 2
        np.testing.assert_array_equal(tracer.closest_hits(origins, directions).triangle, want[0])
        assert tracer.worker_pids == first
        np.testing.assert_array_equal(tracer.closest_hits(origins, directions, exclude_object=1).triangle, want[1])
        second = tracer.worker_pids
        assert tracer._pool.keys == {-1, 1} and not set(second) & set(first)
        np.testing.assert_array_equal(tracer.closest_hits(origins, directions).triangle, want[0])
        np.testing.assert_array_equal(tracer.closest_hits(origins, directions, exclude_object=1).triangle, want[1])
        assert tracer.worker_pids == second and not tracer.warnings


def test_batched_hits_equal_one_ray_cast_per_ray():
    from mathutils import Vector
    scene = cluttered_scene(seed=5, count=200)
    origins, directions = random_rays(3000, seed=6)
    tree, keep = build_tree(scene.positions, scene.object_index, exclude_object=1)
    want_triangle, want_distance = [], []
    for o, d in zip(origins.tolist(), directions.tolist()):
        _, _, index, t = tree.ray_cast(Vector(o), Vector(d))
        want_triangle.append(-1 if index is None else int(keep[index]))
        want_distance.append(math.inf if t is None else t)
    hits = reflections.trace(scene, origins, directions, exclude_object=1)
    assert hits.triangle.tolist() == want_triangle
    np.testing.assert_array_equal(hits.distance, want_distance)
    assert hits.hit.mean() > 0.9


def test_shared_vertices_are_the_corners_bit_for_bit():
    rng = np.random.default_rng(11)
    grid = rng.integers(0, 40, size=(30000, 3)).astype(np.float32) * np.float32(0.37)
    grid[::7, 0] = -0.0       # -0.0 and 0.0 are different bits: kept apart
    grid[1::7, 0] = 0.0
    corners = grid[rng.integers(0, len(grid), size=90000)]
    vertices, row = shared_vertices(corners)
    np.testing.assert_array_equal(vertices[row].view(np.uint32), corners.view(np.uint32))
    distinct = np.unique(np.ascontiguousarray(corners).view(np.dtype((np.void, 12))))
    assert len(vertices) == len(distinct) < len(corners) / 2
    signs = np.signbit(vertices[:, 0]) & (vertices[:, 0] == 0)
    assert signs.any() and ((vertices[:, 0] == 0) & ~signs).any()
    empty, none = shared_vertices(np.zeros((0, 3), np.float32))
    assert empty.shape == (0, 3) and none.shape == (0,)


def test_shared_vertices_keep_every_corner_when_two_rows_share_a_hash():
    # Two different rows of the same 64-bit key (xy·K1 ^ z·K2 mod 2⁶⁴, K1 odd so invertible):
    # merging them would move a corner, so nothing is merged.
    k1, k2, mask = 0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, (1 << 64) - 1
    xy_a, z_a, z_b = 0x3F8000003F000000, 0x40000000, 0x40400000
    key = (xy_a * k1 & mask) ^ (z_a * k2 & mask)
    xy_b = ((key ^ (z_b * k2 & mask)) * pow(k1, -1, 1 << 64)) & mask
    rows = np.zeros((4, 3), np.uint32)
    for i, (xy, z) in enumerate([(xy_a, z_a), (xy_b, z_b), (xy_a, z_a), (xy_b, z_b)]):
        rows[i] = (xy & 0xFFFFFFFF, xy >> 32, z)      # little-endian: x is the low word
    corners = rows.view(np.float32)
    vertices, row = shared_vertices(corners)
    np.testing.assert_array_equal(vertices.view(np.uint32), rows)
    np.testing.assert_array_equal(row, np.arange(4))


def test_the_collector_is_paused_in_the_block_and_back_after_it_however_it_ends():
    import gc
    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(KeyError):
        with collector_paused():
            raise KeyError("the block fails")
    assert gc.isenabled()
    gc.disable()
    try:
        with collector_paused():
            pass
        assert not gc.isenabled()    # the caller's choice stands
    finally:
        gc.enable()


def test_empty_scene_misses_everything():
    empty = triangle_scene(np.zeros((0, 3, 3)))
    origins, directions = random_rays(50000, seed=7)
    with RayTracer(empty, workers=2, min_pool_batch=1) as tracer:
        hits = tracer.closest_hits(origins, directions)
        occluded = tracer.occluded(origins, directions, 10.0)
        between = tracer.occluded_between(origins, -origins)
        assert not tracer.pool_running
    assert not hits.hit.any() and (hits.triangle == -1).all() and np.isinf(hits.distance).all()
    assert hits.position.shape == (50000, 3) and not occluded.any() and not between.any()


def test_zero_rays():
    none = np.zeros((0, 3))
    for workers in (0, 2):
        with RayTracer(cluttered_scene(), workers=workers, min_pool_batch=1) as tracer:
            hits = tracer.closest_hits(none, none)
            assert hits.hit.shape == (0,) and hits.position.shape == (0, 3)
            assert hits.triangle.shape == (0,) and hits.distance.shape == (0,)
            assert tracer.occluded(none, none, 1.0).shape == (0,)
            assert tracer.occluded(none, none, np.zeros(0)).shape == (0,)
            assert tracer.occluded_between(none, none).shape == (0,)


def test_degenerate_rays_miss_and_leave_the_others_alone():
    scene = cluttered_scene()
    origins, directions = random_rays(40000, seed=8, lo=-1.9, hi=1.9)
    limits = np.full(len(origins), 2.0)
    kind = np.arange(len(origins)) % 8             # 0: a valid ray, 1-7: one defect each
    directions[kind == 1] = np.nan
    directions[kind == 2, 0] = np.inf
    directions[kind == 3] = 0.0
    origins[kind == 4, 1] = np.nan
    origins[kind == 5, 2] = 1e39                   # beyond float32
    limits[kind == 6] = np.nan
    limits[kind == 7] = -1.0
    good, bad = kind == 0, kind != 0
    for workers in (0, 2):
        with RayTracer(scene, workers=workers, min_pool_batch=1) as tracer:
            with np.errstate(all="raise"):         # no floating-point warnings either
                hits = tracer.closest_hits(origins, directions, limits)
                occluded = tracer.occluded(origins, directions, limits)
                between = tracer.occluded_between(origins, origins + directions)
            alone = tracer.closest_hits(origins[good], directions[good], limits[good])
            occluded_alone = tracer.occluded(origins[good], directions[good], limits[good])
        assert not hits.hit[bad].any() and (hits.triangle[bad] == -1).all()
        assert np.isinf(hits.distance[bad]).all() and not hits.position[bad].any()
        assert not occluded[bad].any() and not between[(kind >= 1) & (kind <= 5)].any()
        np.testing.assert_array_equal(hits.triangle[good], alone.triangle)
        np.testing.assert_array_equal(hits.distance[good], alone.distance)
        np.testing.assert_array_equal(occluded[good], occluded_alone)
        assert hits.hit[good].mean() > 0.5


def test_huge_coordinates():
    # The floor quad 1e6 times larger and 1e7 away from the world origin.
    offset = np.array([1e7, -1e7, 1e7])
    scene = triangle_scene(np.asarray(FLOOR.positions, np.float64) * 1e6 + offset)
    origins = offset + np.array([[0.2e6, 0.3e6, 2e6], [0.0, 0.0, 0.5e6]])
    directions = np.array([[0.0, 0.0, -1.0], [1e300, 0.0, -1e300]])   # huge components
    with RayTracer(scene, workers=0) as tracer:
        hits = tracer.closest_hits(origins, directions)
        between = tracer.occluded_between(origins[:1], offset + np.array([[0.2e6, 0.3e6, -1e6]]))
    assert hits.hit.all()
    # float32 keeps 1e7 to about 1: distances and positions to a few of those.
    np.testing.assert_allclose(hits.distance, [2e6, math.sqrt(2) * 0.5e6], atol=8.0)
    np.testing.assert_allclose(hits.position, offset + [[0.2e6, 0.3e6, 0], [0.5e6, 0, 0]], atol=8.0)
    assert between.tolist() == [True]
    # A ray from 1e30 m away still finds the 1 m floor (float32 reaches 3.4e38).
    with RayTracer(FLOOR, workers=0) as tracer:
        far = tracer.closest_hits(np.array([[0.1, 0.2, 1e30]]), np.array([[0.0, 0.0, -1.0]]))
    assert far.hit[0] and abs(far.distance[0] / 1e30 - 1.0) < 1e-6


def _cancelled(tracer, origins, directions, limits, polls_before_break):
    calls, fractions = [0], []

    def test_break():
        calls[0] += 1
        return calls[0] > polls_before_break

    start = time.perf_counter()
    out = tracer.occluded(origins, directions, limits, test_break=test_break, progress=fractions.append)
    return out, time.perf_counter() - start, fractions


@pytest.mark.parametrize("workers", [0, 2])
def test_cancellation_returns_promptly(workers):
    scene = cluttered_scene()
    origins, directions = random_rays(1_000_000, seed=10, lo=-1.9, hi=1.9)
    limits = np.full(len(origins), 10.0)
    with RayTracer(scene, workers=workers, chunk_rays=2048, min_pool_batch=1) as tracer:
        small = tracer.occluded(origins[:20000], directions[:20000], limits[:20000])  # starts the pool
        out, seconds, fractions = _cancelled(tracer, origins, directions, limits, polls_before_break=3)
        # The tracer still answers after a cancelled call.
        again = tracer.occluded(origins[:20000], directions[:20000], limits[:20000])
        before_start, _, none_done = _cancelled(tracer, origins, directions, limits, polls_before_break=0)
    assert out is None and before_start is None and none_done == []
    # A million rays take seconds here; the call stopped within a few chunks of 2048.
    assert fractions and max(fractions) < 0.05 and seconds < 1.0, (fractions, seconds)
    np.testing.assert_array_equal(again, small)


def test_an_exception_from_test_break_leaves_the_workers_answering_right():
    scene = cluttered_scene()
    origins, directions = random_rays(200_000, seed=15, lo=-1.9, hi=1.9)
    with RayTracer(scene, workers=0) as tracer:
        want = tracer.closest_hits(origins[:20000], directions[:20000])
    calls = [0]

    def escape():                   # raises once chunks are in the workers
        calls[0] += 1
        if calls[0] > 1:
            raise KeyboardInterrupt

    with RayTracer(scene, workers=2, chunk_rays=2048, min_pool_batch=1) as tracer:
        with pytest.raises(KeyboardInterrupt):
            tracer.closest_hits(origins, directions, test_break=escape)
        # The interrupted call's chunks still answer in the workers; those answers are dropped.
        got = tracer.closest_hits(origins[:20000], directions[:20000])
        assert tracer.pool_running and not tracer.warnings
    np.testing.assert_array_equal(got.triangle, want.triangle)
    np.testing.assert_array_equal(got.distance, want.distance)


def test_progress_reaches_one_in_order():
    scene = cluttered_scene()
    origins, directions = random_rays(30000, seed=11)
    for workers in (0, 2):
        fractions = []
        with RayTracer(scene, workers=workers, chunk_rays=4000, min_pool_batch=1) as tracer:
            tracer.closest_hits(origins, directions, progress=fractions.append)
        assert len(fractions) >= 2 and fractions[-1] == 1.0
        assert all(a < b for a, b in zip(fractions, fractions[1:]))


def _room_with_table(scale):
    """A 2 × 2 × 1 room [-1, 1]² × [0, 1] (object 0) with a 0.6 m square table top at z = 0.5
    (object 1), scaled about the world origin."""
    tris = box((-1, -1, 0), (1, 1, 1)) + quad((0, 0, 0.5), (0.3, 0, 0), (0, 0.3, 0))
    return triangle_scene(np.asarray(tris) * scale, [0] * 12 + [1, 1])


def _crosses_table(p, q):
    """Whether segments p → q cross the table top exactly, and whether they pass at least 1e-4
    from its edge and start and end at least 1e-4 off its plane (so float rounding cannot decide)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (0.5 - p[:, 2]) / (q[:, 2] - p[:, 2])
    at = p + t[:, None] * (q - p)
    margin = 0.3 - np.abs(at[:, :2]).max(axis=1)
    crosses = (p[:, 2] - 0.5) * (q[:, 2] - 0.5) < 0
    decided = ~crosses | (np.abs(margin) > 1e-4)
    decided &= (np.abs(p[:, 2] - 0.5) > 1e-4) & (np.abs(q[:, 2] - 0.5) > 1e-4)
    return crosses & (margin > 0), decided


@pytest.mark.parametrize("scale", [0.01, 100.0])
def test_occlusion_does_not_depend_on_scale(scale):
    rng = np.random.default_rng(12)
    count = 20000
    # Points on the floor and on the ceiling (endpoints on surfaces, as virtual point lights
    # and shaded points are), and points in the air.
    floor = np.column_stack([rng.uniform(-0.99, 0.99, (count, 2)), np.zeros(count)])
    ceiling = np.column_stack([rng.uniform(-0.99, 0.99, (count, 2)), np.ones(count)])
    air = rng.uniform((-0.99, -0.99, 0.01), (0.99, 0.99, 0.99), (count, 3))
    pairs = {"floor to ceiling": (floor, ceiling), "ceiling to floor": (ceiling, floor),
             "air to floor": (air, floor), "air to ceiling": (air, ceiling)}
    answers = {}
    for s in (1.0, scale):
        with RayTracer(_room_with_table(s), workers=0) as tracer:
            answers[s] = {k: tracer.occluded_between(p * s, q * s) for k, (p, q) in pairs.items()}
            # Segments lying in the floor's plane, from floor point to floor point.
            answers[s]["along the floor"] = tracer.occluded_between(floor * s, floor[::-1] * s)
    for key in answers[1.0]:
        np.testing.assert_array_equal(answers[scale][key], answers[1.0][key], err_msg=key)
    for key, (p, q) in pairs.items():
        want, decided = _crosses_table(p, q)
        assert decided.mean() > 0.99
        np.testing.assert_array_equal(answers[scale][key][decided], want[decided], err_msg=key)
        assert want.mean() > 0.02, key
    # Nothing is between two floor points (the rays lie in the floor's plane: the floor's
    # triangles are parallel to them, not hit).
    assert not answers[scale]["along the floor"].any()


def test_a_killed_worker_falls_back_to_tracing_in_process():
    scene = cluttered_scene()
    origins, directions = random_rays(30000, seed=14, lo=-1.9, hi=1.9)
    with RayTracer(scene, workers=0) as tracer:
        want = tracer.closest_hits(origins, directions)
    with RayTracer(scene, workers=2, chunk_rays=2048, min_pool_batch=1) as tracer:
        tracer.occluded(origins, directions, 1.0)
        os.kill(tracer.worker_pids[1], signal.SIGKILL)
        got = tracer.closest_hits(origins, directions)
        assert not tracer.pool_running and tracer.workers == 0
        assert len(tracer.warnings) == 1 and "worker process failed" in tracer.warnings[0]
    np.testing.assert_array_equal(got.triangle, want.triangle)
    np.testing.assert_array_equal(got.distance, want.distance)


@pytest.mark.subprocess
def test_workers_leave_without_running_atexit(tmp_path):
    marks = tmp_path / "atexit"
    script = textwrap.dedent(f"""
        import atexit, os, sys
        import bpy
        import numpy as np
        sys.path.insert(0, os.getcwd())
        sys.path.insert(0, os.path.join(os.getcwd(), "tests"))
        from test_raytrace import cluttered_scene, random_rays
        from gi_addon.cpu.raytrace import RayTracer
        atexit.register(lambda: open({str(marks)!r}, "a").write(f"{{os.getpid()}}\\n"))
        origins, directions = random_rays(50000, seed=13)
        with RayTracer(cluttered_scene(), workers=2, min_pool_batch=1) as tracer:
            print("blocked", int(tracer.occluded(origins, directions, 1.0).sum()), tracer.pool_running)
        print("pid", os.getpid())
    """)
    proc, _ = run_python(["-c", script])
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = dict(line.split(" ", 1) for line in proc.stdout.splitlines()
                 if line.startswith(("blocked", "pid")))
    assert lines["blocked"].endswith("True") and int(lines["blocked"].split()[0]) > 1000
    # Only the parent ran its atexit handlers.
    assert marks.read_text().split() == [lines["pid"].strip()]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_the_heaps_free_pages_go_back_before_the_workers_fork():
    """release_free_heap (called before the workers fork): 600 MB of small arrays freed but for
    every 100th stay with the process (the C heap keeps them for reuse, and pages shared with
    forked workers are copied at the next write); after it, the process holds under 10 % of them."""
    import os
    from gi_addon.cpu.workers import release_free_heap

    def resident_mb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20

    start = resident_mb()
    chunks = [np.ones(8000) for _ in range(10000)]          # 64 kB each, under mmap's threshold
    keep = chunks[::100]
    del chunks
    held = resident_mb() - start
    release_free_heap()
    assert held > 500 and resident_mb() - start < 0.1 * held, (held, resident_mb() - start)
    assert len(keep) == 100
