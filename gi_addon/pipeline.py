"""One frame from an exported Scene to Cycles-named render passes: the steps in order (no bpy here).

    export ─► plan (plan.py; memory.py refuses what cannot fit) ─► FrameRenderer (GPU):
      light paths: VPLs traced on the CPU (cpu/vpl.py) ─► shadow maps ─► capture rounds ─► set captures
      ─► per tile (tiles.py), the camera's view of its samples (frame.py):
           G-buffer ─► direct light, world, mirrors, glossy, VPL light ─► film ─► passes

`prepare_frame` runs the steps every view of a frame needs (light paths, shadows, captures)
once, for the final render, the viewport, the tests and the benchmarks alike; captures are kept
between frames and reused while nothing they depend on changed (core/planner.capture_key). The
pass table is gi_addon/render_passes.py.
"""
from __future__ import annotations

import time

import numpy as np

from .core.planner import capture_key, plan_captures
from .core.quality import Quality
from .frame import FrameResult, RenderSettings, camera_view, coarse_camera_view
from .plan import indirect_plan, plan_frame
from .scene import Scene
from .tiles import gather, plan_tiles, vpl_margin


class CaptureCache:
    """The cube maps of the last frame rendered, by the key of what they depend on."""

    def __init__(self):
        self.key: str | None = None
        self.rounds: list[dict] = []

    def clear(self):
        self.key, self.rounds = None, []


def prepare_vpls(renderer, scene: Scene, quality: Quality, plan: dict, test_break=None) -> bool:
    """Trace the frame's light paths and give the renderer their VPLs (plan["indirect"] says
    whether); False if cancelled. The ray tracer stays open for the shadow rays, until
    renderer.close()."""
    indirect = plan.get("indirect") or indirect_plan(scene, quality)
    plan["indirect"] = indirect
    res = renderer.resources
    traced = trace_light_paths(scene, quality, indirect, res.centre, res.radius, test_break)
    if traced is None:
        return False
    set_light_paths(renderer, indirect, *traced)
    return True


def trace_light_paths(scene: Scene, quality: Quality, indirect: dict, centre, radius, test_break=None):
    """The light paths of a frame on the CPU (no GPU: the viewport runs this on a thread):
    (VPLs, the ray tracer for their shadow rays), (None, None) without indirect light, None if
    cancelled. centre, radius: the scene's bounding sphere (SceneResources')."""
    from .cpu.raytrace import RayTracer
    from .cpu.vpl import generate
    if not indirect["enabled"]:
        return None, None
    # Every call goes to the worker processes where there are any; the tree is built here once,
    # before they fork, and they share its pages (about BYTES_PER_TRACED_TRIANGLE a triangle).
    tracer = RayTracer(scene, min_pool_batch=1)
    try:
        vpls = generate(scene, tracer, quality, indirect["bounces"], centre, radius, test_break)
    except BaseException:
        tracer.close()
        raise
    if vpls is None:
        tracer.close()
        return None
    return vpls, tracer


def set_light_paths(renderer, indirect: dict, vpls, tracer) -> None:
    """Give the renderer traced VPLs (trace_light_paths), their clamp and counts into the plan."""
    from .core.vpl import clamp_distance, lit_radius
    if vpls is None:
        renderer.set_vpls(None, None, 0.0)
        return
    d_clamp = clamp_distance(renderer.quality.vpl_clamp, lit_radius(vpls.position, renderer.resources.radius))
    indirect.update(made=vpls.count, paths=vpls.paths, paths_from=dict(vpls.sources),
                    clamp_distance=d_clamp)
    renderer.set_vpls(vpls, tracer, d_clamp)


def vpl_summary(renderer, plan: dict) -> None:
    """The VPL passes' counts and seconds into plan["indirect"] (after the frame)."""
    indirect = plan.get("indirect")
    if indirect and indirect.get("enabled"):
        for role, stats in renderer.vpl_stats.items():
            indirect[role] = stats.as_dict()


def capture_rounds(renderer, targets, bounces: int, test_break=None, progress=None) -> list[dict] | None:
    """Distance cube maps in rounds: round k is captured seeing round k−1's mirrors (its faces
    shaded once, in the first round; later rounds redo only their mirror pass). Rounds stop
    early once no capture shows another captured object (more would change nothing).
    progress(done, stage) after each capture, done the fraction of the rounds' captures made.
    Returns the rounds (object index -> GPUCapture), None if cancelled."""
    test_break = test_break or (lambda: False)
    progress = progress or (lambda done, stage: None)
    rounds, states = [], {}
    indices = {t.object_index for t in targets}
    for k in range(bounces):
        current = {}
        if k == 0:
            renderer.set_captures({}, pending=indices)
        else:
            renderer.set_captures(rounds[-1])
        for t in targets:
            if k == 0:
                current[t.object_index], states[t.object_index] = renderer.capture(
                    t.object_index, np.array(t.origin), t.resolution, t.clusters, t.levels)
            else:
                current[t.object_index] = renderer.recapture(states[t.object_index])
            progress((k * len(targets) + len(current)) / (bounces * len(targets)),
                     f"Reflection capture {len(current)} of {len(targets)}"
                     + (f", round {k + 1} of at most {bounces}" if bounces > 1 else ""))
            if test_break():
                return None
        rounds.append(current)
        if not any(c.seen & (indices - {obj}) for obj, c in current.items()):
            break
    return rounds


