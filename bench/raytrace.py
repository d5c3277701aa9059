"""CPU rays per second: Blender's BVHTree called once per ray against gi_addon.cpu.raytrace.

On sample_scenes/cornell_metals.blend (exported as the engine exports it) and on a heavier scene
built here (a subdivided, decimated Suzanne of about 100k triangles in a closed box), two kinds
of rays:

* closest hits: origins uniform in the scene's bounds, directions uniform on the sphere;
* shadow rays: segments between two points uniform in the bounds (RayTracer.occluded_between;
  the per-ray loops get the same shortened segments, precomputed).

Ways of tracing them: (a) `BVHTree.ray_cast(Vector(o), Vector(d))` once per ray, the baseline
(for shadow rays with the segment length as its distance argument, and once without it, the hit
distance compared afterwards); (a') the same loop with plain float lists; (b) `RayTracer` in
this process; (c) `RayTracer` with 1 and with 2 worker processes (started before timing; their
start-up is timed apart). Every way must give the same answers as the baseline (checked).

Each measurement records wall time and CPU time: this process's (time.process_time) and each
worker's (/proc/PID/schedstat, nanoseconds on a CPU). The machine's 2 cores are shared with other
sessions, and Linux schedules sessions fairly (autogroup): while another session keeps a core
busy, two workers get no more CPU than one process, and wall-clock rays per second cannot show
the pool's gain. So besides rays/s (wall, best of ROUNDS rounds, every configuration measured
once per round, interleaved), the figures include CPU µs per ray and, for the pools, the
critical path (this process's CPU + the busiest worker's): the time the call takes when each
process has a core of its own. The break-even batch for the pool (MIN_POOL_BATCH) is given both
ways; the pool's rate against rays per task (CHUNK_RAYS) on the critical path.

Writes bench/results/raytrace.json and .md. `--merge`: keep the best of this run and the one
already in the JSON (same settings), figure by figure, so several runs give the best of runs;
`--md-only` rewrites the md from the JSON; `--quick` only checks that the script runs, and
writes to /tmp.

Run: .venv/bin/python bench/raytrace.py [--merge]
"""
from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from gi_addon.cpu import raytrace  # noqa: E402
from gi_addon.cpu.raytrace import RayTracer, build_tree  # noqa: E402

RESULTS = ROOT / "bench" / "results"
ROUNDS = 7
RAYS = 200_000                   # per configuration and kind
BATCHES = (512, 1024, 2048, 4096, 8192, 16384, 32768, 65536)
BATCH_REPEATS = 5                # within a round, per batch size (small batches are quick)
CHUNKS = (1024, 2048, 4096, 8192, 16384, 32768)
SUZANNE_SUBDIVISIONS = 4         # 968 → 248k triangles
SUZANNE_DECIMATE = 0.4           # → about 100k


def cornell_scene():
    from gi_addon.export.depsgraph import export_scene
    bpy.ops.wm.open_mainfile(filepath=str(ROOT / "sample_scenes" / "cornell_metals.blend"), load_ui=False)
    return export_scene(bpy.context.evaluated_depsgraph_get())


def suzanne_scene():
    """Suzanne (2 m across, subdivided and decimated to about 100k triangles) in a closed 4 m box."""
    from gi_addon.export.depsgraph import export_scene
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add(size=4.0, location=(0, 0, 0))
    bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0, 0, 0))
    monkey = bpy.context.object
    subsurf = monkey.modifiers.new("subdivision", 'SUBSURF')
    subsurf.levels = subsurf.render_levels = SUZANNE_SUBDIVISIONS
    decimate = monkey.modifiers.new("decimate", 'DECIMATE')
    decimate.ratio = SUZANNE_DECIMATE
    return export_scene(bpy.context.evaluated_depsgraph_get())


