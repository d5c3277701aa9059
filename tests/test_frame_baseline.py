"""Every sample scene at every preset renders as it did before the frame was rebuilt (issue 8).

tests/references/frame_baseline holds each scene's passes at 32×24 from commit b0b81f5, made by
tests/references/make_frame_baseline.py. Rendered with the sampling that commit used (captures
shade with the camera's shadow samples, all world shadow directions, glossy lobes occluded from
the world like the diffuse one, shadow maps spanning the scene, rough lobes seeing the world
only), every pass must agree to
relMSE < 1e-6, except the passes changed on purpose, which are held where the change cannot
reach:
- Diffuse Direct now follows Cycles' rule: the film divides the filtered light × colour by the
  filtered colour, and a pixel without a diffuse closure gets 0 (it held the irradiance). Where
  the diffuse colour is constant over a pixel's filter footprint, it is unchanged; where that
  colour is 0 throughout, it is now 0.
- Light a mirror finds on a surface is Glossy Indirect (it was Glossy Direct). Where the glossy
  colour is constant over the footprint, Glossy Direct + Glossy Indirect is the old Glossy Direct.
- Diffuse Indirect is new and 0 (rendered without the VPLs' indirect light, which came later).
- A glossy lobe sees an area light or a sun as the lobe integrated over the cap the light
  subtends (issue 24; it was a representative point, which gave 2-48 % of the highlight): in
  scenes with such a light, Glossy Direct is held by tests/test_light_shaders.py against the
  exact integral instead, and Combined only where no lobe is (Glossy Color 0 over the footprint).
- A sun's shadow directions stand for cones of it, each a soft shadow (issue 21): rendered with
  the cones closed (each direction one sharp shadow), as that commit rendered them.
- Adaptive shading (issue 23) lights a pixel whose supersamples see one surface once: rendered
  with it off, every supersample lit, as that commit lit them (tests/test_shading_rate.py holds
  it against Cycles).
"""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
import pytest

from gi_addon import pipeline
from gi_addon.frame import RenderSettings
from image_metrics import rel_mse
from gi_addon.core import lights, mesh_lights
from gi_addon.core.quality import preset
from gi_addon.export.depsgraph import export_scene
from gpu_context import run_in_gpu_context

BASELINE = Path(__file__).resolve().parent / "references" / "frame_baseline"
SCENES = Path(__file__).resolve().parents[1] / "sample_scenes"
FILES = sorted(BASELINE.glob("*.npz"))
UNCHANGED = ("Depth", "Normal", "Object Index", "Diffuse Color", "Glossy Color", "Emission",
             "Environment")
FOOTPRINT = 2        # pixels: the 1.5 px Blackman–Harris filter's reach, rounded up


def _render(name: str, preset_name: str) -> dict:
    bpy.ops.wm.open_mainfile(filepath=str(SCENES / f"{name}.blend"), load_ui=False)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    scene.render.resolution_percentage = 100
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    # The final preset as it was when the baseline was made (since redrawn: core/quality.py).
    base = preset(preset_name) if preset_name != "final" else \
        preset("final").with_(light_samples=36, cube_resolution=256, clusters=384)
    quality = base.with_(capture_light_samples=0, capture_world_samples=0,
                                        capture_shadow_resolution=0, world_samples_by_share=False,
                                        glossy_world_occlusion=False, shadow_cascades=0,
                                        world_cascades=0, fit_shadow_range=False,
                                        glossy_method="world", indirect_light=False,
                                        adaptive_shading=False)
    settings = RenderSettings(32, 24, float(scene.render.filter_size),
                              bool(scene.render.film_transparent))
    frame = run_in_gpu_context(pipeline.render_frame, exported, quality, settings)
    extended = any(e.kind in (lights.KIND_POLYGON, lights.KIND_DISC, lights.KIND_DISTANT)
                   for e in mesh_lights.scene_emitters(exported, quality.mesh_lights))
    # Rows top first, like the EXR.
    return {k: np.flipud(v) for k, v in frame.passes.items()}, extended


def _constant_over_footprint(image: np.ndarray) -> np.ndarray:
    """(h, w) pixels whose colour equals every pixel's within FOOTPRINT (edge pixels: False)."""
    h, w = image.shape[:2]
    out = np.zeros((h, w), bool)
    r = FOOTPRINT
    for y in range(r, h - r):
        for x in range(r, w - r):
            window = image[y - r:y + r + 1, x - r:x + r + 1, :3]
            out[y, x] = np.abs(window - image[y, x, :3]).max() <= 1e-6
    return out


# The draft preset of every scene is in the quick tier; the others are slow (up to 9 s each).
# The files are named by the presets as they are named now (at that commit: preview, default,
# high), with the values they had then.
@pytest.mark.parametrize("path", [pytest.param(p, marks=() if p.stem.endswith("-draft") else pytest.mark.slow)
                                  for p in FILES], ids=[p.stem for p in FILES])
def test_renders_as_before_the_frame_was_rebuilt(path, monkeypatch):
    monkeypatch.setattr(lights, "cone_spread", lambda emitter, count: 0.0)
    name, preset_name = path.stem.rsplit("-", 1)
    old = dict(np.load(path))
    new, extended = _render(name, preset_name)
    for p in UNCHANGED + (() if extended else ("Combined",)):
        a, b = new[p], old[p]
        if p == "Depth":   # 1e10 on the background: compare what a pixel sees, not its square
            a, b = np.minimum(a, 1e5), np.minimum(b, 1e5)
        assert rel_mse(a, b) < 1e-6, p

    diffuse_color = old["Diffuse Color"]
    constant = _constant_over_footprint(diffuse_color)
    lit = constant & (diffuse_color[..., :3].max(axis=-1) > 0.0)
    none = constant & (diffuse_color[..., :3].max(axis=-1) == 0.0)
    if lit.any():
        assert rel_mse(new["Diffuse Direct"], old["Diffuse Direct"], lit) < 1e-6
    assert np.all(new["Diffuse Direct"][none] == 0.0)

    glossy_constant = _constant_over_footprint(old["Glossy Color"])
    if extended:
        no_lobe = glossy_constant & (old["Glossy Color"][..., :3].max(axis=-1) == 0.0)
        assert no_lobe.any()
        assert rel_mse(new["Combined"], old["Combined"], no_lobe) < 1e-6
    elif glossy_constant.any():
        glossy = new["Glossy Direct"] + new["Glossy Indirect"]
        assert rel_mse(glossy, old["Glossy Direct"], glossy_constant) < 1e-6
    assert np.all(new["Diffuse Indirect"] == 0.0)


def test_the_baseline_covers_every_scene_of_that_commit_at_every_preset():
    stems = {p.stem for p in FILES}
    assert len(stems) == 17 * 3
    assert {s.rsplit("-", 1)[1] for s in stems} == {"draft", "preview", "final"}
    commits = {str(np.load(p)["commit"]) for p in FILES}
    assert commits == {"b0b81f54eaf3d08efe4a48221fe2d6e07e2e976d"}
