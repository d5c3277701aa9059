"""The cube-map searches (numpy twin, core/reflections.py) on cube maps with a known answer.

An analytic capture of a box room seen from a reference point o: each texel holds the distance
from o to the wall its centre direction sees, and the wall's index as its radiance, so where a
search lands can be checked against the exact ray-box hit.
"""
import numpy as np
import pytest

from gi_addon.core import reflections as refl
from gi_addon.core.cubemap import face_direction

SIZE = 128
TEXEL = 2.0 / SIZE      # a texel's angular size at a face's centre (radians, about)


def box_capture(lo, hi, origin, size=SIZE, open_top=False) -> refl.CubeCapture:
    """The capture of the box [lo, hi]³ (walls only) from `origin`; radiance = wall index + 1."""
    lo, hi, origin = (np.asarray(v, float) for v in (lo, hi, origin))
    tiles = []
    for face in range(6):
        j, i = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
        uv = np.stack([(i + 0.5) / size, (j + 0.5) / size], axis=-1)
        d = face_direction(face, uv)
        dist, wall = box_hit(lo, hi, origin, d)
        if open_top:
            sky = wall == 5
            dist = np.where(sky, refl.SKY_DISTANCE, dist)
        tile = np.zeros((size, size, 4), np.float32)
        tile[..., :3] = (wall + 1.0)[..., None]
        tile[..., 3] = dist
        if open_top:
            tile[..., :3] = np.where(sky[..., None], 0.0, tile[..., :3])
        tiles.append(tile)
    atlas = np.concatenate(tiles, axis=1)
    finite = atlas[..., 3][atlas[..., 3] < refl.SKY_TEST]
    return refl.CubeCapture(atlas, origin, 0, float(finite.max()) if finite.size else 0.0)


