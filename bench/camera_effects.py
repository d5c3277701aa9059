"""Depth of field and motion blur against Cycles: what each number of lens points or shutter
times costs and buys.

Both on the camera_perspective sample scene (boxes, a sphere, a thin post and a backdrop at
several depths, a sun from the side), 96×72, Combined with direct light only (our indirect light
off) against Cycles at 2048 samples with no bounces (Cycles' denoiser works on Combined), timed
in this run:
- depth of field: f/0.03 on its 35 mm lens, focused on the sphere, so the near box blurs over
  about 8 pixels and the backdrop over about 5;
- motion blur: a shutter of 1 frame at frame 2 of `build.animate_camera_scene` (the sphere
  crossing a third of the frame, the near box turning).
Ours at the preview preset with Lens Samples or Shutter Samples 1…64, the effect off, and Cycles
with its denoiser at a few sample counts. Writes bench/results/camera_effects.md and .json.
Run: .venv/bin/python bench/camera_effects.py
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402

import gi_addon  # noqa: E402
from cycles_render import render_cycles  # noqa: E402
from engine_render import render_passes  # noqa: E402
from helpers import load_build_module  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402

SIZE = (96, 72)
FSTOP = 0.03
SHUTTER = 1.0
REFERENCE_SAMPLES = 2048
COUNTS = (1, 4, 8, 16, 32, 64)
DENOISED_SAMPLES = (4, 16, 64)


def depth_of_field(on: bool):
    scene = load_build_module()._build_camera("perspective")
    dof = scene.camera.data.dof
    dof.use_dof, dof.focus_object, dof.aperture_fstop = on, bpy.data.objects["MidSphere"], FSTOP
    return scene


def motion_blur(on: bool):
    build = load_build_module()
    scene = build.animate_camera_scene(build._build_camera("perspective"), "object")
    scene.render.use_motion_blur, scene.render.motion_blur_shutter = on, SHUTTER
    return scene


EFFECTS = {"depth of field": (depth_of_field, "lens_samples", "lens samples",
                              f"f/{FSTOP} on 35 mm focused on the sphere"),
           "motion blur": (motion_blur, "shutter_samples", "shutter times",
                           f"a shutter of {SHUTTER:g} frame, the sphere crossing a third of the frame")}


def sized(scene):
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    return scene


def cycles(make, samples: int, denoise: bool, on: bool = True):
    ref = render_cycles(sized(make(on)), samples, os.path.join(tempfile.gettempdir(), "bench_camera.exr"),
                        passes=[], max_bounces=0, resolution=SIZE, resolution_percentage=100,
                        denoise=denoise)
    return ref["Combined"][..., :3], ref.pop("_render_seconds")


def ours(make, knob: str, count: int | None):
    """(Combined, seconds) at the preview preset with `knob` = `count` (None: the effect off),
    after a warm-up render."""
    def once():
        scene = sized(make(count is not None))
        scene.gi_addon.preset = 'CUSTOM'
        scene.gi_addon.indirect_light = False       # Cycles with no bounces
        if count is not None:
            setattr(scene.gi_addon, knob, count)
        start = time.perf_counter()
        passes = render_passes(scene)
        return passes["Combined"][..., :3], time.perf_counter() - start
    once()
    return once()


def measure(name: str) -> dict:
    make, knob, words, what = EFFECTS[name]
    truth, reference_s = cycles(make, REFERENCE_SAMPLES, False)
    still_truth, _ = cycles(make, REFERENCE_SAMPLES, False, on=False)
    rows = []

    def row(renderer, image, seconds):
        rows.append({"renderer": renderer, "rel_mse": rel_mse(image, truth), "flip": flip_ldr(image, truth),
                     "seconds": seconds, "speedup_vs_reference": reference_s / seconds})
        print(name, rows[-1], flush=True)

    image, seconds = ours(make, knob, None)
    row(f"Localized GI, {name} off", image, seconds)
    off_error = rel_mse(image, still_truth)
    for k in COUNTS:
        row(f"Localized GI, {k} {words}", *ours(make, knob, k))
    for n in DENOISED_SAMPLES:
        row(f"Cycles + denoiser, {n} samples", *cycles(make, n, True))
    return {"what": what, "knob": knob, "reference_seconds": reference_s,
            "off_against_cycles_off": off_error, "rows": rows}


def main():
    gi_addon.register()
    results = {name: measure(name) for name in EFFECTS}
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "camera_effects.json").write_text(json.dumps(
        {"size": SIZE, "reference_samples": REFERENCE_SAMPLES, "effects": results}, indent=1))
    lines = [f"# Depth of field and motion blur against Cycles ({REFERENCE_SAMPLES} spp), {SIZE[0]}×{SIZE[1]}",
             "", "camera_perspective, Combined of direct light (no bounces), preview preset; this machine "
             "(2 cores, Mesa llvmpipe), times in the same run.", ""]
    for name, r in results.items():
        lines += [f"## {name.capitalize()}: {r['what']}", "",
                  f"Reference: {r['reference_seconds']:.1f} s. Ours with the effect off against Cycles "
                  f"with it off, for scale: relMSE {r['off_against_cycles_off']:.2e}.", "",
                  "| renderer | relMSE | FLIP | time (s) | speed-up vs reference |", "|---|---|---|---|---|"]
        for x in r["rows"]:
            lines.append(f"| {x['renderer']} | {x['rel_mse']:.2e} | {x['flip']:.4f} | {x['seconds']:.2f} | "
                         f"{x['speedup_vs_reference']:.1f}× |")
        lines.append("")
    (out / "camera_effects.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
