"""Method III in numpy (core/clusters.py, core/brdf.py ggx_cap_integral): the cap integral against
Monte Carlo, the furnace, a single cluster against the analytic disc, the clusterings, and the
extremes (roughness 0 and 1, a point touching a cluster, caps on the horizon, an all-sky map, the
scene at 0.01× and 100×)."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import brdf, clusters as cl
from image_metrics import rel_mse
from gi_addon.core.quality import CLUSTER_SOLID_ANGLES, CLUSTERINGS
from gi_addon.core.reflections import SKY_DISTANCE, CubeCapture
from gi_addon.scene import FRESNEL_CONDUCTOR, SpecularLobe

COPPER = (np.array([0.238, 1.007, 1.240]), np.array([3.626, 2.582, 2.393]))
N_UP = np.array([0.0, 0.0, 1.0])


def unit(a):
    a = np.asarray(a, np.float64)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def copper(roughness):
    return SpecularLobe(np.ones(3), roughness, FRESNEL_CONDUCTOR, *COPPER)


def sphere_capture(radius, size=16, radiance=1.0, origin=(0.0, 0.0, 0.0)):
    """The capture at `origin` of a sphere of `radius` about it, of uniform radiance, normals in."""
    d = cl.texel_directions(size)
    atlas = np.zeros((size, 6 * size, 4), np.float32)
    atlas[..., :3] = radiance
    atlas[..., 3] = radius
    return CubeCapture(atlas, np.asarray(origin, np.float64), 0, radius, normals=-d)


def room_capture(size=16, scale=1.0):
    """An asymmetric box room (walls 1.0 to 2.5 away) seen from o, its walls of different
    colours, a bright patch on one, and the sky through an opening in the ceiling; `scale`
    multiplies every distance."""
    d = cl.texel_directions(size)
    lo, hi = np.array([-1.8, -1.0, -0.6]), np.array([0.2, 4.0, 2.4])
    t = np.min(np.where(d > 0, hi / np.where(d > 0, d, 1), lo / np.where(d < 0, d, -1)), axis=-1)
    p = d * t[..., None]
    axis = np.argmax(np.abs(p / np.where(d > 0, hi, -lo)), axis=-1)
    sign = np.take_along_axis(d, axis[..., None], -1)[..., 0] > 0
    normals = np.zeros_like(d)
    np.put_along_axis(normals, axis[..., None], np.where(sign, -1.0, 1.0)[..., None], -1)
    colours = np.array([[0.7, 0.1, 0.1], [0.1, 0.6, 0.1], [0.2, 0.2, 0.8], [0.8, 0.8, 0.3],
                        [0.6, 0.6, 0.6], [0.3, 0.5, 0.5]])
    side = axis * 2 + sign
    atlas = np.zeros((size, 6 * size, 4), np.float32)
    atlas[..., :3] = colours[side]
    patch = (side == 0) & (p[..., 1] < 0.5) & (np.abs(p[..., 2]) < 0.6)
    atlas[patch, :3] *= 8.0
    atlas[..., 3] = t * scale
    sky = (side == 5) & (np.abs(p[..., 0] + 0.8) < 0.6) & (np.abs(p[..., 1] - 1.5) < 1.2)
    atlas[sky, :3] = 0.0
    atlas[sky, 3] = SKY_DISTANCE
    normals[sky] = 0.0
    return CubeCapture(atlas, np.zeros(3), 0, float(t[~sky].max() * scale), normals=normals)


def mc_cap_integral(alpha, n, v, c, sin2, count=200_000, seed=0):
    """∫_cap D G2 / (4 n·v) dl by sampling half vectors from D(h)(n·h): the mean of B over the
    samples the cap holds."""
    rng = np.random.default_rng(seed)
    t, b = brdf.orthonormal_basis(n)
    hl = brdf.ggx_sample_half(alpha, rng.random((count, 2)))
    h = hl[:, :1] * t + hl[:, 1:2] * b + hl[:, 2:] * n
    l = 2.0 * (h @ v)[:, None] * h - v
    inside = l @ c >= np.sqrt(1.0 - sin2)
    return float(np.where(inside, brdf.ggx_bracket(alpha, n, v, l), 0.0).mean())


def mc_albedo(lobe, v, count=400_000, seed=1):
    """∫ F D G2 / (4 n·v) dl over the hemisphere about N_UP: the furnace result."""
    rng = np.random.default_rng(seed)
    alpha = max(lobe.roughness ** 2, brdf.MIN_ALPHA)
    h = brdf.ggx_sample_half(alpha, rng.random((count, 2)))
    l = 2.0 * (h @ v)[:, None] * h - v
    f = brdf.lobe_fresnel(lobe.fresnel_mode, lobe.param_a, lobe.param_b, np.clip(h @ v, 0, 1))
    return (f * brdf.ggx_bracket(alpha, N_UP, v, l)[:, None]).mean(axis=0)


# ------------------------------------------------------------------------------------------------
# The lobe over a cap
# ------------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_cap_integral_matches_monte_carlo_over_lobes_and_caps():
    """Random lobes (α 0.01–1, views to 80° off the normal) and caps (σ 3°–90°, anywhere above
    or across the horizon, centred on the lobe or off it): the integral against 200k samples of
    the lobe. Where the cap holds at least 2 % of the lobe: mean |log error| below 0.12, 90 %
    within 30 %; the 'point' comparison is far worse on the same caps."""
    rng = np.random.default_rng(3)
    errors, point_errors = [], []
    while len(errors) < 60:
        alpha = 10 ** rng.uniform(-2, 0)
        theta_v = rng.uniform(0, np.radians(80))
        v = np.array([np.sin(theta_v), 0.0, np.cos(theta_v)])
        r = 2 * v[2] * N_UP - v
        c = unit(r + rng.normal(0, rng.uniform(0.05, 1.0), 3))
        if c[2] < -0.3:
            continue
        sigma = rng.uniform(np.radians(3), np.radians(90))
        s2 = np.sin(sigma) ** 2
        ref = mc_cap_integral(alpha, N_UP, v, c, s2, seed=len(errors))
        if ref < 0.02:
            continue
        ours, _ = brdf.ggx_cap_integral(alpha, N_UP, v, c, s2)
        point, _ = brdf.ggx_cap_integral(alpha, N_UP, v, c, s2, "point")
        errors.append(abs(np.log(max(float(ours), 1e-9) / ref)))
        point_errors.append(abs(np.log(max(float(point), 1e-9) / ref)))
    errors = np.array(errors)
    assert errors.mean() < 0.12, errors.mean()
    assert np.quantile(errors, 0.9) < np.log(1.3), np.quantile(errors, 0.9)
    assert np.mean(point_errors) > 3 * errors.mean()


def _random_caps(count, seed, grazing=1.0):
    """(α 0.01–1, v with cos up to `grazing`, cap centre in the upper hemisphere, sin²σ)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        alpha = 10 ** rng.uniform(-2, 0)
        cos_v = rng.uniform(0.01, grazing)
        phi = rng.uniform(0, 2 * np.pi)
        v = np.array([np.sqrt(1 - cos_v ** 2) * np.cos(phi), np.sqrt(1 - cos_v ** 2) * np.sin(phi), cos_v])
        c = rng.normal(size=3)
        c[2] = abs(c[2])
        yield alpha, v, unit(c), rng.uniform(0.0, 1.0) ** 2