def box_hit(lo, hi, p, d):
    """Distance along unit d from p (inside the box) to its walls, and the wall index
    (0: -x, 1: +x, 2: -y, 3: +y, 4: -z, 5: +z)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = np.where(d > 0, (hi - p) / d, np.inf)
        t_lo = np.where(d < 0, (lo - p) / d, np.inf)
    t = np.minimum(t_hi, t_lo)
    axis = np.argmin(t, axis=-1)
    dist = np.take_along_axis(t, axis[..., None], -1)[..., 0]
    positive = np.take_along_axis(d, axis[..., None], -1)[..., 0] > 0
    return dist, 2 * axis + positive


def random_sphere_rays(count, radius, origin, seed=0):
    """Points on a sphere of `radius` about o and their mirror directions for random views."""
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    view = rng.normal(size=(count, 3))
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    view = np.where(np.sum(view * n, axis=1, keepdims=True) < 0, -view, view)
    r = 2 * np.sum(n * view, axis=1, keepdims=True) * n - view
    return n * radius, r / np.linalg.norm(r, axis=1, keepdims=True)


def angle(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1))


ROOM = ((-1, -1, 0), (1, 1, 2))
CENTRE = np.array([0.0, 0.0, 1.0])


def exact_direction(capture, x, r):
    """Direction from o of the exact hit of x + R·d with the room (x relative to o)."""
    lo, hi = (np.asarray(v, float) for v in ROOM)
    dist, _ = box_hit(lo, hi, capture.origin + x, r)
    return x + r * dist[..., None]


@pytest.mark.parametrize("axis", range(6))
def test_iteration_is_exact_for_rays_perpendicular_to_a_wall(axis):
    rng = np.random.default_rng(axis)
    x = rng.uniform(-0.4, 0.4, size=(200, 3))
    r = np.zeros((200, 3))
    r[:, axis // 2] = 1.0 if axis % 2 else -1.0
    worst = {}
    for size in (SIZE, 4 * SIZE):
        capture = box_capture(*ROOM, CENTRE, size=size)
        want = exact_direction(capture, x, r)
        texel = 2.0 / size
        # The first guess is exact up to R's texel; the steps after it read distances where
        # the guess lands, exact up to the texel there: the error is a fraction of a texel
        # and shrinks with the texel, so the iteration converges to the exact hit.
        for steps in (0, 1, 4):
            got, sky = refl.search(capture, x, r, "iteration", steps)
            assert not sky.any()
            err = np.linalg.norm(got - want, axis=-1) / np.linalg.norm(want, axis=-1)
            assert err.max() < (0.05 if steps == 0 else 0.5) * texel, (size, steps, err.max())
            worst[size, steps] = err.max()
    assert worst[4 * SIZE, 4] < 0.4 * worst[SIZE, 4]


def test_iteration_is_exact_for_rays_through_the_reference_point():
    capture = box_capture(*ROOM, CENTRE + np.array([0.1, -0.2, 0.05]))
    rng = np.random.default_rng(1)
    r = rng.normal(size=(500, 3))
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    s = rng.uniform(0.0, 0.4, size=(500, 1))
    x = -s * r                         # x + R·s = o: the ray passes through o
    want = exact_direction(capture, x, r)
    for steps in (0, 2, 8):
        got, sky = refl.search(capture, x, r, "iteration", steps)
        assert not sky.any()
        # The hit lies along R from o: the lookup lands in R's own texel.
        assert angle(got, want).max() < 0.75 * TEXEL, steps


@pytest.mark.parametrize("origin_offset", [(0, 0, 0), (0.3, -0.2, 0.1)])
def test_linear_secant_finds_the_true_hit_and_classic_does_not(origin_offset):
    capture = box_capture(*ROOM, CENTRE + np.asarray(origin_offset))
    x, r = random_sphere_rays(4000, 0.4, capture.origin)
    x = x - np.asarray(origin_offset)   # the sphere stays at the room's centre
    want = exact_direction(capture, x, r)
    errors = {}
    for method, steps, secant in (("classic", 0, 0), ("parallax", 0, 0), ("iteration", 8, 0),
                                  ("linear_secant", 24, 4)):
        got, sky = refl.search(capture, x, r, method, steps, secant)
        assert not sky.any() and np.all(np.isfinite(got))
        errors[method] = angle(got, want)
    # Linear + secant: within 1.5 texels for all but edge-straddling rays.
    assert np.mean(errors["linear_secant"] < 1.5 * TEXEL) > 0.995
    assert np.median(errors["classic"]) > 10 * TEXEL
    assert np.mean(errors["linear_secant"]) * 5 < np.mean(errors["classic"])


def test_error_falls_as_steps_grow():
    capture = box_capture(*ROOM, CENTRE + np.array([0.2, 0.1, -0.1]))
    x, r = random_sphere_rays(4000, 0.5, capture.origin, seed=3)
    x = x - np.array([0.2, 0.1, -0.1])
    want = exact_direction(capture, x, r)
    linear = [np.mean(angle(refl.search(capture, x, r, "linear_secant", n, s)[0], want))
              for n, s in ((3, 0), (6, 1), (12, 2), (24, 4), (48, 8))]
    iteration = [np.mean(angle(refl.search(capture, x, r, "iteration", n)[0], want))
                 for n in (0, 1, 2, 4, 8, 16)]
    for series in (linear, iteration):
        for a, b in zip(series, series[1:]):
            assert b <= a * 1.05 + 0.05 * TEXEL, series
    assert linear[-1] < 0.5 * TEXEL and iteration[-1] < TEXEL


def test_twin_radiance_is_the_wall_the_ray_hits():
    capture = box_capture(*ROOM, CENTRE)
    x, r = random_sphere_rays(3000, 0.4, capture.origin, seed=5)
    lo, hi = (np.asarray(v, float) for v in ROOM)
    _, wall = box_hit(lo, hi, capture.origin + x, r)
    got = refl.reflected_radiance(capture, x, r, "linear_secant", lambda d: np.zeros(d.shape),
                                  24, 4)
    # Bilinear radiance blends walls only within a texel of an edge.
    assert np.mean(np.abs(got[:, 0] - (wall + 1.0)) < 1e-6) > 0.97


# --- stability at the extremes -------------------------------------------------------------------

ALL = (("classic", 0, 0), ("parallax", 0, 0), ("iteration", 8, 0), ("linear_secant", 24, 4))


def _finite(capture, x, r):
    for method, steps, secant in ALL:
        got, sky = refl.search(capture, x, r, method, steps, secant)
        assert np.all(np.isfinite(got)), method
        rad = refl.reflected_radiance(capture, x, r, method, lambda d: np.ones(d.shape), steps, secant)
        assert np.all(np.isfinite(rad)), method
    return got, sky


def test_reference_point_within_a_thousandth_of_a_wall():
    origin = np.array([1.0 - 1e-3, 0.0, 1.0])
    capture = box_capture(*ROOM, origin)
    x, r = random_sphere_rays(2000, 0.3, origin, seed=7)
    x = x + (CENTRE - origin)                 # rays from a sphere at the centre
    got, sky = _finite(capture, x, r)
    assert not sky.any()
    want = exact_direction(capture, x, r)
    err = angle(got, want)
    classic = angle(refl.search(capture, x, r, "classic")[0], want)
    # The near wall is seen at grazing angles from o, so its stored distances are coarse: most
    # hits are still exact to a fraction of a texel, and the mean stays far below classic's.
    assert np.median(err) < 0.5 * TEXEL and np.mean(err < 2 * TEXEL) > 0.8
    assert np.mean(err) * 10 < np.mean(classic)


def test_object_touching_a_wall():
    # A sphere of radius 0.4 touching the +x wall, its reference point at its centre.
    origin = np.array([0.6, 0.0, 1.0])
    capture = box_capture(*ROOM, origin)
    x, r = random_sphere_rays(2000, 0.4, origin, seed=9)
    got, sky = _finite(capture, x, r)
    want = exact_direction(capture, x, r)
    assert np.mean(angle(got, want) < 2 * TEXEL) > 0.98


def test_rays_parallel_to_walls_and_from_the_reference_point():
    capture = box_capture(*ROOM, CENTRE)
    # From o itself, from almost o, and parallel to two walls: the exact hit.
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [1e-12, 0.0, 0.0]])
    r = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0], [0, 0, 1.0]])
    got, sky = _finite(capture, x, r)
    assert not sky.any()
    assert np.all(angle(got, exact_direction(capture, x, r)) < 2 * TEXEL)
    # Rays lying in a wall's plane (from a point on the +x wall, on the ceiling) graze that wall
    # all the way to the next one: either wall is an answer, and nothing else is.
    x = np.array([[1.0, 0.0, 0.0], [0.0, 0.3, 1.0]])
    r = np.array([[0, 1.0, 0], [0, 1.0, 0]])
    for method, steps, secant in ALL:
        got, sky = refl.search(capture, x, r, method, steps, secant)
        wall = refl.fetch_nearest(capture.atlas, got)[:, 0] - 1
        assert not sky.any() and np.all(np.isfinite(got))
        if method != "classic":
            assert wall[0] in (1, 3) and wall[1] in (5, 3), (method, wall)


def test_rays_that_leave_to_the_sky():
    capture = box_capture(*ROOM, CENTRE, open_top=True)
    x, r = random_sphere_rays(2000, 0.4, capture.origin, seed=11)
    lo, hi = (np.asarray(v, float) for v in ROOM)
    _, wall = box_hit(lo, hi, capture.origin + x, r)
    got, sky = _finite(capture, x, r)
    # The ray leaves through the open top exactly when it would hit the top wall.
    assert np.mean(sky == (wall == 5)) > 0.99
    rad = refl.reflected_radiance(capture, x, r, "linear_secant", lambda d: np.full(d.shape, 7.0), 24, 4)
    assert np.all(rad[sky] == 7.0)


def test_a_cube_map_that_sees_only_sky():
    atlas = np.zeros((SIZE, 6 * SIZE, 4), np.float32)
    atlas[..., 3] = refl.SKY_DISTANCE
    capture = refl.CubeCapture(atlas, np.zeros(3), 0, 0.0)
    x, r = random_sphere_rays(500, 0.4, np.zeros(3), seed=13)
    for method, steps, secant in ALL:
        got, sky = refl.search(capture, x, r, method, steps, secant)
        assert sky.all() and np.all(np.isfinite(got)), method


@pytest.mark.parametrize("scale", [0.01, 100.0])
def test_the_search_does_not_depend_on_scale(scale):
    base = box_capture(*ROOM, CENTRE)
    scaled = box_capture(np.asarray(ROOM[0]) * scale, np.asarray(ROOM[1]) * scale, CENTRE * scale)
    x, r = random_sphere_rays(2000, 0.4, CENTRE, seed=17)
    for method, steps, secant in ALL:
        a, sky_a = refl.search(base, x, r, method, steps, secant)
        b, sky_b = refl.search(scaled, x * scale, r, method, steps, secant)
        assert np.array_equal(sky_a, sky_b)
        # The same texels: directions agree to float rounding, far below a texel.
        assert angle(a, b).max() < 1e-3 * TEXEL, method


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="unknown reflection method"):
        refl.search(box_capture(*ROOM, CENTRE, size=8), np.zeros((1, 3)), np.array([[1.0, 0, 0]]),
                    "raymarch")
