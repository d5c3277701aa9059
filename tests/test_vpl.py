"""Method IV, virtual point lights (issue 10): the formulas (core/vpl.py) against their analytic
values, the light paths' energy (cpu/vpl.py), the GPU passes (vpl_*.glsl) against their numpy
twin, the triage (threshold 0 is brute force, exactly), occlusion, the clamp at distance 0, and
the cases at the edges: a light of zero power, a scene with no diffuse surface, 10⁵ VPLs, and the
scene at 0.01× and 100× its size. Colour bleeding against Cycles is in tests/test_passes_cycles.py
with the other passes."""
from __future__ import annotations

import time

import numpy as np
import pytest

from gi_addon import pipeline
from gi_addon.frame import RenderSettings, camera_view
from gi_addon.plan import plan_frame
from gi_addon.core import vpl as vplmath, vpl_compensation, vpl_filters, vpl_triage
from gi_addon.core.color import LUMINANCE_WEIGHTS as LUMINANCE
from gi_addon.core.cubemap import oct_decode
from image_metrics import rel_mse
from gi_addon.core.quality import preset
from gi_addon.cpu import vpl as cpuvpl
from gi_addon.cpu.raytrace import RayTracer
from gpu_context import run_in_gpu_context
from gi_addon.scene import Light, Material, ObjectInfo, Scene, World

RNG = np.random.default_rng(5)


def one_vpl(position, normal, intensity, glossy=(0, 0, 0, 0), towards=None):
    p = np.asarray(position, np.float64).reshape(1, 3)
    n = np.asarray(normal, np.float64).reshape(1, 3)
    return vplmath.VPLs(p, n, np.asarray(intensity, np.float64).reshape(1, 3),
                        glossy=np.asarray(glossy, np.float64).reshape(1, 4),
                        towards=n if towards is None else np.asarray(towards, np.float64).reshape(1, 3))


# ------------------------------------------------------------------------------------------------
# Formulas
# ------------------------------------------------------------------------------------------------

def test_a_vpl_facing_a_point_gives_the_analytic_contribution():
    """I cos θ_p cos θ_x / (π d²), at distances above the clamp, at angles; the clamp's value
    I cos cos / (π d_c²) below it."""
    I = np.array([2.0, 1.0, 0.5])
    v = one_vpl((0, 0, 0), (0, 0, 1), I)
    for d in (0.3, 1.0, 7.0):
        x = np.array([[0.0, 0.0, d]])
        got = vplmath.diffuse_light(v, x, [[0, 0, -1.0]], d_clamp=0.1)
        assert np.allclose(got, I / (np.pi * d * d), rtol=1e-12)
    # 60° off the VPL's normal, the receiver tilted 30° away from it.
    x = np.array([[np.sin(np.pi / 3), 0.0, np.cos(np.pi / 3)]]) * 2.0
    n = -np.array([np.sin(np.pi / 3 - np.pi / 6), 0.0, np.cos(np.pi / 3 - np.pi / 6)])
    got = vplmath.diffuse_light(v, x, n[None], 0.0)
    assert np.allclose(got, I * 0.5 * np.cos(np.pi / 6) / (np.pi * 4.0), rtol=1e-12)
    # Below the clamp: the value at d_c.
    got = vplmath.diffuse_light(v, [[0, 0, 0.01]], [[0, 0, -1.0]], d_clamp=0.1)
    assert np.allclose(got, I / (np.pi * 0.01), rtol=1e-12)
    # Behind the VPL or facing away: nothing.
    assert np.all(vplmath.diffuse_light(v, [[0, 0, -1.0]], [[0, 0, 1.0]], 0.1) == 0)
    assert np.all(vplmath.diffuse_light(v, [[0, 0, 1.0]], [[0, 0, 1.0]], 0.1) == 0)


def test_a_glossy_vpl_reflects_its_flux_with_its_lobe():
    """The glossy part of a VPL's intensity along o is Φ × its BRDF(ω_i, o) × cos o: GGX with
    Fresnel 1 (brdf.ggx_eval_cos with the roles of v and l swapped, which Smith's G2 and D allow)."""
    from gi_addon.core import brdf
    alpha = 0.16
    wi = np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    colour = np.array([0.9, 0.5, 0.3])
    v = one_vpl((0, 0, 0), (0, 0, 1), (0, 0, 0), (*colour, alpha), wi)
    o = RNG.normal(size=(200, 3))
    o[:, 2] = np.abs(o[:, 2])
    o /= np.linalg.norm(o, axis=1, keepdims=True)
    got = vplmath.emitted_towards(v, o[:, None, :])[:, 0]
    n = np.array([0, 0, 1.0])
    # D(h) G2 / (4 cos ω_i): the GGX BRDF × cos o with Fresnel 1.
    lobe_value = brdf.ggx_d(np.clip((o + wi) @ n / np.linalg.norm(o + wi, axis=1), 0, None), alpha) / (
        4.0 * (wi @ n)) / (1.0 + brdf.ggx_lambda(wi @ n, alpha) + brdf.ggx_lambda(o @ n, alpha))
    assert np.allclose(got, colour * lobe_value[:, None], rtol=1e-10)


def test_threshold_zero_traces_every_pair_and_equals_brute_force_in_numpy():
    p = RNG.exponential(size=(50, 40)) * (RNG.random((50, 40)) > 0.3)
    pairs = p[..., None] * RNG.uniform(0.5, 1.5, (50, 40, 3))
    radiance = pairs * 0.5
    visible = RNG.random((50, 40)) > 0.4
    significant, sampled = vpl_triage.triage(p, 0.0, 1 / 32)
    assert np.array_equal(significant, p > 0) and not sampled.any()
    brute = np.where(visible[..., None], pairs, 0.0).sum(axis=1)
    assert np.array_equal(vpl_triage.triaged_sum(pairs, p, radiance, significant, sampled, visible, 1 / 32), brute)
    # A positive threshold traces far fewer and estimates the rest from the sampled pairs.
    significant, sampled = vpl_triage.triage(p, 0.05, 1 / 8)
    assert (significant | sampled).sum() < 0.5 * (p > 0).sum()
    estimate = vpl_triage.triaged_sum(pairs, p, radiance, significant, sampled, visible, 1 / 8)
    dropped = vpl_triage.triaged_sum(pairs, p, radiance, significant, sampled, visible, 1 / 8, "dropped")
    assert rel_mse(estimate, brute) < 0.1 < rel_mse(dropped, brute)


def test_the_rest_is_sampled_in_proportion_to_its_potential_and_its_estimate_is_unbiased():
    """Over 4000 points of 200 VPLs each (potentials spread over three decades), a pair is
    sampled with probability π = min(1, rate · N · potential / total), about 20 a point: the
    sampled count of each potential bin within 4σ of Σ π there. Visibility depends on the
    potential (the brighter pairs more often hidden), and the Hájek ratio over the whole rest
    keeps the mean light within 0.5 % of brute force (measured 0.2 %); adding the sampled pairs
    apart with their own visibility, the rest left × the ratio, comes out 7 % too dark (the
    samples lean to the brighter, more hidden pairs)."""
    rng = np.random.default_rng(5)
    m, n, rate = 4000, 200, 0.1
    p = np.exp(rng.uniform(-7.0, 0.0, (m, n)))
    pairs = p[..., None] * np.array([1.0, 0.8, 0.6])
    visible = rng.random((m, n)) > 0.2 + 0.6 * (p > 0.1)
    significant, sampled = vpl_triage.triage(p, 0.05, rate, np.arange(m))
    pi = vpl_triage.inclusion(p, rate)
    assert np.allclose(pi, np.minimum(1.0, rate * n * p / p.sum(axis=1, keepdims=True)))
    rest = ~significant
    for lo, hi in ((-7, -5), (-5, -3), (-3, -1), (-1, 0)):
        bin_ = rest & (p >= np.exp(lo)) & (p < np.exp(hi))
        expected, var = pi[bin_].sum(), (pi[bin_] * (1 - pi[bin_])).sum()
        assert abs(sampled[bin_].sum() - expected) < 4 * np.sqrt(var) + 1, (lo, sampled[bin_].sum(), expected)
    brute = np.where(visible[..., None], pairs, 0.0).sum(axis=1).sum()
    estimate = vpl_triage.triaged_sum(pairs, p, pairs, significant, sampled, visible, rate).sum()
    assert abs(estimate / brute - 1) < 0.005, estimate / brute
    ratio = vpl_triage.rest_visibility(p, pairs, significant, sampled, visible, rate)
    traced = significant | sampled
    apart = (np.where(traced[..., None] & visible[..., None], pairs, 0.0).sum(axis=1)
             + np.where(traced[..., None], 0.0, pairs).sum(axis=1) * ratio).sum()
    assert apart / brute < 0.95, apart / brute


