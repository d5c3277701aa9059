"""Cycles references for the mirror render tests: the mirror_box and mirror_box_open sample
scenes at 160×120, 4096 samples, max bounces 1 (camera → mirror → wall with the wall's direct
light: the light our captures hold until indirect light exists), Combined plus the Glossy,
Diffuse, Object Index and Environment passes, stored as tests/references/<scene>.exr.
Run: .venv/bin/python tests/references/make_mirror_references.py"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from cycles_render import render_cycles  # noqa: E402
from engine_render import open_sample  # noqa: E402
from exr_io import write_small_exr  # noqa: E402

SCENES = ("mirror_box", "mirror_box_open")
SIZE = (160, 120)
SAMPLES = 4096


def main():
    for name in SCENES:
        scene = open_sample(name)
        start = time.perf_counter()
        passes = render_cycles(scene, SAMPLES, os.path.join(tempfile.gettempdir(), f"mirror_{name}.exr"),
                               passes=["Glossy Direct", "Glossy Indirect", "Glossy Color",
                                       "Diffuse Direct", "Diffuse Color", "Environment",
                                       "Object Index"],
                               max_bounces=1, resolution=SIZE, resolution_percentage=100)
        passes.pop("_render_seconds", None)
        write_small_exr(str(ROOT / "tests" / "references" / f"{name}.exr"), passes)
        print(f"{name}: {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
