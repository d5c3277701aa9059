"""Scale against Cycles, in one run, each case in a fresh process of this Python:
- instances: geometry-node instances (a 12-triangle cube on each point of a grid), 10³, 10⁴ and
  10⁵ of them;
- triangles: one mesh of 10⁴, 10⁵ and 10⁶ triangles (a geometry-nodes grid, realized);
- images: one packed image of 1k², 4k² and 8k² texels on every surface's colour;
all on the lights_point sample scene at 320×240.

For each case: our export alone (export_scene), our F12 render with the draft preset (its
stage timings, export included) and its peak memory above the process's before it
(tests/memory_probe.py's high-water mark), then Cycles at 16 samples (CPU) in a process of its
own, its time and peak memory measured the same way.

    .venv/bin/python bench/scale.py [--cases instances:1000,triangles:10000,images:1024 ...]

Writes bench/results/scale.md and bench/results/scale.json. Not measured here: 10⁶ instances,
10⁷ triangles and 16k images (each several GB and minutes on this 2-core machine).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"

_WORKER = r'''
import json, sys, time
repo, kind, count, engine_name = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
sys.path[:0] = [repo, repo + "/tests"]
import memory_probe
memory_probe._no_huge_pages()
import bpy
import gi_addon
from gi_addon import engine
gi_addon.register()
import importlib.util
spec = importlib.util.spec_from_file_location("build", repo + "/sample_scenes/build.py")
build = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build)
scene = build.build_lights_point()
result = {"kind": kind, "count": count}
if kind in ("instances", "triangles"):
    holder = bpy.data.objects.new("Holder", bpy.data.meshes.new("Holder"))
    scene.collection.objects.link(holder)
    tree = bpy.data.node_groups.new("Geometry", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    grid = tree.nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Size X"].default_value = grid.inputs["Size Y"].default_value = 1.5
    out = tree.nodes.new("NodeGroupOutput")
    if kind == "instances":
        side = round(count ** 0.5)
        grid.inputs["Vertices X"].default_value = grid.inputs["Vertices Y"].default_value = side
        cube = tree.nodes.new("GeometryNodeMeshCube")
        cube.inputs["Size"].default_value = (0.3 / side,) * 3
        points = tree.nodes.new("GeometryNodeInstanceOnPoints")
        tree.links.new(grid.outputs["Mesh"], points.inputs["Points"])
        tree.links.new(cube.outputs["Mesh"], points.inputs["Instance"])
        tree.links.new(points.outputs["Instances"], out.inputs["Geometry"])
        result["instances"] = side * side
    else:                       # one mesh: a grid of 2 (side − 1)² triangles, above the floor
        side = round((count / 2) ** 0.5) + 1
        grid.inputs["Vertices X"].default_value = grid.inputs["Vertices Y"].default_value = side
        tree.links.new(grid.outputs["Mesh"], out.inputs["Geometry"])
        holder.location = (0.0, -0.8, 0.4)
        holder.rotation_euler = (0.5, 0.0, 0.3)
    holder.modifiers.new("Geometry", "NODES").node_group = tree
else:                           # one packed image, count² texels, on every surface's colour
    import numpy as np
    image = bpy.data.images.new("Big", count, count, alpha=False)
    y, x = np.mgrid[0:count, 0:count].astype(np.float32) / count
    pixels = np.stack([x, y, 0.5 + 0.5 * np.sin(40 * x * y), np.ones_like(x)], axis=-1)
    image.pixels.foreach_set(pixels.ravel())
    del pixels, x, y
    image.pack()
    for material in bpy.data.materials:
        if material.node_tree is None:
            continue
        bsdf = next((n for n in material.node_tree.nodes if n.type == 'BSDF_DIFFUSE'), None)
        if bsdf is not None:
            node = material.node_tree.nodes.new("ShaderNodeTexImage")
            node.image = image
            material.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Color"])
    result["texels"] = count * count
if engine_name == "ours":
    from gi_addon.export.depsgraph import export_scene
    t = time.perf_counter()
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    result["export"] = time.perf_counter() - t
    result["triangles"] = exported.triangle_count
    del exported
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = "DRAFT"
    memory_probe._warm_up(bpy, engine)
else:
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 16
    scene.cycles.device = "CPU"
with memory_probe.HighWaterMark() as memory:
    t = time.perf_counter()
    bpy.ops.render.render()
    result["wall"] = time.perf_counter() - t
result["memory"] = memory.peak - memory.before
if engine_name == "ours":
    result["status"] = engine.last_render.get("status")
    result["timings"] = engine.last_render.get("timings", {})
print("RESULT " + json.dumps(result), flush=True)
'''


CASES = ("instances:1000,instances:10000,instances:100000,triangles:10000,triangles:100000,"
         "triangles:1000000,images:1024,images:4096,images:8192")


def run(kind: str, count: int, engine: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _WORKER, str(REPO), kind, str(count), engine],
                          capture_output=True, text=True, timeout=3600)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    if not lines:
        raise RuntimeError(f"{engine} at {kind} {count}: exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def size_words(r: dict) -> str:
    o = r["ours"]
    if o["kind"] == "instances":
        return f"{o['instances']} instances"
    if o["kind"] == "triangles":
        return "one mesh"
    return f"a {o['count']}² image"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", default=CASES)
    args = parser.parse_args(argv)
    rows = []
    for case in args.cases.split(","):
        kind, count = case.split(":")
        ours, cycles = run(kind, int(count), "ours"), run(kind, int(count), "cycles")
        rows.append({"kind": kind, "ours": ours, "cycles": cycles})
        print(f"{case}: ours {ours['wall']:.2f} s ({ours['memory'] / 2**20:.0f} MiB), "
              f"export {ours['export']:.2f} s; Cycles {cycles['wall']:.2f} s ({cycles['memory'] / 2**20:.0f} MiB)",
              flush=True)
    machine = f"{os.cpu_count()} cores, {platform.machine()}, Mesa llvmpipe"
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "scale.json").write_text(json.dumps({"machine": machine, "rows": rows}, indent=1) + "\n")
    lines = [f"# Scale against Cycles: instances, triangles and images ({machine})", "",
             "Written by `bench/scale.py` (see its docstring). lights_point at 320×240 with geometry-node "
             "instances of a 12-triangle cube, one mesh of many triangles, or one packed image on every "
             "surface; ours: the draft preset; Cycles: 16 samples, CPU. Memory: the render's peak "
             "above the process's memory before it (kernel high-water mark).", "",
             "| case | triangles | ours: export (s) | ours: frame (s) | ours: memory (MiB) | "
             "Cycles (s) | Cycles memory (MiB) | time ratio | memory ratio | ours: stages |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        o, c = r["ours"], r["cycles"]
        stages = " · ".join(f"{k} {v:.2f}" for k, v in o["timings"].items() if k != "total")
        lines.append(f"| {size_words(r)} | {o['triangles']} | {o['export']:.2f} | {o['wall']:.2f} | "
                     f"{o['memory'] / 2**20:.0f} | {c['wall']:.2f} | {c['memory'] / 2**20:.0f} | "
                     f"{o['wall'] / c['wall']:.1f}× | {o['memory'] / max(c['memory'], 1):.1f}× | {stages} |")
    (RESULTS / "scale.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
