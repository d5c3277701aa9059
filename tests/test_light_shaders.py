"""The direct-light GLSL (lights.glsl, common.glsl) held to its numpy twins (core/lights.py,
core/cubemap.py, core/world.py), and the twins held to brute-force integrals."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import brdf, cubemap, glossy_lights, lights, world as worldmath
from gi_addon.scene import Image, Light, World
from gpu_context import run_in_gpu_context
from glsl_evaluate import evaluate_glsl_in_context
from emitter_glsl import EMITTER_BODY, MESH_LIGHTS, emitter_columns
from gi_addon.gpu.shaders import library

RNG = np.random.default_rng(7)


def light_matrix(position, rotation_deg=(0.0, 0.0, 0.0)):
    from math import cos, radians, sin
    rx, ry, rz = (radians(a) for a in rotation_deg)
    x = np.array([[1, 0, 0], [0, cos(rx), -sin(rx)], [0, sin(rx), cos(rx)]])
    y = np.array([[cos(ry), 0, sin(ry)], [0, 1, 0], [-sin(ry), 0, cos(ry)]])
    z = np.array([[cos(rz), -sin(rz), 0], [sin(rz), cos(rz), 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = z @ y @ x
    m[:3, 3] = position
    return m


LIGHTS = {
    "point": Light("point", 'POINT', np.array([50.0, 40, 30]), light_matrix((0.2, -0.1, 2.0))),
    "point_sized": Light("sized", 'POINT', np.array([50.0, 50, 50]), light_matrix((0.0, 0.3, 1.5)), radius=0.4),
    "spot": Light("spot", 'SPOT', np.full(3, 80.0), light_matrix((0.0, 0.0, 2.0), (20, 0, 0)),
                  spot_size=np.radians(60), spot_blend=0.4),
    "sun": Light("sun", 'SUN', np.full(3, 3.0), light_matrix((0, 0, 5), (30, 10, 0)), angle=np.radians(4)),
    "sun_wide": Light("wide", 'SUN', np.full(3, 3.0), light_matrix((0, 0, 5), (50, 10, 0)),
                      angle=np.radians(120)),
    "sun_sky": Light("hemisphere", 'SUN', np.full(3, 3.0), light_matrix((0, 0, 5), (70, 0, 0)),
                     angle=np.radians(180)),
    "area_rectangle": Light("rect", 'AREA', np.full(3, 40.0), light_matrix((0.1, 0, 1.2), (15, -10, 30)),
                            shape='RECTANGLE', size_x=1.2, size_y=0.4),
    "area_ellipse": Light("ellipse", 'AREA', np.full(3, 40.0), light_matrix((0, 0.2, 1.0), (-20, 0, 0)),
                          shape='ELLIPSE', size_x=0.8, size_y=0.5),
}


def receivers(count=400):
    """Receivers below the lights (z up to 0.6) and, one in eight, around them (z up to 2), some
    behind an area light and some in its plane."""
    x = RNG.uniform(-1.5, 1.5, (count, 3))
    x[:, 2] = np.where(np.arange(count) % 8 == 0, RNG.uniform(0.6, 2.0, count), RNG.uniform(-0.5, 0.6, count))
    n = RNG.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return x, n


EMITTERS = {**{name: lights.emitter_from_light(light) for name, light in LIGHTS.items()}, **MESH_LIGHTS}


@pytest.fixture(scope="module")
def glsl_irradiance():
    source = library("common.glsl", "lights.glsl")
    x, n = receivers()

    def run():
        out = {}
        for name, e in EMITTERS.items():
            inputs = {"x": x, "n": n, **emitter_columns(e, len(x))}
            body = EMITTER_BODY + "  return vec4(unoccluded_irradiance(e, x, n), 0.0);"
            out[name] = evaluate_glsl_in_context(source, body, inputs)[:, :3]
        d = RNG.normal(size=(500, 3))
        uvf = evaluate_glsl_in_context(
            source, "vec2 uv; int f = cube_face_uv(d, uv); return vec4(uv, float(f), 0.0);", {"d": d})
        eq = evaluate_glsl_in_context(source, "vec4(equirect_uv(d), 0.0, 0.0)", {"d": d})
        return out, (d, uvf, eq)

    result, extra = run_in_gpu_context(run)
    return x, n, result, extra


@pytest.mark.parametrize("name", list(EMITTERS))
def test_glsl_irradiance_matches_numpy_twin(glsl_irradiance, name):
    x, n, result, _ = glsl_irradiance
    expected = lights.unoccluded_irradiance(EMITTERS[name], x, n)
    scale = max(np.abs(expected).max(), 1e-6)
    np.testing.assert_allclose(result[name], expected, atol=2e-5 * scale, rtol=2e-4)
    assert np.all(np.isfinite(result[name]))
    assert (expected > 0).mean() > 0.1, "the receivers must see the light"


def test_glsl_cube_and_equirect_addressing_match_numpy(glsl_irradiance):
    d, uvf, eq = glsl_irradiance[3]
    face, uv = cubemap.cube_face_uv(d)
    np.testing.assert_array_equal(uvf[:, 2].astype(int), face)
    np.testing.assert_allclose(uvf[:, :2], uv, atol=1e-5)
    e = worldmath.equirect_uv(d)
    # u wraps at the seam: compare on the circle
    du = np.abs(eq[:, 0] - e[:, 0])
    assert np.all(np.minimum(du, 1 - du) < 1e-4)
    np.testing.assert_allclose(eq[:, 1], e[:, 1], atol=1e-4)


@pytest.mark.parametrize("name", ["area_rectangle", "area_ellipse", "point_sized", "mesh_panel"])
def test_polygon_irradiance_equals_brute_force_integral(name):
    """Lambert's formula (with horizon clipping) against a dense sum over the emitter; a mesh
    panel lights both its sides."""
    e = EMITTERS[name]
    x, n = receivers(6)
    if e.two_sided:
        x[:3] = e.position + np.array([1.0, -1.0, 1.0])[:, None] * (0.8 * e.direction + [[0.1, 0.2, 0.0]])
        n[:3] = -np.sign(np.array([1.0, -1.0, 1.0]))[:, None] * e.direction
    got = lights.unoccluded_irradiance(e, x, n)[:, 0]
    g = (np.arange(300) + 0.5) / 300 * 2 - 1
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    for i in range(len(x)):
        if e.kind == lights.KIND_POLYGON:
            inside = (a * a + b * b <= 1.0) if e.ellipse else np.ones_like(a, bool)
            p = e.position + a[inside, None] * e.axis_u + b[inside, None] * e.axis_v
            area = 4 * np.linalg.norm(e.axis_u) * np.linalg.norm(e.axis_v) * inside.mean()
            normal = e.direction
        else:
            inside = a * a + b * b <= 1.0
            w = (x[i] - e.position) / np.linalg.norm(x[i] - e.position)
            t, bt = lights.light_basis(w[None])
            p = e.position + e.radius * (a[inside, None] * t[0] + b[inside, None] * bt[0])
            area = np.pi * e.radius ** 2
            normal = w
        d = p - x[i]
        dist = np.linalg.norm(d, axis=1)
        w = d / dist[:, None]
        cos_r = np.clip(w @ n[i], 0, None)
        cos_l = np.abs(w @ normal) if e.two_sided else np.clip(-(w @ normal), 0, None)
        expect = (cos_r * cos_l / dist ** 2).mean() * area * e.emission[0]
        assert got[i] == pytest.approx(expect, rel=0.02, abs=1e-4 * e.emission[0])


def test_point_light_of_p_watts_gives_p_over_4pi_d2():
    e = lights.emitter_from_light(Light("p", 'POINT', np.full(3, 100.0), light_matrix((0, 0, 3.0))))
    got = lights.unoccluded_irradiance(e, np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
    assert got[0, 0] == pytest.approx(100.0 / (4 * np.pi * 9.0))


@pytest.mark.parametrize("angle, tilt, measured", [(10.0, 0.0, 1.0), (120.0, 0.0, 0.9999),
                                                   (180.0, 0.0, 1.0), (120.0, 60.0, 0.5597),
                                                   (180.0, 60.0, 0.7502)])
def test_sun_irradiance_follows_what_cycles_renders_at_any_angle(angle, tilt, measured):
    """E / S on a floor under a sun of angular diameter `angle` tilted `tilt` from the zenith,
    as Cycles 5.0 rendered it (256 spp, Diffuse Direct × π): S at normal incidence whatever the
    angle, and the cap's exact irradiance when it dips below the horizon."""
    world_from_light = np.eye(4)
    t = np.radians(tilt)
    world_from_light[:3, :3] = [[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]]
    e = lights.emitter_from_light(Light("s", 'SUN', np.full(3, 2.0), world_from_light,
                                        angle=np.radians(angle)))
    got = lights.unoccluded_irradiance(e, np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
    assert got[0, 0] / 2.0 == pytest.approx(measured, abs=2e-3)


def test_spot_cone_follows_cycles_smoothstep():
    e = lights.emitter_from_light(LIGHTS["spot"])
    axis = e.direction
    cos_half = np.cos(np.radians(30))
    assert lights.spot_attenuation(e, axis[None])[0] == 1.0
    t, _ = lights.light_basis(axis[None])
    outside = np.cos(np.radians(31)) * axis + np.sin(np.radians(31)) * t[0]
    assert lights.spot_attenuation(e, outside[None])[0] == 0.0
    edge = np.cos(np.radians(29)) * axis + np.sin(np.radians(29)) * t[0]
    s = (np.cos(np.radians(29)) - cos_half) / ((1 - cos_half) * 0.4)
    assert lights.spot_attenuation(e, edge[None])[0] == pytest.approx(s * s * (3 - 2 * s))


def test_cube_face_directions_round_trip():
    for face in range(6):
        uv = RNG.uniform(0.01, 0.99, (50, 2))
        d = cubemap.face_direction(face, uv)
        f, back = cubemap.cube_face_uv(d)
        assert np.all(f == face)
        np.testing.assert_allclose(back, uv, atol=1e-12)


def test_world_irradiance_of_an_environment_map_matches_brute_force():
    h, w = 32, 64
    d, sa = worldmath.equirect_directions(w, h)
    pixels = np.zeros((h, w, 4), np.float32)
    pixels[..., :3] = (0.5 + 0.5 * np.clip(d[..., 2:3], 0, 1)) * np.array([1.0, 0.8, 0.6])
    world = World(texture=0, strength=2.0)
    images = [Image("sky", pixels)]
    normals = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 0, -1.0]])
    got = worldmath.irradiance(world, images, normals)
    rad = pixels[..., :3].reshape(-1, 3) * 2.0
    dd = d.reshape(-1, 3)
    for i, nn in enumerate(normals):
        expect = (rad * (np.clip(dd @ nn, 0, None) * sa.ravel())[:, None]).sum(axis=0)
        np.testing.assert_allclose(got[i], expect, rtol=0.03)