def prepare_frame(renderer, scene: Scene, quality: Quality, plan: dict, targets,
                  captures: CaptureCache | None = None, test_break=None, progress=None,
                  timings: dict | None = None) -> list[dict] | None:
    """The steps every view of a frame needs, in order: shadow maps, then the capture rounds (or
    the cached ones), then the last round set for the mirror pass. Returns the rounds ([] without
    mirrors), None if cancelled. Fills `timings` (seconds) and the plan's capture entries."""
    test_break = test_break or (lambda: False)
    progress = progress or (lambda fraction, stage: None)
    timings = timings if timings is not None else {}
    progress(0.05, "Light paths")
    t = time.perf_counter()
    if not prepare_vpls(renderer, scene, quality, plan, test_break):
        return None
    timings["light paths"] = time.perf_counter() - t
    if test_break():
        return None
    progress(0.1, "Shadow maps")
    t = time.perf_counter()
    fit = coarse_camera_view(scene) if scene.camera is not None else None
    renderer.build_shadows(plan["world_shadow_maps"], fit, captures=bool(targets))
    timings["shadows"] = time.perf_counter() - t
    if test_break():
        return None
    rounds: list[dict] = []
    if targets:
        progress(0.3, "Reflection captures")
        t = time.perf_counter()
        key = capture_key(scene, quality, targets)
        if captures is not None and captures.key == key:
            rounds = captures.rounds
            plan["captures_reused"] = True
        else:
            rounds = capture_rounds(renderer, targets, quality.reflection_bounces, test_break,
                                    lambda done, stage: progress(0.3 + 0.1 * done, stage))
            if rounds is None:
                return None
            if captures is not None:
                captures.key, captures.rounds = key, rounds
            plan["captures_reused"] = False
        plan["capture_rounds"] = len(rounds)
        renderer.set_captures(rounds[-1])
        timings["captures"] = time.perf_counter() - t
        if test_break():
            return None
    return rounds


def render_frame(scene: Scene, quality: Quality, settings: RenderSettings,
                 test_break=None, progress=None, captures: CaptureCache | None = None,
                 on_tile=None, region: tuple | None = None) -> FrameResult | None:
    """Render one frame; must run inside a GPU context. None if cancelled.

    The camera's image is rendered in tiles (at most TILE_SAMPLES samples each), so memory does
    not grow with the resolution. on_tile(tile, passes): each tile's pixel passes (h, w, c) as
    it is done; without it the passes are gathered into FrameResult.passes. region: the pixels
    (x0, y0, x1, y1) to render (Render Region), default all; gathered passes then hold the
    region only. captures: a cache kept between frames (animation), so unchanged cube maps are
    reused."""
    from .gpu.renderer import FrameRenderer
    test_break = test_break or (lambda: False)
    progress = progress or (lambda fraction, stage: None)
    timings = {}
    t0 = time.perf_counter()
    targets = plan_captures(scene, quality)
    plan = plan_frame(scene, quality, targets)
    renderer = FrameRenderer(scene, quality, test_break)
    timings["upload"] = time.perf_counter() - t0
    try:
        return _render_tiles(renderer, scene, quality, settings, plan, targets, timings, t0,
                             test_break, progress, captures, on_tile, region)
    finally:
        renderer.close()


def _render_tiles(renderer, scene, quality, settings, plan, targets, timings, t0, test_break,
                  progress, captures, on_tile, region):
    if prepare_frame(renderer, scene, quality, plan, targets, captures, test_break, progress,
                     timings) is None:
        return None
    ss = quality.supersampling
    width, height = scene.camera.width, scene.camera.height
    region = region or (0, 0, width, height)
    tiles = plan_tiles(region, width, height, ss, settings.filter_width, margin=vpl_margin(quality))
    plan["tiles"] = len(tiles)
    pass_indices = np.array([o.pass_index for o in scene.objects] or [0], np.float32)
    gathered = {} if on_tile is None else None
    timings["shading"] = timings["film"] = 0.0
    for i, tile in enumerate(tiles):
        progress(0.4 + 0.6 * i / len(tiles), f"Shading tile {i + 1} of {len(tiles)}")
        t = time.perf_counter()
        shaded = renderer.render_view(camera_view(scene, ss, tile.samples),
                                      transparent=settings.film_transparent, origin=tile.samples[:2])
        shaded.wait()
        timings["shading"] += time.perf_counter() - t
        if test_break():
            return None
        t = time.perf_counter()
        passes = renderer.film(shaded, ss, settings.filter_width, pass_indices=pass_indices,
                               pixels=tile.pixels, sample_origin=tile.samples[:2])
        timings["film"] += time.perf_counter() - t
        del shaded
        if gathered is not None:
            gather(gathered, passes, tile, region)
        else:
            on_tile(tile, passes)
    timings["total"] = time.perf_counter() - t0
    vpl_summary(renderer, plan)
    return FrameResult(gathered or {}, timings, plan, list(scene.warnings))
