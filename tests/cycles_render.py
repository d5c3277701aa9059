"""Rendering a scene with Cycles (CPU) in the running bpy and reading back its passes.

Used by the reference script and by tests that need a fresh ground truth. The render goes through
a multilayer EXR on disk (Blender 5.0: `media_type = 'MULTI_LAYER_IMAGE'` before `file_format`),
read back with `tests/exr_io.py.read_multilayer_exr`: arrays have row 0 at the top.

Not named `cycles.py`: the tests folder is on sys.path under pytest, and a module called `cycles`
there shadows Blender's Cycles add-on, which then fails to register (no 'CYCLES' engine).
"""
from __future__ import annotations

import os
import sys
import time

import bpy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from exr_io import read_multilayer_exr  # noqa: E402

# EXR pass name -> the view-layer switch that makes Cycles write it.
PASS_SWITCHES = {
    "Depth": "use_pass_z",
    "Normal": "use_pass_normal",
    "Object Index": "use_pass_object_index",
    "Diffuse Direct": "use_pass_diffuse_direct",
    "Diffuse Indirect": "use_pass_diffuse_indirect",
    "Diffuse Color": "use_pass_diffuse_color",
    "Glossy Direct": "use_pass_glossy_direct",
    "Glossy Indirect": "use_pass_glossy_indirect",
    "Glossy Color": "use_pass_glossy_color",
    "Transmission Direct": "use_pass_transmission_direct",
    "Transmission Indirect": "use_pass_transmission_indirect",
    "Transmission Color": "use_pass_transmission_color",
    "Emission": "use_pass_emit",
    "Environment": "use_pass_environment",
}


def render_cycles(scene: bpy.types.Scene, samples: int, out_path: str, passes=None, *,
                  seed: int = 0, max_bounces: int | None = None,
                  filter_width: float | None = None, resolution=None,
                  resolution_percentage: int | None = None, denoise: bool = False) -> dict:
    """Render `scene` with Cycles on the CPU into the multilayer EXR `out_path`.

    `passes` lists EXR pass names (keys of PASS_SWITCHES; "Combined" is always written); None
    keeps the view layer's passes as they are. Sampling is plain: adaptive sampling and
    denoising off (on with `denoise`: OpenImageDenoise, as Blender's default), fixed seed. `filter_width` None keeps the scene's pixel filter (Blender's
    default is Blackman-Harris 1.5 px). Returns {pass name: (h, w, c) float32} with an extra
    entry "_render_seconds" (a float) for the wall time of the render itself.
    """
    cycles = scene.cycles
    scene.render.engine = "CYCLES"
    cycles.device = "CPU"
    cycles.samples = samples
    cycles.use_adaptive_sampling = False
    cycles.adaptive_threshold = 0.0
    cycles.use_denoising = denoise
    if denoise:
        cycles.denoiser = "OPENIMAGEDENOISE"
    cycles.seed = seed
    cycles.use_animated_seed = False
    if max_bounces is not None:
        cycles.max_bounces = max_bounces
    if filter_width is not None:
        cycles.filter_width = filter_width
    if resolution is not None:
        scene.render.resolution_x, scene.render.resolution_y = resolution
    if resolution_percentage is not None:
        scene.render.resolution_percentage = resolution_percentage

    layer = scene.view_layers[0]
    if passes is not None:
        unknown = set(passes) - set(PASS_SWITCHES) - {"Combined"}
        if unknown:
            raise ValueError(f"unknown passes {sorted(unknown)}")
        for name, switch in PASS_SWITCHES.items():
            setattr(layer, switch, name in passes)
    layer.use_pass_combined = True

    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    settings.exr_codec = "ZIP"
    scene.render.use_file_extension = False
    out_path = os.path.abspath(out_path)
    scene.render.filepath = out_path

    start = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    seconds = time.perf_counter() - start
    if not os.path.exists(out_path):
        raise RuntimeError(f"Cycles wrote no file at {out_path}")
    result = read_multilayer_exr(out_path)
    if passes is not None:
        missing = (set(passes) | {"Combined"}) - set(result)
        if missing:
            raise RuntimeError(f"{out_path} lacks passes {sorted(missing)}")
    result["_render_seconds"] = seconds
    return result