def scene_rays(scene, count, seed):
    """Closest-hit rays: origins uniform in the bounds (shrunk by 1 %), unit directions."""
    lo, hi = scene.bounds()
    centre, half = (lo + hi) / 2, (hi - lo) / 2 * 0.99
    rng = np.random.default_rng(seed)
    origins = centre + half * rng.uniform(-1, 1, (count, 3))
    directions = rng.normal(size=(count, 3))
    return origins, directions / np.linalg.norm(directions, axis=1, keepdims=True)


def scene_segments(scene, count, seed):
    lo, hi = scene.bounds()
    centre, half = (lo + hi) / 2, (hi - lo) / 2 * 0.99
    rng = np.random.default_rng(seed)
    return (centre + half * rng.uniform(-1, 1, (count, 3)),
            centre + half * rng.uniform(-1, 1, (count, 3)))


def shortened(a, b):
    """The rays occluded_between traces: start, unit direction, max distance."""
    segment = b - a
    length = np.linalg.norm(segment, axis=1)
    magnitude = np.maximum(np.abs(a).max(axis=1), np.abs(b).max(axis=1))
    cut = raytrace.SEGMENT_EPSILON * length + raytrace.COORDINATE_SLACK * magnitude
    unit = segment / length[:, None]
    return a + cut[:, None] * unit, unit, length - 2 * cut


# --- the per-ray loops -----------------------------------------------------------------------------

def loop_closest_vector(tree, keep, origins, directions):
    from mathutils import Vector
    ray_cast = tree.ray_cast
    triangle = np.full(len(origins), -1, np.int64)
    for i, (o, d) in enumerate(zip(origins.tolist(), directions.tolist())):
        index = ray_cast(Vector(o), Vector(d))[2]
        if index is not None:
            triangle[i] = keep[index]
    return triangle


def loop_closest_lists(tree, keep, origins, directions):
    ray_cast = tree.ray_cast
    triangle = np.full(len(origins), -1, np.int64)
    for i, (o, d) in enumerate(zip(origins.tolist(), directions.tolist())):
        index = ray_cast(o, d)[2]
        if index is not None:
            triangle[i] = keep[index]
    return triangle


def loop_shadow_vector(tree, origins, directions, limits):
    from mathutils import Vector
    ray_cast = tree.ray_cast
    return np.array([ray_cast(Vector(o), Vector(d), m)[2] is not None
                     for o, d, m in zip(origins.tolist(), directions.tolist(), limits.tolist())])


def loop_shadow_lists(tree, origins, directions, limits):
    ray_cast = tree.ray_cast
    return np.array([ray_cast(o, d, m)[2] is not None
                     for o, d, m in zip(origins.tolist(), directions.tolist(), limits.tolist())])


def loop_shadow_vector_no_distance(tree, origins, directions, limits):
    from mathutils import Vector
    ray_cast = tree.ray_cast
    out = []
    for o, d, m in zip(origins.tolist(), directions.tolist(), limits.tolist()):
        t = ray_cast(Vector(o), Vector(d))[3]
        # float32(m): the BVH compares its float32 distance with the float32 limit.
        out.append(t is not None and t < float(np.float32(m)))
    return np.array(out)


# --- timing ---------------------------------------------------------------------------------------

def _on_cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/schedstat") as f:
        return int(f.read().split()[0]) * 1e-9


def measured(fn, tracer=None):
    """(output, wall s, CPU s of this process and all workers, critical-path CPU s: this
    process's plus the busiest worker's)."""
    pids = tracer.worker_pids if tracer is not None else []
    workers0 = [_on_cpu_seconds(p) for p in pids]
    cpu0, wall0 = time.process_time(), time.perf_counter()
    out = fn()
    wall, own = time.perf_counter() - wall0, time.process_time() - cpu0
    workers = [_on_cpu_seconds(p) - w for p, w in zip(pids, workers0)]
    return out, wall, own + sum(workers), own + max(workers, default=0.0)


