"""Adaptive shading (core/shading_rate.py, gpu/shading_rate.py): which pixels are lit once, the
compact layout and its write-back, the GLSL held to the twin, and the image against Cycles."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import shading_rate as rate

SS = 3


def _plane(h=24, w=30):
    """A view of h × w samples seeing one plane z = 0 facing +z, material 0, object 0, from
    straight above (a pinhole 1 m up)."""
    from gi_addon.core.cubemap import oct_encode
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    position = np.stack([x * 0.01, y * 0.01, np.zeros_like(x), np.ones_like(x)], -1)
    normal = np.zeros((h, w, 4))
    normal[..., 2], normal[..., 3] = 1.0, 1.0          # material index + 1
    geometric = normal.copy()                           # object index + 1
    eye = np.array([0.15, 0.12, 1.0])
    to_eye = eye - position[..., :3]
    to_eye /= np.linalg.norm(to_eye, axis=-1, keepdims=True)
    uv = np.zeros((h, w, 4))
    uv[..., 2:] = oct_encode(to_eye.reshape(-1, 3)).reshape(h, w, 2)
    colour = np.full((h, w, 4), 0.04)
    return position, normal, geometric, uv, colour, np.zeros((h, w, 4))


def _kinds(arrays, origin=(0, 0), alpha=0.25):
    """The kinds of a view whose one material's sharpest lobe has α (roughness 0.5 by default)."""
    return rate.classify(*arrays, np.array([alpha]), SS, origin)


def test_one_smooth_surface_is_lit_once_a_pixel():
    kinds = _kinds(_plane())
    assert kinds.shape == (8, 10)
    assert (kinds == rate.COHERENT).all()


def test_every_pixel_a_silhouette_crosses_is_lit_at_every_sample():
    arrays = _plane()
    n = arrays[1]
    n[:, 13:, 3] = 0.0                       # the world from sample column 13 on: pixel column 4 is cut
    kinds = _kinds(arrays)
    assert (kinds[:, 4] == rate.EDGE).all()
    assert (kinds[:, :4] == rate.COHERENT).all() and (kinds[:, 5:] == rate.EMPTY).all()


@pytest.mark.parametrize("change", ["object", "material", "normal", "crease", "step", "colour"])
def test_what_lies_inside_a_pixel_makes_it_an_edge(change):
    position, normal, geometric, uv, colour, transmission = arrays = _plane()
    at = (7, 10)                             # one sample of pixel (2, 3), not its representative
    if change == "object":
        geometric[at + (3,)] = 2.0
    elif change == "material":
        normal[at + (3,)] = 2.0
    elif change == "normal":                 # the shading normal turned 8°
        normal[at + (slice(0, 3),)] = (np.sin(0.14), 0.0, np.cos(0.14))
    elif change == "crease":
        geometric[at + (slice(0, 3),)] = (np.sin(0.14), 0.0, np.cos(0.14))
    elif change == "step":                   # a surface behind, seen through the pixel
        position[at + (2,)] = -0.05
    else:
        colour[at + (slice(0, 3),)] = 0.05
    kinds = _kinds(arrays)
    assert kinds[2, 3] == rate.EDGE
    assert (np.delete(kinds.ravel(), 2 * 10 + 3) == rate.COHERENT).all()


def test_small_changes_keep_a_pixel_coherent():
    position, normal, geometric, uv, colour, transmission = arrays = _plane()
    at = (7, 10)
    normal[at + (slice(0, 3),)] = (np.sin(0.05), 0.0, np.cos(0.05))     # 2.9°
    colour[at + (slice(0, 3),)] = 0.041                                    # 2.5 %
    position[at + (2,)] = 0.0005                                           # 3° off the plane
    assert (_kinds(arrays, alpha=0.25) == rate.COHERENT).all()    # the mirrored turn (0.1) within α


