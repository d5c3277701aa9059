"""Fresnel in the render: a polished sphere of each measured metal under a uniform white world
and one point light; our glossy light against Cycles' (Metallic BSDF, Physical Conductor,
roughness 0; references at 1024 spp made by tests/references/make_metal_references.py).

With roughness 0 and a uniform world the glossy radiance is F(θ) times the world radiance at
every pixel, so the image is a map of the Fresnel curve: Schlick's error near grazing shows,
and the better models remove it.
"""
from __future__ import annotations

import numpy as np
import pytest

from engine_render import reference, render_passes
from gi_addon.core import metals
from image_metrics import combined_from_passes, rel_mse
from sample_scenes.metal_spheres import build_metal_sphere

# Measured with the preview preset (64×64): every metal passes the relMSE bound with the exact
# model. Mean |error| on grazing pixels (cos θ < 0.55) against Cycles, exact / Schlick / fitted:
# iron 0.00034 / 0.088 / 0.00039, chromium 0.00036 / 0.096 / 0.00066,
# aluminium 0.00034 / 0.048 / 0.0010.
REL_MSE_BOUND = 5e-4


def sphere_render(name, model):
    n, k = metals.preset(name)
    scene = build_metal_sphere(n, k)
    scene.gi_addon.fresnel_model = model
    return render_passes(scene)


def glossy(passes):
    return combined_from_passes(passes)


@pytest.fixture(scope="module")
def renders():
    out = {}
    for name in metals.PRESET_NAMES:
        out[(name, 'exact')] = sphere_render(name, 'exact')
    for name in ("iron", "chromium", "aluminium"):
        for model in ('schlick', 'fitted'):
            out[(name, model)] = sphere_render(name, model)
    return out


def masks(ours):
    normal = ours["Normal"][..., :3]
    covered = np.linalg.norm(normal, axis=-1) > 0.99          # away from the silhouette
    cos_view = np.abs(normal[..., 1])                        # camera looks along +Y
    return covered, covered & (cos_view < 0.55)


@pytest.mark.slow
@pytest.mark.parametrize("name", metals.PRESET_NAMES)
def test_polished_metal_glossy_matches_cycles(renders, name):
    ours = renders[(name, 'exact')]
    ref = reference(f"metal_{name}")
    covered, _ = masks(ours)
    assert covered.sum() > 1000
    ours_rgb = ours["Combined"][..., :3]
    ref_rgb = glossy(ref)
    assert rel_mse(ours_rgb, ref_rgb, covered) < REL_MSE_BOUND
    # Colour of the metal at normal incidence: the centre pixels.
    centre = ours_rgb[28:36, 28:36].mean(axis=(0, 1))
    np.testing.assert_allclose(centre, ref_rgb[28:36, 28:36].mean(axis=(0, 1)), rtol=0.02)


@pytest.mark.parametrize("name", ("iron", "chromium", "aluminium"))
@pytest.mark.slow
def test_schlick_error_at_grazing_is_visible_and_better_models_remove_it(renders, name):
    ref = glossy(reference(f"metal_{name}"))
    _, grazing = masks(renders[(name, 'exact')])
    assert grazing.sum() > 50
    err = {model: np.abs(renders[(name, model)]["Combined"][..., :3] - ref)[grazing].mean()
           for model in ('exact', 'schlick', 'fitted')}
    assert err['schlick'] > 0.03 and err['schlick'] > 20.0 * err['exact'], err
    assert err['fitted'] < 0.003, err
