"""Renders the committed Cycles references in tests/references/<scene>.exr, and their README.

    .venv/bin/python tests/references/make_references.py [scene ...]

Light scenes (`lights_*`): 96×72, 1024 samples, no adaptive sampling, no denoising, seed 0,
Blender's default pixel filter (Blackman-Harris, 1.5 px), max_bounces 0 (Diffuse Direct does
not depend on bounces, and Combined is then exactly Diffuse Direct × Diffuse Color); passes
Combined, Diffuse Direct, Diffuse Color, Depth.
Camera scenes (`camera_*`): the scene's resolution at 30 % (100 % for the 160×90 one), 1 sample,
filter width 0.01 px; passes Depth and Object Index. Cycles writes both from the first sample
only (film_write_data_passes: `sample == 0`, overwrite, not accumulated), so more samples change
nothing; the first sample's ray passes through the pixel centre, so the maps are unfiltered
point samples at (x + 0.5, y + 0.5), with Depth = camera-space z distance and 1e10 where the
ray misses.
Files are written with tests/exr_io.py.write_small_exr: colour in half float, Depth and Object
Index in float32, ZIP compression; rows top to bottom.
"""
from __future__ import annotations

import os
import platform
import sys
import tempfile
import time

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.path.join(ROOT, "sample_scenes"))

import build  # noqa: E402  (sample_scenes/build.py)
from cycles_render import render_cycles  # noqa: E402
from exr_io import write_small_exr  # noqa: E402

LIGHT_SAMPLES = 1024
LIGHT_RESOLUTION = (96, 72)
LIGHT_PASSES = ["Combined", "Diffuse Direct", "Diffuse Color", "Depth"]
CAMERA_SAMPLES = 1
CAMERA_PASSES = ["Depth", "Object Index"]
CAMERA_FILTER_WIDTH = 0.01


def reference_jobs():
    """(scene name, render_cycles keyword arguments) for every reference."""
    jobs = []
    for kind in build.LIGHT_KINDS:
        jobs.append(("lights_" + kind, dict(
            samples=LIGHT_SAMPLES, passes=LIGHT_PASSES, resolution=LIGHT_RESOLUTION,
            resolution_percentage=100, max_bounces=0)))
    for kind in build.CAMERA_KINDS:
        jobs.append(("camera_" + kind, dict(
            samples=CAMERA_SAMPLES, passes=CAMERA_PASSES, filter_width=CAMERA_FILTER_WIDTH,
            resolution_percentage=100 if kind == "nonsquare" else 30, max_bounces=0)))
    return jobs


def render_reference(name: str, settings: dict, tmp_dir: str) -> dict:
    scene = build.builder(name)()
    passes = render_cycles(scene, out_path=os.path.join(tmp_dir, name + ".exr"), **settings)
    seconds = passes.pop("_render_seconds")
    keep = {p: passes[p] for p in settings["passes"]}
    if "Combined" in keep:
        keep["Combined"] = keep["Combined"][:, :, :3]
    path = os.path.join(HERE, name + ".exr")
    write_small_exr(path, keep)
    height, width = next(iter(keep.values())).shape[:2]
    return dict(name=name, seconds=seconds, width=width, height=height,
                samples=settings["samples"], passes=list(keep),
                kib=os.path.getsize(path) / 1024)


README_HEAD = """# Cycles references

Made by `make_references.py` in this folder (`.venv/bin/python tests/references/make_references.py`),
with bpy {bpy_version} (Cycles on the CPU, {cpu}), from the scenes of `sample_scenes/build.py`.
Read them with `tests/exr_io.py.read_multilayer_exr`: {{pass: (h, w, c) float32}}, row 0 at the
top.

- `lights_*`: {light_w}×{light_h}, {light_spp} samples, adaptive sampling off, denoising off,
  seed 0, pixel filter Blackman-Harris 1.5 px (Blender's default), max_bounces 0, so Combined is
  exactly Diffuse Direct × Diffuse Color (direct light only; the world is black).
  Passes: {light_passes}. Colour stored as half float.
- `camera_*`: the scene's resolution at 30 % (160×90 `camera_nonsquare` at 100 %), {cam_spp}
  sample, filter width {cam_fw} px. Passes: {cam_passes}, float32. Cycles writes Depth and
  Object Index from the first sample only (overwrite, no filtering or averaging), and that
  sample's ray goes through the pixel centre, so these are point samples at (x + ½, y + ½):
  Depth is the camera-space z distance of the first hit, 1e10 where the ray misses; Object
  Index is the hit object's `pass_index`, 0 on the background. Checked with bpy 5.0.1 on
  `camera_perspective` at 96×72: on the backdrop, Depth equals the z of the analytic ray through
  the pixel centre to 1e-6 m (filter width 0.01) and to 7e-6 m (default 1.5 px filter, depth
  about 9.5 m); seed 0 vs 1 and 1 vs 16 samples give bit-identical Depth and Object Index. So
  the default filter does not blur these passes either; the small width only makes the centre
  exact.

Noise in a reference counts against the renderer compared with it (docs/design.md, How results are compared): 1024 samples is
the minimum for thresholds, use 4096 for headline figures.

| scene | size | samples | passes | render time (s) | file (KiB) |
|---|---|---|---|---|---|
"""


def write_readme(rows, total_seconds):
    text = README_HEAD.format(
        bpy_version=bpy.app.version_string,
        cpu=f"{os.cpu_count()} cores, {platform.machine()}",
        light_w=LIGHT_RESOLUTION[0], light_h=LIGHT_RESOLUTION[1], light_spp=LIGHT_SAMPLES,
        light_passes=", ".join(LIGHT_PASSES), cam_spp=CAMERA_SAMPLES,
        cam_fw=CAMERA_FILTER_WIDTH, cam_passes=", ".join(CAMERA_PASSES))
    for row in rows:
        text += (f"| {row['name']} | {row['width']}×{row['height']} | {row['samples']} | "
                 f"{', '.join(row['passes'])} | {row['seconds']:.2f} | {row['kib']:.0f} |\n")
    text += (f"\nTotal render time {total_seconds:.0f} s on a machine shared with other "
             f"jobs (times are wall clock of `bpy.ops.render.render`).\n")
    with open(os.path.join(HERE, "README.md"), "w", encoding="utf-8") as f:
        f.write(text)


def main(argv):
    jobs = reference_jobs()
    if argv:
        jobs = [j for j in jobs if j[0] in argv]
    rows = []
    with tempfile.TemporaryDirectory() as tmp_dir:
        for name, settings in jobs:
            start = time.perf_counter()
            row = render_reference(name, settings, tmp_dir)
            rows.append(row)
            print(f"{name}: {row['width']}x{row['height']} {row['samples']} spp "
                  f"{row['seconds']:.1f} s render, {time.perf_counter() - start:.1f} s total, "
                  f"{row['kib']:.0f} KiB", flush=True)
    if not argv:
        write_readme(rows, sum(r["seconds"] for r in rows))


if __name__ == "__main__":
    main(sys.argv[1:])
