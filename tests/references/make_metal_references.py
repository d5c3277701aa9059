"""Cycles references for the Fresnel render test: a polished sphere of each measured metal
(sample_scenes/metal_spheres.py) at 64×64, 1024 samples, Combined + Glossy passes, stored as
tests/references/metal_<name>.exr. Run: .venv/bin/python tests/references/make_metal_references.py"""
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
from gi_addon.core import metals  # noqa: E402
from exr_io import write_small_exr  # noqa: E402
from sample_scenes.metal_spheres import build_metal_sphere  # noqa: E402


def main():
    for name in metals.PRESET_NAMES:
        n, k = metals.preset(name)
        scene = build_metal_sphere(n, k)
        start = time.perf_counter()
        passes = render_cycles(scene, 1024, os.path.join(tempfile.gettempdir(), f"metal_{name}.exr"),
                               passes=["Glossy Direct", "Glossy Indirect", "Glossy Color", "Environment"],
                               max_bounces=4)
        seconds = time.perf_counter() - start
        passes.pop("_render_seconds", None)
        write_small_exr(str(ROOT / "tests" / "references" / f"metal_{name}.exr"), passes)
        print(f"{name}: {seconds:.1f} s")


if __name__ == "__main__":
    main()