def test_a_mirror_is_lit_at_every_sample_and_a_rough_surface_once():
    """The mirrored view direction moves 0.6° from sample to sample here: within α = 0.25
    (roughness 0.5), not within a mirror's (and a lobe of no weight is no lobe)."""
    arrays = _plane()
    assert (_kinds(arrays, alpha=0.25) == rate.COHERENT).all()
    assert (_kinds(arrays, alpha=0.0) == rate.EDGE).all()
    assert (_kinds(arrays, alpha=rate.NO_LOBE) == rate.COHERENT).all()


def test_a_materials_sharpest_lobe_is_its_alpha():
    from gi_addon.scene import FRESNEL_DIELECTRIC, Material, RefractionLobe, SpecularLobe
    lobe = lambda r, w=(1.0, 1.0, 1.0): SpecularLobe(weight=np.array(w), roughness=r, fresnel_mode=FRESNEL_DIELECTRIC)
    mats = [Material("plain"), Material("two", lobes=[lobe(0.5), lobe(0.2)]),
            Material("weightless", lobes=[lobe(0.1, (0.0, 0.0, 0.0)), lobe(0.6)]),
            Material("glass", refraction=RefractionLobe(weight=np.ones(3), ior=1.45, roughness=0.1))]
    assert np.allclose(rate.sharpest_alpha(mats), [rate.NO_LOBE, 0.04, 0.36, 0.01])


def test_pixels_the_view_cuts_are_edges_at_any_origin():
    """A tile's view starts at any image sample: its pixel grid is the image's."""
    arrays = _plane(23, 28)
    kinds = _kinds(arrays, origin=(4, 8))     # 4 mod 3 = 1, 8 mod 3 = 2 samples into a pixel
    cols, rows, ox, oy = rate.pixel_grid(28, 23, SS, (4, 8))
    assert (cols, rows, ox, oy) == (10, 9, 1, 2)
    assert kinds.shape == (9, 10)
    assert (kinds[0] == rate.EDGE).all() and (kinds[:, 0] == rate.EDGE).all()
    assert (kinds[-1] == rate.EDGE).all() and (kinds[:, -1] == rate.EDGE).all()   # 2+23, 1+28 not whole
    assert (kinds[1:-1, 1:-1] == rate.COHERENT).all()