def test_the_cap_mass_follows_a_narrow_lobe_whose_half_vectors_turn_fast():
    """The GGX mass of a cap (its polygon's edges mapped to the lobe's stretched half vectors in
    CAP_SUBDIVISIONS pieces, a piece halved while its ends lie far apart there) against the same
    map in 128 pieces, over 1500 random lobes, views and caps: within 0.01 everywhere (measured
    0.0078; 99 % within 0.003). Without the halving, a narrow lobe's cap holding its reflection at
    a grazing view lost up to 0.92 of its mass."""
    alpha, v, c, s2 = (np.array(x) for x in zip(*_random_caps(1500, 1)))
    cos_s, sin_s = np.sqrt(1 - s2), np.sqrt(s2)
    ours = brdf.ggx_cap_mass(alpha, N_UP, v, c, cos_s, sin_s)
    poly = brdf.cap_polygon(c, cos_s, sin_s)
    dense = np.concatenate([brdf.ggx_polygon_mass(alpha[k:k + 250], N_UP, v[k:k + 250], poly[k:k + 250],
                                                  c[k:k + 250], 128) for k in range(0, 1500, 250)])
    errors = np.abs(ours - dense)
    assert errors.max() < 0.01 and np.quantile(errors, 0.99) < 0.004, (errors.max(), np.quantile(errors, 0.99))


