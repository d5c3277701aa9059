"""Speed and accuracy of direct light against Cycles, per light type and quality preset.

For every lights_* sample scene at 96×72: Cycles at 1024 samples (timed in this run, CPU) as
the reference, and our engine at each preset (timed, the GPU context on whatever machine runs
this: llvmpipe on CPU-only machines). Writes bench/results/direct_light.md and .json: relMSE and
FLIP of Diffuse Direct, and the time ratio Cycles / ours. Run: .venv/bin/python bench/direct_light.py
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
from engine_render import open_sample, render_passes  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402

SCENES = ("point", "point_sized", "spot", "sun", "area_square", "area_rectangle", "area_disk",
          "area_ellipse")
PRESETS = ("DRAFT", "PREVIEW", "FINAL")
SIZE = (96, 72)


def main():
    gi_addon.register()
    rows = []
    for kind in SCENES:
        scene = open_sample(f"lights_{kind}")
        ref = render_cycles(scene, 1024, os.path.join(tempfile.gettempdir(), "bench_ref.exr"), passes=["Diffuse Direct"],
                            max_bounces=0, resolution=SIZE)
        cycles_s = ref.pop("_render_seconds")
        for preset in PRESETS:
            scene = open_sample(f"lights_{kind}")
            render_passes(scene, *SIZE, preset=preset)  # warm-up: shader compilation
            scene = open_sample(f"lights_{kind}")
            start = time.perf_counter()
            ours = render_passes(scene, *SIZE, preset=preset)
            ours_s = time.perf_counter() - start
            a, b = ours["Diffuse Direct"][..., :3], ref["Diffuse Direct"][..., :3]
            rows.append({"scene": f"lights_{kind}", "preset": preset.lower(),
                         "rel_mse": rel_mse(a, b), "flip": flip_ldr(a, b),
                         "seconds": ours_s, "cycles_seconds": cycles_s,
                         "speedup_vs_cycles_1024spp": cycles_s / ours_s})
            print(rows[-1], flush=True)
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "direct_light.json").write_text(json.dumps({"size": SIZE, "cycles_samples": 1024,
                                                       "rows": rows}, indent=1))
    lines = ["# Direct light against Cycles (1024 spp), 96×72, Diffuse Direct", "",
             "Times on this machine in the same run (our GPU passes on llvmpipe when no GPU).", "",
             "| scene | preset | relMSE | FLIP | ours (s) | Cycles (s) | speed-up |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['preset']} | {r['rel_mse']:.2e} | {r['flip']:.4f} | "
                     f"{r['seconds']:.2f} | {r['cycles_seconds']:.2f} | {r['speedup_vs_cycles_1024spp']:.1f}× |")
    (out / "direct_light.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
