"""Render one .blend in this process and print its peak memory against the engine's estimate:
`python tests/memory_probe.py SCENE.blend PRESET WIDTH HEIGHT [REPO] [SETTING=VALUE ...]` prints
one JSON line, RESULT {...}: status, wall seconds, the process's anonymous resident memory (with
its worker processes' private memory) before the render and at its peak (bytes; on llvmpipe the
GPU's memory is anonymous host memory too), the stage timings, the plan's memory estimate by part
and its indirect light. SETTING=VALUE pairs set the scene's Localized GI settings
(`vpl_count=100000`; with PRESET custom they are the frame's quality). Used by
tests/test_real_scenes.py and bench/memory.py, each probe in a fresh process so the peak is the
render's own.

The peak is the kernel's high-water mark, not a sample: a thread sampling every 5 ms missed short
peaks (the same render measured 0.53× and 1.0× of its estimate). Anonymous memory, not all of it:
file-backed pages of the bpy library come and go with the machine's page cache, which made the
same render measure anywhere from 1× to 2×; they are all faulted in before the render starts."""
from __future__ import annotations

import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


MADV_POPULATE_READ = 22          # Linux 5.14: fault a mapping's pages in, as a read would


def _status() -> dict[str, int]:
    """This process's memory lines of /proc/self/status, in bytes."""
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("Vm", "Rss")):
                key, value = line.split(":", 1)
                out[key] = int(value.split()[0]) * 1024
    return out


def _populate_file_pages() -> None:
    """Fault in every readable file-backed mapping of this process (the bpy library, Mesa, the
    Python modules): from here on their pages are resident and stay so (the machine has memory to
    spare), so the high-water mark of the resident set moves only with anonymous memory."""
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    libc.madvise.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int)
    with open("/proc/self/maps") as f:
        for line in f:
            fields = line.split()
            if len(fields) < 6 or not fields[5].startswith("/") or fields[1][0] != "r":
                continue
            lo, hi = (int(x, 16) for x in fields[0].split("-"))
            libc.madvise(lo, hi - lo, MADV_POPULATE_READ)


def anonymous() -> int:
    """Anonymous and shared-memory resident bytes of this process now."""
    s = _status()
    return s.get("RssAnon", 0) + s.get("RssShmem", 0)


class HighWaterMark:
    """The peak of this process's anonymous memory while it runs, read from the kernel's
    high-water mark of the resident set (VmHWM, reset on entry through /proc/self/clear_refs), so
    no peak can fall between two samples. VmHWM counts file-backed pages too: they are all faulted
    in on entry (`_populate_file_pages`) and the ones mapped later (none, after a warm-up) are
    taken out with the file pages resident on exit. The forked workers' private memory is added
    at its largest, sampled (it is their own growth, small and steady: results of ray chunks)."""

    def __enter__(self):
        import threading
        _populate_file_pages()
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        self.before = anonymous()
        self.file_before = _status().get("RssFile", 0)
        self.workers = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample_workers, daemon=True)
        self._thread.start()
        return self

    def _sample_workers(self):
        while not self._stop.wait(0.005):
            self.workers = max(self.workers, _workers_private())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        s = _status()
        self.file_pages = s.get("RssFile", 0)
        self.peak = s["VmHWM"] - self.file_pages + self.workers


def _workers_private() -> int:
    """Private bytes of this process's children (the ray tracer's forked workers: the pages they
    share with this one are counted once, here)."""
    total = 0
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


def _no_huge_pages() -> None:
    """Transparent huge pages make resident memory grow in 2 MB steps, by as much as the
    machine's recent history allows: the same render measured anywhere from 1× to 2×. Off for
    this process (prctl PR_SET_THP_DISABLE), memory is counted page by page."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(41, 1, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _warm_up(bpy, engine) -> None:
    """Render a small scene of its own first, so that what any first render loads (Mesa's
    libraries, the compiler, the shaders every frame uses) is in place before the measured one,
    then forget what it left in the engine's caches."""
    scene = bpy.data.scenes.new("memory probe warm-up")
    scene.render.engine = engine.ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y = 16, 12
    mesh = bpy.data.meshes.new("warm-up")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    camera = bpy.data.objects.new("warm-up camera", bpy.data.cameras.new("warm-up"))
    camera.location = (0, 0, 3)
    light = bpy.data.objects.new("warm-up light", bpy.data.lights.new("warm-up", "POINT"))
    light.location = (0.5, 0.3, 1.0)
    for obj in (bpy.data.objects.new("warm-up plane", mesh), camera, light):
        scene.collection.objects.link(obj)
    scene.camera = camera
    bpy.ops.render.render(scene=scene.name)
    bpy.data.scenes.remove(scene)
    if hasattr(engine, "forget_caches"):   # older commits (bench/memory.py compares with one) keep them
        engine.forget_caches()
    import gc
    gc.collect()
    try:
        from gi_addon.cpu.workers import release_free_heap
    except ImportError:
        return
    release_free_heap()


def _value(text: str):
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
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
    from gi_addon.core import quality
    former = getattr(quality, "FORMER_PRESETS", {})     # (a checkout from before the renaming has none)
    scene.gi_addon.preset = former.get(preset, preset).upper()
    scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
    scene.render.resolution_percentage = 100
    for key, text in settings.items():
        setattr(scene.gi_addon, key, _value(text))
    for layer in scene.view_layers:
        engine.enable_all_passes(layer)
    _warm_up(bpy, engine)
    start = time.perf_counter()
    with HighWaterMark() as memory:
        try:
            bpy.ops.render.render()
        except RuntimeError:
            pass
    wall = time.perf_counter() - start
    before, peak = memory.before, memory.peak
    pages = {"file pages before": memory.file_before, "file pages after": memory.file_pages,
             "workers": memory.workers}
    result = engine.last_render
    print("RESULT " + json.dumps({"status": result.get("status"), "message": result.get("message"),
                                  "wall": wall, "before": before, "peak": peak, "pages": pages,
                                  "timings": result.get("timings", {}),
                                  "estimate": result.get("plan", {}).get("memory", {}),
                                  "indirect": result.get("plan", {}).get("indirect", {})},
                                 default=str), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