@pytest.mark.parametrize("origin", [(0, 0), (4, 8), (2, 1)])
def test_the_layout_writes_every_sample_its_own_or_its_pixels_light(origin):
    rng = np.random.default_rng(3)
    h, w = 23, 29
    cols, rows, ox, oy = rate.pixel_grid(w, h, SS, origin)
    kinds = rng.choice([rate.EMPTY, rate.COHERENT, rate.EDGE], size=(rows, cols))
    objects = rng.integers(-1, 4, size=(rows, cols))      # -1: a pixel seeing several
    objects[kinds == rate.COHERENT] = np.abs(objects[kinds == rate.COHERENT])
    slots, samples, count, ranges = rate.compact_layout(kinds, SS, w, h, origin, slots_width=17,
                                                        objects=objects)
    assert count == (kinds == rate.COHERENT).sum() + SS * SS * (kinds == rate.EDGE).sum()
    # Coherent pixels grouped by object, edges after them: a pass for one object draws its
    # rows and the edges'.
    first, kind = slots[..., 0].astype(int), slots[..., 1].astype(int)
    size = np.where(kind == rate.EDGE, SS * SS, np.where(kind == rate.COHERENT, 1, 0))
    mixed = (kind == rate.EDGE) & (objects < 0)
    for o in range(-1, 4):
        mine = (kind != rate.EMPTY) & (objects == o)
        slots_of = {f + k for f, n in zip(first[mine], size[mine]) for k in range(n)}
        if o >= 0:     # one object's slots are one run
            assert ranges[o] == (min(slots_of), max(slots_of) + 1) and len(slots_of) == max(slots_of) + 1 - min(slots_of)
            assert (first[mine & (kind == rate.COHERENT)].max() < first[mine & (kind == rate.EDGE)].min())
        rows_drawn = []
        for y0, y1 in rate.row_spans(ranges, 17, o):
            rows_drawn += range(y0, y1)
        assert len(rows_drawn) == len(set(rows_drawn))        # each row once: the passes add
        rows_drawn = set(rows_drawn)
        assert {f // 17 for f in slots_of} <= rows_drawn
        assert {(f + k) // 17 for f in first[mixed] for k in range(SS * SS)} <= rows_drawn
    assert ranges[rate.EDGES] == (count - SS * SS * mixed.sum(), count)
    assert samples.shape[1] == 17 and samples.shape[0] * 17 >= count
    # A value per view sample, gathered into the slots as the gather pass does, scattered back.
    values = rng.random((h, w, 4)).astype(np.float32)
    flat = samples.reshape(-1, 4)
    ok = flat[:, 0] >= 0
    gathered = np.zeros_like(flat)
    gathered[ok] = values[flat[ok, 1].astype(int), flat[ok, 0].astype(int)]
    back = rate.scatter(gathered.reshape(samples.shape), slots, SS, w, h, origin)
    y, x = np.mgrid[0:h, 0:w]
    kind = kinds[(y + oy) // SS, (x + ox) // SS]
    rep_x = np.clip(((x + ox) // SS) * SS - ox + SS // 2, 0, w - 1)
    rep_y = np.clip(((y + oy) // SS) * SS - oy + SS // 2, 0, h - 1)
    assert np.array_equal(back[kind == rate.EDGE], values[kind == rate.EDGE])
    assert (back[kind == rate.EMPTY] == 0).all()
    coherent = kind == rate.COHERENT
    assert np.array_equal(back[coherent], values[rep_y[coherent], rep_x[coherent]])


# --- on the GPU ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cornell_tile():
    """The Cornell room's G-buffer at 3 × 3 samples a pixel for a tile starting at image sample
    (5, 7), its surface colours, the GLSL classification and the compact G-buffer made from it,
    and a write-back of known slot values, all read back."""
    from gpu_context import run_in_gpu_context
    from mirror_measure import export_sample
    from gi_addon.core.quality import preset
    from gi_addon.frame import camera_view
    from gi_addon.gpu import shading_rate as gpu_rate
    from gi_addon.gpu.gbuffer import GBUFFER_TARGETS
    from gi_addon.gpu.passes import surface
    from gi_addon.gpu.renderer import FrameRenderer, ViewBuffers
    from gi_addon.gpu.resources import texture
    scene = export_sample("cornell_metals", 64, 48)
    origin = (5, 7)
    samples = (origin[0], origin[1], origin[0] + 160, origin[1] + 119)

    def run():
        renderer = FrameRenderer(scene, preset("preview"))
        try:
            gbuffer = renderer.rasterize([camera_view(scene, SS, samples)])
            buffers = ViewBuffers(gbuffer)
            surface.run(renderer, buffers)
            kinds, objects = gpu_rate.classify(renderer, buffers, SS, origin)
            plan = gpu_rate.layout((kinds, objects), SS, gbuffer.width, gbuffer.height, origin)
            compact = gpu_rate.compact(renderer, gbuffer, plan)
            lit = ViewBuffers(compact, lighting_only=True)
            rng = np.random.default_rng(1)
            slot_values = {n: rng.random((compact.height, compact.width, 4)).astype(np.float32)
                           for n in gpu_rate.LIGHTING}
            lit.textures.update({n: texture(v) for n, v in slot_values.items()})
            gpu_rate.scatter(renderer, lit, buffers, plan)
            first = {n: buffers.read(n) for n in gpu_rate.LIGHTING}
            refined = gpu_rate.refine(renderer, buffers, plan)
            # A second pass over the refined pixels, the rest kept.
            again = gpu_rate.refined_layout(plan, refined, gbuffer.width, gbuffer.height)
            lit2 = ViewBuffers(gpu_rate.compact(renderer, gbuffer, again), lighting_only=True)
            again_values = {n: rng.random((lit2.height, lit2.width, 4)).astype(np.float32)
                            for n in gpu_rate.LIGHTING}
            lit2.textures.update({n: texture(v) for n, v in again_values.items()})
            gpu_rate.scatter(renderer, lit2, buffers, again)
            return {"kinds": kinds, "objects": objects, "plan": plan, "slot_values": slot_values,
                    "first": first, "refined": refined, "again": again, "again_values": again_values,
                    **{f"again_{n}": buffers.read(n) for n in gpu_rate.LIGHTING},
                    "alphas": rate.sharpest_alpha(scene.materials),
                    **{n: gbuffer.read(n) for n in GBUFFER_TARGETS},
                    **{f"compact_{n}": compact.read(n) for n in GBUFFER_TARGETS},

                    "glossy_color": buffers.read("glossy_color"),
                    "transmission_color": buffers.read("transmission_color")}
        finally:
            renderer.close()
    return run_in_gpu_context(run), origin


def test_the_classification_glsl_is_its_twin(cornell_tile):
    out, origin = cornell_tile
    twin = rate.classify(out["g_position"], out["g_normal"], out["g_geometric"], out["g_uv"],
                         out["glossy_color"], out["transmission_color"], out["alphas"], SS, origin)
    assert twin.shape == out["kinds"].shape
    agree = (twin == out["kinds"]).mean()
    assert agree >= 0.999, agree        # float32 against float64 at a threshold, a pixel or two
    assert np.array_equal(out["objects"], rate.pixel_objects(out["g_normal"], out["g_geometric"], SS, origin))
    kinds = out["kinds"]
    # Measured: 1.5 % edges on the room at 64 × 48 (its silhouettes, the metals' rims).
    assert 0.005 < (kinds == rate.EDGE).mean() < 0.25
    assert (kinds == rate.COHERENT).mean() > 0.6


def test_every_pixel_whose_samples_see_two_objects_is_an_edge(cornell_tile):
    out, origin = cornell_tile
    h, w = out["g_normal"].shape[:2]
    cols, rows, ox, oy = rate.pixel_grid(w, h, SS, origin)
    ids = np.full((rows * SS, cols * SS), np.nan)          # outside the view: no sample
    ids[oy:oy + h, ox:ox + w] = np.where(out["g_normal"][..., 3] > 0.5, out["g_geometric"][..., 3], 0.0)
    blocks = ids.reshape(rows, SS, cols, SS).transpose(0, 2, 1, 3).reshape(rows, cols, -1)
    mixed = np.nanmax(blocks, -1) != np.nanmin(blocks, -1)
    assert mixed.sum() > 20
    assert (out["kinds"][mixed] == rate.EDGE).all()


def test_the_compact_gbuffer_and_the_write_back_are_their_twins(cornell_tile):
    out, origin = cornell_tile
    plan = out["plan"]
    flat = plan.samples.reshape(-1, 4)
    ok = flat[:, 0] >= 0
    for name in ("g_position", "g_normal", "g_geometric", "g_uv"):
        compact = out[f"compact_{name}"].reshape(-1, 4)
        expected = out[name][flat[ok, 1].astype(int), flat[ok, 0].astype(int)]
        assert np.array_equal(compact[ok], expected), name
        assert (compact[~ok] == 0).all()
    h, w = out["g_normal"].shape[:2]
    for name, values in out["slot_values"].items():
        assert np.array_equal(out["first"][name], rate.scatter(values, plan.slots, SS, w, h, origin)), name
    again = out["again"]
    assert again.count == SS * SS * out["refined"].sum()
    for name, values in out["again_values"].items():
        expected = rate.scatter(values, again.slots, SS, w, h, origin, base=out["first"][name])
        assert np.array_equal(out[f"again_{name}"], expected), name


def test_the_refinement_glsl_is_its_twin(cornell_tile):
    """Random light written back into the room's tile: the pixels shading_rate_refine.glsl
    picks are those the twin picks from the light at the representatives."""
    out, origin = cornell_tile
    plan = out["plan"]
    h, w = out["g_normal"].shape[:2]
    cols, rows, ox, oy = rate.pixel_grid(w, h, SS, origin)
    y = np.clip(np.arange(rows) * SS - oy + SS // 2, 0, h - 1)
    x = np.clip(np.arange(cols) * SS - ox + SS // 2, 0, w - 1)
    total = sum(out["first"][n][..., :3].astype(np.float64) for n in out["first"])
    light = (total @ np.array([0.2126, 0.7152, 0.0722]))[y[:, None], x[None, :]]
    twin = rate.refine(light, out["kinds"], out["objects"])
    assert twin.sum() > 50
    assert (twin == out["refined"]).mean() >= 0.999


def test_light_that_bends_or_steps_across_a_pixel_refines_it_and_a_gradient_does_not():
    kinds = np.full((6, 8), rate.COHERENT)
    objects = np.zeros((6, 8), np.int32)
    y, x = np.mgrid[0:6, 0:8].astype(float)
    assert not rate.refine(1.0 + 0.3 * x + 0.2 * y, kinds, objects).any()        # linear: exact
    step = np.where(x < 3.5, 1.0, 0.2)                                           # a shadow's edge
    refined = rate.refine(step, kinds, objects)
    assert refined[:, 3:5].all() and not refined[:, :2].any() and not refined[:, 6:].any()
    bump = 1.0 / (1.0 + (x - 4) ** 2 + (y - 3) ** 2)                             # a lamp close by
    assert rate.refine(bump, kinds, objects)[3, 4]
    other = objects.copy()
    other[:, 4:] = 1                                  # the step at an object's border: not refined
    assert not rate.refine(step, kinds, other)[:, 3].any()
    assert not rate.refine(np.full((6, 8), 1e-9) * (x % 2), kinds, objects).any()   # dark noise


def test_adaptive_shading_costs_no_accuracy_against_cycles():
    """The Cornell room (three metals, two mirrors, an area light; full global illumination)
    against Cycles' 4096-sample reference (tests/references/gi_cornell_metals.exr, 128 × 96), every
    supersample lit and adaptively. Measured (2026-12-24): relMSE of Combined 5.45e-3 / 5.46e-3, of
    Glossy Direct + Indirect 0.0429 / 0.0429; 13 % of the pixels lit at every sample (at this
    small size the metals' and mirrors' pixels are mostly edges) and 5 % refined, 25.9 % of the
    samples lit. Bound: adaptive within 3 % of full on both, and the light passes' samples at
    most 30 % of the grid."""
    from gpu_context import run_in_gpu_context
    from exr_io import read_multilayer_exr
    from helpers import ROOT
    from image_metrics import rel_mse
    from mirror_measure import export_sample
    from gi_addon import pipeline
    from gi_addon.core.quality import preset
    from gi_addon.frame import RenderSettings
    ref = read_multilayer_exr(f"{ROOT}/tests/references/gi_cornell_metals.exr")
    scene = export_sample("cornell_metals", 128, 96)
    errors, plans = {}, {}
    for adaptive in (False, True):
        frame = run_in_gpu_context(pipeline.render_frame, scene, preset("preview").with_(adaptive_shading=adaptive),
                                   RenderSettings(128, 96))
        p = {k: np.flipud(v)[..., :3] for k, v in frame.passes.items()}
        errors[adaptive] = (rel_mse(p["Combined"], ref["Combined"][..., :3]),
                            rel_mse(p["Glossy Direct"] + p["Glossy Indirect"],
                                    ref["Glossy Direct"][..., :3] + ref["Glossy Indirect"][..., :3]))
        plans[adaptive] = frame.plan
    assert "shading_rate" not in plans[False]
    r = plans[True]["shading_rate"]
    assert r["slots"] <= 0.3 * r["samples"] and r["refined"] > 0, r
    for full, fast in zip(errors[False], errors[True]):
        assert fast <= 1.03 * full + 1e-5, errors
