"""Rough metals in a render (method III, issue 9), against Cycles: the rough_metals sample scene
(copper 0.2 beside a red wall, silver 0.4 before a blue one, gold 0.7 beside a green one, an area
light from the left) and its HDRI-lit variant, Glossy Indirect on each metal against the Cycles
references (tests/references/passes_rough_metals*.exr: 4096 samples, 192×144, max bounces 1; we
render one reflection bounce to match); the copper turning red on the side that faces the red
wall; no seam as the roughness crosses from the mirror search to the clusters; and roughness at
its extremes, never NaN; and the scene at 0.01× and 100× its size (as the method alone is in
tests/test_clusters.py).
"""
from __future__ import annotations

import numpy as np
import pytest

from engine_render import glossy_pixels, open_sample, render_passes
from image_metrics import interior, rel_mse
from exr_io import read_multilayer_exr

from pathlib import Path

REFERENCES = Path(__file__).resolve().parent / "references"
SIZE = (192, 144)
METALS = {"CopperSphere": 1, "SilverSuzanne": 2, "GoldBox": 3}


def one_bounce(scene):
    """Custom settings as Cycles' max bounces 1: one reflection bounce, one light bounce, no
    VPL light in the cube maps (the metals see the walls' direct light only)."""
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.reflection_bounces = 1
    scene.gi_addon.vpl_bounces = 1
    scene.gi_addon.vpl_capture_visibility = 'none'
    return scene


def render(name, size=SIZE, **knobs):
    scene = one_bounce(open_sample(name))
    for key, value in knobs.items():
        setattr(scene.gi_addon, key, value)
    return {k: v[..., :3] for k, v in render_passes(scene, *size).items()}


@pytest.fixture(scope="module", params=["rough_metals", pytest.param("rough_metals_hdri", marks=pytest.mark.slow)])
def pair(request):
    name = request.param
    ref = read_multilayer_exr(str(REFERENCES / f"passes_{name}.exr"))
    return name, render(name), {k: v[..., :3] for k, v in ref.items()}


# relMSE of Glossy Indirect per metal against Cycles, default settings. Measured (2026-12-13):
# rough_metals copper 0.056, silver 0.094, gold 0.0055 (means within 1 %, 11 % dark on the
# Suzanne, which does not see itself: Cycles' Suzanne reflects its own ears); rough_metals_hdri
# 0.052, 0.109, 0.0098. The bounds leave a margin for the reference's noise.
BOUNDS = {
    "rough_metals": {"CopperSphere": 0.1, "SilverSuzanne": 0.15, "GoldBox": 0.02},
    "rough_metals_hdri": {"CopperSphere": 0.1, "SilverSuzanne": 0.15, "GoldBox": 0.02},
}


@pytest.mark.slow
def test_glossy_indirect_of_rough_metals_matches_cycles(pair):
    """Each metal's Glossy Indirect (what it reflects of the room, lit directly) against Cycles
    on its own pixels, and its mean within 15 % (the Suzanne's is 11 % dark); the world-only method (no captures for rough
    lobes, the engine before method III) is far off on the same pixels."""
    name, ours, ref = pair
    for metal, index in METALS.items():
        mask = glossy_pixels(ours, ref, index)
        assert mask.sum() > 150, (metal, mask.sum())
        err = rel_mse(ours["Glossy Indirect"], ref["Glossy Indirect"], mask)
        assert err < BOUNDS[name][metal], (metal, err)
        ratio = ours["Glossy Indirect"][mask].mean() / ref["Glossy Indirect"][mask].mean()
        assert ratio == pytest.approx(1.0, abs=0.15), (metal, ratio)


def test_without_captures_for_rough_lobes_the_room_is_missing():
    """The same scene with Glossy Method 'world' (rough lobes see only the world) and no VPLs: Glossy
    Indirect is zero on the metals, where Cycles' is 0.3–0.6."""
    ours = render("rough_metals", glossy_method='world', indirect_light=False)
    ref = read_multilayer_exr(str(REFERENCES / "passes_rough_metals.exr"))
    for metal, index in METALS.items():
        mask = glossy_pixels(ours, ref, index)
        assert ours["Glossy Indirect"][mask].max() == 0.0
        assert ref["Glossy Indirect"][..., :3][mask].mean() > 0.2


def test_rough_copper_turns_red_on_the_side_facing_the_red_wall(pair):
    """The copper sphere's side facing the red wall (normals towards −x) reflects it: its Glossy
    Indirect is redder (red over green) than the side facing the room (+x), in Cycles and here,
    and our red-to-green ratio on each side is within 20 % of Cycles'."""
    name, ours, ref = pair
    mask = glossy_pixels(ours, ref, METALS["CopperSphere"])
    nx = ours["Normal"][..., 0]
    ratios = {}
    for label, image in (("ours", ours), ("cycles", ref)):
        gi = image["Glossy Indirect"]
        wall = gi[mask & (nx < -0.5)].mean(0)
        room = gi[mask & (nx > 0.3)].mean(0)
        ratios[label] = (wall[0] / wall[1], room[0] / room[1])
    assert (mask & (nx < -0.5)).sum() > 30 and (mask & (nx > 0.3)).sum() > 30
    for label in ratios:
        wall_rg, room_rg = ratios[label]
        assert wall_rg > 1.3 * room_rg, (label, ratios)
    for side in range(2):
        assert ratios["ours"][side] == pytest.approx(ratios["cycles"][side], rel=0.2), ratios


