"""The cost model's calibration: frames of the sample scenes at every point of the quality ladder
and a few knobs moved, each stage's seconds against the work the plan gives it (gi_addon/cost.py).

For each scene and size, every point of ladder(final) and the preview preset with one knob moved
(KNOBS) is rendered once to compile what it needs (at the first size), then timed (a frame with nothing
kept from the one before; compiling programs taken out). The model is fitted to all of them
and written to gi_addon/data/cost_model.json (the model the engine ships); how well it predicts
is reported in-sample and leaving each scene out of the fit in turn (the prediction for a scene
the model has never seen).

    .venv/bin/python bench/cost_model.py [--scenes a,b] [--sizes 128x96,256x192]

Writes bench/results/cost_model.{md,json} and gi_addon/data/cost_model.json. The seconds are
this machine's (Mesa llvmpipe and its CPU cores): the engine corrects them by what its own
frames measure.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import gi_addon  # noqa: E402
from engine_render import open_sample, render_exported  # noqa: E402
from gi_addon import cost  # noqa: E402
from gi_addon.core import quality as q  # noqa: E402
from gi_addon.export.depsgraph import export_scene  # noqa: E402

RESULTS = ROOT / "bench" / "results"
SCENES = ("cornell_metals", "diffuse_room", "world_hdri", "rough_metals_hdri", "mirror_box_open",
          "metal_sun_sky")
KNOBS = (
    ("VPL interleave 1", {"vpl_interleave": 1}),
    ("light samples 36", {"light_samples": 36}),
    ("shadow resolution 1024", {"shadow_resolution": 1024}),
    ("cube resolution 256", {"cube_resolution": 256}),
)


def qualities():
    points = list(q.ladder(q.PRESETS["final"], "final"))
    points += [(label, q.PRESETS["preview"].with_(**knobs)) for label, knobs in KNOBS]
    return points


def measure(name: str, sizes) -> list[dict]:
    frames = []
    for n, size in enumerate(sizes):
        open_sample(name, size)
        exported = export_scene(bpy.context.evaluated_depsgraph_get())
        for label, quality in qualities():
            if n == 0:
                render_exported(exported, quality, size)         # compiles what it needs
            frame, _, seconds = render_exported(exported, quality, size)
            stages = cost.measured_stages(frame.timings)
            frames.append({"scene": name, "size": list(size), "setting": label,
                           "features": cost.features(exported, quality, *size),
                           "stages": stages, "seconds": sum(stages.values()),
                           "compile": frame.timings.get("compile", 0.0)})
            print(name, size, label, f"{frames[-1]['seconds']:.2f} s", flush=True)
    return frames


def ratios(model, frames) -> np.ndarray:
    return np.array([model.seconds(f["features"]) / max(f["seconds"], 1e-6) for f in frames])


def summary(r: np.ndarray) -> str:
    err = np.abs(np.log(r))
    return (f"median ×{np.exp(np.median(err)):.2f}, 90th percentile ×{np.exp(np.percentile(err, 90)):.2f}, "
            f"worst ×{np.exp(err.max()):.2f}; predicted/measured {r.min():.2f}–{r.max():.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--sizes", default="128x96,256x192")
    args = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    gi_addon.register()
    names = [n for n in args.scenes.split(",") if n]
    frames = [f for name in names for f in measure(name, sizes)]
    machine = f"{platform.machine()}, Mesa llvmpipe, {platform.system()}"
    model = cost.fit(frames, machine)
    inside = ratios(model, frames)
    held = []
    for name in names:
        others = [f for f in frames if f["scene"] != name]
        mine = [f for f in frames if f["scene"] == name]
        held.append(ratios(cost.fit(others), mine))
    held_all = np.concatenate(held)
    # How much slower than predicted a frame of an unseen scene may be: the 90th percentile.
    model = replace(model, margin=round(float(np.percentile(1.0 / held_all, 90)), 3))
    cost.MODEL_FILE.parent.mkdir(parents=True, exist_ok=True)
    cost.MODEL_FILE.write_text(json.dumps(model.as_dict(), indent=1) + "\n")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "cost_model.json").write_text(json.dumps(
        {"machine": machine, "model": model.as_dict(), "frames": frames,
         "in_sample": inside.tolist(), "held_out": held_all.tolist()}, indent=1) + "\n")
    lines = [f"# The cost model's calibration ({machine})", "",
             f"{len(frames)} frames: {len(names)} scenes × sizes {', '.join(f'{w}×{h}' for w, h in sizes)} × "
             f"{len(qualities())} settings (the ladder up to final and preview with one knob moved). "
             "Seconds: a frame with nothing kept from the one before, programs compiled beforehand and "
             "any compiling taken out.", "",
             f"- In sample: {summary(inside)}",
             f"- Each scene left out of the fit: {summary(held_all)}",
             f"- The margin a time limit holds predictions to (90th percentile of measured / predicted, "
             f"scenes left out): ×{model.margin:.2f}", "",
             "| scene | setting | size | measured (s) | predicted (s) | left out (s) |", "|---|---|---|---|---|---|"]
    k = 0
    for name, r in zip(names, held):
        for i, f in enumerate(f for f in frames if f["scene"] == name):
            lines.append(f"| {name} | {f['setting']} | {f['size'][0]}×{f['size'][1]} | {f['seconds']:.2f} | "
                         f"{model.seconds(f['features']):.2f} | {r[i] * f['seconds']:.2f} |")
            k += 1
    lines += ["", "Coefficients (seconds per unit of work):", ""]
    for stage, cs in model.coefficients.items():
        lines.append(f"- {stage}: " + (", ".join(f"{n} {c:.3g}" for n, c in cs.items()) or "0"))
    (RESULTS / "cost_model.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:6]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
