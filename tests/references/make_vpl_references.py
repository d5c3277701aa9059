"""Cycles references of full global illumination, for the VPL benchmark (bench/vpl.py) and the
Cornell room's Combined in the README: the cornell_metals and diffuse_room sample scenes (the
committed .blend files, their own bounce settings: max bounces 8) at 128×96, 4096 samples, seed
0, adaptive sampling and denoising off, Blender's default pixel filter, Cycles on the CPU with
one thread. Passes as make_pass_references.PASSES, stored as tests/references/gi_<scene>.exr.
Prints each render's time. Run: .venv/bin/python tests/references/make_vpl_references.py [scene ...]"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "references"))

from make_pass_references import THREADS, render_pass_reference  # noqa: E402

SCENES = ("cornell_metals", "diffuse_room")
SIZE = (128, 96)
SAMPLES = 4096


def main(argv):
    names = argv or SCENES
    with tempfile.TemporaryDirectory() as tmp_dir:
        for name in names:
            row = render_pass_reference(name, tmp_dir, SIZE, SAMPLES, max_bounces=None, prefix="gi")
            print(f"{name}: {SIZE[0]}x{SIZE[1]} {SAMPLES} spp, full GI, {THREADS} thread, "
                  f"{row['seconds']:.1f} s render", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