class Best:
    """The least wall, CPU and critical-path seconds seen for each key."""

    def __init__(self):
        self.seconds: dict = {}

    def add(self, key, wall, cpu, critical):
        old = self.seconds.get(key, (math.inf,) * 3)
        self.seconds[key] = tuple(min(a, b) for a, b in zip(old, (wall, cpu, critical)))

    def __getitem__(self, key):
        return self.seconds[key]


# --- measurement ---------------------------------------------------------------------------------

def measure_scene(name, scene, rounds):
    origins, directions = scene_rays(scene, RAYS, seed=1)
    seg_a, seg_b = scene_segments(scene, RAYS, seed=2)
    s_origin, s_unit, s_limit = shortened(seg_a, seg_b)
    t = time.perf_counter()
    tree, keep = build_tree(scene.positions, scene.object_index)
    build_s = time.perf_counter() - t
    tracers = {"in-process": RayTracer(scene, workers=0)}
    pool_start_s = {}
    for workers in (1, 2):
        tracer = RayTracer(scene, workers=workers, min_pool_batch=1)
        t = time.perf_counter()
        # Builds the tree, then forks the workers, which inherit it (cpu/raytrace.py).
        tracer.occluded(origins[:2048 * workers], directions[:2048 * workers], 1.0)
        pool_start_s[workers] = time.perf_counter() - t
        tracers[f"pool {workers} worker" + ("s" if workers > 1 else "")] = tracer
    tracers["in-process"].occluded(origins[:1], directions[:1], 1.0)

    ways = {
        "vector loop": (lambda: loop_closest_vector(tree, keep, origins, directions),
                        lambda: loop_shadow_vector(tree, s_origin, s_unit, s_limit)),
        "vector loop, no distance argument": (
            None, lambda: loop_shadow_vector_no_distance(tree, s_origin, s_unit, s_limit)),
        "list loop": (lambda: loop_closest_lists(tree, keep, origins, directions),
                      lambda: loop_shadow_lists(tree, s_origin, s_unit, s_limit)),
    }
    for way, tracer in tracers.items():
        ways[way] = ((lambda tr=tracer: tr.closest_hits(origins, directions).triangle),
                     (lambda tr=tracer: tr.occluded_between(seg_a, seg_b)))
    best = Best()
    reference = {}
    for r in range(rounds):
        for way, fns in ways.items():
            for kind, fn in zip(("closest", "shadow"), fns):
                if fn is None:
                    continue
                out, *seconds = measured(fn, tracers.get(way))
                best.add((way, kind), *seconds)
                if kind not in reference:
                    reference[kind] = out
                elif not np.array_equal(out, reference[kind]):
                    raise AssertionError(f"{name}: {way} {kind} differs from the vector loop")
        print(f"{name} round {r + 1}/{rounds}, best k rays/s (wall), closest/shadow: " + ", ".join(
            f"{way} " + "/".join(f"{RAYS / best[(way, k)][0] / 1e3:.0f}"
                                 for k in ("closest", "shadow") if (way, k) in best.seconds)
            for way in ways), flush=True)

    rates = {}
    for (way, kind), (wall, cpu, critical) in best.seconds.items():
        rates.setdefault(way, {})[kind] = {
            "rays_per_s": RAYS / wall, "cpu_us_per_ray": 1e6 * cpu / RAYS,
            "critical_path_rays_per_s": RAYS / critical if way.startswith("pool") else None}
    batches = break_even(scene, tracers["in-process"], tracers["pool 2 workers"], rounds)
    chunks = chunk_sweep(scene, seg_a, seg_b, rounds)
    for tracer in tracers.values():
        tracer.close()
    return {
        "triangles": scene.triangle_count,
        "rays": RAYS,
        "tree_build_s": build_s,
        "pool_start_s": {str(k): v for k, v in pool_start_s.items()},
        "hit_fraction": float(np.mean(reference["closest"] >= 0)),
        "occluded_fraction": float(np.mean(reference["shadow"])),
        "ways": rates,
        "batches": batches,
        "chunks": chunks,
    }