def test_the_cap_integral_at_grazing_views_keeps_the_lobe():
    """∫ over random caps at views within 17° of the horizon (cos v < 0.3) against Monte Carlo,
    relative to the lobe's albedo: 90 % within 0.12, every one within 0.35 (measured 0.059 and
    0.25 over 150 caps). What is left is B's mean from 16 samples (the mass is right); before
    the mass followed narrow lobes, caps holding their reflection lost up to the whole albedo."""
    errors = []
    for k, (alpha, v, c, s2) in enumerate(_random_caps(150, 2, grazing=0.3)):
        ref = mc_cap_integral(alpha, N_UP, v, c, s2, count=100_000, seed=k)
        ours, _ = brdf.ggx_cap_integral(alpha, N_UP, v, c, s2)
        errors.append(abs(float(ours) - ref) / float(brdf.ggx_albedo(alpha, v[2])))
    assert np.quantile(errors, 0.9) < 0.12 and max(errors) < 0.35, (np.quantile(errors, 0.9), max(errors))


@pytest.mark.parametrize("alpha", [0.04, 0.16, 0.49, 1.0])
def test_cap_integral_of_the_hemisphere_is_the_lobes_albedo(alpha):
    """The cap of the whole upper hemisphere holds the whole lobe: its integral is the
    directional albedo without Fresnel, from the normal to 80° off it, within 8 % up to
    α = 0.49 (12 % at 80°) and 16 % at α = 1 (where the lobe's 16 fixed samples leave B's mean
    15 % off at 35°). The error is B's mean from the samples: the mass is within 0.01 (at 80°
    and α = 0.49 it was 0.03 low before it followed the turning half vectors, which hid the
    mean's +11 %: measured +6.9 % then, +11.3 % now)."""
    for theta in (0.0, 0.6, 1.0, 1.4):
        v = np.array([np.sin(theta), 0.0, np.cos(theta)])
        ours, _ = brdf.ggx_cap_integral(alpha, N_UP, v, N_UP, 1.0)
        ref = mc_cap_integral(alpha, N_UP, v, N_UP, 1.0)
        bound = 0.16 if alpha == 1.0 else 0.12 if theta == 1.4 else 0.08
        assert abs(ours / ref - 1) < bound, (alpha, theta, float(ours), ref)


def test_a_narrow_lobe_inside_a_wide_cap_counts_whole():
    """A mirror-like lobe (α = 0.01) whose reflected direction lies inside a 30° cap: the cap
    holds all of it, so the integral is its albedo (≈ 1), where point-sampling at the cap's
    centre (10° from the reflection) gives almost nothing."""
    v = unit([0.5, 0.0, 1.0])
    r = 2 * v[2] / np.linalg.norm(v) * N_UP - v
    c = unit(r + np.array([0.0, 0.18, 0.0]))
    assert np.degrees(np.arccos(c @ r)) > 9
    ours, rep = brdf.ggx_cap_integral(0.01, N_UP, v, c, np.sin(np.radians(30)) ** 2)
    point, _ = brdf.ggx_cap_integral(0.01, N_UP, v, c, np.sin(np.radians(30)) ** 2, "point")
    assert abs(float(ours) - 1.0) < 0.02
    assert float(point) < 0.1 * float(ours)
    np.testing.assert_allclose(rep, r, atol=1e-9)


# ------------------------------------------------------------------------------------------------
# Clusters against closed forms
# ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("roughness", [0.2, 0.5, 1.0])
def test_furnace_white_sphere_gives_the_albedo_with_fresnel(roughness):
    """A capture of a uniform white sphere (radius 10) around o, 1536 clusters: at o, off o and
    almost at the sphere, the glossy light of a copper lobe is its albedo with the conductor
    Fresnel, within 4 %, and the diffuse light is 1 within 3 %."""
    capture = sphere_capture(10.0)
    clusters = cl.uniform_clusters(capture, 16)
    assert clusters.count == 1536
    lobe = copper(roughness)
    n = N_UP[None]
    for x in ([0.0, 0.0, 0.0], [3.0, 1.0, -2.0], [9.0, 0.0, 0.0]):
        x = np.array([x])
        for theta in (0.3, 1.1):
            v = np.array([[np.sin(theta), 0.0, np.cos(theta)]])
            glossy = cl.glossy_light(clusters, x, n, v, lobe)[0]
            np.testing.assert_allclose(glossy, mc_albedo(lobe, v[0]), rtol=0.04)
        np.testing.assert_allclose(cl.diffuse_light(clusters, x, n)[0], 1.0, rtol=0.03)