def test_the_rest_keeps_the_colour_of_the_vpls_a_point_sees():
    """A point's rest: 60 weak red VPLs behind a wall and 60 weak green ones in view, equal in
    luminance, about a quarter of each sampled. The rest's visibility is estimated channel by
    channel, so the rest comes out green and as bright as the unhidden half: within float
    rounding of brute force. One ratio for all channels (the luminance-weighted mean, 1/2) would
    give it half the red and half the green."""
    red, green = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    colour = np.repeat([red / (red @ LUMINANCE), green / (green @ LUMINANCE)], 60, axis=0)   # (120, 3)
    pairs = colour[None] * 0.01
    p = pairs @ LUMINANCE
    visible = np.repeat([False, True], 60)[None]
    significant, sampled = vpl_triage.triage(p, 0.05, 1 / 4, [0])
    assert not significant.any() and sampled[0, :60].sum() > 5 and sampled[0, 60:].sum() > 5
    brute = np.where(visible[..., None], pairs, 0.0).sum(axis=1)
    estimate = vpl_triage.triaged_sum(pairs, p, pairs, significant, sampled, visible, 1 / 4)
    assert np.allclose(estimate, brute, rtol=1e-12, atol=0.0) and estimate[0, 0] == 0.0
    one_ratio = pairs.sum(axis=1) * 0.5
    assert rel_mse(one_ratio, brute) > 0.1


def _paths(count: int, seed: int):
    """Light paths' settings: `count` VPLs from `seed`, started at random points."""
    return preset("preview").with_(vpl_count=count, vpl_seed=seed, vpl_sampling="random")


def closed_box(albedo=0.5, size=2.0, power=100.0):
    """A closed cube of one grey Lambertian material, a point light at its centre."""
    h = size / 2
    c = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = np.array([[c[a], c[b], c[d]] for a, b, cc, d in quads for (a, b, d) in ((a, b, cc), (a, cc, d))],
                    np.float32)
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    t = len(tris)
    light = Light("Point", "POINT", np.full(3, power), np.eye(4))
    return Scene(tris, np.repeat(normal[:, None], 3, axis=1).astype(np.float32), np.zeros((t, 3, 2), np.float32),
                 np.zeros(t, np.int32), np.zeros(t, np.int32), [Material("Grey", np.full(3, albedo))],
                 [ObjectInfo("Box", 0, t, -np.full(3, h), np.full(3, h))], [light], World(), None)


def test_interleaving_deals_whole_paths_into_subsets_that_each_carry_all_the_light():
    """core/vpl.py interleaved: 37 paths (some with several VPLs, some with none) into 2 × 2
    subsets: each VPL once, in the block of its path mod 4, scaled by 37 / the subset's paths;
    the blocks' padding has no light; the subsets' light weighted by their share of the paths
    adds up to the VPLs' own, exactly. k is lowered to √paths (6 for 37 paths)."""
    n, paths = 50, 37
    path = np.sort(RNG.choice(np.arange(paths), n))
    vpls = vplmath.VPLs(RNG.normal(size=(n, 3)), np.tile([0.0, 0.0, 1.0], (n, 1)), RNG.uniform(0, 1, (n, 3)),
                        paths=paths, glossy=np.column_stack([RNG.uniform(0, 1, (n, 3)), np.full(n, 0.4)]),
                        path=path)
    table, size, k = vpl_filters.interleaved(vpls, 2)
    assert k == 2 and table.count == 4 * size and size == np.bincount(path % 4).max()
    paths_in = np.array([len(range(s, paths, 4)) for s in range(4)])
    real = table.path >= 0
    assert sorted(table.path[real]) == sorted(path)
    for s in range(4):
        block = slice(s * size, (s + 1) * size)
        mine = path % 4 == s
        assert np.all(table.path[block][real[block]] % 4 == s) and real[block].sum() == mine.sum()
        assert np.allclose(np.sort(table.intensity[block][real[block]], axis=0),
                           np.sort(vpls.intensity[mine] * paths / paths_in[s], axis=0))
    assert np.all(table.intensity[~real] == 0) and np.all(table.glossy[~real] == 0)
    share = np.repeat(paths_in / paths, size)[:, None]
    assert np.allclose((table.intensity * share).sum(0), vpls.intensity.sum(0), rtol=1e-12)
    assert np.allclose((table.glossy[:, :3] * share).sum(0), vpls.glossy[:, :3].sum(0), rtol=1e-12)
    assert vpl_filters.interleaved(vpls, 7)[2] == 6 and vpl_filters.interleaved(vpls, 1)[0] is vpls


def test_the_interleaving_filter_gives_every_point_the_mean_of_all_subsets():
    """core/vpl.py deinterleave on a plane whose points see subset s = (x mod k) + k (y mod k)
    with light c_s: every point at least k − 1 from the border gets the mean of the c_s exactly
    (the tent weighs each subset k²), a constant stays constant up to the border, and a point
    across a crease (normals 90° apart) takes nothing from the other side."""
    h, w = 12, 14
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    position = np.stack([x * 0.01, y * 0.01, np.zeros_like(x), np.full_like(x, 3.0)], axis=-1)
    normal = np.zeros((h, w, 4))
    normal[..., 2] = normal[..., 3] = 1.0
    for k in (2, 3, 4):
        c = RNG.uniform(0, 1, (k * k, 3))
        light = c[vpl_filters.point_subset(x.astype(int), y.astype(int), k)]
        out, flat = vpl_filters.deinterleave((light, np.full((h, w, 3), 0.7)), position, normal, k)
        inner = (slice(k - 1, h - k + 1), slice(k - 1, w - k + 1))
        assert np.allclose(out[inner], c.mean(axis=0), rtol=1e-12)
        assert np.allclose(flat, 0.7, rtol=1e-12)
    crease = normal.copy()
    crease[:, 7:, :3] = (1.0, 0.0, 0.0)
    light = np.where((x >= 7)[..., None], 5.0, 1.0) * np.ones(3)
    out, = vpl_filters.deinterleave((light,), position, crease, 3)
    assert np.allclose(out[:, :7], 1.0) and np.allclose(out[:, 7:], 5.0)


def test_light_paths_keep_the_energy_of_a_closed_box():
    """Every path from a point light inside a closed grey box (albedo ρ) hits a wall: the first
    bounce's VPLs hold ρΦ exactly (Σ π I), and k bounces with Russian roulette ρ^k Φ in
    expectation (within 3 σ of their spread)."""
    scene = closed_box(0.5)
    with RayTracer(scene, workers=0) as tracer:
        v = cpuvpl.generate(scene, tracer, _paths(4000, 1), 3)
    flux = 100.0                                  # W, the Blender point light's power
    first = v.bounce == 0
    assert np.allclose(np.pi * v.intensity[first].sum(axis=0), 0.5 * flux, rtol=1e-9)
    for k in (1, 2):
        got = np.pi * v.intensity[v.bounce == k].sum(axis=0) / 0.5      # the flux that arrived
        expected = 0.5 ** k * flux
        spread = 3 * expected / np.sqrt(max((v.bounce == k).sum(), 1)) * 1.5
        assert np.all(np.abs(got - expected) < spread), (k, got, expected)
    # Normals face the light (inwards), positions lie on the walls.
    assert np.all(np.sum(v.normal * -v.position, axis=1) > 0)
    assert np.allclose(np.abs(v.position).max(axis=1), 1.0, atol=1e-5)


def test_light_paths_are_deterministic_for_a_seed_and_a_light_of_zero_power_gets_none():
    scene = closed_box(0.5)
    scene.lights.append(Light("Off", "POINT", np.zeros(3), np.eye(4)))
    with RayTracer(scene, workers=0) as tracer:
        a = cpuvpl.generate(scene, tracer, _paths(500, 3), 3)
        b = cpuvpl.generate(scene, tracer, _paths(500, 3), 3)
        c = cpuvpl.generate(scene, tracer, _paths(500, 4), 3)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.intensity, b.intensity)
    assert not np.array_equal(a.position[:50], c.position[:50])
    assert a.sources == {"Point": a.paths} and a.count >= 500
    scene.lights = scene.lights[1:]
    with RayTracer(scene, workers=0) as tracer:
        assert cpuvpl.generate(scene, tracer, _paths(500, 0), 3).count == 0


def _paths_by_number(v):
    """{path number: (its VPLs' positions, intensities)}."""
    return {int(k): (v.position[v.path == k], v.intensity[v.path == k]) for k in np.unique(v.path)}