def test_uniform_world_irradiance_is_pi_times_radiance():
    world = World(color=np.array([0.2, 0.5, 1.0]))
    got = worldmath.irradiance(world, [], np.array([[0.3, -0.4, 0.866]]))
    np.testing.assert_allclose(got[0], np.pi * world.color, rtol=1e-5)


def brute_force_glossy(e, x, n, v, alpha, k=160):
    """The lobe ∫ D G2 / (4 n·v) L dl over the emitter, summed over a k × k grid on it (a cap of
    the sky for a sun)."""
    g = (np.arange(k) + 0.5) / k * 2 - 1
    a, b = (m.ravel() for m in np.meshgrid(g, g))
    if e.kind == lights.KIND_DISTANT:
        c = -e.direction
        t, bt = lights.light_basis(c[None])
        inside = a * a + b * b <= 1.0
        tan = np.tan(e.radius)
        l = c + tan * (a[inside, None] * t[0] + b[inside, None] * bt[0])
        l = l / np.linalg.norm(l, axis=1)[:, None]
        d_omega = (2 * tan / k) ** 2 * (l @ c) ** 3     # the tangent plane at unit distance
        radiance = e.emission[0] / (np.pi * np.sin(e.radius) ** 2)
    else:
        if e.kind == lights.KIND_POLYGON:
            inside = (a * a + b * b <= 1.0) if e.ellipse else np.ones_like(a, bool)
            p = e.position + a[inside, None] * e.axis_u + b[inside, None] * e.axis_v
            d_area = 4 * np.linalg.norm(e.axis_u) * np.linalg.norm(e.axis_v) / len(a)
            normal = e.direction
        else:
            inside = a * a + b * b <= 1.0
            w = (x - e.position) / np.linalg.norm(x - e.position)
            t, bt = lights.light_basis(w[None])
            p = e.position + e.radius * (a[inside, None] * t[0] + b[inside, None] * bt[0])
            d_area = (2 * e.radius / k) ** 2
            normal = w                                    # the disc faces the receiver
        d = p - x
        dist = np.linalg.norm(d, axis=1)
        l = d / dist[:, None]
        cos_l = np.abs(l @ normal) if e.two_sided else np.clip(-(l @ normal), 0, None)
        d_omega = cos_l * d_area / dist ** 2
        radiance = e.emission[0]
    nl, nv = l @ n, v @ n
    h = (v + l) / np.linalg.norm(v + l, axis=1, keepdims=True)
    g2 = 1 / (1 + brdf.ggx_lambda(nv, alpha) + brdf.ggx_lambda(nl, alpha))
    f = np.where(nl > 0, brdf.ggx_d(np.clip(h @ n, 0, None), alpha) * g2 / (4 * nv), 0.0)
    return float((f * d_omega).sum() * radiance)


