"""Glossy highlights of lights with extent against Cycles, over roughness and light size.

A floor of Glossy BSDF (GGX, white) under one light from the side, seen where it mirrors the
light: a 2:1 area light of 0.25 or 1.0 m, a 4 × 2 m panel 0.8 m above the floor close to
what it lights, the 1 m light seen from 0.3 m above the floor (grazing views), a disk of 1 m,
and a sphere light of radius 0.1 or 0.4 m, at roughness 0.1 to 1. Cycles renders Glossy Direct at 1024 samples with no bounces (the
reference, timed in this run); our engine renders it at the preview preset. Per case: relMSE
and FLIP of Glossy Direct on the floor, and the ratio of its mean to Cycles'.

With `--before PATH` (a checkout of an older commit, its own shaders beside its gi_addon), the
same cases are rendered by that engine too, in a second process, and both are written:
bench/results/glossy_lights.{md,json}. Run: .venv/bin/python bench/glossy_lights.py [--before PATH]
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENGINE_ROOT = Path(os.environ.get("GI_ENGINE_ROOT", ROOT))
sys.path.insert(0, str(ENGINE_ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

SIZE = (96, 72)
CYCLES_SAMPLES = 1024
ROUGHNESS = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0)
# (kind, size): 'area' a 2:1 rectangle from the side; 'panel' a 2:1 rectangle 4 m wide, 0.8 m
# above the floor and close to what it lights; 'grazing' the 1 m rectangle seen by a camera
# 0.3 m above the floor (views down to n·v 0.1); 'disk' a disk of that diameter from the side;
# 'sphere' a sphere light of that radius.
LIGHTS = (("area", 0.25), ("area", 1.0), ("panel", 4.0), ("grazing", 1.0), ("disk", 1.0), ("sphere", 0.1),
          ("sphere", 0.4))


def build(kind: str, size: float, roughness: float):
    from helpers import load_build_module
    build = load_build_module()
    scene = build.reset()
    build.set_world_color((0.0, 0.0, 0.0))
    mat = bpy.data.materials.new("Glossy")
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfGlossy")
    bsdf.distribution = "GGX"
    bsdf.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    build.add_quad("Floor", [(-4, -4, 0), (4, -4, 0), (4, 5, 0), (-4, 5, 0)], mat, pass_index=1)
    target = (0.3, 0.6, 0.0)
    if kind in ("area", "grazing"):
        build.add_light("Light", "AREA", 60.0 * size, (1.1, 2.2, 1.3), target, shape='RECTANGLE',
                        size=size, size_y=0.5 * size)
    elif kind == "disk":
        build.add_light("Light", "AREA", 60.0 * size, (1.1, 2.2, 1.3), target, shape='DISK', size=size)
    elif kind == "panel":
        build.add_light("Light", "AREA", 60.0 * size, (0.5, 1.9, 0.8), target, shape='RECTANGLE',
                        size=size, size_y=0.5 * size)
    else:
        build.add_light("Light", "POINT", 150.0, (1.1, 2.2, 1.3), shadow_soft_size=size)
    build.add_camera((-0.4, -3.2, 0.3 if kind == "grazing" else 1.4), target, lens=32.0)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    return scene


def render_ours() -> list[dict]:
    """Our Glossy Direct for every case, in this process's engine (GI_ENGINE_ROOT)."""
    import gi_addon
    from engine_render import render_passes
    gi_addon.register()
    rows = []
    for kind, size in LIGHTS:
        for roughness in ROUGHNESS:
            scene = build(kind, size, roughness)
            scene.gi_addon.indirect_light = False
            start = time.perf_counter()
            passes = render_passes(scene)
            rows.append({"glossy": passes["Glossy Direct"][..., :3].tolist(),
                         "seconds": time.perf_counter() - start})
    return rows


def main(argv):
    if "--ours-only" in argv:            # the second process: print our renders as JSON
        print("RESULT " + json.dumps(render_ours()))
        return
    from cycles_render import render_cycles
    from image_metrics import flip_ldr, interior, rel_mse
    before = None
    if "--before" in argv:
        path = argv[argv.index("--before") + 1]
        proc = subprocess.run([sys.executable, __file__, "--ours-only"], capture_output=True, text=True,
                              env={**os.environ, "GI_ENGINE_ROOT": path}, timeout=3000)
        line = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
        if not line:
            raise SystemExit(f"the engine at {path} rendered nothing:\n{proc.stderr[-3000:]}")
        before = json.loads(line[0][len("RESULT "):])
    ours = render_ours()
    rows = []
    case = 0
    for kind, size in LIGHTS:
        for roughness in ROUGHNESS:
            scene = build(kind, size, roughness)
            ref = render_cycles(scene, CYCLES_SAMPLES, os.path.join(tempfile.gettempdir(), "bench_glossy.exr"),
                                passes=["Glossy Direct", "Object Index"], max_bounces=0)
            index = np.rint(ref["Object Index"][..., 0])
            floor = interior(index, 2) & (index == 1)
            b = ref["Glossy Direct"][..., :3]
            row = {"light": kind, "size": size, "roughness": roughness,
                   "cycles_seconds": ref["_render_seconds"], "cycles_mean": float(b[floor].mean())}
            for label, renders in (("after", ours), ("before", before)):
                if renders is None:
                    continue
                a = np.asarray(renders[case]["glossy"], np.float32)
                row[label] = {"rel_mse": rel_mse(a, b, floor), "flip": flip_ldr(a, b),
                              "mean_ratio": float(a[floor].mean() / max(b[floor].mean(), 1e-12)),
                              "seconds": renders[case]["seconds"]}
            rows.append(row)
            print(row, flush=True)
            case += 1
    out = ROOT / "bench" / "results"
    (out / "glossy_lights.json").write_text(json.dumps({"size": SIZE, "cycles_samples": CYCLES_SAMPLES,
                                                        "rows": rows}, indent=1))
    (out / "glossy_lights.md").write_text(table(rows))


def table(rows) -> str:
    """The Markdown table of the rows (with the before column where they have one)."""
    before = all("before" in r for r in rows)
    lines = ["# Glossy highlights of lights with extent against Cycles", "",
             f"A Glossy BSDF floor (GGX) under one light, {SIZE[0]}×{SIZE[1]}, Glossy Direct on the floor "
             f"(two pixels inside its edges) against Cycles at {CYCLES_SAMPLES} samples with no bounces; "
             "preview preset. Written by bench/glossy_lights.py"
             + (", `before` an older checkout in the same run." if before else "."), "",
             "| light | roughness | Cycles mean | relMSE before → after | FLIP before → after | mean / Cycles' before → after |"
             if before else "| light | roughness | Cycles mean | relMSE | FLIP | mean / Cycles' |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        light = f"{r['light']} {r['size']:g} m"
        a = r["after"]
        if before:
            o = r["before"]
            lines.append(f"| {light} | {r['roughness']:g} | {r['cycles_mean']:.3f} | {o['rel_mse']:.1e} → "
                         f"**{a['rel_mse']:.1e}** | {o['flip']:.3f} → **{a['flip']:.3f}** | "
                         f"{o['mean_ratio']:.2f} → **{a['mean_ratio']:.2f}** |")
        else:
            lines.append(f"| {light} | {r['roughness']:g} | {r['cycles_mean']:.3f} | {a['rel_mse']:.1e} | "
                         f"{a['flip']:.3f} | {a['mean_ratio']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main(sys.argv[1:])