def test_a_moved_object_changes_only_the_light_paths_that_meet_it_and_a_moved_light_moves_its_own():
    """Each path draws its own random numbers (core/sequences.PathRandom), so the light paths of
    two frames differ only where the scene did. The diffuse room at 3 bounces, 2000 VPLs:
    - the short box moved 0.3 m: the paths none of whose VPLs lie within 0.5 m of the box's old
      or new place are bit-identical in both frames; they are 1608 of the 2000, and 1844 paths
      in all are unchanged (measured 2026-12-23; with one generator shared by all paths, a path
      that ended differently shifted the numbers of every later one: 740 of 1538 far paths and
      848 in all were unchanged);
    - the ceiling light moved 0.2 m: every path leaves it in the same direction, so its first
      hits lie along the same rays (each first VPL's direction towards the light is the same to
      1e-9)."""
    import dataclasses
    from mirror_measure import export_sample
    scene = export_sample("diffuse_room", 16, 12)
    box = next(o for o in scene.objects if o.name == "ShortBox")
    part = slice(box.first_triangle, box.first_triangle + box.triangle_count)
    shift = np.array([0.3, 0.0, 0.0], np.float32)
    positions = scene.positions.copy()
    positions[part] += shift
    moved = dataclasses.replace(scene, positions=positions)
    quality = preset("preview").with_(vpl_count=2000)
    with RayTracer(scene, workers=0) as tracer:
        before = cpuvpl.generate(scene, tracer, quality, 3)
    with RayTracer(moved, workers=0) as tracer:
        after = cpuvpl.generate(moved, tracer, quality, 3)
    a, b = _paths_by_number(before), _paths_by_number(after)
    lo, hi = box.bbox_min - 0.5, box.bbox_max + shift + 0.5
    far = [k for k in a.keys() & b.keys()
           if not any(np.all((p >= lo) & (p <= hi), axis=1).any() for p in (a[k][0], b[k][0]))]
    same = [k for k in far if np.array_equal(a[k][0], b[k][0]) and np.array_equal(a[k][1], b[k][1])]
    assert len(same) == len(far) and len(far) > 0.7 * len(a), (len(same), len(far), len(a))
    unchanged = [k for k in a.keys() & b.keys() if np.array_equal(a[k][0], b[k][0])]
    assert len(unchanged) > 0.85 * len(a), len(unchanged)

    light = next(l for l in scene.lights if l.name == "CeilingLight")
    lit = dataclasses.replace(light, world_from_light=light.world_from_light.copy())
    lit.world_from_light[:3, 3] += (0.2, -0.1, 0.0)
    moved_light = dataclasses.replace(scene, lights=[lit])
    with RayTracer(moved_light, workers=0) as tracer:
        after = cpuvpl.generate(moved_light, tracer, quality, 3)
    first_a, first_b = before.bounce == 0, after.bounce == 0
    shared = np.intersect1d(before.path[first_a], after.path[first_b])
    assert len(shared) > 0.9 * first_a.sum()
    ta = before.towards[first_a][np.searchsorted(before.path[first_a], shared)]
    tb = after.towards[first_b][np.searchsorted(after.path[first_b], shared)]
    assert np.abs(ta - tb).max() < 1e-9


# ------------------------------------------------------------------------------------------------
# The GPU passes
# ------------------------------------------------------------------------------------------------

SIZE = (48, 36)


@pytest.fixture(scope="module")
def cornell():
    from mirror_measure import export_sample
    return export_sample("cornell_metals", *SIZE)


def render_view(scene, quality, vpls=None, passes=None):
    """One camera view at one sample a pixel, the frame's steps done (VPLs generated unless
    given); its buffers read back, the renderer's VPL stats and the points' unoccluded totals."""
    from gi_addon.core.planner import plan_captures
    from gi_addon.gpu.passes import vpl as vplpass
    from gi_addon.gpu.resources import read_texture
    from gi_addon.gpu.renderer import SHADING_PASSES, FrameRenderer

    def run():
        renderer = FrameRenderer(scene, quality)
        targets = plan_captures(scene, quality)
        plan = plan_frame(scene, quality, targets)
        try:
            pipeline.prepare_frame(renderer, scene, quality, plan, targets)
            if vpls is not None:
                renderer.set_vpls(vpls, RayTracer(scene), renderer.vpls.clamp_distance
                                  if renderer.vpls else vplmath.clamp_distance(quality.vpl_clamp, renderer.resources.radius))
            buffers = renderer.render_view(camera_view(scene, 1), passes or SHADING_PASSES)
            out = buffers.numpy()
            totals = None
            if renderer.vpls is not None:
                t = vplpass.unoccluded(renderer, renderer.vpls, buffers.gbuffer)
                totals = [read_texture(x, buffers.width, buffers.height) for x in t]
            return out, renderer.vpl_stats["camera"], totals, renderer.vpls.vpls if renderer.vpls else None, \
                frozenset(renderer.captures), renderer.vpls.clamp_distance if renderer.vpls else 0.0
        finally:
            renderer.close()
    return run_in_gpu_context(run)


def on_camera_points(scene, quality, body):
    """body(renderer, its VPLs on the GPU, the camera's points at one sample a pixel) in a GPU
    context, after the frame's steps; its result."""
    from gi_addon.core.planner import plan_captures
    from gi_addon.gpu.renderer import FrameRenderer

    def run():
        renderer = FrameRenderer(scene, quality)
        try:
            plan = plan_frame(scene, quality, plan_captures(scene, quality))
            pipeline.prepare_frame(renderer, scene, quality, plan, [])
            return body(renderer, renderer.vpls, renderer.rasterize([camera_view(scene, 1)]))
        finally:
            renderer.close()
    return run_in_gpu_context(run)


def samples_of(s):
    x = s["g_position"][..., :3].reshape(-1, 3).astype(np.float64)
    n = s["g_normal"][..., :3].reshape(-1, 3).astype(np.float64)
    v = oct_decode(s["g_uv"][..., 2:4].reshape(-1, 2).astype(np.float64))
    material = np.rint(s["g_normal"][..., 3]).reshape(-1).astype(int) - 1
    obj = np.rint(s["g_geometric"][..., 3]).reshape(-1).astype(int) - 1
    uv = s["g_uv"][..., :2].reshape(-1, 2)
    return x, n, v, material, obj, uv


def test_gpu_potentials_match_their_numpy_twin(cornell):
    """vpl_total.glsl's sums of diffuse light, glossy radiance and potential per sample against
    core/vpl.py sample_pairs on the same G-buffer samples and VPLs (glossy VPLs on the copper
    included; no captures, so the rough copper's own lobe takes the VPLs' light too): 99 % of
    samples within 0.5 %."""
    q = preset("preview").with_(supersampling=1, reflection_bounces=0, vpl_count=96, vpl_interleave=1)
    s, stats, totals, vpls, captured, d_clamp = render_view(cornell, q)
    assert vpls.count >= 96 and (vpls.glossy[:, 3] > 0).any()
    x, n, v, material, obj, uv = samples_of(s)
    covered = material >= 0
    d, g, p, albedo = vplmath.sample_pairs(vpls, cornell, x[covered], n[covered], v[covered], material[covered],
                                           uv[covered], d_clamp, q.mirror_roughness, captured, obj[covered])
    gpu_d = totals[0][..., :3].reshape(-1, 3)[covered]
    gpu_p = totals[0][..., 3].reshape(-1)[covered]
    gpu_g = totals[1][..., :3].reshape(-1, 3)[covered]
    for gpu, twin in ((gpu_d, d.sum(axis=1)), (gpu_g, g.sum(axis=1))):
        rel = np.abs(gpu - twin).max(-1) / np.maximum(twin.max(-1), 1e-3 * twin.max() + 1e-30)
        assert np.quantile(rel, 0.99) < 0.005, np.quantile(rel, 0.99)
    rel = np.abs(gpu_p - p.sum(axis=1)) / np.maximum(p.sum(axis=1), 1e-3 * p.sum(axis=1).max())
    assert np.quantile(rel, 0.99) < 0.005
    assert g.sum() > 0 and d.sum() > 0