def _rectangle(position, size_u, size_v, tilt=0.0):
    """A one-sided rectangle of unit radiance shining down (tilted about x by `tilt`)."""
    d = np.array([0.0, np.sin(tilt), -np.cos(tilt)])
    u = np.array([0.5 * size_u, 0.0, 0.0])
    v = np.cross(d, u)
    v = v / np.linalg.norm(v) * 0.5 * size_v
    return lights.Emitter("rect", lights.KIND_POLYGON, np.ones(3), np.asarray(position, float), d,
                          axis_u=u, axis_v=v)


def _disk(position, radius_u, radius_v):
    """A one-sided ellipse (a disk where the radii agree) of unit radiance shining down."""
    return lights.Emitter("disk", lights.KIND_POLYGON, np.ones(3), np.asarray(position, float),
                          np.array([0.0, 0.0, -1.0]), axis_u=np.array([radius_u, 0.0, 0.0]),
                          axis_v=np.array([0.0, radius_v, 0.0]), ellipse=True)


NEAR_LIGHTS = {      # seen from the origin of a floor z = 0
    "large_near": _rectangle((0.0, 2.0, 0.6), 6.0, 3.0),      # a 6 × 3 m panel 0.6 m up, in front
    "strip_overhead": _rectangle((0.0, 1.5, 1.0), 0.3, 4.0),  # a 4 m strip passing overhead
    "small_far": _rectangle((0.0, 4.0, 2.0), 2.0, 1.0),
    "disk_near": _disk((0.0, 1.5, 0.6), 2.0, 2.0),            # a disk of 2 m radius 0.6 m up
    "disk_far": _disk((0.0, 4.0, 2.0), 0.5, 0.5),
    "ellipse_near": _disk((0.0, 1.5, 0.8), 0.6, 2.0),
}


