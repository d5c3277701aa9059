"""Render one .blend in this process and print its peak memory against the engine's estimate:
`python tests/memory_probe.py SCENE.blend PRESET WIDTH HEIGHT [REPO] [SETTING=VALUE ...]` prints
one JSON line, RESULT {...}: status, wall seconds, the process's anonymous resident memory (and its worker
processes' private memory) before the render and at its peak (bytes; sampled every few milliseconds: on llvmpipe the GPU's memory is
anonymous host memory too), the stage timings, the plan's memory estimate by part and its indirect light. SETTING=VALUE
pairs set the scene's Localized GI settings (`vpl_count=100000`; with PRESET custom they are the
frame's quality). Used by
tests/test_real_scenes.py and bench/memory.py, each probe in a fresh process so the peak is the
render's own. Anonymous memory, not all of it: file-backed pages of the bpy library come and go
with the machine's page cache (the kernel maps cached neighbours in on each fault), which made the
same render measure anywhere from 1× to 2×."""
from __future__ import annotations

import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def resident() -> int:
    """Anonymous resident bytes of this process (RssAnon) and the private bytes of its child
    processes (the ray tracer's workers, forked: the pages they share with this one are counted
    once, here)."""
    total = 0
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("RssAnon"):
                total += int(line.split()[1]) * 1024
    for pid in _children():
        try:
            with open(f"/proc/{pid}/smaps_rollup") as f:
                for line in f:
                    if line.startswith(("Private_Dirty", "Private_Clean")):
                        total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def _children() -> list[int]:
    pids = []
    try:
        for task in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{task}/children") as f:
                pids += [int(p) for p in f.read().split()]
    except OSError:
        pass
    return pids


class PeakSampler:
    """The largest `resident()` seen while it runs, sampled on a thread every 5 ms."""

    def __init__(self):
        import threading
        self.peak = resident()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, resident())

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, resident())


def _no_huge_pages() -> None:
    """Transparent huge pages make resident memory grow in 2 MB steps, by as much as the
    machine's recent history allows: the same render measured anywhere from 1× to 2×. Off for
    this process (prctl PR_SET_THP_DISABLE), memory is counted page by page."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(41, 1, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def main(argv):
    _no_huge_pages()
    settings = dict(a.split("=", 1) for a in argv if "=" in a)
    argv = [a for a in argv if "=" not in a]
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
    for key, text in settings.items():
        setattr(scene.gi_addon, key, _value(text))
    for layer in scene.view_layers:
        engine.enable_all_passes(layer)
    before = resident()
    start = time.perf_counter()
    with PeakSampler() as sampler:
        try:
            bpy.ops.render.render()
        except RuntimeError:
            pass
    wall = time.perf_counter() - start
    peak = sampler.peak
    result = engine.last_render
    print("RESULT " + json.dumps({"status": result.get("status"), "message": result.get("message"),
                                  "wall": wall, "before": before, "peak": peak,
                                  "timings": result.get("timings", {}),
                                  "estimate": result.get("plan", {}).get("memory", {}),
                                  "indirect": result.get("plan", {}).get("indirect", {})},
                                 default=str), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