def test_interleaved_points_see_their_subset_and_the_filter_matches_its_twin(cornell):
    """With 2 × 2 interleaving, the view's first point at (1, 0) of the image's grid:
    vpl_total.glsl's sums at each point are core/vpl.py sample_pairs's over its subset's rows of
    the table (99 % of points within 0.5 %), and vpl_deinterleave.glsl is core/vpl.py
    deinterleave on random light within 1e-5."""
    from gi_addon.gpu.passes import vpl as vplpass
    from gi_addon.gpu.resources import read_texture, texture
    q = preset("preview").with_(supersampling=1, reflection_bounces=0, vpl_count=96, vpl_interleave=2)
    rng = np.random.default_rng(3)

    def run(renderer, vp, points):
        w, h = points.width, points.height
        totals = vplpass.unoccluded(renderer, vp, points, blocks=(1, 0))
        light = [rng.uniform(0, 1, (h, w, 4)).astype(np.float32) for _ in range(2)]
        out = vplpass.deinterleave(renderer, points, [texture(a) for a in light], 3)
        return ({n: points.read(n) for n in points.textures}, read_texture(totals[0], w, h),
                light, [read_texture(t, w, h) for t in out], vp.vpls, vp.count, vp.interleave,
                vp.first_rows(w, h, (1, 0)), vp.clamp_distance)

    g, total, light, out, table, size, k, first_row, d_clamp = on_camera_points(cornell, q, run)
    assert k == 2 and table.count == 4 * size
    h, w = total.shape[:2]
    x, n, v, material, obj, uv = samples_of(g)
    covered = material >= 0
    d, _, p, _ = vplmath.sample_pairs(table, cornell, x[covered], n[covered], v[covered], material[covered],
                                      uv[covered], d_clamp, q.mirror_roughness, frozenset(), obj[covered])
    yy, xx = np.divmod(np.arange(h * w), w)
    assert np.array_equal(first_row, vpl_filters.point_subset(xx + 1, yy, 2) * size)
    mine = (np.arange(table.count)[None, :] >= first_row[covered, None]) & \
           (np.arange(table.count)[None, :] < first_row[covered, None] + size)
    assert len(np.unique(first_row[covered])) == 4
    want_d = (d * mine[..., None]).sum(axis=1)
    want_p = (p * mine).sum(axis=1)
    got_d, got_p = total[..., :3].reshape(-1, 3)[covered], total[..., 3].reshape(-1)[covered]
    rel = np.abs(got_d - want_d).max(-1) / np.maximum(want_d.max(-1), 1e-3 * want_d.max() + 1e-30)
    assert np.quantile(rel, 0.99) < 0.005, np.quantile(rel, 0.99)
    rel = np.abs(got_p - want_p) / np.maximum(want_p, 1e-3 * want_p.max())
    assert np.quantile(rel, 0.99) < 0.005
    twin = vpl_filters.deinterleave([a[..., :3] for a in light], g["g_position"], g["g_normal"], 3)
    for ours, want in zip(out, twin):
        assert np.allclose(ours[..., :3], want, rtol=1e-5, atol=1e-6)


@pytest.mark.slow
def test_interleaving_buys_four_times_the_vpls_for_fewer_shadow_rays():
    """The diffuse room at full GI (128 × 96) against Cycles at 4096 samples
    (tests/references/gi_diffuse_room.exr), seeds 0 and 1: 1024 VPLs interleaved 4 × 4 (each
    point sees 1/16) trace fewer shadow rays than 256 VPLs seen by every point, and have less
    than 0.6 of their relMSE in Diffuse Indirect. Measured (2026-12-14) over seeds 0-3: 110 216-
    114 097 rays against 356 318-377 665, relMSE 0.0049-0.0084 against 0.0142-0.0168 (0.31-0.59
    of it)."""
    from helpers import ROOT
    from mirror_measure import export_sample
    from exr_io import read_multilayer_exr
    ref = read_multilayer_exr(f"{ROOT}/tests/references/gi_diffuse_room.exr")
    scene = export_sample("diffuse_room", 128, 96)
    settings = RenderSettings(128, 96)
    error, rays = {"plain": 0.0, "interleaved": 0.0}, {"plain": 0, "interleaved": 0}
    for seed in (0, 1):
        for key, knobs in (("plain", dict(vpl_count=256, vpl_interleave=1)),
                           ("interleaved", dict(vpl_count=1024, vpl_interleave=4))):
            frame = run_in_gpu_context(pipeline.render_frame, scene,
                                       preset("preview").with_(vpl_seed=seed, **knobs), settings)
            passes = {k: np.flipud(v)[..., :3] for k, v in frame.passes.items()}
            mask = (ref["Diffuse Color"][..., :3].max(-1) > 0.02) & (passes["Diffuse Color"].max(-1) > 0.02)
            assert mask.sum() > 5000
            error[key] += rel_mse(passes["Diffuse Indirect"], ref["Diffuse Indirect"][..., :3], mask)
            rays[key] += frame.plan["indirect"]["camera"]["shadow_rays"]
    assert rays["interleaved"] < rays["plain"], rays
    assert error["interleaved"] < 0.6 * error["plain"], error


@pytest.mark.parametrize("origin", [(0, 0), (4, 1)])
def test_the_upsampling_to_every_sample_matches_its_twin(cornell, origin):
    """vpl_resolve.glsl against core/vpl.py upsample: random light at the points of a 3 × 3
    grid (vpl_points.glsl) over the Cornell room's samples at 3 × 3 supersampling, the view's
    first sample at `origin` of the image: 99.9 % of samples within 1e-4 (the rest: bilinear
    weights within float rounding of the 1e-6 fallback)."""
    from gi_addon.gpu.passes import vpl as vplpass
    from gi_addon.gpu.resources import adding_into, cleared_targets, read_texture, texture
    q = preset("preview").with_(reflection_bounces=0, vpl_count=16)
    rng = np.random.default_rng(4)

    def run(renderer, vp, _):
        samples = renderer.rasterize([camera_view(cornell, 3)])
        points = vplpass.points_of(renderer, samples, 3, origin)
        blocks = vplpass.first_block(origin, 3)
        light = [rng.uniform(0, 1, (points.height, points.width, 4)).astype(np.float32) for _ in range(2)]
        out, fb = cleared_targets(samples.width, samples.height, 2)
        with adding_into(fb, samples.width, samples.height):
            vplpass.resolve(renderer, samples, points, [texture(a) for a in light], 3, origin, blocks)
        return ({n: samples.read(n) for n in ("g_position", "g_normal")},
                {n: points.read(n) for n in ("g_position", "g_normal")}, light,
                [read_texture(t, samples.width, samples.height) for t in out], blocks)

    g, pts, light, out, blocks = on_camera_points(cornell, q, run)
    twin = vpl_filters.upsample([a[..., :3] for a in light], pts["g_position"], pts["g_normal"],
                            g["g_position"], g["g_normal"], 3, origin, blocks)
    covered = g["g_normal"][..., 3] > 0.5
    assert covered.sum() > 10_000
    for ours, want in zip(out, twin):
        close = np.all(np.abs(ours[..., :3] - want) <= 1e-4 * np.maximum(np.abs(want), 1.0), axis=-1)
        assert np.mean(close[covered]) > 0.999, np.mean(close[covered])
        assert np.all(ours[~covered] == 0)


def test_the_shadow_mapped_light_matches_its_twin(cornell):
    """vpl_shadowed.glsl against core/vpl.py shadow_mapped with random cube shadow maps (8² a
    face, distances spread over the room so that some texels shadow and some do not) for the
    Cornell room's first 12 VPLs, interleaved 2 × 2: 99 % of points within 1e-3; the maps shadow
    some of the light and not all."""
    from gi_addon.gpu.passes import vpl as vplpass
    from gi_addon.gpu.resources import adding_into, cleared_targets, read_texture
    q = preset("preview").with_(supersampling=1, reflection_bounces=0, vpl_count=64, vpl_interleave=2)
    size, count = 8, 12
    maps = np.random.default_rng(6).uniform(0.0, 1.2 * np.linalg.norm(np.subtract(*cornell.bounds())),
                                              (6 * count, size, size)).astype(np.float32)

    def run(renderer, vp, points):
        import gpu
        w, h = points.width, points.height
        textures, shading = vplpass.inputs(renderer, vp, points)
        tex = gpu.types.GPUTexture((size, size), layers=6 * count, format='R32F',
                                   data=gpu.types.Buffer('FLOAT', maps.size, maps.ravel()))
        out, fb = cleared_targets(w, h, 2)
        with adding_into(fb, w, h):
            renderer.programs.draw(vplpass.VPL_SHADOWED, {**textures, "shadow_maps": tex},
                                   {**shading, "first": 0, "count": count, "resolution": size})
        return ({n: points.read(n) for n in points.textures}, [read_texture(t, w, h) for t in out],
                vp.vpls, vp.count, vp.first_rows(w, h), vp.clamp_distance)

    g, out, table, rows, first_row, d_clamp = on_camera_points(cornell, q, run)
    x, n, v, material, obj, uv = samples_of(g)
    covered = material >= 0
    d, gl, p, _ = vplmath.sample_pairs(table, cornell, x[covered], n[covered], v[covered], material[covered],
                                       uv[covered], d_clamp, q.mirror_roughness, frozenset(), obj[covered])
    index = np.arange(table.count)[None, :]
    seen = (index >= first_row[covered, None]) & (index < first_row[covered, None] + rows)
    ng = g["g_geometric"][..., :3].reshape(-1, 3).astype(np.float64)[covered]
    twin = vplmath.shadow_mapped(table, 0, d, gl, p, x[covered], ng, maps.astype(np.float64), size, seen)
    unshadowed = (d * (seen & (p > 0))[..., None])[:, :count].sum(axis=1)
    for ours, want in zip(out, twin):
        got = ours[..., :3].reshape(-1, 3)[covered]
        rel = np.abs(got - want).max(-1) / np.maximum(np.abs(want).max(-1), 1e-3 * np.abs(want).max() + 1e-30)
        assert np.quantile(rel, 0.99) < 1e-3, np.quantile(rel, 0.99)
    assert 0.2 < twin[0].sum() / unshadowed.sum() < 0.95, twin[0].sum() / unshadowed.sum()