def single_cluster(direction, distance, solid_angle, radiance, origin=np.zeros(3)):
    d = unit(direction)
    return cl.Clusters(np.asarray(origin, np.float64), d[None], np.array([distance]),
                       np.array([radiance], np.float64), np.array([solid_angle]),
                       (-d * solid_angle * distance ** 2)[None])


@pytest.mark.parametrize("distance_from_x", [0.05, 0.5, 2.0, 20.0])
def test_a_single_cluster_gives_the_analytic_disc_value(distance_from_x):
    """One cluster of area A = Δω r² facing a receiver on its axis at r*: a disc's irradiance
    there is π L A / (A + π r*²) (sin²σ of the disc's cap), so the diffuse light (E/π) is
    L A / (A + π r*²), from a cluster far off (r* ≫ √A) to one almost touching it. The point
    form agrees where the disc is small and saturates where it is not."""
    radiance = np.array([3.0, 2.0, 0.5])
    clusters = single_cluster([0.0, 0.0, 1.0], 1.0, 0.3, radiance)
    area = 0.3
    x = np.array([[0.0, 0.0, 1.0 - distance_from_x]])
    light = cl.diffuse_light(clusters, x, N_UP[None], normalized=False)[0]
    np.testing.assert_allclose(light, radiance * area / (area + np.pi * distance_from_x ** 2), rtol=1e-9)
    point = cl.diffuse_light(clusters, x, N_UP[None], form="point", normalized=False)[0]
    if distance_from_x >= 2.0:
        np.testing.assert_allclose(point, light, rtol=0.05)
    assert np.all(point <= radiance + 1e-9)


def test_a_single_cluster_on_a_rough_lobe_matches_monte_carlo_over_its_disc():
    """One cluster 1 m above a receiver, α = 0.64 copper seen 40° off the normal: the glossy
    light is L times the lobe's integral over the disc's cap with the conductor Fresnel, within
    6 % of Monte Carlo."""
    lobe = copper(0.8)
    clusters = single_cluster([0.2, 0.0, 1.0], 1.0, 0.4, np.array([1.0, 1.0, 1.0]))
    x = np.zeros((1, 3))
    v = np.array([np.sin(0.7), 0.0, np.cos(0.7)])
    glossy = cl.glossy_light(clusters, x, N_UP[None], v[None], lobe, normalized=False)[0]
    l, s2 = cl.caps(clusters, x)
    rng = np.random.default_rng(2)
    alpha = lobe.roughness ** 2
    h = brdf.ggx_sample_half(alpha, rng.random((400_000, 2)))
    ls = 2 * (h @ v)[:, None] * h - v
    inside = ls @ l[0, 0] >= np.sqrt(1 - s2[0, 0])
    f = brdf.lobe_fresnel(lobe.fresnel_mode, lobe.param_a, lobe.param_b, np.clip(h @ v, 0, 1))
    ref = (np.where(inside, brdf.ggx_bracket(alpha, N_UP, v, ls), 0)[:, None] * f).mean(0)
    np.testing.assert_allclose(glossy, ref, rtol=0.06)


def test_localized_at_the_reference_point_is_the_classic_view():
    """At o itself, the localized solid angles (thesis area, point form) are the clusters' own:
    the localized and classic results agree there, and differ away from o."""
    capture = room_capture()
    clusters = cl.uniform_clusters(capture, 4)
    o = np.zeros((1, 3))
    n = unit([[0.3, -0.2, 1.0]])
    near = cl.diffuse_light(clusters, o, n, form="point", oriented=False)
    far = cl.diffuse_light(clusters, o, n, localized=False)
    np.testing.assert_allclose(near, far, rtol=1e-9)
    off = np.array([[0.8, -0.5, 0.3]])
    assert np.abs(cl.diffuse_light(clusters, off, n) - cl.diffuse_light(clusters, off, n, localized=False)).max() > 0.02


