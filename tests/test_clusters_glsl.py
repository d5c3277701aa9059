"""Method III's shaders held to their numpy twins on the GPU (llvmpipe here): the lobe over a cap
and the directional albedo (caps.glsl: core/brdf.py ggx_cap_integral, ggx_albedo), a capture's
clusters (cluster_build.glsl: core/clusters.py clusters_of_regions), its filtered levels
(capture_box.glsl, capture_ggx.glsl: core/capture_levels.py), and the clusters' light on a real
scene (clusters.glsl, cluster_resolve.glsl: core/clusters.py glossy_light), uniform and
adaptive, normalized or not, through the batches the pass draws in and the CPU fallback for
large regions. Every GPU evaluation of the module runs in one GPU-context render per fixture."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon import pipeline
from gi_addon.frame import camera_view
from gi_addon.plan import plan_frame
from gi_addon.core import brdf, capture_levels as levelmath, clusters as cl
from gi_addon.core.cubemap import oct_decode, oct_encode
from gi_addon.core.planner import plan_captures
from gi_addon.core.quality import preset
from gi_addon.core.reflections import SKY_DISTANCE, CubeCapture
from gpu_context import run_in_gpu_context
from glsl_evaluate import evaluate_glsl_in_context
from gi_addon.gpu.shaders import library, load_glsl

RNG = np.random.default_rng(11)
CAP_LIBRARY = ("common.glsl", "fresnel.glsl", "brdf.glsl", "lights.glsl", "caps.glsl")


def unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def f32(a):
    return np.asarray(a, np.float32).astype(np.float64)


def synthetic_capture(size=32):
    """A capture with varied radiance, distances, oblique normals and a patch of sky."""
    d = cl.texel_directions(size)
    atlas = np.zeros((size, 6 * size, 4), np.float32)
    atlas[..., 3] = 3 + np.sin(5 * d[..., 0]) + d[..., 1]
    atlas[..., :3] = RNG.uniform(0, 2, (size, 6 * size, 3)) * (1 + 4 * (d[..., :1] > 0.7))
    normals = unit(-d + 0.3 * RNG.normal(size=d.shape))
    sky = d[..., 2] > 0.8
    atlas[sky, 3] = SKY_DISTANCE
    atlas[sky, :3] = 0.0
    normals[sky] = 0.0
    # What the GPU stores: normals octahedral.
    stored = np.where(sky[..., None], 0.0, oct_decode(oct_encode(normals)))
    far = float(atlas[..., 3][~sky].max())
    return CubeCapture(atlas, np.array([0.2, -0.1, 0.3]), 0, far, normals=normals), \
        CubeCapture(atlas, np.array([0.2, -0.1, 0.3]), 0, far, normals=stored)


# ------------------------------------------------------------------------------------------------
# Formulas
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def formulas():
    count = 3000
    n = unit(RNG.normal(size=(count, 3)))
    v = unit(RNG.normal(size=(count, 3)))
    v = np.where(np.sum(v * n, -1, keepdims=True) < 0, -v, v)
    c = unit(RNG.normal(size=(count, 3)))
    s2 = RNG.uniform(0, 1, count) ** 2
    alpha = np.maximum(RNG.uniform(0, 1, count) ** 2, brdf.MIN_ALPHA)
    n, v, c, s2, alpha = map(f32, (n, v, c, s2, alpha))
    cos_v = RNG.uniform(0, 1, count)

    def run():
        from gi_addon.gpu.resources import texture
        src = library(*CAP_LIBRARY)
        lut = {"ggx_albedo_lut": texture(np.repeat(brdf.albedo_table()[..., None], 4, axis=-1))}
        cap = evaluate_glsl_in_context(
            src, "vec3 rep; float val = ggx_cap_integral(alpha, n, v, c, s2, false, lobe_samples(alpha, n, v), rep);"
            " return vec4(val, ggx_cap_mass(alpha, n, v, c, sqrt(1.0 - s2), sqrt(s2)), rep.x, rep.y);",
            {"alpha": alpha, "n": n, "v": v, "c": c, "s2": s2}, textures=lut)
        point = evaluate_glsl_in_context(
            src, "vec3 rep; return vec4(ggx_cap_integral(alpha, n, v, c, s2, true, lobe_samples(alpha, n, v), rep), 0.0, 0.0, 0.0);",
            {"alpha": alpha, "n": n, "v": v, "c": c, "s2": s2}, textures=lut)
        albedo = evaluate_glsl_in_context(src, "return vec4(ggx_albedo(alpha, cos_v), 0.0, 0.0, 0.0);",
                                          {"alpha": alpha, "cos_v": cos_v}, textures=lut)
        half = evaluate_glsl_in_context(src, "return vec4(ggx_sample_half(alpha, hammersley(int(i), 16)), 0.0);",
                                        {"alpha": alpha, "i": index}, textures=lut)
        probe = library("common.glsl") + load_glsl("glossy_probe.glsl").split("void main()")[0]
        parallax = evaluate_glsl_in_context(probe, "return vec4(parallax_direction(x, r, o, lo, hi), 0.0);",
                                            {"x": px, "r": n, "o": np.tile(o, (count, 1)),
                                             "lo": np.tile(lo, (count, 1)), "hi": np.tile(hi, (count, 1))})
        return cap, point, albedo, half, parallax

    index = np.arange(count) % 16.0
    o, lo, hi = np.array([0.2, -0.1, 0.3]), np.array([-1.5, -2.0, -0.4]), np.array([2.0, 1.0, 2.2])
    px = f32(RNG.uniform(-2.5, 2.5, (count, 3)))   # some outside the box: r itself
    cap, point, albedo, half, parallax = run_in_gpu_context(run)
    return dict(n=n, v=v, c=c, s2=s2, alpha=alpha, cos_v=cos_v, cap=cap, point=point, albedo=albedo,
                index=index, half=half, parallax=parallax, px=px, o=o, lo=lo, hi=hi)


def test_cap_integral_glsl_matches_numpy(formulas):
    """Over random lobes and caps (half of them holding some lobe): the GGX mass within 1e-4, the
    integral within 2 % for 99 % of the caps that hold at least 1e-3, and the point comparison
    likewise; a wrong variant (the mass alone, B̄ = 1) would miss by far more."""
    f = formulas
    value, rep = brdf.ggx_cap_integral(f["alpha"], f["n"], f["v"], f["c"], f["s2"])
    mass = brdf.ggx_cap_mass(f["alpha"], f["n"], f["v"], f["c"], np.sqrt(1 - f["s2"]), np.sqrt(f["s2"]))
    assert np.abs(f["cap"][:, 1] - mass).max() < 1e-4
    held = value > 1e-3
    assert held.mean() > 0.4
    rel = np.abs(f["cap"][:, 0] - value)[held] / value[held]
    assert np.quantile(rel, 0.99) < 0.02, np.quantile(rel, 0.99)
    assert np.abs(f["cap"][:, 2:4] - rep[:, :2]).max() < 1e-4
    point, _ = brdf.ggx_cap_integral(f["alpha"], f["n"], f["v"], f["c"], f["s2"], "point")
    big = point > 1e-3
    assert np.quantile(np.abs(f["point"][:, 0] - point)[big] / point[big], 0.99) < 0.02
    assert np.quantile(np.abs(mass - value)[held] / value[held], 0.5) > 0.05


def test_albedo_glsl_matches_numpy(formulas):
    f = formulas
    ours = brdf.ggx_albedo(f["alpha"], f["cos_v"])
    assert np.abs(f["albedo"][:, 0] - ours).max() < 1e-5
    assert ours.min() < 0.5 < ours.max()


def test_lobe_samples_glsl_match_numpy(formulas):
    """The fixed lobe samples every cap of a shaded point shares: Hammersley points and GGX half
    vectors drawn from them, within 2e-4 (float32 sin θ = sqrt(1 − cos² θ) near the normal)."""
    f = formulas
    ours = brdf.ggx_sample_half(f["alpha"], brdf.hammersley(16)[f["index"].astype(int)])
    assert np.abs(f["half"][:, :3] - ours).max() < 2e-4
    assert ours[:, 2].min() < 0.5 < ours[:, 2].max()


def test_parallax_direction_glsl_matches_numpy(formulas):
    """The box-projected probe's lookup direction (glossy_probe.glsl), points inside and outside
    the proxy box, within 1e-4; inside, it is not the reflected direction itself."""
    f = formulas
    ours = levelmath.parallax_direction(f["px"], f["n"], f["o"], f["lo"], f["hi"])
    assert np.abs(f["parallax"][:, :3] - ours).max() < 1e-4
    inside = np.all((f["px"] >= f["lo"]) & (f["px"] <= f["hi"]), axis=-1)
    assert 0.2 < inside.mean() < 0.9
    assert np.abs(ours[inside] - f["n"][inside]).max() > 0.3
    np.testing.assert_allclose(ours[~inside], f["n"][~inside])


def test_albedo_table_is_the_lobes_hemisphere_integral():
    """ggx_albedo against 300k-sample Monte Carlo at random α and views, to 80° and beyond:
    within 1.5 %."""
    rng = np.random.default_rng(5)
    n = np.array([0.0, 0.0, 1.0])
    for _ in range(12):
        alpha, theta = rng.uniform(0.001, 1.0), rng.uniform(0.0, 1.5)
        v = np.array([np.sin(theta), 0.0, np.cos(theta)])
        h = brdf.ggx_sample_half(alpha, rng.random((300_000, 2)))
        l = 2 * (h @ v)[:, None] * h - v
        ref = brdf.ggx_bracket(alpha, n, v, l).mean()
        assert brdf.ggx_albedo(alpha, np.cos(theta)) == pytest.approx(ref, rel=0.015), (alpha, theta)


# ------------------------------------------------------------------------------------------------
# Clusters and filtered levels of a capture
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def built():
    capture, stored = synthetic_capture()

    def run():
        from gi_addon.gpu import capture_levels as gl, clusters as gc
        from gi_addon.gpu.captures import GPUCapture
        from gi_addon.gpu.programs import Programs
        from gi_addon.gpu.resources import read_texture
        programs = Programs({"FRESNEL_MODEL": 0})
        gpu_capture = GPUCapture.upload(capture)
        levels = gl.build(programs, gpu_capture, 0.1)
        out = {"levels": levels.numpy(),
               "boxes": read_texture(levels.boxes, 6 * 32, sum(levelmath.box_sizes(32)))}
        for clustering, count in (("uniform", 96), ("adaptive", 100)):
            out[clustering] = gc.build(programs, gpu_capture, clustering, count).numpy()
        return out

    return capture, stored, run_in_gpu_context(run)


@pytest.mark.parametrize("clustering,count", [("uniform", 96), ("adaptive", 100)])
def test_cluster_build_glsl_matches_numpy(built, clustering, count):
    """Every cluster's direction, distance, radiance, solid angle, vector area, and the regions'
    sky, within 1e-4 of the largest value (float32 sums)."""
    _, stored, gpu = built
    ours = cl.cluster(stored, clustering, count)
    theirs = gpu[clustering]
    assert theirs.count == ours.count > 0.8 * count
    assert len(theirs.sky_solid_angle) == len(ours.sky_solid_angle) > 0
    for name in ("direction", "distance", "radiance", "solid_angle", "vector_area", "sky_direction",
                 "sky_solid_angle"):
        a, b = getattr(theirs, name), getattr(ours, name)
        assert np.abs(a - b).max() <= 1e-4 * max(np.abs(b).max(), 1e-9), name


def test_capture_levels_glsl_match_numpy(built):
    """The box pyramid exactly (to float32 sums), the GGX levels within 0.5 % of their scale on
    average and 2 % for 90 % of the texels. (Texels along face edges of the
    roughest levels differ up to 10 %: their samples read the pyramid's coarsest levels, 1–4
    texels a face, where the GPU's and numpy's bilinear reads across a face edge differ.)"""
    capture, _, gpu = built
    pyramid = levelmath.box_pyramid(capture)
    y = 0
    for level in pyramid:
        s = level.shape[0]
        assert np.abs(gpu["boxes"][y:y + s, :6 * s] - level).max() < 2e-4
        y += s
    levels = levelmath.capture_levels(capture, 0.1)
    for j, (a, b) in enumerate(zip(gpu["levels"], levels)):
        err = np.abs(a - b).max(-1) / max(np.abs(b).max(), 1e-9)
        assert err.mean() < 0.005 and np.quantile(err, 0.9) < 0.02, (j, err.mean(), np.quantile(err, 0.9))


# ------------------------------------------------------------------------------------------------
# The clusters' light on a scene
# ------------------------------------------------------------------------------------------------

CASES = {
    "default": dict(),
    "adaptive_point_raw": dict(clustering="adaptive", clusters=40, cluster_solid_angle="point",
                               cluster_normalized=False, cluster_oriented=False),
    "many_batches": dict(clusters=1536),
    "cpu_regions": dict(clusters=6, glossy_cube_resolution=256),
}


@pytest.fixture(scope="module")
def scene_light():
    from mirror_measure import export_sample
    scene = export_sample("rough_metals", 48, 36)

    def run():
        from gi_addon.gpu.renderer import FrameRenderer
        out = {}
        for name, knobs in CASES.items():
            # Blend Roughness = Mirror Roughness: the clusters shade the rough lobes whole.
            q = preset("preview").with_(supersampling=1, reflection_bounces=1, glossy_blend_roughness=0.1,
                                        **knobs)
            renderer = FrameRenderer(scene, q)
            targets = plan_captures(scene, q)
            plan = plan_frame(scene, q, targets)
            rounds = pipeline.prepare_frame(renderer, scene, q, plan, targets)
            samples = renderer.render_view(camera_view(scene, 1)).numpy()
            out[name] = (q, samples, {o: c.clusters.numpy() for o, c in rounds[-1].items()})
        return out

    return scene, run_in_gpu_context(run)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_cluster_pass_matches_numpy_on_rough_metals(scene_light, case):
    """Each rough metal's Glossy Indirect and diffuse light from its clusters (what the cluster
    passes add: with Blend Roughness at the Mirror Roughness the mirror share is 0 here) against core/clusters.py on the
    same G-buffer samples and the clusters read back: within 1 % of each pixel's value for 99 %
    of them."""
    scene, results = scene_light
    q, s, clusters = results[case]
    ids = np.rint(s["g_geometric"][..., 3]).astype(int) - 1
    mats = np.rint(s["g_normal"][..., 3]).astype(int) - 1
    x, n = s["g_position"][..., :3].astype(np.float64), s["g_normal"][..., :3].astype(np.float64)
    v = oct_decode(s["g_uv"][..., 2:4])
    assert len(clusters) == 3
    for obj, c in clusters.items():
        sel = ids == obj
        assert sel.sum() > 20
        lobe = scene.materials[mats[sel][0]].lobes[0]
        twin = cl.glossy_light(c, x[sel], n[sel], v[sel], lobe, q.cluster_solid_angle, q.cluster_localized,
                               q.cluster_integration, q.fresnel_model, q.cluster_oriented, q.cluster_normalized)
        gpu = s["mirror_indirect"][..., :3][sel]
        rel = np.abs(gpu - twin).max(-1) / np.maximum(twin.max(-1), 1e-3)
        assert np.quantile(rel, 0.99) < 0.01, (case, scene.objects[obj].name, np.quantile(rel, 0.99))
        assert twin.max() > 0.05
