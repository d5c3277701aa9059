"""The time limit, measured: on each sample scene with full global illumination, the final preset
under limits of --limits seconds, each frame's seconds against its limit and its error against
Cycles converged.

For each scene at --size (default 200×150) and limit T: the frame is rendered once (compiling
what the chosen point needs), then again, timed, with nothing kept from the one before and the
process's learnt corrections forgotten each time, so every frame is chosen by the shipped cost
model alone (a process's first frame on this machine). Time: the frame's seconds as the limit
counts them (engine stages, compiling programs, export and writing left out). Error: FLIP and
relMSE of Combined against Cycles at --truth samples.

    .venv/bin/python bench/time_limit.py [--size 200x150] [--truth 512] [--limits 0.5,1,2,4,8,16]

Writes bench/results/time_limit.{md,json}. Mesa llvmpipe on this machine's CPU cores.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import gi_addon  # noqa: E402
from cycles_render import render_cycles  # noqa: E402
from engine_render import open_sample, render_passes  # noqa: E402
from gi_addon import cost, engine  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402

RESULTS = ROOT / "bench" / "results"
SCENES = ("cornell_metals", "diffuse_room", "world_hdri", "rough_metals_hdri", "mirror_box_open",
          "metal_sun_sky")
TOLERANCE = 1.2         # a frame within 1.2 T meets its limit (the bound)


def _render(name, size, limit, forget):
    scene = open_sample(name, size)
    scene.gi_addon.preset = 'FINAL'
    scene.gi_addon.time_limit = limit
    engine._FRAME_CACHE.clear()
    if forget:
        cost.forget()
        engine._LIMITED.clear()
    passes = render_passes(scene)
    r = engine.last_render
    return passes["Combined"][..., :3], sum(cost.measured_stages(r["timings"]).values()), r["plan"]["time_limit"]


def _limited(name, size, limit):
    """[(Combined, seconds, the choice)] of a first frame, chosen by the shipped model alone,
    and of a second frame in the same process, chosen with what the first taught it (and kept
    at the first's point unless a better one fits with room to spare: cost.STICK)."""
    _render(name, size, limit, True)        # compiles what the chosen point needs
    first = _render(name, size, limit, True)
    return [first, _render(name, size, limit, False)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="200x150")
    ap.add_argument("--truth", type=int, default=512)
    ap.add_argument("--limits", default="0.5,1,2,4,8,16")
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    limits = [float(v) for v in args.limits.split(",")]
    gi_addon.register()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in [n for n in args.scenes.split(",") if n]:
            truth = render_cycles(open_sample(name, size), args.truth, f"{tmp}/{name}.exr")["Combined"][..., :3]
            rows = []
            for limit in limits:
                for k, (image, seconds, chosen) in enumerate(_limited(name, size, limit)):
                    rows.append({"limit": limit, "frame": k + 1, "seconds": seconds, "chose": chosen["chose"],
                                 "predicted": chosen["predicted"], "margin": chosen["margin"], "kept": chosen.get("kept", False),
                                 "fits": chosen["fits"], "flip": flip_ldr(image, truth),
                                 "rel_mse": rel_mse(image, truth)})
                    print(name, json.dumps(rows[-1]), flush=True)
            results[name] = rows
    RESULTS.mkdir(parents=True, exist_ok=True)
    machine = f"{platform.machine()}, Mesa llvmpipe"
    (RESULTS / "time_limit.json").write_text(json.dumps(
        {"size": list(size), "truth": args.truth, "machine": machine, "scenes": results}, indent=1) + "\n")
    lines = [f"# The time limit on the sample scenes ({size[0]}×{size[1]}; {machine})", "",
             f"The final preset under each limit; Cycles at {args.truth} samples as the truth. Seconds as the "
             "limit counts them (export, writing and compiling programs left out), with nothing kept from "
             "the frame before. Frame 1: a process's first frame, chosen by the shipped cost model and its "
             "margin alone; frame 2: the next frame of the same process, chosen with what frame 1 taught it "
             "(bench/time_limit.py).", ""]
    for frame in (1, 2):
        rows = [r for rs in results.values() for r in rs if r["frame"] == frame]
        met = [r for r in rows if r["fits"]]
        within = sum(r["seconds"] <= TOLERANCE * r["limit"] for r in met)
        worst = max((r["seconds"] / r["limit"] for r in met), default=float("nan"))
        used = np.median([r["seconds"] / r["limit"] for r in met]) if met else float("nan")
        falls = sum(all(b["flip"] <= a["flip"] + 0.002 for a, b in zip(rs, rs[1:]))
                    for rs in ([r for r in v if r["frame"] == frame] for v in results.values()))
        lines += [f"- Frame {frame}: a point predicted to fit for {len(met)} of {len(rows)} limits; within "
                  f"{TOLERANCE} T: {within} of {len(met)} (the slowest at {worst:.2f} T, the median "
                  f"{used:.2f} T); FLIP falls (or stays within 0.002) as the limit grows on {falls} of "
                  f"{len(results)} scenes."]
    lines += ["", "| scene | limit (s) | frame | chose | predicted (s) × margin | took (s) | took / limit | FLIP | relMSE |",
              "|---|---|---|---|---|---|---|---|---|"]
    for name, rs in results.items():
        for r in rs:
            lines.append(f"| {name} | {r['limit']:g} | {r['frame']} | {r['chose']}{'' if r['fits'] else ' (none fits)'} | "
                         f"{r['predicted']:.2f} × {r['margin']:.2f} | {r['seconds']:.2f} | "
                         f"{r['seconds'] / r['limit']:.2f} | {r['flip']:.4f} | {r['rel_mse']:.4f} |")
    (RESULTS / "time_limit.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:8]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
