"""Each light and colour pass against Cycles, on its own (issue 8), on the scenes with metals,
world images and lamps: cornell_metals (area light, three metals), metal_sun_sky (sun and sky),
mirror_box_open (sun and sky, a mirror) and world_hdri (a real HDRI rotated 40°, a point light).

References: tests/references/passes_<scene>.exr, Cycles 1024 samples at 128×96, max bounces 1.
Each pass is compared where it is defined: light passes where the matching colour is not
negligible in either image (Cycles divides light by colour, so a sliver of colour at a
silhouette makes its light pass anything), and without the sub-pixel highlights of lamps and
suns seen in mirrors (found or missed by one sample; tests/mirror_measure.py HIGHLIGHT).
Diffuse Indirect (the virtual point lights, one light bounce as the references' one bounce) on
cornell_metals and diffuse_room, and the colour its walls take from their neighbours. Not
compared here: Glossy Indirect of rough lobes (the glossy clusters: tests/test_glossy_render.py,
on the rough_metals scenes). We render one reflection bounce, as the references have.
The bounds are what the engine reaches now, with a margin for Cycles' noise.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

from engine_render import open_sample, render_passes
from image_metrics import interior, rel_mse
from exr_io import read_multilayer_exr
from mirror_measure import HIGHLIGHT

from pathlib import Path

REFERENCES = Path(__file__).resolve().parent / "references"
SCENES = ("cornell_metals", "metal_sun_sky", "mirror_box_open", "world_hdri")
# Objects whose lobes are mirror-sharp (roughness ≤ 0.1), by pass index, per scene.
MIRRORS = {"cornell_metals": (1, 2), "metal_sun_sky": (1, 2), "mirror_box_open": (1,),
           "world_hdri": (1,)}
# relMSE bounds per scene: (Diffuse Direct on diffuse pixels, Glossy Direct on glossy pixels,
# Glossy Indirect on mirror pixels).
# Measured (2026-12-13): cornell 3.3e-4 / 7.6e-3 / 0.043; metal_sun_sky 8.1e-4 / 0.31 (its
# reference is noisy on the near-mirror gold, 1024 samples of a 2° sun) / 0.19; mirror_box_open
# 7.8e-3 / 2.5e-3 / 3.5e-3; world_hdri 3.0e-3 / 0.025 / 0.020. Glossy Indirect with one reflection
# bounce and 2 px off other objects (with the default two, cornell's was 0.19: our second round
# shows mirror-in-mirror, Cycles' one bounce does not). Before shadow cascades fitted to the
# camera, world_hdri's and metal_sun_sky's Diffuse Direct were 0.012 and 8.4e-3 (their 40 m and
# 20 m floors spread the shadow maps' texels).
BOUNDS = {
    "cornell_metals": (6e-4, 0.015, 0.08),
    "metal_sun_sky": (2e-3, 0.45, 0.3),
    "mirror_box_open": (0.012, 5e-3, 7e-3),
    "world_hdri": (5e-3, 0.05, 0.05),
}


# Our settings for Cycles' max bounces 1.
ONE_BOUNCE = dict(reflection_bounces=1, vpl_bounces=1, vpl_capture_visibility='none')


@functools.lru_cache(maxsize=None)   # the colour and the indirect tests share a scene's render
def one_bounce_pair(name: str):
    """(name, our passes, Cycles' passes), RGB, rendered as the reference: one bounce (a capture
    shows the surfaces around lit directly, not their own reflections, the default's second
    round, which Cycles' one bounce leaves out, nor their indirect light; the VPLs are the
    light's first hits, one diffuse bounce)."""
    scene = open_sample(name)
    scene.gi_addon.preset = 'CUSTOM'
    for key, value in ONE_BOUNCE.items():
        setattr(scene.gi_addon, key, value)
    ours = render_passes(scene, 128, 96)
    ref = read_multilayer_exr(str(REFERENCES / f"passes_{name}.exr"))
    return name, {k: v[..., :3] for k, v in ours.items()}, {k: v[..., :3] for k, v in ref.items()}


@pytest.fixture(scope="module", params=SCENES)
def pair(request):
    return one_bounce_pair(request.param)


def _no_highlight(ours, ref, *passes):
    keep = np.ones(ours["Combined"].shape[:2], bool)
    for p in passes:
        keep &= (ours[p].max(axis=-1) < HIGHLIGHT) & (ref[p].max(axis=-1) < HIGHLIGHT)
    return keep


@pytest.mark.slow
def test_colour_passes_match_cycles(pair):
    name, ours, ref = pair
    assert rel_mse(ours["Diffuse Color"], ref["Diffuse Color"]) < 2e-3
    assert rel_mse(ours["Glossy Color"], ref["Glossy Color"]) < 5e-3
    assert np.all(ours["Emission"] == 0.0) and np.abs(ref["Emission"]).max() < 1e-6


def test_environment_matches_cycles_including_a_rotated_hdri(pair):
    """A mirrored or shifted world lookup fails here on world_hdri (u = ½ must look along +X)."""
    name, ours, ref = pair
    assert rel_mse(ours["Environment"], ref["Environment"]) < 1e-3
    sky = ref["Environment"].max(axis=-1) > 0
    if sky.any():
        assert ours["Environment"][sky].mean() / ref["Environment"][sky].mean() == pytest.approx(1.0, abs=0.01)


def test_diffuse_direct_matches_cycles_where_surfaces_are_diffuse(pair):
    name, ours, ref = pair
    diffuse = (ours["Diffuse Color"].max(axis=-1) > 0.05) & (ref["Diffuse Color"].max(axis=-1) > 0.05)
    assert diffuse.sum() > 3000
    assert rel_mse(ours["Diffuse Direct"], ref["Diffuse Direct"], diffuse) < BOUNDS[name][0]
    ratio = ours["Diffuse Direct"][diffuse].mean() / ref["Diffuse Direct"][diffuse].mean()
    assert ratio == pytest.approx(1.0, abs=0.03)


def test_diffuse_direct_is_zero_where_a_surface_has_no_diffuse_closure(pair):
    """Cycles' rule: no diffuse closure, no Diffuse Direct (a pure metal's irradiance is not it)."""
    name, ours, ref = pair
    none = ours["Diffuse Color"].max(axis=-1) == 0.0
    metal_interior = none & (ref["Diffuse Color"].max(axis=-1) == 0.0) & (ref["Depth"][..., 0] < 1e9)
    assert metal_interior.sum() > 100
    assert np.all(ours["Diffuse Direct"][none] == 0.0)
    assert np.all(ref["Diffuse Direct"][metal_interior] == 0.0)


def test_glossy_direct_matches_cycles_on_glossy_surfaces(pair):
    name, ours, ref = pair
    glossy = ((ours["Glossy Color"].max(axis=-1) > 0.3) & (ref["Glossy Color"].max(axis=-1) > 0.3)
              & _no_highlight(ours, ref, "Glossy Direct"))
    assert glossy.sum() > 300
    assert rel_mse(ours["Glossy Direct"], ref["Glossy Direct"], glossy) < BOUNDS[name][1]


def test_glossy_indirect_matches_cycles_on_mirrors(pair):
    """What a mirror shows of the surfaces around it (lit directly: one bounce) is Glossy
    Indirect, in Cycles and here; pixels within 2 px of another object left out (a rough metal
    beside the mirror has Glossy Indirect of its own, which the filter mixes in)."""
    name, ours, ref = pair
    index = np.rint(ref["Object Index"][..., 0])
    mirror = (np.isin(index, MIRRORS[name]) & interior(index, 2) & (ref["Glossy Color"].max(axis=-1) > 0.3)
              & (ours["Glossy Color"].max(axis=-1) > 0.3) & _no_highlight(ours, ref, "Glossy Indirect"))
    assert mirror.sum() > 200
    assert ours["Glossy Indirect"][mirror].max() > 0.05
    assert rel_mse(ours["Glossy Indirect"], ref["Glossy Indirect"], mirror) < BOUNDS[name][2]


def test_combined_is_composed_from_the_passes_as_in_cycles(pair):
    from image_metrics import combined_from_passes
    name, ours, ref = pair
    for passes in (ours, ref):
        assert rel_mse(combined_from_passes(passes), passes["Combined"]) < 1e-4


# --- indirect light (virtual point lights) ------------------------------------------------------

INDIRECT_SCENES = ("cornell_metals", "diffuse_room")
# relMSE of Diffuse Indirect where the diffuse colour is above 0.05 in both, the default VPLs
# (2304 interleaved 6 × 6 from Halton starts, bias compensated from the direct light), one light
# bounce. Measured (2026-12-14): cornell_metals 0.0175 (its level 0.91 of Cycles': the metals
# cast caustics, light a near-mirror sphere reflects onto the floor and walls, which VPLs cannot
# carry), diffuse_room 0.0027 (level 1.000). Before bias compensation, 1024 interleaved 4 × 4:
# 0.0175 and 0.0066 (level 0.93: the clamp's 3 %). With 256 VPLs seen by every point
# (2026-12-13): 0.036 and 0.019.
INDIRECT_BOUNDS = {"cornell_metals": 0.03, "diffuse_room": 0.008}


@pytest.fixture(scope="module", params=INDIRECT_SCENES)
def indirect_pair(request):
    return one_bounce_pair(request.param)


def _diffuse(ours, ref, level=0.05):
    return (ours["Diffuse Color"].max(axis=-1) > level) & (ref["Diffuse Color"].max(axis=-1) > level)


def test_diffuse_indirect_matches_cycles(indirect_pair):
    name, ours, ref = indirect_pair
    mask = _diffuse(ours, ref)
    assert mask.sum() > 3000
    got, want = ours["Diffuse Indirect"][mask], ref["Diffuse Indirect"][mask]
    assert rel_mse(ours["Diffuse Indirect"], ref["Diffuse Indirect"], mask) < INDIRECT_BOUNDS[name]
    # The light's level: within 20 % (the clamp removes a few per cent; the Cornell room's
    # caustics are missing).
    assert abs(got.mean() / want.mean() - 1.0) < 0.2, (got.mean(), want.mean())


def test_the_walls_take_the_colour_of_their_neighbours(indirect_pair):
    """Colour bleeding: on the white surfaces (floor, ceiling, back wall), Diffuse Indirect is
    redder (red over green) in the third of the image beside the red wall than in the third
    beside the green (or, in the diffuse room, the white) wall, here as in Cycles, each side's
    ratio within 20 % of Cycles', the left redder than the right by at least half as much as in
    Cycles. Measured (2026-12-13, 256 VPLs), ours against Cycles (one bounce): 2.02 /
    2.09 and 0.90 / 0.78 in the Cornell room (the green side less green: the missing caustics),
    1.35 / 1.31 and 1.08 / 1.01 in the diffuse room; (2026-12-14, the default 1024 interleaved
    4 × 4) 1.81 / 2.09 and 0.84 / 0.78 in the Cornell room (contrast 2.15 against 2.68), 1.28 /
    1.31 and 1.08 / 1.01 in the diffuse room (contrast 1.19 against 1.29); (2026-12-14, 2304
    interleaved 6 × 6, bias compensated) 2.21 / 2.09 and 0.76 / 0.78 (contrast 2.91 against
    2.69), 1.30 / 1.31 and 1.02 / 1.01 (contrast 1.27 against 1.29)."""
    name, ours, ref = indirect_pair
    colour = ref["Diffuse Color"]
    white = (colour.min(axis=-1) > 0.5) & (colour.max(axis=-1) - colour.min(axis=-1) < 0.05) & _diffuse(ours, ref)
    h, w = white.shape
    x = np.arange(w)[None, :].repeat(h, axis=0)
    sides = {"left": white & (x < 0.3 * w), "right": white & (x > 0.7 * w)}

    def red_over_green(passes, mask):
        light = passes["Diffuse Indirect"][mask]
        return light[:, 0].mean() / light[:, 1].mean()

    ratios = {}
    for side, mask in sides.items():
        assert mask.sum() > 100, side
        ratios[side] = (red_over_green(ours, mask), red_over_green(ref, mask))
        assert ratios[side][0] == pytest.approx(ratios[side][1], rel=0.2), (side, ratios)
    # The left third redder than the right by at least half as much as in Cycles.
    contrast = [ratios["left"][i] / ratios["right"][i] for i in (0, 1)]
    assert contrast[1] > 1.2 and contrast[0] - 1.0 > 0.5 * (contrast[1] - 1.0), (contrast, ratios)
