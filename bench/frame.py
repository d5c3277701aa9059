"""Where a frame's time goes, before and after the frame was rebuilt (issue 8), in one run.

For the Cornell room (area light, three metals, two mirrors) and world_hdri (a real HDRI and a
point light), at the default and final presets, it renders a frame with this checkout and with
an older commit (default: b0b81f5, the last before the rebuild), checked out into a temporary
git worktree beside this one, each in its own process of this same Python with the bpy module.
Every frame is a first frame: the capture cache is cleared, and both commits compile their
shaders per frame. Stage timings (upload, shadows, captures, shading, film, write) are the
medians over the repeats, wall time that of bpy.ops.render.render. Error is measured against the
Cycles references (tests/references/passes_<scene>.exr, 1024 samples, 128×96, one bounce) at
their size, on Combined less Cycles' Diffuse Indirect (which neither commit has yet: the light
both model), as relMSE and FLIP, and per pass for Diffuse Direct (diffuse pixels).

    .venv/bin/python bench/frame.py [--old COMMIT] [--repeats 3] [--size 256x192]

Writes bench/results/frame.md and bench/results/frame.json. Timings are Mesa llvmpipe on the
machine's CPU cores: read them as ratios between the two commits measured here.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
SCENES = ("cornell_metals", "world_hdri")
PRESETS = ("preview", "final")
DEFAULT_OLD = "b0b81f54eaf3d08efe4a48221fe2d6e07e2e976d"
STAGES = ("upload", "shadows", "captures", "shading", "film", "write")

_WORKER = r'''
import json, os, statistics, sys, tempfile, time
repo, blend, preset, width, height, repeats, exr = sys.argv[1:8]
sys.path.insert(0, repo)
import bpy
import gi_addon
from gi_addon import engine
gi_addon.register()

def render(w, h):
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = preset.upper()
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    engine.enable_all_passes(scene.view_layers[0])
    engine._FRAME_CACHE.clear()
    start = time.perf_counter()
    bpy.ops.render.render(write_still=False, scene=scene.name)
    wall = time.perf_counter() - start
    assert engine.last_render["status"] == "FINISHED", engine.last_render
    return scene, wall, dict(engine.last_render["timings"]), engine.last_render.get("plan", {})

runs = [render(int(width), int(height)) for _ in range(int(repeats))]
stages = {}
for name in {k for _, _, t, _ in runs for k in t}:
    stages[name] = statistics.median(t.get(name, 0.0) for _, _, t, _ in runs)
walls = [w for _, w, _, _ in runs]
plan = runs[-1][3]
scene, _, _, _ = render(128, 96)
settings = scene.render.image_settings
settings.media_type = 'MULTI_LAYER_IMAGE'
settings.file_format = 'OPEN_EXR_MULTILAYER'
settings.color_depth = '32'
bpy.data.images["Render Result"].save_render(filepath=exr, scene=scene)
print("RESULT " + json.dumps({"stages": stages, "wall": statistics.median(walls), "walls": walls,
                              "shadow_maps": plan.get("shadow_maps"),
                              "world_shadow_maps": plan.get("world_shadow_maps"),
                              "capture_rounds": plan.get("capture_rounds")}))
'''


def worker(repo: Path, scene: str, preset: str, size, repeats: int, exr: Path) -> dict:
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(_WORKER)
        script = f.name
    try:
        proc = subprocess.run([sys.executable, script, str(repo), str(REPO / "sample_scenes" / f"{scene}.blend"),
                               preset, str(size[0]), str(size[1]), str(repeats), str(exr)],
                              capture_output=True, text=True, timeout=3600)
    finally:
        os.unlink(script)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{repo} {scene} {preset} failed:\n{proc.stderr[-3000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def errors(exr: Path, scene: str) -> dict:
    sys.path.insert(0, str(REPO))
    sys.path.insert(0, str(REPO / "tests"))
    import numpy as np
    from image_metrics import flip_ldr, rel_mse
    from exr_io import read_multilayer_exr
    ours = read_multilayer_exr(str(exr))
    ref = read_multilayer_exr(str(REPO / "tests" / "references" / f"passes_{scene}.exr"))
    modelled = ref["Combined"][..., :3] - ref["Diffuse Indirect"][..., :3] * ref["Diffuse Color"][..., :3]
    combined = ours["Combined"][..., :3]
    diffuse = (ours["Diffuse Color"][..., :3].max(-1) > 0.05) & (ref["Diffuse Color"][..., :3].max(-1) > 0.05)
    return {"combined_rel_mse": rel_mse(combined, modelled), "combined_flip": flip_ldr(combined, modelled),
            "diffuse_direct_rel_mse": rel_mse(ours["Diffuse Direct"], ref["Diffuse Direct"], diffuse)}


def commit_of(path: Path) -> str:
    return subprocess.run(["git", "-C", str(path), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--old", default=DEFAULT_OLD)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--size", default="256x192")
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(old), args.old],
                       check=True, capture_output=True)
        try:
            variants = {"before": old, "after": REPO}
            for scene in SCENES:
                for preset in PRESETS:
                    for label, repo in variants.items():
                        exr = Path(tmp) / f"{label}_{scene}_{preset}.exr"
                        start = time.perf_counter()
                        r = worker(repo, scene, preset, size, args.repeats, exr)
                        r.update(errors(exr, scene), scene=scene, preset=preset, variant=label,
                                 commit=commit_of(repo))
                        runs.append(r)
                        print(f"{scene} {preset} {label}: {r['wall']:.2f} s "
                              f"({', '.join(f'{k} {v:.2f}' for k, v in r['stages'].items())}); "
                              f"relMSE {r['combined_rel_mse']:.4f} FLIP {r['combined_flip']:.4f} "
                              f"[{time.perf_counter() - start:.0f} s]", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(old)],
                           capture_output=True)
    result = {"size": list(size), "repeats": args.repeats, "machine": f"{os.cpu_count()} cores, "
              f"{platform.machine()}, Mesa llvmpipe", "runs": runs}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "frame.json").write_text(json.dumps(result, indent=1) + "\n")
    (RESULTS / "frame.md").write_text(markdown(result))
    print((RESULTS / "frame.md").read_text())
    return 0


def markdown(result: dict) -> str:
    runs = result["runs"]
    w, h = result["size"]
    lines = [f"# Frame stages before and after the rebuild ({w}×{h}, median of {result['repeats']}; "
             f"{result['machine']})", "",
             "Error: against Cycles 1024 spp at 128×96, Combined less Cycles' Diffuse Indirect.", "",
             "| scene | preset | commit | wall (s) | " + " | ".join(STAGES) +
             " | speed-up | relMSE | FLIP | Diffuse Direct relMSE |",
             "|---|---|---|---|" + "---|" * len(STAGES) + "---|---|---|---|"]
    for scene in SCENES:
        for preset in PRESETS:
            pair = {r["variant"]: r for r in runs if r["scene"] == scene and r["preset"] == preset}
            for label in ("before", "after"):
                r = pair[label]
                speed = pair["before"]["wall"] / r["wall"]
                lines.append(f"| {scene} | {preset} | {label} ({r['commit']}) | {r['wall']:.2f} | " +
                             " | ".join(f"{r['stages'].get(s, 0.0):.2f}" if s in r["stages"] else "–"
                                        for s in STAGES) +
                             f" | {speed:.2f}× | {r['combined_rel_mse']:.4f} | {r['combined_flip']:.4f} | "
                             f"{r['diffuse_direct_rel_mse']:.4f} |")
    after = [r for r in runs if r["variant"] == "after"]
    lines += ["", "What dominates now (share of the staged time, after):", ""]
    for r in after:
        total = sum(r["stages"].get(s, 0.0) for s in STAGES) or 1.0
        top = sorted(((r["stages"].get(s, 0.0) / total, s) for s in STAGES), reverse=True)[:2]
        lines.append(f"- {r['scene']} {r['preset']}: " + ", ".join(f"{s} {100 * f:.0f} %" for f, s in top))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
