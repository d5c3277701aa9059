"""Scale against Cycles: geometry-node instances (a 12-triangle cube on each point of a grid, on
the lights_point sample scene at 320×240), 10³, 10⁴ and 10⁵ of them, in one run.

For each count, in a fresh process of this Python each: our export alone (export_scene), our
F12 render with the preview preset (its stage timings, export included) and its peak memory
above the process's before it (tests/memory_probe.py's high-water mark), then Cycles at 16
samples (CPU) in a process of its own, its time and peak memory measured the same way.

    .venv/bin/python bench/scale.py [--counts 1000,10000,100000]

Writes bench/results/scale.md and bench/results/scale.json. Not yet measured here (issue 21):
10⁴…10⁷ triangles of one mesh and 1k…16k images.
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
repo, count, engine_name = sys.argv[1], int(sys.argv[2]), sys.argv[3]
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
side = round(count ** 0.5)
scene = build.build_lights_point()
holder = bpy.data.objects.new("Holder", bpy.data.meshes.new("Holder"))
scene.collection.objects.link(holder)
tree = bpy.data.node_groups.new("Instances", "GeometryNodeTree")
tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
grid = tree.nodes.new("GeometryNodeMeshGrid")
grid.inputs["Vertices X"].default_value = grid.inputs["Vertices Y"].default_value = side
grid.inputs["Size X"].default_value = grid.inputs["Size Y"].default_value = 1.5
cube = tree.nodes.new("GeometryNodeMeshCube")
cube.inputs["Size"].default_value = (0.3 / side,) * 3
points = tree.nodes.new("GeometryNodeInstanceOnPoints")
out = tree.nodes.new("NodeGroupOutput")
tree.links.new(grid.outputs["Mesh"], points.inputs["Points"])
tree.links.new(cube.outputs["Mesh"], points.inputs["Instance"])
tree.links.new(points.outputs["Instances"], out.inputs["Geometry"])
holder.modifiers.new("Instances", "NODES").node_group = tree
result = {"instances": side * side}
if engine_name == "ours":
    from gi_addon.export.depsgraph import export_scene
    t = time.perf_counter()
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    result["export"] = time.perf_counter() - t
    result["triangles"] = exported.triangle_count
    del exported
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = "PREVIEW"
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


def run(count: int, engine: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _WORKER, str(REPO), str(count), engine],
                          capture_output=True, text=True, timeout=3600)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    if not lines:
        raise RuntimeError(f"{engine} at {count}: exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--counts", default="1000,10000,100000")
    args = parser.parse_args(argv)
    rows = []
    for count in (int(c) for c in args.counts.split(",")):
        ours, cycles = run(count, "ours"), run(count, "cycles")
        rows.append({"instances": ours["instances"], "ours": ours, "cycles": cycles})
        print(f"{ours['instances']} instances: ours {ours['wall']:.2f} s ({ours['memory'] / 2**20:.0f} MiB), "
              f"export {ours['export']:.2f} s; Cycles {cycles['wall']:.2f} s ({cycles['memory'] / 2**20:.0f} MiB)",
              flush=True)
    machine = f"{os.cpu_count()} cores, {platform.machine()}, Mesa llvmpipe"
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "scale.json").write_text(json.dumps({"machine": machine, "rows": rows}, indent=1) + "\n")
    lines = [f"# Scale against Cycles: geometry-node instances ({machine})", "",
             "Written by `bench/scale.py` (see its docstring). A 12-triangle cube on each point of a "
             "grid, lights_point at 320×240; ours: the preview preset; Cycles: 16 samples, CPU. Memory: "
             "the render's peak above the process's memory before it (kernel high-water mark).", "",
             "| instances | triangles | ours: export (s) | ours: frame (s) | ours: memory (MiB) | "
             "Cycles (s) | Cycles memory (MiB) | time ratio | memory ratio | ours: stages |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        o, c = r["ours"], r["cycles"]
        stages = " · ".join(f"{k} {v:.2f}" for k, v in o["timings"].items() if k != "total")
        lines.append(f"| {r['instances']} | {o['triangles']} | {o['export']:.2f} | {o['wall']:.2f} | "
                     f"{o['memory'] / 2**20:.0f} | {c['wall']:.2f} | {c['memory'] / 2**20:.0f} | "
                     f"{o['wall'] / c['wall']:.1f}× | {o['memory'] / max(c['memory'], 1):.1f}× | {stages} |")
    (RESULTS / "scale.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