@pytest.mark.parametrize("name, bound", [("large_near", 0.45), ("strip_overhead", 0.10),
                                         ("small_far", 0.05), ("disk_near", 0.25), ("disk_far", 0.25),
                                         ("ellipse_near", 0.15)])
def test_glossy_light_of_a_rectangle_holds_near_it_and_at_grazing_views(name, bound):
    """An area light's highlight on a floor integrated over the light itself, for roughness 0.1
    to 0.7 and views from n·v 0.9 down to 0.1, against a dense sum over the light: each within
    `bound` of the brightest of its light and roughness. Measured, the worst: 0.41 (large_near,
    roughness 0.7 at n·v 0.1: B's mean from the 16 lobe samples and a 4 × 4 grid over a panel
    that spans most of the sky; 0.07 or less at n·v ≥ 0.5), 0.04 (strip_overhead), 0.012
    (small_far), 0.16 (disk_near), 0.14 (disk_far, roughness 0.1: the disk's octagon of its area
    beside a narrow lobe at its rim), 0.08 (ellipse_near). The round caps it replaced (the
    light's area foreshortened about its centre, a row of them along a long rectangle; a disk's
    foreshortened area too) were off by 1.00, 0.995, 0.96, 0.99, 1.13 and 1.00 of the brightest
    (at roughness 0.1, where the narrow lobe met the light off its centre: 0.000, 0.74 and 0.05
    of the sum there for the rectangles)."""
    e = NEAR_LIGHTS[name]
    x, n = np.zeros(3), np.array([0.0, 0.0, 1.0])
    for roughness in (0.1, 0.3, 0.5, 0.7):
        alpha = roughness ** 2
        ours, exact = [], []
        for cos_v in (0.9, 0.7, 0.5, 0.3, 0.2, 0.1):
            v = np.array([0.0, -np.sqrt(1.0 - cos_v ** 2), cos_v])
            value, _ = glossy_lights.emitter_glossy(e, x[None], n[None], v[None], np.array([alpha]))
            ours.append(value[0, 0])
            exact.append(brute_force_glossy(e, x, n, v, alpha, k=400))
        ours, exact = np.array(ours), np.array(exact)
        assert np.all(np.isfinite(ours)) and exact.max() > 0
        assert np.abs(ours - exact).max() < bound * exact.max(), (roughness, ours, exact)


