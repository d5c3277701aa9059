"""Cycles references of every light and colour pass, for the per-pass tests: the cornell_metals,
metal_sun_sky, mirror_box_open, world_hdri and diffuse_room sample scenes (the committed .blend files) at
128×96, 1024 samples, and rough_metals and rough_metals_hdri at 192×144, 4096 samples; seed 0, adaptive sampling and denoising off, Blender's default pixel filter
(Blackman-Harris 1.5 px), max bounces 1 (Diffuse Indirect is one diffuse bounce, and Glossy
Indirect holds what a mirror shows of surfaces lit directly), Cycles on the CPU with one thread
(the machine's cores are shared). Passes: Combined (RGB), Diffuse and Glossy
Direct/Indirect/Color, Emission, Environment, Depth, Normal, Object Index, stored with
tests/exr_io.py.write_small_exr as tests/references/passes_<scene>.exr. Prints each render's time.
Run: .venv/bin/python tests/references/make_pass_references.py [scene ...]"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402

from cycles_render import PASS_SWITCHES, render_cycles  # noqa: E402
from exr_io import write_small_exr  # noqa: E402

SCENES = ("cornell_metals", "metal_sun_sky", "mirror_box_open", "world_hdri", "rough_metals",
          "rough_metals_hdri", "diffuse_room")
SIZE = (128, 96)
SAMPLES = 1024
# The glossy scenes (bench/glossy.py, tests/test_glossy_render.py): more pixels on the metals and
# 4096 samples, so the reference's noise stays well below the errors the methods are told by.
OVERRIDES = {"rough_metals": dict(size=(192, 144), samples=4096),
             "rough_metals_hdri": dict(size=(192, 144), samples=4096)}
MAX_BOUNCES = 1
THREADS = 1
PASSES = ["Combined", "Diffuse Direct", "Diffuse Indirect", "Diffuse Color", "Glossy Direct",
          "Glossy Indirect", "Glossy Color", "Emission", "Environment", "Depth", "Normal",
          "Object Index"]
assert set(PASSES) - {"Combined"} == set(PASS_SWITCHES)


def settings(name: str) -> tuple[tuple[int, int], int]:
    """(size, samples) of a scene's reference."""
    extra = OVERRIDES.get(name, {})
    return extra.get("size", SIZE), extra.get("samples", SAMPLES)


def render_pass_reference(name: str, tmp_dir: str, size=None, samples=None, max_bounces=MAX_BOUNCES,
                          prefix: str = "passes") -> dict:
    """Render sample scene `name` with Cycles and store its PASSES as
    tests/references/<prefix>_<name>.exr; size and samples default to settings(name), and
    max_bounces None keeps the scene's own Light Paths."""
    # The committed file, not a fresh build: world_hdri's image path is relative to it.
    bpy.ops.wm.open_mainfile(filepath=str(ROOT / "sample_scenes" / f"{name}.blend"),
                             load_ui=False)
    scene = bpy.context.scene
    scene.render.threads_mode = "FIXED"
    scene.render.threads = THREADS
    default_size, default_samples = settings(name)
    size, samples = size or default_size, samples or default_samples
    passes = render_cycles(scene, samples, os.path.join(tmp_dir, name + ".exr"), passes=PASSES,
                           seed=0, max_bounces=max_bounces, resolution=size,
                           resolution_percentage=100)
    seconds = passes.pop("_render_seconds")
    keep = {p: passes[p] for p in PASSES}
    keep["Combined"] = keep["Combined"][:, :, :3]   # opaque film: alpha is 1 everywhere
    path = ROOT / "tests" / "references" / f"{prefix}_{name}.exr"
    write_small_exr(str(path), keep)
    return dict(name=name, seconds=seconds, kib=path.stat().st_size / 1024, size=size, samples=samples)


def main(argv):
    names = argv or SCENES
    unknown = sorted(set(names) - set(SCENES))
    if unknown:
        raise SystemExit(f"unknown scenes {unknown}; known: {list(SCENES)}")
    with tempfile.TemporaryDirectory() as tmp_dir:
        for name in names:
            row = render_pass_reference(name, tmp_dir)
            print(f"{name}: {row['size'][0]}x{row['size'][1]} {row['samples']} spp, {THREADS} thread, "
                  f"{row['seconds']:.1f} s render, {row['kib']:.0f} KiB", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
