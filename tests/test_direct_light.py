"""Direct light against Cycles: each light type on a diffuse scene, our Diffuse Direct pass
against Cycles' at 1024 samples (tests/references, made by make_references.py), and point-light
shadows where Cycles has them."""
from __future__ import annotations

import numpy as np
import pytest

from engine_render import open_sample, reference, render_passes
from image_metrics import flip_ldr, rel_mse

# Bounds hold every light type with margin; measured (preview preset, 96×72): relMSE 4.5e-5 to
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


@pytest.mark.slow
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


def test_front_texels_hold_every_texel_a_one_sided_light_can_need():
    """gpu/shadows.py front_texels on each cube face, for lights facing along axes and tilted:
    every texel whose direction lies in front of the light is inside the rectangle, at least
    FRONT_MARGIN − 1 texels from its edges (but at the face's); every texel outside it is
    behind; no rectangle only where no texel is in front."""
    from gi_addon.gpu.gbuffer import CUBE_FACES
    from gi_addon.gpu.shadows import FRONT_MARGIN, front_texels
    size = 64
    rng = np.random.default_rng(3)
    facings = [np.array(v, float) for v in ((0, 0, -1), (1, 0, 0), (0, 1, 0))]
    facings += [v / np.linalg.norm(v) for v in rng.normal(size=(20, 3))]
    centres = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(centres, centres)            # [row = texel y, column = texel x]
    skipped = partial = 0
    for n in facings:
        for f, up in CUBE_FACES:
            r = np.cross(f, up) / np.linalg.norm(np.cross(f, up))
            u = np.cross(r, f)
            d = x[..., None] * r + y[..., None] * u + f
            front = d @ n > 0.0
            rect = front_texels(f, up, n, size)
            if rect is None:
                assert not front.any()
                skipped += 1
                continue
            x0, y0, x1, y1 = rect
            inside = np.zeros((size, size), bool)
            inside[y0:y1, x0:x1] = True
            assert not (front & ~inside).any()
            m = FRONT_MARGIN - 1          # the rectangle less its margin, where not at the face's edge
            core = np.zeros((size, size), bool)
            core[y0 + m if y0 else 0:y1 - m if y1 < size else size,
                 x0 + m if x0 else 0:x1 - m if x1 < size else size] = True
            assert not (front & ~core).any()
            partial += inside.sum() < size * size
    assert skipped >= 3 and partial >= 12      # each kind of face was met


def test_shadow_maps_drawn_only_where_a_one_sided_light_shines_change_no_pixel(monkeypatch):
    """An area light tilted from the side: Diffuse Direct with the cube faces' front texels alone
    drawn equals the one with whole faces drawn (front_texels replaced), pixel for pixel."""
    from gi_addon.gpu import shadows
    scene = open_sample("lights_area_rectangle")
    scene.gi_addon.indirect_light = False
    light = next(o for o in scene.objects if o.type == 'LIGHT')
    light.rotation_euler = (1.4, -0.4, 0.3)     # shining half across the floor
    ours = render_passes(scene, 64, 48)["Diffuse Direct"][..., :3]
    monkeypatch.setattr(shadows, "front_texels", lambda f, up, facing, size: (0, 0, size, size))
    whole = render_passes(scene, 64, 48)["Diffuse Direct"][..., :3]
    assert whole.max() > 0.05 and (whole < 1e-4).mean() > 0.05     # lit, and some of it behind
    np.testing.assert_allclose(ours, whole, rtol=0, atol=1e-6)
