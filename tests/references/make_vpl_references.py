"""Cycles references of full global illumination, for the VPL benchmark (bench/vpl.py) and the
Cornell room's Combined in the README: the cornell_metals and diffuse_room sample scenes (the
committed .blend files, their own bounce settings: max bounces 8) at 128×96, 4096 samples, seed
0, adaptive sampling and denoising off, Blender's default pixel filter, Cycles on the CPU with
one thread. Passes as make_pass_references.PASSES, stored as tests/references/gi_<scene>.exr.
Prints each render's time. Run: .venv/bin/python tests/references/make_vpl_references.py [scene ...]"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402

from cycles_render import render_cycles  # noqa: E402
from gi_addon.io_exr import write_small_exr  # noqa: E402
from make_pass_references import PASSES, THREADS  # noqa: E402

SCENES = ("cornell_metals", "diffuse_room")
SIZE = (128, 96)
SAMPLES = 4096


def render_gi_reference(name: str, tmp_dir: str) -> float:
    bpy.ops.wm.open_mainfile(filepath=str(ROOT / "sample_scenes" / f"{name}.blend"), load_ui=False)
    scene = bpy.context.scene
    scene.render.threads_mode = "FIXED"
    scene.render.threads = THREADS
    passes = render_cycles(scene, SAMPLES, os.path.join(tmp_dir, name + ".exr"), passes=PASSES,
                           seed=0, resolution=SIZE, resolution_percentage=100)
    seconds = passes.pop("_render_seconds")
    keep = {p: passes[p] for p in PASSES}
    keep["Combined"] = keep["Combined"][:, :, :3]
    write_small_exr(str(ROOT / "tests" / "references" / f"gi_{name}.exr"), keep)
    return seconds


def main(argv):
    names = argv or SCENES
    with tempfile.TemporaryDirectory() as tmp_dir:
        for name in names:
            seconds = render_gi_reference(name, tmp_dir)
            print(f"{name}: {SIZE[0]}x{SIZE[1]} {SAMPLES} spp, full GI, {THREADS} thread, "
                  f"{seconds:.1f} s render", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