@pytest.mark.parametrize("name, roughness, bound", [
    ("area_rectangle", 0.3, 0.10), ("area_rectangle", 0.6, 0.05), ("area_ellipse", 0.4, 0.08),
    ("point_sized", 0.3, 0.08), ("point_sized", 0.7, 0.03), ("sun_wide", 0.5, 0.05),
    ("mesh_panel", 0.4, 0.08)])
def test_glossy_light_of_a_sized_light_is_the_lobe_integrated_over_it(name, roughness, bound):
    """emitter_glossy against a dense sum over the light, for viewers whose mirror direction
    meets the light (near its centre, at its edge, beside it): the summed highlight within
    `bound` and no case off by more than 3 × that. Measured, in the order of the cases: 0.999,
    1.001, 1.000, 0.997, 1.007, 0.997, 0.999 of the sum, the worst case 0.3, 0.8, 0.3, 0.3,
    3.5, 8.1, 0.5 % of the brightest (before area lights were integrated over their shape:
    0.98, 1.00, 1.02, 1.00, 1.01, 1.00, 0.96 and 8, 2, 13, 0.3, 3, 8, 11 %); the representative
    point it replaced (Karis 2013) gave 0.15, 0.36, 0.25, 0.19, 0.48, 0.02 of the sum."""
    e = EMITTERS[name]
    alpha = roughness ** 2
    rng = np.random.default_rng(5)
    ours, exact = [], []
    for trial in range(12):
        x = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), 0.0])
        n = np.array([0.0, 0.0, 1.0])
        toward = (-e.direction if e.kind == lights.KIND_DISTANT else e.position - x)
        r = toward / np.linalg.norm(toward) + rng.normal(0, 0.25, 3)
        r = r / np.linalg.norm(r)
        if r[2] < 0.1:
            continue
        v = 2 * r[2] * n - r
        value, _ = glossy_lights.emitter_glossy(e, x[None], n[None], v[None], np.array([alpha]))
        ours.append(value[0, 0])
        exact.append(brute_force_glossy(e, x, n, v, alpha))
    ours, exact = np.array(ours), np.array(exact)
    assert len(exact) >= 8 and exact.max() > 0
    assert abs(ours.sum() / exact.sum() - 1) < bound, ours.sum() / exact.sum()
    assert np.abs(ours - exact).max() < 3 * bound * exact.max()
