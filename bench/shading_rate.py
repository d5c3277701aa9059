"""Adaptive shading: what lighting each pixel once where its supersamples see one surface buys
and costs, on every sample scene, in one run.

For each sample scene (sample_scenes/*.blend, at --size, preview preset, full global
illumination): our frame with Adaptive Shading off (every supersample lit, as before it existed)
and on, each timed as a first frame (programs compiled, nothing kept: the frame cache cleared)
after a warm-up render of that mode, and compared with Cycles' converged render (--samples,
default 1024, its bounces as the scene has them) by relMSE and FLIP of Combined; Cycles at 16
samples timed in the same run. The share of pixels lit at every supersample (edges) and of the
samples the light passes shaded are from the frame's plan.

    .venv/bin/python bench/shading_rate.py [--size 200x150] [--samples 1024] [--scenes a,b]

Writes bench/results/shading_rate.md and .json. Timings are Mesa llvmpipe on this machine's
CPU cores: read them as ratios within the run.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

import gi_addon  # noqa: E402
from cycles_render import render_cycles  # noqa: E402
from engine_render import open_sample, render_passes  # noqa: E402
from gi_addon import engine  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402

RESULTS = ROOT / "bench" / "results"


def ours(name: str, size, adaptive: bool):
    """(Combined, seconds, plan) of a first frame with compiled programs."""
    for warm in (True, False):
        scene = open_sample(name, size)
        scene.gi_addon.adaptive_shading = adaptive
        engine._FRAME_CACHE.clear()
        start = time.perf_counter()
        passes = render_passes(scene, preset="PREVIEW")
        seconds = time.perf_counter() - start
    return passes["Combined"][..., :3], seconds, dict(engine.last_render.get("plan", {}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="200x150")
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--scenes", default="")
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    gi_addon.register()
    names = [n for n in args.scenes.split(",") if n] or sorted(p.stem for p in (ROOT / "sample_scenes").glob("*.blend"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            scene = open_sample(name, size)
            truth = render_cycles(scene, args.samples, f"{tmp}/{name}_truth.exr")["Combined"][..., :3]
            scene = open_sample(name, size)
            cycles16 = render_cycles(scene, 16, f"{tmp}/{name}_16.exr")
            row = {"scene": name, "cycles16_s": cycles16["_render_seconds"],
                   "cycles16_flip": flip_ldr(cycles16["Combined"][..., :3], truth)}
            for label, adaptive in (("full", False), ("adaptive", True)):
                image, seconds, plan = ours(name, size, adaptive)
                row[f"{label}_s"] = seconds
                row[f"{label}_relmse"] = rel_mse(image, truth)
                row[f"{label}_flip"] = flip_ldr(image, truth)
                if adaptive and "shading_rate" in plan:
                    r = plan["shading_rate"]
                    row["edge_share"] = r["edge"] / max(r["pixels"], 1)
                    row["slot_share"] = r["slots"] / max(r["samples"], 1)
            rows.append(row)
            print(json.dumps(row), flush=True)
    write(rows, size, args.samples)
    return 0


def write(rows, size, samples):
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {"size": list(size), "reference_samples": samples, "machine": f"{platform.machine()}, Mesa llvmpipe"}
    (RESULTS / "shading_rate.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    lines = [f"# Adaptive shading on every sample scene ({size[0]}×{size[1]}, preview preset; "
             f"{meta['machine']})", "",
             f"Error: Combined against Cycles {samples} spp at the same size. Time: a first frame "
             "with compiled programs (nothing kept between frames). Edges: pixels lit at every "
             "supersample; lit: the samples the light passes shaded, of the full grid's.", "",
             "| scene | full (s) | adaptive (s) | speed-up | full relMSE | adaptive relMSE | full FLIP | "
             "adaptive FLIP | edges | lit | Cycles 16 spp (s) | its FLIP |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['full_s']:.2f} | {r['adaptive_s']:.2f} | "
                     f"{r['full_s'] / r['adaptive_s']:.2f}× | {r['full_relmse']:.4f} | {r['adaptive_relmse']:.4f} | "
                     f"{r['full_flip']:.4f} | {r['adaptive_flip']:.4f} | {100 * r.get('edge_share', 0):.1f} % | "
                     f"{100 * r.get('slot_share', 1):.1f} % | {r['cycles16_s']:.2f} | {r['cycles16_flip']:.4f} |")
    full, fast = sum(r["full_s"] for r in rows), sum(r["adaptive_s"] for r in rows)
    worst = max(r["adaptive_flip"] - r["full_flip"] for r in rows)
    lines += ["", f"All scenes: {full:.1f} s → {fast:.1f} s ({full / fast:.2f}×); the largest FLIP "
              f"increase {worst:+.4f}; median speed-up "
              f"{np.median([r['full_s'] / r['adaptive_s'] for r in rows]):.2f}×."]
    (RESULTS / "shading_rate.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