# ------------------------------------------------------------------------------------------------
# Clusterings
# ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("per_side", [1, 2, 4, 8, 16])
def test_uniform_clusters_keep_the_maps_solid_angle_and_light(per_side):
    """m × m clusters a face: K = 6 m² on an all-surface map; their solid angles add up to 4π
    and their light (L Δω) to the map's."""
    capture = sphere_capture(2.0, size=16, radiance=0.5)
    atlas = np.asarray(capture.atlas).copy()
    atlas[..., 0] *= 1 + cl.texel_directions(16)[..., 0] ** 2
    capture = CubeCapture(atlas, capture.origin, 0, 2.0, normals=capture.normals)
    clusters = cl.uniform_clusters(capture, per_side)
    assert clusters.count == 6 * per_side ** 2
    omega = cl.texel_solid_angles(16)
    total = np.tile(omega, (1, 6))
    assert abs(clusters.solid_angle.sum() - 4 * np.pi) < 1e-9
    np.testing.assert_allclose((clusters.radiance * clusters.solid_angle[:, None]).sum(0),
                               (atlas[..., :3] * total[..., None]).sum((0, 1)), rtol=1e-6)
    np.testing.assert_allclose(clusters.distance, 2.0, rtol=1e-6)


def test_adaptive_clusters_spend_more_on_the_bright_patch():
    """Median cut at K = 96 on the room: every texel in exactly one region, and the bright patch
    (2.3 % of the texels, 14 % of the light) gets more than twice uniform's clusters."""
    capture = room_capture()
    regions = cl.median_cut_regions(capture, 96)
    assert len(regions) == 96
    counts = np.zeros((16, 6 * 16), int)
    for face, r0, r1, c0, c1 in regions:
        counts[r0:r1, face * 16 + c0:face * 16 + c1] += 1
    assert counts.min() == 1 and counts.max() == 1
    adaptive = cl.adaptive_clusters(capture, 96)
    uniform = cl.uniform_clusters(capture, 4)
    def on_patch(c):
        return int((c.radiance.max(axis=1) > 2.0).sum())
    assert on_patch(adaptive) > 2 * max(on_patch(uniform), 1)


def test_all_sky_map_has_no_clusters_and_no_light():
    """A capture that sees only sky: no clusters, and zero glossy and diffuse light (the world
    pass gives the sky), never NaN."""
    atlas = np.zeros((8, 48, 4), np.float32)
    atlas[..., 3] = SKY_DISTANCE
    capture = CubeCapture(atlas, np.zeros(3), 0, 0.0, normals=np.zeros((8, 48, 3)))
    for clustering in CLUSTERINGS:
        clusters = cl.cluster(capture, clustering, 24)
        assert clusters.count == 0
        x, n, v = np.zeros((3, 3)), np.tile(N_UP, (3, 1)), np.tile(N_UP, (3, 1))
        assert np.all(cl.glossy_light(clusters, x, n, v, copper(0.5)) == 0)
        assert np.all(cl.diffuse_light(clusters, x, n) == 0)


# ------------------------------------------------------------------------------------------------
# Extremes
# ------------------------------------------------------------------------------------------------

def shaded_points(count=40, seed=4, scale=1.0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.6, 0.6, (count, 3)) * scale
    n = unit(rng.normal(size=(count, 3)))
    v = unit(rng.normal(size=(count, 3)))
    v = np.where(np.sum(v * n, -1, keepdims=True) < 0, -v, v)
    return x, n, v


@pytest.mark.parametrize("roughness", [0.0, 1e-4, 1e-2, 1.0])
def test_extreme_roughness_is_finite_and_bounded(roughness):
    """Roughness 0, 1e-4 (clamped to MIN_ALPHA), 0.01 and 1 on the room's clusters, both forms,
    both integrations: finite, non-negative, and no brighter than the brightest cluster."""
    capture = room_capture()
    clusters = cl.uniform_clusters(capture, 4)
    x, n, v = shaded_points()
    for form in CLUSTER_SOLID_ANGLES:
        for integration in brdf.CAP_INTEGRATIONS:
            g = cl.glossy_light(clusters, x, n, v, copper(roughness), form=form, integration=integration)
            assert np.isfinite(g).all() and (g >= 0).all()
            assert g.max() <= 1.05 * clusters.radiance.max() * (2 if integration == "point" else 1)


def test_a_point_touching_a_cluster_stays_bounded_in_the_disc_form():
    """x at a cluster's own point (r* = 0) and 1e-9 from it: the disc form gives at most a
    hemisphere of the cluster's radiance, however close; the point form clamps at 2π."""
    capture = room_capture()
    clusters = cl.uniform_clusters(capture, 2)
    c = clusters.points()[3]
    facing = unit(clusters.origin - c)
    for offset in (0.0, 1e-9, 1e-5):
        x = (c + facing * offset)[None]
        for form in CLUSTER_SOLID_ANGLES:
            d = cl.diffuse_light(clusters, x, facing[None], form=form)
            g = cl.glossy_light(clusters, x, facing[None], facing[None], copper(0.5), form=form)
            assert np.isfinite(d).all() and np.isfinite(g).all()
            assert d.max() <= clusters.radiance.max() * (1 + 1e-9)
            assert g.max() <= clusters.radiance.max()
    l, s2 = cl.caps(clusters, (c + facing * 1e-9)[None])
    assert np.all(s2 <= 1.0)