def _copper_sweep(roughnesses, **knobs):
    """What the copper sphere reflects of the room (Glossy Indirect, colour included: the lamp's
    highlight is Glossy Direct's) at each roughness, and its pixels."""
    import bpy
    out = []
    for r in roughnesses:
        scene = open_sample("rough_metals")
        node = bpy.data.materials["CopperRough02"].node_tree.nodes["Metallic BSDF"]
        node.inputs["Roughness"].default_value = r
        one_bounce(scene)   # and no light path scatters off the copper, whose roughness would change them
        for key, value in knobs.items():
            setattr(scene.gi_addon, key, value)
        p = render_passes(scene, 96, 72)
        out.append(p["Glossy Indirect"][..., :3] * p["Glossy Color"][..., :3])
        mask = interior(p["Object Index"][..., 0]) & (np.rint(p["Object Index"][..., 0]) == 1)
    return out, mask


SWEEP = (0.0, 0.05, 0.08, 0.095, 0.1, 0.105, 0.12, 0.15, 0.2, 0.3, 0.4, 0.5)


@pytest.mark.slow
def test_no_seam_between_the_mirror_search_and_the_clusters():
    """Copper from roughness 0 to 0.5 across the mirror roughness (0.1), where the mirror search
    hands over to the clusters (Glossy Blend Roughness 0.3): per unit of roughness, the image
    changes no more from 0.1 to 0.105 than three times the median of the steps above it (below,
    the sharp mirror does not change at all), and its mean moves by under 1 %. A hard switch
    (Blend Roughness = Mirror Roughness) jumps there: more than three times as much as ours.
    Measured (2026-12-13): 0.22 against a median 0.24 above; the hard switch 2.0. Since the
    glossy lobes see lights with extent through their caps (2026-12-22), the lamp's highlights on
    the other metals the copper reflects are brighter (the cap integral gives 2-7 times what the
    representative point gave, tests/test_light_shaders.py) and the step is 0.59 (median 0.24,
    the hard switch 2.27)."""
    images, mask = _copper_sweep(SWEEP)
    means = np.array([img[mask].mean() for img in images])
    steps = np.array([rel_mse(b, a, mask) for a, b in zip(images, images[1:])])
    dr = np.diff(SWEEP)
    at = SWEEP.index(0.1)
    rate = steps / dr          # change per unit of roughness
    above = rate[at + 1:]
    assert rate[at] < 3.0 * np.median(above), (rate[at], np.median(above))
    assert np.all(rate[:at] < 1e-6)
    assert abs(means[at + 1] / means[at] - 1) < 0.01, means
    assert np.all(np.isfinite(means)) and means.min() > 0.05
    hard, hard_mask = _copper_sweep((0.1, 0.105), glossy_blend_roughness=0.1)
    assert rel_mse(hard[1], hard[0], hard_mask) / 0.005 > 3.0 * rate[at]


@pytest.mark.slow
@pytest.mark.parametrize("roughness", [0.0, 1e-4, 1.0])
def test_extreme_roughness_renders_finite(roughness):
    """The copper at roughness 0 (a mirror), 1e-4 (below the mirror threshold) and 1: every pass
    finite and non-negative, Glossy Indirect lit (the red wall), for each solid-angle form."""
    import bpy
    for form in ("disc", "point"):
        scene = open_sample("rough_metals")
        bpy.data.materials["CopperRough02"].node_tree.nodes["Metallic BSDF"].inputs["Roughness"].default_value = roughness
        scene.gi_addon.preset = 'CUSTOM'
        scene.gi_addon.cluster_solid_angle = form
        passes = render_passes(scene, 48, 36)
        for name, image in passes.items():
            assert np.isfinite(image).all(), (form, name)
        copper = np.rint(passes["Object Index"][..., 0]) == 1
        gi = passes["Glossy Indirect"][..., :3][copper]
        assert gi.min() >= 0.0 and gi.mean() > 0.1, (form, gi.mean())


def _scaled_render(scale):
    """rough_metals with every object scaled about the origin by `scale` (the lamp's power by
    scale², so its radiance stays; the camera's clipping with it), one reflection bounce."""
    from engine_render import open_scaled
    scene = open_scaled("rough_metals", scale)
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.reflection_bounces = 1
    return render_passes(scene, 96, 72)


@pytest.mark.slow
def test_the_scene_at_a_hundredth_and_a_hundred_times_its_size_renders_the_same():
    """rough_metals at 0.01× and 100×: the metals' Glossy Indirect (the clusters, localized with
    the stored distances) and the whole image within relMSE 1e-4 of 1×. Measured (2026-12-13):
    Glossy Indirect 1.9e-7 and 1.2e-7, Combined 5.5e-9 and 6.2e-9."""
    base = _scaled_render(1.0)
    metals = np.isin(np.rint(base["Object Index"][..., 0]), list(METALS.values()))
    assert metals.sum() > 300 and base["Glossy Indirect"][..., :3][metals].mean() > 0.2
    for scale in (0.01, 100.0):
        other = _scaled_render(scale)
        assert rel_mse(other["Glossy Indirect"][..., :3], base["Glossy Indirect"][..., :3], metals) < 1e-4, scale
        assert rel_mse(other["Combined"][..., :3], base["Combined"][..., :3]) < 1e-4, scale