def _crossing(sizes, ratio):
    """The batch from which the pool wins (ratio pool / in-process < 1 there and beyond),
    log-interpolated; None if it loses at the largest size."""
    losing = [i for i, r in enumerate(ratio) if r >= 1.0]
    if not losing:
        return sizes[0]
    i = losing[-1]
    if i == len(sizes) - 1:
        return None
    f = math.log(ratio[i]) / (math.log(ratio[i]) - math.log(ratio[i + 1]))
    return sizes[i] * (sizes[i + 1] / sizes[i]) ** f


def break_even(scene, inproc, pool, rounds):
    """Seconds per call against batch size, in-process and with the 2-worker pool, both kinds of
    rays; the break-even batch by wall time here and on the pool's critical path (free cores)."""
    out = {}
    for kind in ("closest", "shadow"):
        best = Best()
        for _ in range(rounds):
            for batch in BATCHES:
                if kind == "closest":
                    o, d = scene_rays(scene, batch, seed=batch)
                    calls = ((inproc, lambda t: t.closest_hits(o, d)), (pool, lambda t: t.closest_hits(o, d)))
                else:
                    a, b = scene_segments(scene, batch, seed=batch)
                    calls = ((inproc, lambda t: t.occluded_between(a, b)),
                             (pool, lambda t: t.occluded_between(a, b)))
                for tracer, fn in calls:
                    for _ in range(BATCH_REPEATS):
                        _, *seconds = measured(lambda: fn(tracer), tracer)
                        best.add((tracer is pool, batch), *seconds)
        wall = {b: (best[(False, b)][0], best[(True, b)][0]) for b in BATCHES}
        # In-process, the call's time on a free core is its CPU time.
        free = {b: (best[(False, b)][1], best[(True, b)][2]) for b in BATCHES}
        out[kind] = {
            "ms": {str(b): {"in-process wall": 1e3 * wall[b][0], "pool wall": 1e3 * wall[b][1],
                            "in-process cpu": 1e3 * free[b][0], "pool critical path": 1e3 * free[b][1]}
                   for b in BATCHES},
            "break_even_wall": _crossing(BATCHES, [wall[b][1] / wall[b][0] for b in BATCHES]),
            "break_even_free_cores": _crossing(BATCHES, [free[b][1] / free[b][0] for b in BATCHES]),
        }
    return out


def chunk_sweep(scene, seg_a, seg_b, rounds):
    """2-worker pool shadow rays per second against rays per task, wall and critical path."""
    best = Best()
    tracers = {c: RayTracer(scene, workers=2, chunk_rays=c, min_pool_batch=1) for c in CHUNKS}
    for tracer in tracers.values():
        tracer.occluded_between(seg_a[:4096], seg_b[:4096])
    for _ in range(rounds):
        for chunk, tracer in tracers.items():
            _, *seconds = measured(lambda: tracer.occluded_between(seg_a, seg_b), tracer)
            best.add(chunk, *seconds)
    for tracer in tracers.values():
        tracer.close()
    return {str(c): {"rays_per_s": len(seg_a) / best[c][0],
                     "critical_path_rays_per_s": len(seg_a) / best[c][2]} for c in CHUNKS}


def merge_runs(old, new):
    """Figure by figure the best of two runs' results: the most rays/s, the least time; the
    break-even batches recomputed from the merged times."""
    def best(a, b, key):
        if isinstance(a, dict):
            return {k: best(a[k], b[k], k) for k in b}
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and key not in (
                "triangles", "rays", "hit_fraction", "occluded_fraction"):
            return max(a, b) if key.endswith("rays_per_s") else min(a, b)
        return b
    merged = dict(new)
    merged["scenes"] = best(old["scenes"], new["scenes"], "scenes")
    for s in merged["scenes"].values():
        for b in s["batches"].values():
            sizes = [int(k) for k in b["ms"]]
            ms = [b["ms"][str(k)] for k in sizes]
            b["break_even_wall"] = _crossing(sizes, [m["pool wall"] / m["in-process wall"] for m in ms])
            b["break_even_free_cores"] = _crossing(
                sizes, [m["pool critical path"] / m["in-process cpu"] for m in ms])
    merged["runs"] = old.get("runs", 1) + 1
    merged["machine"]["load_average_at_start"] = old["machine"]["load_average_at_start"]
    return merged


