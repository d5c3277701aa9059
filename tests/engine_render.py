"""Render a scene with Localized GI in-process and read its passes back (for tests and bench)."""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from gi_addon import engine
from image_metrics import interior
from exr_io import read_multilayer_exr
from helpers import render_result_passes

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_SCENES = ROOT / "sample_scenes"
REFERENCES = ROOT / "tests" / "references"


def open_sample(name: str, size=None):
    """A sample scene opened from its committed .blend; with size (w, h), rendered at it (100 %)."""
    bpy.ops.wm.open_mainfile(filepath=str(SAMPLE_SCENES / f"{name}.blend"), load_ui=False)
    scene = bpy.context.scene
    if size is not None:
        scene.render.resolution_x, scene.render.resolution_y = size
        scene.render.resolution_percentage = 100
    return scene


def render_exported(exported, quality, size):
    """One frame of an exported scene (pipeline.render_frame in a GPU context, filter 1.5, opaque)
    and its wall seconds: (frame, passes RGB with row 0 at the top, seconds)."""
    import time
    from gi_addon import pipeline
    from gi_addon.frame import RenderSettings
    from gpu_context import run_in_gpu_context
    settings = RenderSettings(size[0], size[1], 1.5, False)
    start = time.perf_counter()
    frame = run_in_gpu_context(pipeline.render_frame, exported, quality, settings)
    seconds = time.perf_counter() - start
    return frame, {k: np.flipud(v)[..., :3] for k, v in frame.passes.items()}, seconds


def open_scaled(name: str, scale: float):
    """A sample scene with every object scaled about the origin by `scale`: the lamps' power by
    scale², so their radiance stays, and the camera's clipping with it."""
    from mathutils import Matrix
    scene = open_sample(name)
    m = Matrix.Scale(scale, 4)
    for obj in scene.objects:
        obj.matrix_world = m @ obj.matrix_world
        if obj.type == 'LIGHT':
            obj.data.energy *= scale * scale
        if obj.type == 'CAMERA':
            obj.data.clip_start *= scale
            obj.data.clip_end *= scale
    bpy.context.view_layer.update()
    return scene


def render_passes(scene, width=None, height=None, percentage=100, preset=None) -> dict[str, np.ndarray]:
    """Render `scene` with our engine; {pass: (h, w, c) float32, row 0 at the top}."""
    scene.render.engine = engine.ENGINE_ID
    if width is not None:
        scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = percentage
    if preset:
        scene.gi_addon.preset = preset
    engine.enable_all_passes(scene.view_layers[0])
    bpy.ops.render.render(write_still=False, scene=scene.name)
    status = engine.last_render.get("status")
    assert status == "FINISHED", engine.last_render.get("message")
    return render_result_passes(scene=scene)


def direct_light_pair(scene, exr_path, passes, samples: int = 256) -> tuple[dict, dict]:
    """(ours, Cycles') passes of `scene`'s direct light: Cycles with no bounces at `samples`
    (written to exr_path), ours with the indirect light off; Cycles renders first, as it changes
    the render engine."""
    from cycles_render import render_cycles
    ref = render_cycles(scene, samples, str(exr_path), passes=passes, max_bounces=0)
    scene.gi_addon.indirect_light = False
    return render_passes(scene), ref


def reference(name: str) -> dict[str, np.ndarray]:
    return read_multilayer_exr(str(REFERENCES / f"{name}.exr"))


HIGHLIGHT = 5.0   # a light pass this bright is a lamp's highlight, found or missed by one sample


def glossy_pixels(ours: dict, ref: dict, indices, radius: int = 1, colour: float = 0.1,
                  light_pass: str = "Glossy Indirect") -> np.ndarray:
    """(h, w) bool: the pixels of the objects with pass indices `indices` where both images
    show them, `radius` px inside their silhouettes, with Glossy Color above `colour` in both and
    `light_pass` below HIGHLIGHT in both."""
    index = np.rint(ref["Object Index"][..., 0])
    return (np.isin(index, list(np.atleast_1d(indices))) & interior(index, radius)
            & (np.rint(ours["Object Index"][..., 0]) == index)
            & (ref["Glossy Color"][..., :3].max(-1) > colour) & (ours["Glossy Color"][..., :3].max(-1) > colour)
            & (ref[light_pass][..., :3].max(-1) < HIGHLIGHT) & (ours[light_pass][..., :3].max(-1) < HIGHLIGHT))