@pytest.mark.slow
@pytest.mark.parametrize("interleave", [1, 2])
def test_threshold_zero_equals_brute_force_exactly(cornell, interleave):
    q = preset("preview").with_(supersampling=1, reflection_bounces=1, vpl_count=64 * interleave ** 2,
                                vpl_interleave=interleave)
    brute, b_stats, *_ = render_view(cornell, q.with_(vpl_visibility="brute_force"))
    zero, z_stats, *_ = render_view(cornell, q.with_(vpl_threshold=0.0))
    assert b_stats.shadow_rays == b_stats.pairs > 50_000
    assert z_stats.shadow_rays == b_stats.pairs
    for name in ("diffuse_indirect", "glossy_indirect"):
        assert np.array_equal(zero[name], brute[name]), name
    assert brute["diffuse_indirect"][..., :3].mean() > 0.01


def traced_visibility(scene, x, vpls, potential) -> np.ndarray:
    """(M, N) V of every pair of positive potential between points x (M, 3) and VPLs, from the
    ray tracer (False elsewhere)."""
    i, j = np.nonzero(potential > 0)
    visible = np.zeros(potential.shape, bool)
    with RayTracer(scene, workers=0) as tracer:
        visible[i, j] = ~tracer.occluded_between(x[i], vpls.position[j])
    return visible


def test_brute_force_on_the_gpu_equals_the_twins_sum_of_every_traced_pair(cornell):
    """Brute force's Diffuse Indirect (48 VPLs seen by every point, two batches of 24) against
    Σ light × V of core/vpl.py over every pair of positive potential, V from the ray tracer:
    within float rounding at every point with a diffuse colour. A batch's bits are a word below
    2^24; with bits 23 and 0 set it is odd and at least 2^23, where floats lie a whole number
    apart: the gather once read it as uint(word + 0.5), which rounds to the even word above, and
    left some of those pairs untraced (estimated instead)."""
    q = preset("preview").with_(supersampling=1, reflection_bounces=0, vpl_count=48, vpl_interleave=1,
                                vpl_compensation=0, vpl_visibility="brute_force")
    out, stats, _, vpls, captured, d_clamp = render_view(cornell, q)
    x, n, v, material, obj, uv = samples_of(out)
    covered = material >= 0
    pairs, _, p, albedo = vplmath.sample_pairs(vpls, cornell, x[covered], n[covered], v[covered],
                                               material[covered], uv[covered], d_clamp, q.mirror_roughness,
                                               captured, obj[covered])
    assert stats.shadow_rays == stats.pairs == (p > 0).sum()
    visible = traced_visibility(cornell, x[covered], vpls, p)
    twin = np.where(visible[..., None], pairs, 0.0).sum(axis=1)
    ours = out["diffuse_indirect"][..., :3].reshape(-1, 3)[covered]
    diffuse = albedo.max(axis=1) > 0.02
    odd_high = np.zeros(len(p), bool)
    for first in range(0, p.shape[1] - 23, 24):
        odd_high |= (p[:, first] > 0) & (p[:, first + 23] > 0)
    assert (odd_high & diffuse).sum() > 100 and 0.5 < visible[p > 0].mean() < 1.0
    assert np.allclose(ours[diffuse], twin[diffuse], rtol=2e-4, atol=1e-6)