def _same_settings(old, new) -> bool:
    keys = ("rounds", "batch_repeats", "chunk_rays", "min_pool_batch")
    return (all(old.get(k) == new.get(k) for k in keys) and old["scenes"].keys() == new["scenes"].keys()
            and all(old["scenes"][n]["triangles"] == new["scenes"][n]["triangles"]
                    and old["scenes"][n]["rays"] == new["scenes"][n]["rays"] for n in new["scenes"]))


def machine():
    model = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "blender": bpy.app.version_string,
            "load_average_at_start": list(os.getloadavg())}


def main():
    global ROUNDS, RAYS
    quick = "--quick" in sys.argv           # checks that the script runs; figures not for the record
    if quick:
        ROUNDS, RAYS = 1, 20_000
    if "--md-only" in sys.argv:
        write_md(json.loads((RESULTS / "raytrace.json").read_text()))
        return
    data = {"machine": machine(), "rounds": ROUNDS, "batch_repeats": BATCH_REPEATS,
            "chunk_rays": raytrace.CHUNK_RAYS, "min_pool_batch": raytrace.MIN_POOL_BATCH, "scenes": {}}
    t = time.perf_counter()
    for name, build in (("cornell_metals", cornell_scene), ("suzanne_box", suzanne_scene)):
        data["scenes"][name] = measure_scene(name, build(), ROUNDS)
    data["machine"]["load_average_at_end"] = list(os.getloadavg())
    data["seconds"] = time.perf_counter() - t
    out = Path("/tmp") if quick else RESULTS
    out.mkdir(parents=True, exist_ok=True)
    previous = out / "raytrace.json"
    if "--merge" in sys.argv and previous.exists():
        old = json.loads(previous.read_text())
        if _same_settings(old, data):
            data = merge_runs(old, data)
        else:
            print("--merge: the previous run used other settings; not merged")
    (out / "raytrace.json").write_text(json.dumps(data, indent=1))
    write_md(data, out)
    print(f"wrote {out / 'raytrace.md'}")


def _k(rate):
    return f"{rate / 1e3:.0f}k"