def test_caps_on_and_across_the_horizon_are_clipped_exactly():
    """Caps of 20° centred on the horizon, 10° below it (their discs still reach over it) and 25°
    below (wholly under it): the diffuse irradiance is the clipped cap's, against Monte Carlo
    over the cap within 2 % (0 for the last); the glossy integral stays finite and is 0 there."""
    from gi_addon.core import lights
    sigma = np.radians(20)
    s2 = np.sin(sigma) ** 2
    rng = np.random.default_rng(7)
    for elevation in (0.0, -10.0, -25.0):
        e = np.radians(elevation)
        c = np.array([np.cos(e), 0.0, np.sin(e)])
        cos_t = np.cos(sigma) + (1 - np.cos(sigma)) * rng.random(400_000)
        phi = 2 * np.pi * rng.random(400_000)
        t, b = brdf.orthonormal_basis(c)
        sin_t = np.sqrt(1 - cos_t ** 2)
        d = cos_t[:, None] * c + sin_t[:, None] * (np.cos(phi)[:, None] * t + np.sin(phi)[:, None] * b)
        ref = 2 * np.pi * (1 - np.cos(sigma)) * np.maximum(d @ N_UP, 0).mean()
        ours = lights.cap_irradiance(c @ N_UP, s2)
        if elevation == -25.0:
            assert ours == 0.0 and ref == 0.0
        else:
            assert ours == pytest.approx(ref, rel=0.02), (elevation, ours, ref)
        for alpha in (brdf.MIN_ALPHA, 0.25, 1.0):
            v = unit([-1.0, 0.0, 0.2])
            value, _ = brdf.ggx_cap_integral(alpha, N_UP, v, c, s2)
            assert np.isfinite(value) and value >= 0.0
            if elevation == -25.0:
                assert value == 0.0


@pytest.mark.parametrize("scale", [0.01, 100.0])
def test_the_scene_scaled_gives_the_same_light(scale):
    """The room and its shaded points at 0.01× and 100×: glossy and diffuse light within relMSE
    1e-4 of 1× (solid angles depend only on ratios of lengths)."""
    base = room_capture()
    scaled = room_capture(scale=scale)
    x, n, v = shaded_points()
    xs = x * scale
    for clustering in CLUSTERINGS:
        a, b = cl.cluster(base, clustering, 24), cl.cluster(scaled, clustering, 24)
        ga = cl.glossy_light(a, x, n, v, copper(0.4))
        gb = cl.glossy_light(b, xs, n, v, copper(0.4))
        assert rel_mse(gb, ga) < 1e-4
        assert rel_mse(cl.diffuse_light(b, xs, n), cl.diffuse_light(a, x, n)) < 1e-4


@pytest.mark.slow
def test_the_albedo_table_is_ggx_brackets_mean_to_the_bit():
    """brdf.albedo_table writes ggx_bracket out by component (2.4 s of every process's first
    frame went to the vector form's reductions); it must stay the vector form's table exactly."""
    from gi_addon.core.brdf import (ALBEDO_GRID, ALBEDO_SIZE, MIN_ALPHA, albedo_table, ggx_bracket,
                                    ggx_sample_half)
    size, grid = ALBEDO_SIZE, ALBEDO_GRID
    centres = (np.arange(size) + 0.5) / size
    g = (np.arange(grid) + 0.5) / grid
    xi = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    n = np.array([0.0, 0.0, 1.0])
    v = np.stack([np.sqrt(1.0 - centres ** 2), np.zeros(size), centres], axis=-1)[:, None, :]
    expected = np.zeros((size, size))
    for i, alpha in enumerate(np.maximum(np.arange(size) / (size - 1.0), MIN_ALPHA)):
        h = ggx_sample_half(alpha, xi)[None]
        l = 2.0 * np.sum(h * v, axis=-1)[..., None] * h - v
        expected[i] = ggx_bracket(alpha, n, v, l).mean(axis=-1)
    np.testing.assert_array_equal(albedo_table(), expected.astype(np.float32))
