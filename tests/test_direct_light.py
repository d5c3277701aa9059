"""Direct light against Cycles: each light type on a diffuse scene, our Diffuse Direct pass
against Cycles' at 1024 samples (tests/references, made by make_references.py), and point-light
shadows where Cycles has them."""
from __future__ import annotations

import numpy as np
import pytest

from engine_render import open_sample, reference, render_passes
from gi_addon.core.metrics import flip_ldr, rel_mse

# Bounds hold every light type with margin; measured (default preset, 96×72): relMSE 4.5e-5 to
# 3.4e-4 and FLIP 0.0023 to 0.0052, mostly the reference's own noise and penumbra estimates.
REL_MSE_BOUND = 1.0e-3
FLIP_BOUND = 0.012
LIGHT_SCENES = ("point", "point_sized", "spot", "sun", "area_square", "area_rectangle",
                "area_disk", "area_ellipse")


@pytest.fixture(scope="module")
def renders():
    out = {}
    for kind in LIGHT_SCENES:
        scene = open_sample(f"lights_{kind}")
        scene.gi_addon.indirect_light = False     # the references: Cycles at max bounces 0
        out[kind] = render_passes(scene, 96, 72)
    return out


@pytest.mark.parametrize("kind", LIGHT_SCENES)
def test_diffuse_direct_matches_cycles_for_each_light_type(renders, kind):
    ours = renders[kind]["Diffuse Direct"][..., :3]
    ref = reference(f"lights_{kind}")["Diffuse Direct"][..., :3]
    assert rel_mse(ours, ref) < REL_MSE_BOUND
    assert flip_ldr(ours, ref) < FLIP_BOUND
    assert ours.mean() == pytest.approx(ref.mean(), rel=0.01)  # light units: total energy


@pytest.mark.parametrize("kind", LIGHT_SCENES)
def test_combined_is_direct_times_colour_like_cycles(renders, kind):
    ours = renders[kind]
    ref = reference(f"lights_{kind}")["Combined"][..., :3]
    assert rel_mse(ours["Combined"][..., :3], ref) < REL_MSE_BOUND
    np.testing.assert_allclose(ours["Diffuse Color"][..., :3],
                               reference(f"lights_{kind}")["Diffuse Color"][..., :3], atol=0.01)


def test_point_light_hard_shadow_lies_where_cycles_has_it(renders):
    ours = renders["point"]["Diffuse Direct"][..., 0]
    ref = reference("lights_point")["Diffuse Direct"][..., 0]
    lit = ref > 0.02
    dark = ref < 0.002
    # Inside Cycles' umbra we are dark; where Cycles is lit we are lit: at most the one-pixel
    # rim of antialiased edge pixels may differ.
    assert dark.sum() > 50, "the scene must have a visible shadow"
    wrong = (dark & (ours > 0.02)) | (lit & (ours < 0.002))
    assert wrong.sum() <= 0.01 * ours.size


def test_shadows_off_lights_the_umbra():
    scene = open_sample("lights_point")
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.shadows = False
    ours = render_passes(scene, 96, 72)["Diffuse Direct"][..., 0]
    ref = reference("lights_point")["Diffuse Direct"][..., 0]
    umbra = ref < 0.002
    assert (ours[umbra] > 0.002).mean() > 0.5
