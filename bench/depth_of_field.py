"""Depth of field against Cycles: what each number of lens points costs and buys.

The camera_perspective sample scene (boxes, a sphere, a thin post and a backdrop at several
depths, a sun from the side) with Depth of Field on: f/0.03 on its 35 mm lens, focused on the
sphere, so the near box blurs over about 8 pixels and the backdrop over about 5; 96×72. Combined
with direct light only (our indirect light off) against Cycles at 2048 samples with no bounces
(Cycles' denoiser works on Combined), timed in this run: ours at the default preset with Lens Samples 1…64, the pinhole (Depth of Field off),
and Cycles with its denoiser at a few sample counts. Writes bench/results/depth_of_field.md and
.json. Run: .venv/bin/python bench/depth_of_field.py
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
REFERENCE_SAMPLES = 2048
LENS_SAMPLES = (1, 4, 8, 16, 32, 64)
DENOISED_SAMPLES = (4, 16, 64)


def dof_scene(on: bool = True):
    scene = load_build_module()._build_camera("perspective")
    dof = scene.camera.data.dof
    dof.use_dof, dof.focus_object, dof.aperture_fstop = on, bpy.data.objects["MidSphere"], FSTOP
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    return scene


def lit(passes):
    return passes["Combined"][..., :3]


def cycles(samples: int, denoise: bool, on: bool = True):
    ref = render_cycles(dof_scene(on), samples, os.path.join(tempfile.gettempdir(), "bench_dof.exr"),
                        passes=[], max_bounces=0, resolution=SIZE,
                        resolution_percentage=100, denoise=denoise)
    return ref, ref.pop("_render_seconds")


def ours(lens_samples: int | None):
    """(passes, seconds) at the default preset with Lens Samples `lens_samples` (None: Depth of
    Field off), after a warm-up render."""
    def once():
        scene = dof_scene(lens_samples is not None)
        scene.gi_addon.preset = 'CUSTOM'
        scene.gi_addon.indirect_light = False       # Cycles with no bounces
        if lens_samples is not None:
            scene.gi_addon.lens_samples = lens_samples
        start = time.perf_counter()
        passes = render_passes(scene)
        return passes, time.perf_counter() - start
    once()
    return once()


def main():
    gi_addon.register()
    reference, reference_s = cycles(REFERENCE_SAMPLES, False)
    pinhole_reference, _ = cycles(REFERENCE_SAMPLES, False, on=False)
    truth = lit(reference)
    rows = []

    def row(name, image, seconds):
        rows.append({"renderer": name, "rel_mse": rel_mse(image, truth), "flip": flip_ldr(image, truth),
                     "seconds": seconds, "speedup_vs_reference": reference_s / seconds})
        print(rows[-1], flush=True)

    passes, seconds = ours(None)
    row("Localized GI, Depth of Field off (the pinhole)", lit(passes), seconds)
    pinhole_error = rel_mse(lit(passes), lit(pinhole_reference))
    for k in LENS_SAMPLES:
        passes, seconds = ours(k)
        row(f"Localized GI, {k} lens samples", lit(passes), seconds)
    for n in DENOISED_SAMPLES:
        ref, seconds = cycles(n, True)
        row(f"Cycles + denoiser, {n} samples", lit(ref), seconds)
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "depth_of_field.json").write_text(json.dumps(
        {"size": SIZE, "fstop": FSTOP, "reference_samples": REFERENCE_SAMPLES,
         "reference_seconds": reference_s, "pinhole_against_pinhole_cycles": pinhole_error,
         "rows": rows}, indent=1))
    lines = [f"# Depth of field against Cycles ({REFERENCE_SAMPLES} spp), {SIZE[0]}×{SIZE[1]}",
             "",
             f"camera_perspective, f/{FSTOP} on 35 mm focused on the sphere, Combined of direct "
             "light (no bounces), default preset; this machine (2 cores, Mesa llvmpipe), times "
             f"in the same run (the reference: {reference_s:.1f} s). Our pinhole against Cycles' "
             f"pinhole, for scale: relMSE {pinhole_error:.2e}.", "",
             "| renderer | relMSE | FLIP | time (s) | speed-up vs reference |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['renderer']} | {r['rel_mse']:.2e} | {r['flip']:.4f} | {r['seconds']:.2f} | "
                     f"{r['speedup_vs_reference']:.1f}× |")
    (out / "depth_of_field.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
