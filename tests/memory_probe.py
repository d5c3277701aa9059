"""Render one .blend in this process and print its peak memory against the engine's estimate:
`python tests/memory_probe.py SCENE.blend PRESET WIDTH HEIGHT` prints one JSON line,
RESULT {...}: status, wall seconds, resident memory before the render and at its peak (bytes),
the stage timings and the plan's memory estimate by part. Used by tests/test_real_scenes.py and
bench/memory.py, each probe in a fresh process so the peak is the render's own."""
from __future__ import annotations

import json
import os
import resource
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def resident() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) * 1024
    return 0


def main(argv):
    blend, preset, width, height = argv[:4]
    repo = argv[4] if len(argv) > 4 else ROOT
    sys.path.insert(0, repo)
    import bpy
    import gi_addon
    from gi_addon import engine
    gi_addon.register()
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = preset.upper()
    scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
    scene.render.resolution_percentage = 100
    for layer in scene.view_layers:
        engine.enable_all_passes(layer)
    before = resident()
    start = time.perf_counter()
    try:
        bpy.ops.render.render()
    except RuntimeError:
        pass
    wall = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    result = engine.last_render
    print("RESULT " + json.dumps({"status": result.get("status"), "message": result.get("message"),
                                  "wall": wall, "before": before, "peak": peak,
                                  "timings": result.get("timings", {}),
                                  "estimate": result.get("plan", {}).get("memory", {})}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