def write_md(data, out=RESULTS):
    m = data["machine"]
    scenes = data["scenes"]
    lines = [
        "# CPU rays per second: BVHTree per ray against gi_addon.cpu.raytrace",
        "",
        f"Written by `bench/raytrace.py`. Machine: {m['cpu']}, **{m['cores']} cores**, shared with "
        f"other sessions (load average {m['load_average_at_start'][0]:.1f} at the start, "
        f"{m['load_average_at_end'][0]:.1f} at the end); {m['platform']}, Python {m['python']}, "
        f"Blender {m['blender']} (bpy module).",
        "",
        f"Every figure is the **best of {data.get('runs', 1)} run(s) of the script, each the best "
        f"of {data['rounds']} rounds** (each round measures every configuration once, "
        "interleaved, so a busy spell does not hit one configuration only). "
        "Linux shares the CPU fairly between sessions: while other sessions keep a core busy, two "
        "worker processes get no more CPU than one, so the wall-clock rates understate the pool. "
        "*CPU µs/ray* is the work each way costs (this process and its workers together), and "
        "*free cores* is the pool's rate from its critical path (this process's CPU + the busiest "
        "worker's): what it does when each process has a core.",
        "",
        f"{scenes['cornell_metals']['rays'] // 1000}k rays per configuration. *Closest*: origins "
        "uniform in the scene's bounds, directions uniform. *Shadow*: segments between two points "
        "uniform in the bounds (`occluded_between`, each end cut by 1e-4 of the length; the loops "
        "get the same cut segments). Including the numpy work around the calls; every way gives "
        "the same answers as the baseline (checked). Pools started before timing.",
        "",
    ]
    for name, s in scenes.items():
        w = s["ways"]
        base = w["vector loop"]
        lines += [
            f"## {name}: {s['triangles']} triangles",
            "",
            f"Tree built in {1e3 * s['tree_build_s']:.0f} ms; pool start-up (the tree, built before "
            f"the workers fork, and the fork): {1e3 * s['pool_start_s']['1']:.0f} ms with 1 worker, "
            f"{1e3 * s['pool_start_s']['2']:.0f} ms with 2. {100 * s['hit_fraction']:.0f} % of the "
            f"closest-hit rays hit, {100 * s['occluded_fraction']:.0f} % of the segments are occluded.",
            "",
            "| way | closest: rays/s | × baseline | CPU µs/ray | free cores | shadow: rays/s | "
            "× baseline | CPU µs/ray | free cores |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        rows = (("(a) `ray_cast(Vector, Vector)` per ray: baseline", "vector loop"),
                ("(a) baseline without the distance argument", "vector loop, no distance argument"),
                ("(a') `ray_cast(list, list)` per ray", "list loop"),
                ("(b) RayTracer, in-process", "in-process"),
                ("(c) RayTracer, 1 worker process", "pool 1 worker"),
                ("(c) RayTracer, 2 worker processes", "pool 2 workers"))
        for label, key in rows:
            cells = []
            for kind in ("closest", "shadow"):
                v = w[key].get(kind)
                if v is None:
                    cells += ["–"] * 4
                    continue
                critical = v["critical_path_rays_per_s"]
                cells += [_k(v["rays_per_s"]), f"{v['rays_per_s'] / base[kind]['rays_per_s']:.2f}×",
                          f"{v['cpu_us_per_ray']:.2f}", _k(critical) if critical else "–"]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines += ["", f"Milliseconds per call against batch size (best of rounds × {data['batch_repeats']}):"
                  " wall clock here, and on free cores (in-process: its CPU time; pool: its critical path).", ""]
        for kind, b in s["batches"].items():
            sizes = list(b["ms"])
            lines += [f"| {kind} rays | " + " | ".join(sizes) + " |", "|---|" + "---|" * len(sizes)]
            for column in ("in-process wall", "pool wall", "in-process cpu", "pool critical path"):
                label = {"in-process wall": "in-process, wall", "pool wall": "2 workers, wall",
                         "in-process cpu": "in-process, free core",
                         "pool critical path": "2 workers, free cores"}[column]
                lines.append(f"| {label} | " + " | ".join(f"{b['ms'][k][column]:.2f}" for k in sizes) + " |")
            fmt = lambda x: f"about {x:.0f} rays" if x else "none up to these sizes"  # noqa: E731
            lines += ["", f"Break-even ({kind}): {fmt(b['break_even_wall'])} by wall clock here, "
                      f"{fmt(b['break_even_free_cores'])} on free cores.", ""]
        lines += ["2 worker processes, shadow rays per second against rays per task:", "",
                  "| rays per task | " + " | ".join(s["chunks"]) + " |",
                  "|---|" + "---|" * len(s["chunks"]),
                  "| wall | " + " | ".join(_k(v["rays_per_s"]) for v in s["chunks"].values()) + " |",
                  "| free cores | " + " | ".join(_k(v["critical_path_rays_per_s"])
                                               for v in s["chunks"].values()) + " |",
                  ""]
    lines += [f"The module's settings when this ran: MIN_POOL_BATCH = {data['min_pool_batch']} "
              f"(calls with fewer rays trace in-process), CHUNK_RAYS = {data['chunk_rays']}.", ""]
    (out / "raytrace.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