def test_the_triage_on_the_gpu_equals_its_twin_sum_with_the_sampled_rest(cornell):
    """The whole GPU triage (vpl_mask.glsl, the ray tracer, vpl_gather.glsl's six sums and
    vpl_combine.glsl at Rest Radius 0, so that each point keeps its own samples) against
    core/vpl.py triaged_sum over the same pairs: the significant pairs × V, the rest × the
    samples' Hájek ratio per channel (weights 1/π). Diffuse Indirect and Glossy Indirect within
    float rounding at all but the points whose bits differ (a potential within float rounding of
    the threshold or of π); 48 VPLs seen by every point, a quarter of the rest sampled."""
    q = preset("preview").with_(supersampling=1, reflection_bounces=0, vpl_count=48, vpl_interleave=1,
                                vpl_compensation=0, vpl_rest_rate=0.25, vpl_rest_radius=0)
    out, stats, _, vpls, captured, d_clamp = render_view(cornell, q)
    x, n, v, material, obj, uv = samples_of(out)
    covered = material >= 0
    h, w = out["g_normal"].shape[:2]
    diffuse, glossy, p, albedo = vplmath.sample_pairs(vpls, cornell, x[covered], n[covered], v[covered],
                                                      material[covered], uv[covered], d_clamp,
                                                      q.mirror_roughness, captured, obj[covered])
    index = (np.arange(h * w) // w * 65536 + np.arange(h * w) % w)[covered]
    significant, sampled = vpl_triage.triage(p, q.vpl_threshold, q.vpl_rest_rate, index)
    assert stats.shadow_rays == (significant | sampled).sum() and sampled.sum() > 2000
    visible = traced_visibility(cornell, x[covered], vpls, p)
    radiance = vplmath.radiances(diffuse, glossy, albedo)
    close = np.ones(len(p), bool)
    for name, pairs in (("diffuse_indirect", diffuse), ("glossy_indirect", glossy)):
        twin = vpl_triage.triaged_sum(pairs, p, radiance, significant, sampled, visible, q.vpl_rest_rate)
        ours = out[name][..., :3].reshape(-1, 3)[covered]
        close &= np.isclose(ours, twin, rtol=2e-4, atol=1e-6).all(axis=1)
    assert glossy.sum() > 0.0 and close.mean() > 0.995, close.mean()


@pytest.mark.parametrize("knobs, fewer", [
    # Each point sees all 256 VPLs, triage at 0.02 with 1/32 of the rest (the defaults before
    # interleaving).
    (dict(vpl_count=256, vpl_interleave=1, vpl_threshold=0.02, vpl_rest_rate=1 / 32, vpl_rest_radius=2), 10),
    # The default, 2304 interleaved 6 × 6, each point seeing about 90, triage at 0.05 with 1/16
    # of the rest: measured (2026-12-14) 11.6× fewer (9 054 rays against 104 882), relMSE 0.0037
    # against brute.
    ({}, 10),
])
@pytest.mark.slow
def test_the_default_triage_traces_few_rays_and_stays_close_to_brute_force(cornell, knobs, fewer):
    q = preset("preview").with_(supersampling=1, reflection_bounces=1, **knobs)
    brute, b_stats, *_ = render_view(cornell, q.with_(vpl_visibility="brute_force"))
    triage, t_stats, *_ = render_view(cornell, q)
    assert t_stats.pairs == b_stats.pairs
    assert t_stats.shadow_rays * fewer < b_stats.shadow_rays, (t_stats.shadow_rays, b_stats.shadow_rays)
    covered = brute["g_normal"][..., 3] > 0.5
    assert rel_mse(triage["diffuse_indirect"][..., :3], brute["diffuse_indirect"][..., :3], covered) < 0.01


def test_the_triages_words_give_each_pair_once_and_the_visible_words_back():
    """gpu/passes/vpl.py's word handling (no GPU): VPL 24 w + j of a batch is bit j of word w;
    _pairs lists each set bit once, and _visible_words of those pairs, all seen, gives the words
    back (and a pair hidden clears its bit only)."""
    from gi_addon.core.vpl_bits import VPL_BATCH, VPL_BATCH_WORDS, VPL_WORD_BITS, pairs, visible_words
    rng = np.random.default_rng(5)
    count = VPL_BATCH - 5                                     # the last word part full
    bits = rng.random((300, VPL_BATCH)) < 0.3
    bits[:, count:] = False
    bits[:50] = False                                         # points with no pair
    bits[60, :] = bits[60, :] | (np.arange(VPL_BATCH) < count)   # one with every pair
    words = np.zeros((300, VPL_BATCH_WORDS), np.uint32)
    for k in range(VPL_BATCH):
        words[:, k // VPL_WORD_BITS] |= bits[:, k].astype(np.uint32) << np.uint32(k % VPL_WORD_BITS)
    points, vpls = pairs(words, count)
    assert len(points) == bits.sum()
    assert set(zip(points.tolist(), vpls.tolist())) == set(zip(*np.nonzero(bits)))
    np.testing.assert_array_equal(visible_words(points, vpls, np.ones(len(points), bool), 300), words)
    hidden = np.flatnonzero((points == 60) & (vpls == VPL_WORD_BITS + 23))   # bit 23 of word 1
    seen = np.ones(len(points), bool)
    seen[hidden] = False
    back = visible_words(points, vpls, seen, 300)
    assert back[60, 1] == words[60, 1] - 2 ** 23 and (back[60, [0, 2, 3]] == words[60, [0, 2, 3]]).all()
    assert (np.delete(back, 60, 0) == np.delete(words, 60, 0)).all()


def test_a_fully_occluded_vpl_contributes_nothing():
    """A VPL outside the diffuse room's back wall, facing in: every pair is blocked by the wall.
    Unshadowed it lights the room; with its shadow rays (brute force or triage) nothing. (No bias
    compensation: it would give the direct light's bounce in the corners.)"""
    from mirror_measure import export_sample
    scene = export_sample("diffuse_room", 32, 24)
    lo, hi = scene.bounds()
    outside = one_vpl((0.0, hi[1] + 0.5, 1.2), (0, -1, 0), (50.0, 50.0, 50.0))
    q = preset("preview").with_(supersampling=1, reflection_bounces=1, vpl_compensation=0)
    free, *_ = render_view(scene, q.with_(vpl_visibility="unshadowed"), outside)
    assert free["diffuse_indirect"][..., :3].mean() > 0.05
    for visibility in ("brute_force", "triage"):
        blocked, stats, *_ = render_view(scene, q.with_(vpl_visibility=visibility), outside)
        assert stats.shadow_rays > 300
        assert np.all(blocked["diffuse_indirect"][..., :3] == 0.0), visibility


def test_a_vpl_on_the_shaded_surface_stays_bounded_by_the_clamp():
    """A VPL 1e-9 m above the diffuse room's floor, facing up: the floor beneath it gets at most
    I / (π d_c²), finite everywhere, on the GPU as in numpy."""
    from mirror_measure import export_sample
    scene = export_sample("diffuse_room", 32, 24)
    lo, hi = scene.bounds()
    I = np.array([5.0, 5.0, 5.0])
    q = preset("preview").with_(supersampling=1, reflection_bounces=1, vpl_visibility="unshadowed")
    # A floor point the camera sees, the one nearest the image's bottom centre.
    probe, *_ = render_view(scene, q.with_(indirect_light=False))
    on_floor = np.abs(probe["g_position"][..., 2] - lo[2]) < 1e-4
    rows, cols = np.nonzero(on_floor)
    k = np.argmin(rows * 100 + np.abs(cols - 16))
    centre = probe["g_position"][rows[k], cols[k], :3].astype(np.float64)
    vpl = one_vpl(centre + np.array([0, 0, 1e-9]), (0, 0, 1), I)
    s, *_ = render_view(scene, q, vpl)
    d_clamp = vplmath.clamp_distance(q.vpl_clamp, 0.5 * np.linalg.norm(hi - lo))
    bound = I[0] / (np.pi * d_clamp ** 2)
    light = s["diffuse_indirect"][..., :3]
    assert np.all(np.isfinite(light)) and light.max() <= bound * (1 + 1e-5)
    assert np.allclose(vplmath.diffuse_light(vpl, centre[None], [[0, 0, 1.0]], d_clamp), 0.0)   # beside it, cos = 0
    above = vplmath.diffuse_light(vpl, (centre + [0, 0, 1e-12])[None], [[0, 0, -1.0]], d_clamp)
    assert np.all(np.isfinite(above)) and above.max() <= bound * (1 + 1e-12)


def test_a_scene_without_a_diffuse_surface_skips_the_pass_and_says_so(cornell):
    import copy
    scene = copy.deepcopy(cornell)
    for m in scene.materials:
        m.diffuse_color = np.zeros(3)
    q = preset("preview").with_(supersampling=1, reflection_bounces=1)
    plan = plan_frame(scene, q)
    assert plan["indirect"]["enabled"] is False and "no surface has a diffuse colour" in plan["indirect"]["reason"]
    s, stats, totals, vpls, *_ = render_view(scene, q)
    assert vpls is None and stats.views == 0 and np.all(s["diffuse_indirect"] == 0)


def test_a_light_of_zero_power_makes_no_vpls_and_the_frame_says_why(cornell):
    import copy
    scene = copy.deepcopy(cornell)
    for light in scene.lights:
        light.color = np.zeros(3)
    plan = plan_frame(scene, preset("preview"))
    assert plan["indirect"] == {"enabled": False, "reason": "nothing emits light"}
    half = copy.deepcopy(cornell)
    half.lights.append(Light("Dark", "POINT", np.zeros(3), np.eye(4)))
    plan = plan_frame(half, preset("preview"))
    assert plan["indirect"]["sources"] == [cornell.lights[0].name]


@pytest.mark.subprocess
@pytest.mark.memory
def test_a_hundred_thousand_vpls_keep_memory_bounded_and_can_be_cancelled():
    """10⁵ VPLs on a 16×12 view of the diffuse room: the frame finishes, and its peak memory
    is less than 150 MiB (1.5 KiB a VPL) above the same frame's with 256 VPLs (79 MiB measured,
    30 MiB of it the VPL tables the plan estimates). Each is measured in a fresh process
    (tests/memory_probe.py, as the other memory tests are: the peak is the render's own, and no
    sampling thread runs beside this process's GPU work). A cancel during the VPL pass ends the
    frame within a second or two, with the light paths and the tile reported before."""
    import json
    from helpers import ROOT, SAMPLE_SCENES, run_python, without_egl_noise
    from mirror_measure import export_sample

    def probe(count):
        proc, _ = run_python([f"{ROOT}/tests/memory_probe.py", f"{SAMPLE_SCENES}/diffuse_room.blend", "custom",
                              "16", "12", "supersampling=1", f"vpl_count={count}", "vpl_bounces=1"])
        lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
        assert lines, without_egl_noise(proc.stderr)[-2000:]
        r = json.loads(lines[-1][len("RESULT "):])
        assert r["status"] == "FINISHED", r
        assert r["indirect"]["made"] >= count and r["indirect"]["camera"]["shadow_rays"] > 0, r["indirect"]
        return r["peak"] - r["before"]

    few, many = probe(256), probe(100_000)
    assert many - few < 150 * 2**20, (few / 2**20, many / 2**20)

    scene = export_sample("diffuse_room", 16, 12)
    q = preset("preview").with_(supersampling=1, vpl_count=100_000, vpl_bounces=1)
    settings = RenderSettings(16, 12)
    stages = []

    # Cancel once the VPL pass has asked a few times (it asks after every batch).
    calls = {"n": 0, "at": None}

    def test_break():
        calls["n"] += 1
        if calls["n"] == 40:
            calls["at"] = time.perf_counter()
        return calls["n"] >= 40

    result = run_in_gpu_context(pipeline.render_frame, scene, q, settings, test_break,
                                progress=lambda f, stage: stages.append(stage))
    assert result is None and time.perf_counter() - calls["at"] < 2.0
    assert "Light paths" in stages and any(s.startswith("Shading tile") for s in stages), stages


def _scaled(scale):
    """The diffuse room with every object scaled about the origin (lamp power × scale², the
    camera's clipping × scale), exported at 32×24."""
    import bpy
    from engine_render import open_scaled
    from gi_addon.export.depsgraph import export_scene
    scene = open_scaled("diffuse_room", scale)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 24, 100
    bpy.context.view_layer.update()
    return export_scene(bpy.context.evaluated_depsgraph_get())


def test_the_scene_at_a_hundredth_and_a_hundred_times_its_size_renders_the_same():
    """The diffuse room at 0.01× and 100× (the lamp's power × scale²): its Diffuse Indirect
    within relMSE 1e-4 of 1×."""
    q = preset("preview").with_(supersampling=1, reflection_bounces=1, vpl_count=128)
    base, *_ = render_view(_scaled(1.0), q)
    covered = base["g_normal"][..., 3] > 0.5
    assert base["diffuse_indirect"][..., :3][covered].mean() > 0.02
    for scale in (0.01, 100.0):
        other, *_ = render_view(_scaled(scale), q)
        assert rel_mse(other["diffuse_indirect"][..., :3], base["diffuse_indirect"][..., :3], covered) < 1e-4, scale


def test_shadow_mapped_vpls_agree_with_brute_force():
    """The comparison method: a 32² cube shadow map a VPL instead of shadow rays. On the diffuse
    room it is within relMSE 0.02 of brute force and several times closer to it than the
    unshadowed sum. (On the Cornell room the 32² maps shadow the floor beside the metals too
    much: relMSE 0.064, the unshadowed sum 0.087: bench/vpl.py measures it against Cycles.)"""
    from mirror_measure import export_sample
    scene = export_sample("diffuse_room", *SIZE)
    q = preset("preview").with_(supersampling=1, reflection_bounces=1, vpl_count=64)
    brute, b_stats, *_ = render_view(scene, q.with_(vpl_visibility="brute_force"))
    mapped, stats, *_ = render_view(scene, q.with_(vpl_visibility="shadow_maps"))
    free, *_ = render_view(scene, q.with_(vpl_visibility="unshadowed"))
    covered = brute["g_normal"][..., 3] > 0.5
    assert stats.shadow_rays == 0
    # The plan's potential and the clamp's share are the unoccluded totals' whatever the shadows.
    assert stats.potential == pytest.approx(b_stats.potential, rel=1e-6) and stats.potential > 0
    assert stats.clamped_away == pytest.approx(b_stats.clamped_away, rel=1e-6)
    err = rel_mse(mapped["diffuse_indirect"][..., :3], brute["diffuse_indirect"][..., :3], covered)
    assert err < 0.02
    assert 3 * err < rel_mse(free["diffuse_indirect"][..., :3], brute["diffuse_indirect"][..., :3], covered)


def test_light_paths_take_as_many_bounces_as_the_scenes_light_paths_allow():
    """Light Bounces 0 (the default): min(Max Bounces, Diffuse Bounces) of the scene's Light Paths
    (Cycles' settings, kept in the .blend whatever engine renders it); none: no VPL pass."""
    import bpy
    from engine_render import open_sample
    from gi_addon.export.depsgraph import export_scene
    scene = open_sample("cornell_metals")
    assert plan_frame(export_scene(bpy.context.evaluated_depsgraph_get()), preset("preview"))[
        "indirect"]["bounces"] == 8                      # the sample scenes': 8 and 8
    scene.cycles.diffuse_bounces = 2
    assert plan_frame(export_scene(bpy.context.evaluated_depsgraph_get()), preset("preview"))[
        "indirect"]["bounces"] == 2
    assert plan_frame(export_scene(bpy.context.evaluated_depsgraph_get()),
                      preset("preview").with_(vpl_bounces=5))["indirect"]["bounces"] == 5
    scene.cycles.max_bounces = 0
    plan = plan_frame(export_scene(bpy.context.evaluated_depsgraph_get()), preset("preview"))
    assert plan["indirect"]["enabled"] is False and "Light Paths" in plan["indirect"]["reason"]


def test_the_triage_and_the_rest_estimate_on_the_gpu_match_their_numpy_twins(cornell):
    """vpl_mask.glsl's bits for every VPL (about 120: two batches, the second's last word part
    full) against core/vpl.py triage (the point index y · 65536 + x, the rest's rate 1/4), and
    vpl_combine.glsl against core/vpl.py combine on random sums over the Cornell room's points
    (a rest a little below 0 in places, as rounding leaves it where every pair is significant):
    the bits agree on all but pairs within float rounding of the threshold (99.9 %), the light
    within 1e-5."""
    from gi_addon.core.vpl_bits import VPL_BATCH, VPL_WORD_BITS
    from gi_addon.gpu.passes import vpl as vplpass
    from gi_addon.gpu.passes.vpl_triage import VPL_MASK
    from gi_addon.gpu.resources import cleared_targets, read_texture, texture
    q = preset("preview").with_(supersampling=1, reflection_bounces=0, vpl_count=120, vpl_interleave=1)
    rng = np.random.default_rng(2)

    def run(renderer, vp, points):
        import gpu
        w, h = points.width, points.height
        textures, shading = vplpass.inputs(renderer, vp, points)
        total = vplpass.unoccluded(renderer, vp, points)[0]
        masks = []
        assert vp.count > VPL_BATCH and vp.count % VPL_WORD_BITS
        for first in range(0, vp.count, VPL_BATCH):
            tex, fb = cleared_targets(w, h, 2)
            count = min(VPL_BATCH, vp.count - first)
            with fb.bind():
                gpu.state.viewport_set(0, 0, w, h)
                renderer.programs.draw(VPL_MASK, {**textures, "vpl_total": total},
                                       {**shading, "first": first, "count": count,
                                        "threshold": q.vpl_threshold, "rest_scale": 0.25 * vp.count,
                                        "origin": (0, 0, 0, 0), "brute_force": 0})
            masks.append([read_texture(t, w, h).reshape(-1, 4) for t in tex])
        sums = [rng.uniform(0, 1, (h, w, 4)).astype(np.float32) for _ in range(6)]
        sums[1][..., 3] *= rng.random((h, w)) > 0.3     # some points with no significant pair,
        sums[0][..., 3] = np.minimum(sums[0][..., 3], sums[1][..., 3])
        sums[4][..., :3] = np.minimum(sums[4][..., :3], sums[5][..., :3])
        sums[4][:, :w // 3, 1] = sums[5][:, :w // 3, 1] = 0.0   # a channel with no sampled rest
        sums[2][:h // 4] *= -1e-6                                # rounding's rest, below 0
        light = vplpass.combine(renderer, points, [texture(a) for a in sums], 0)
        return ({n: points.read(n) for n in points.textures},
                masks, read_texture(total, w, h), sums, [read_texture(t, w, h) for t in light], vp.vpls,
                vp.clamp_distance)

    g, masks, total, sums, light, vpls, d_clamp = on_camera_points(cornell, q, run)
    h, w = total.shape[:2]
    x, n, v, material, obj, uv = samples_of(g)
    covered = material >= 0
    _, _, p, _ = vplmath.sample_pairs(vpls, cornell, x[covered], n[covered], v[covered], material[covered],
                                      uv[covered], d_clamp, q.mirror_roughness, frozenset(), obj[covered])
    index = (np.arange(h * w) // w * 65536 + np.arange(h * w) % w)[covered]
    significant, sampled = vpl_triage.triage(p, q.vpl_threshold, 0.25, index)
    # VPL 96 b + 24 c + j: bit j of channel c of batch b's targets (significant, sampled).
    bits = lambda word: ((np.rint(word).astype(np.uint32)[:, None] >> np.arange(24, dtype=np.uint32)) & 1).astype(bool)
    gpu_sig, gpu_rest = (np.concatenate([bits(m[t][:, c]) for m in masks for c in range(4)],
                                        axis=1)[covered][:, :len(vpls.position)] for t in (0, 1))
    assert significant.sum() > 1000 and sampled.sum() > 1000
    assert np.mean(gpu_sig == significant) > 0.999 and np.mean(gpu_rest == sampled) > 0.999
    twin = vpl_filters.combine(sums, g["g_position"], g["g_normal"], "estimated", q.vpl_rest_radius)
    for ours, want in zip(light, twin):
        assert np.allclose(ours[..., :3], want, rtol=1e-5, atol=1e-6)


# Bias compensation
# ------------------------------------------------------------------------------------------------

def corner_grid(spacing, half_rows, columns, floor_width):
    """A grid of points over a floor (z = 0, normal +z) meeting a wall (x = 0, normal +x) along the
    y axis, as an unfolded view of the corner: column i is the floor at x = floor_width − u, then
    the wall at z = u − floor_width (u = (i + ½) spacing), row j at y = (j − half_rows) spacing.
    (position with a view depth of 10 in w, normal with coverage in w, which points are floor)."""
    rows = 2 * half_rows + 1
    jj, ii = np.mgrid[0:rows, 0:columns]
    u = (ii + 0.5) * spacing
    floor = u < floor_width
    position = np.zeros((rows, columns, 4))
    normal = np.zeros((rows, columns, 4))
    position[..., 0] = np.where(floor, floor_width - u, 0.0)
    position[..., 1] = (jj - half_rows) * spacing
    position[..., 2] = np.where(floor, 0.0, u - floor_width)
    position[..., 3] = 10.0
    normal[..., 2], normal[..., 0], normal[..., 3] = floor, ~floor, 1.0
    return position, normal, floor


def corner_reference(a, d_clamp, n=2000):
    """What the clamp removes (E/π) at a floor point a from a wall of radiance 1: the integral
    over the wall of cos_x cos_y (1/d² − 1/d_c²)⁺ / π, in polar coordinates about the point's foot
    on the wall (cos_x = z/d, cos_y = a/d)."""
    rho = (np.arange(n) + 0.5) / n * np.sqrt(max(d_clamp ** 2 - a * a, 0.0))
    phi = (np.arange(n) + 0.5) / n * np.pi
    r, p = np.meshgrid(rho, phi)
    d2 = a * a + r * r
    f = a * r * np.sin(p) / d2 * np.maximum(1.0 / d2 - 1.0 / d_clamp ** 2, 0.0) * r
    return f.sum() * (rho[1] - rho[0]) * (phi[1] - phi[0]) / np.pi


def test_bias_compensation_gives_back_what_the_clamp_takes_in_a_corner():
    """core/vpl.py compensate on a corner (a wall of radiance 1 beside a floor that sends none,
    d_c 10 points wide): each floor point takes the integral of what the clamp removed, within
    15 % of the largest; summed across the floor within 5 %; nothing beyond d_c; nothing without
    a clamp. Measured (2026-12-14): the sum 0.4 % above, points within 11 %."""
    d_clamp, spacing = 0.1, 0.01
    position, normal, floor = corner_grid(spacing, 30, 60, 0.3)
    light = np.zeros(position.shape[:2] + (3,))
    direct = np.where(floor[..., None], 0.0, 1.0) * np.ones(3)
    out = vpl_compensation.compensate(light, direct, np.ones_like(light), position, normal, d_clamp)
    row = out[30, :, 0]
    a = position[30, :, 0]
    near = floor[30] & (a < d_clamp)
    want = np.array([corner_reference(x, d_clamp) for x in a[near]])
    got = row[near]
    assert np.abs(got - want).max() < 0.15 * want.max(), np.abs(got - want).max() / want.max()
    assert abs(got.sum() / want.sum() - 1.0) < 0.05, got.sum() / want.sum()
    assert np.all(row[floor[30] & (a > d_clamp + spacing)] == 0.0)
    assert np.all(out[~floor] == 0.0)           # the wall gets nothing from a floor that sends none
    assert np.all(vpl_compensation.compensate(light, direct, np.ones_like(light), position, normal, 0.0) == 0.0)


def test_bias_compensation_taps_cover_the_disc_its_reach_spans():
    """The taps' grid areas add up to the disc of the reach less the point's own (within the
    core's rounding), every tap within the reach, and the reach is capped."""
    for reach in (2.0, 6.0, 16.0, 24.0):
        taps = vpl_compensation.compensation_taps(reach)
        total = sum(t[2] for t in taps)
        disc = np.pi * max(reach, vpl_compensation.COMPENSATION_CORE) ** 2
        # The core counts its 20 points (π 2.5² − 1 = 18.6 of the disc).
        assert abs(total - (disc - 1.0)) < 1.5, (reach, total, disc)
        assert max(np.hypot(i, j) for i, j, _ in taps) <= max(reach, vpl_compensation.COMPENSATION_CORE) + 0.71
    assert vpl_compensation.compensation_reach(np.array([1e-9, 0.0]), 1.0).tolist() == [vpl_compensation.COMPENSATION_REACH, 0.0]
    with pytest.raises(ValueError, match="vpl_compensation"):
        preset("preview").with_(vpl_compensation=5)


@pytest.mark.parametrize("stride, rounds", [(1, 1), (3, 2)])
def test_the_bias_compensation_on_the_gpu_matches_its_twin(cornell, stride, rounds):
    """vpl_radiance.glsl and vpl_compensate.glsl (one or two rounds) against core/vpl.py
    compensate on the Cornell room's points (their direct light from vpl_points.glsl at stride
    3), with random VPL light and direct light: 99.9 % of the points' light within 1e-5 (a tap's rounding in
    float32 may pick a neighbour of float64's; measured 2026-12-14: all of them, within 6e-8;
    mirroring the rings' taps about the diagonal leaves 99.4 %)."""
    from gi_addon.gpu.passes import vpl as vplpass
    from gi_addon.gpu.resources import read_texture, texture
    q = preset("preview").with_(reflection_bounces=0, vpl_count=16, supersampling=stride)
    rng = np.random.default_rng(5)

    def run(renderer, vp, _):
        samples = renderer.rasterize([camera_view(cornell, stride)])
        colours = renderer.shade(samples, passes=frozenset(("surface",)))
        direct = rng.uniform(0, 2, (samples.height, samples.width, 4)).astype(np.float32)
        points = vplpass.points_of(renderer, samples, stride, (0, 0), texture(direct))
        w, h = points.width, points.height
        light = [rng.uniform(0, 1, (h, w, 4)).astype(np.float32) for _ in range(2)]
        albedo = vplpass.points_of(renderer, samples, stride, (0, 0), colours.textures["diffuse_color"])
        out = vplpass.compensate(renderer, points, [texture(a) for a in light], vp.clamp_distance, rounds)
        return ({n: points.read(n) for n in ("g_position", "g_normal", "vpl_point_direct")},
                albedo.read("vpl_point_direct"), light, [read_texture(t, w, h) for t in out], vp.clamp_distance)

    pts, albedo, light, out, d_clamp = on_camera_points(cornell, q, run)
    covered = pts["g_normal"][..., 3] > 0.5
    assert covered.sum() > 500
    twin = vpl_compensation.compensate(light[0], pts["vpl_point_direct"], albedo, pts["g_position"], pts["g_normal"],
                              d_clamp, rounds)
    given = twin - light[0][..., :3]
    assert given[covered].mean() > 1e-3          # it does give back (measured 0.004 from direct light alone)
    rel = np.abs(out[0][..., :3] - twin).max(-1) / np.maximum(twin.max(-1), 1e-6)
    assert np.mean(rel[covered] < 1e-5) > 0.999, np.mean(rel[covered] < 1e-5)
    assert abs(out[0][..., :3][covered].sum() / twin[covered].sum() - 1.0) < 1e-3
    assert np.array_equal(out[1], light[1])                                      # glossy passes through


def test_bias_compensation_brings_the_diffuse_rooms_corners_closer_to_cycles():
    """The diffuse room at full GI (128 × 96) against Cycles at 4096 samples, seeds 0 and 1: one
    round of bias compensation has less than 0.85 of the uncompensated relMSE in Diffuse Indirect
    and less than 0.6 of its bias in the level (the mean over the image, averaged over the seeds:
    the light the clamp removes; a seed's own level also varies by about ±0.01, which no
    compensation removes). Measured (2026-12-23, the default 2304 VPLs at 6 × 6, each path with
    its own random numbers): relMSE 0.0025 / 0.0025 against 0.0040 / 0.0037 (0.65 of it), level
    −0.0187 / +0.0071 against −0.0309 / −0.0051, a bias of −0.0058 against −0.0180 (0.32 of it);
    over seeds 0–5 −0.0089 against −0.0211."""
    from helpers import ROOT
    from mirror_measure import export_sample
    from exr_io import read_multilayer_exr
    ref = read_multilayer_exr(f"{ROOT}/tests/references/gi_diffuse_room.exr")
    ref_di = ref["Diffuse Indirect"][..., :3]
    scene = export_sample("diffuse_room", 128, 96)
    settings = RenderSettings(128, 96)
    error, level = {0: 0.0, 1: 0.0}, {0: 0.0, 1: 0.0}
    for seed in (0, 1):
        for rounds in (0, 1):
            frame = run_in_gpu_context(pipeline.render_frame, scene,
                                       preset("preview").with_(vpl_seed=seed, vpl_compensation=rounds), settings)
            assert frame.plan["indirect"]["compensation"] == rounds
            passes = {k: np.flipud(v)[..., :3] for k, v in frame.passes.items()}
            mask = (ref["Diffuse Color"][..., :3].max(-1) > 0.02) & (passes["Diffuse Color"].max(-1) > 0.02)
            di = passes["Diffuse Indirect"]
            error[rounds] += rel_mse(di, ref_di, mask)
            level[rounds] += di[mask].sum() / ref_di[mask].sum() - 1.0
    assert error[1] < 0.85 * error[0], error
    assert abs(level[1]) < 0.6 * abs(level[0]), level
