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

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .core import blur as blurmath
from .core import lens as lensmath
from .core.planner import capture_key, plan_captures
from .core.quality import KNOBS, Quality
from .frame import FrameResult, RenderSettings, camera_view, coarse_camera_view
from .plan import indirect_plan, plan_frame
from .render_passes import compose_pixels
from .scene import Scene
from .tiles import gather, plan_tiles, vpl_margin


class CaptureCache:
    """The cube maps of the last frame rendered, by the key of what they depend on."""

    def __init__(self):
        self.key: str | None = None
        self.rounds: list[dict] = []

    def clear(self):
        self.key, self.rounds = None, []


class FrameCache:
    """What the last frame made, for the next frame of the same scene (an animation's frames in
    one process, a re-render): its renderer (the uploaded geometry, images and materials), its
    shadow maps, its light paths and its cube maps. Each is kept only where nothing it depends
    on changed (changes.scene_change, and the renderer's own checks of what its shadow maps were
    fitted to), so a frame renders the same whether it follows another or not (bit for bit:
    tests/test_animation.py); `take` says in the plan what was kept and what redone."""

    def __init__(self):
        self.scene: Scene | None = None
        self.quality: Quality | None = None
        self.renderer = None
        self.captures = CaptureCache()

    def clear(self):
        if self.renderer is not None:
            self.renderer.close()
        self.scene = self.quality = self.renderer = None
        self.captures.clear()

    def take(self, scene: Scene, quality: Quality, test_break=None):
        """A renderer for this frame and what it keeps of the last one (Reuse). The cache lets
        go of the last renderer: `keep` takes this frame's once it is done."""
        from .changes import scene_change, shadow_redo
        from .core import mesh_lights
        from .gpu.renderer import FrameRenderer
        old, last = self.renderer, self.scene
        self.renderer = None
        if old is None or last is None or quality != self.quality:
            if old is not None:
                old.close()
            self.captures.clear()
            return FrameRenderer(scene, quality, test_break), Reuse(why="a first frame")
        change = scene_change(last, scene, quality.mesh_lights)
        if change.layout or change.images:
            old.close()
            return FrameRenderer(scene, quality, test_break), Reuse(
                why="objects, materials or images were added, removed or edited")
        if change.objects or change.emitters or change.world:
            redo = shadow_redo(change, mesh_lights.scene_emitters(scene, quality.mesh_lights))
            old.release()       # only its shadow maps are kept: its uploads go before the new ones
            return FrameRenderer(scene, quality, test_break), Reuse(old, redo, False, _words(change, last, scene, quality.mesh_lights))
        # The same geometry, lights and world: the renderer itself, its materials edited; its
        # light paths unless a material changed (their bounces' colours).
        old.reuse(scene, test_break, change.materials)
        return old, Reuse(old, set(), not change.materials, _words(change, last, scene, quality.mesh_lights))

    def keep(self, renderer, scene: Scene, quality: Quality):
        """The frame is done: keep its renderer (its ray tracer's workers stay, for the next)."""
        if self.renderer is not None and self.renderer is not renderer:
            self.renderer.close()
        self.renderer, self.scene, self.quality = renderer, scene, quality


def _words(change, before: Scene, after: Scene, mesh_lights: int) -> str:
    """Why a frame redid what it redid, in words: what changed since the frame before."""
    from .core.mesh_lights import scene_emitters
    said = sorted(change.objects)[:3]
    said += [after.materials[i].name for i in change.materials][:3]
    emitters = scene_emitters(after, mesh_lights)
    said += sorted({emitters[i].name for i in change.emitters if i < len(emitters)})[:3]
    if change.world:
        said.append("the world")
    a, b = before.camera, after.camera
    if (a is None) != (b is None) or a is not None and not (
            np.array_equal(a.world_from_camera, b.world_from_camera) and np.array_equal(a.projection, b.projection)):
        said.append("the camera")
    return ", ".join(said) + " changed" if said else "nothing changed"


@dataclass
class Reuse:
    """What a frame keeps of the one before (FrameCache.take): the renderer whose shadow maps it
    keeps (None: it renders them all), which sets it redoes all the same, whether the renderer's
    light paths are kept, and why."""
    kept: object = None
    redo: set | None = None
    light_paths: bool = False
    why: str = ""


def prepare_vpls(renderer, scene: Scene, quality: Quality, plan: dict, test_break=None,
                 progress=None) -> bool:
    """Trace the frame's light paths and give the renderer their VPLs (plan["indirect"] says
    whether); False if cancelled. The ray tracer stays open for the shadow rays, until
    renderer.close(). progress(fraction, words) as the paths are traced."""
    indirect = plan.get("indirect") or indirect_plan(scene, quality)
    plan["indirect"] = indirect
    res = renderer.resources
    traced = trace_light_paths(scene, quality, indirect, res.centre, res.radius, test_break, progress)
    if traced is None:
        return False
    set_light_paths(renderer, indirect, *traced)
    return True


def trace_light_paths(scene: Scene, quality: Quality, indirect: dict, centre, radius, test_break=None,
                      progress=None):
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
        vpls = generate(scene, tracer, quality, indirect["bounces"], centre, radius, test_break, progress)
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
    else:
        d_clamp = clamp_distance(renderer.quality.vpl_clamp, lit_radius(vpls.position, renderer.resources.radius))
        indirect.update(made=vpls.count, paths=vpls.paths, paths_from=dict(vpls.sources),
                        clamp_distance=d_clamp)
        renderer.set_vpls(vpls, tracer, d_clamp)
    renderer.indirect = dict(indirect)      # what a kept renderer's light paths were made with


def vpl_summary(renderer, plan: dict) -> None:
    """The VPL passes' counts and seconds into plan["indirect"] (after the frame)."""
    indirect = plan.get("indirect")
    if indirect and indirect.get("enabled"):
        for role, stats in renderer.vpl_stats.items():
            indirect[role] = stats.as_dict()


def rate_summary(renderer, plan: dict) -> None:
    """Adaptive shading's pixels and slots over the frame's views into plan["shading_rate"]
    (gpu/shading_rate.py Layout.stats summed; absent where it did not run)."""
    if renderer.rate_stats:
        keys = renderer.rate_stats[0].keys()
        plan["shading_rate"] = {k: sum(s[k] for s in renderer.rate_stats) for k in keys}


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
                  timings: dict | None = None, reuse: Reuse | None = None) -> list[dict] | None:
    """The steps every view of a frame needs, in order: light paths, shadow maps, then the
    capture rounds (or the cached ones), then the last round set for the mirror pass; `reuse`:
    what it keeps of the frame before (FrameCache.take). Returns the rounds ([] without mirrors),
    None if cancelled. Fills `timings` (seconds) and the plan's entries, plan["reuse"] among
    them."""
    test_break = test_break or (lambda: False)
    progress = progress or (lambda fraction, stage: None)
    timings = timings if timings is not None else {}
    reuse = reuse or Reuse()
    progress(0.05, "Light paths")
    t = time.perf_counter()
    if reuse.light_paths and getattr(renderer, "indirect", None) is not None:
        plan["indirect"] = dict(renderer.indirect)
    elif not prepare_vpls(renderer, scene, quality, plan, test_break,
                          lambda done, words: progress(0.05 + 0.05 * done, words)):
        return None
    timings["light paths"] = time.perf_counter() - t
    if test_break():
        return None
    progress(0.1, "Shadow maps")
    t = time.perf_counter()
    fit = coarse_camera_view(scene) if scene.camera is not None else None
    keeping = reuse.kept is not None and reuse.redo is not None
    renderer.build_shadows(plan["world_shadow_maps"], fit, captures=bool(targets),
                           kept=reuse.kept if keeping else None, redo=reuse.redo if keeping else None,
                           progress=lambda done, words: progress(0.1 + 0.2 * done, words))
    timings["shadows"] = time.perf_counter() - t
    names = [e.name for e in renderer.resources.emitters] + ["world"]
    rendered = {len(names) - 1 if k == "world" else k for k in renderer.shadows.rendered}
    plan["reuse"] = {"why": reuse.why, "upload": reuse.kept is not renderer, "kept": reuse.kept is not None,
                     "light_paths": not reuse.light_paths,
                     "shadow_maps": [names[k] for k in sorted(rendered)]}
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
                 test_break=None, progress=None, cache: FrameCache | None = None,
                 on_tile=None, region: tuple | None = None) -> FrameResult | None:
    """Render one frame; must run inside a GPU context. None if cancelled.

    The camera's image is rendered in tiles (at most TILE_SAMPLES samples each), so memory does
    not grow with the resolution. on_tile(tile, passes): each tile's pixel passes (h, w, c) as
    it is done; without it the passes are gathered into FrameResult.passes. region: the pixels
    (x0, y0, x1, y1) to render (Render Region), default all; gathered passes then hold the
    region only. cache: what the frame before made (FrameCache: an animation's frames in one
    process), kept where it still holds; plan["reuse"] says what was redone."""
    from .gpu.programs import compile_seconds
    from .gpu.renderer import FrameRenderer
    test_break = test_break or (lambda: False)
    progress = progress or (lambda fraction, stage: None)
    timings = {}
    t0 = time.perf_counter()
    compiled = compile_seconds()
    targets = plan_captures(scene, quality)
    plan = plan_frame(scene, quality, targets)
    if cache is not None:
        renderer, reuse = cache.take(scene, quality, test_break)
    else:
        renderer, reuse = FrameRenderer(scene, quality, test_break), Reuse()
    timings["upload"] = time.perf_counter() - t0
    frame = None
    try:
        frame = _render_tiles(renderer, scene, quality, settings, plan, targets, timings, t0,
                              test_break, progress, cache.captures if cache is not None else None,
                              on_tile, region, reuse)
        # Programs compiled on the way (inside the stages; the first frame in a process).
        timings["compile"] = compile_seconds() - compiled
        return frame
    finally:
        if reuse.kept is not None and reuse.kept is not renderer:
            reuse.kept.close()          # its maps are kept or let go; its ray tracer is done
        if cache is not None and frame is not None:
            cache.keep(renderer, scene, quality)
        else:
            renderer.close()


def camera_samples(scene, quality) -> list[tuple]:
    """The (lens point, time) pairs a frame is seen from, each a shading pass: Lens Samples
    aperture points where the camera has depth of field (core/lens.py), Shutter Samples times
    where the scene has motion blur (core/blur.py), both the larger count where it has both;
    None for a pinhole or the frame's time. [(None, None)]: one pass."""
    lens = scene.camera.lens if scene.camera is not None else None
    blur = scene.blur
    count = max(quality.lens_samples if lens is not None else 1,
                quality.shutter_samples if blur is not None else 1)
    points = list(lensmath.aperture_points(lens, count)) if lens is not None else [None] * count
    times = [float(t) for t in blurmath.times(blur, count)] if blur is not None else [None] * count
    return list(zip(points, times))


PLASTIC = 1.324717957244746      # the R2 sequence's constant (Roberts 2018)


def view_quality(quality: Quality, views: int) -> Quality:
    """The quality each of `views` views of one frame is shaded at (depth of field, motion blur):
    the smallest supersampling s with views · s² ≥ supersampling² (views_supersampling), and
    VPL points about √(views / supersampling²) pixels apart, so the views together compute
    about as many as one view at full supersampling (the indirect light is smooth). The quality
    itself for one view."""
    if views <= 1:
        return quality
    ss = views_supersampling(quality.supersampling, views)
    pixels = max(1, round((quality.vpl_stride or quality.supersampling) / quality.supersampling))
    spacing = max(1, int(round(math.sqrt(views / quality.supersampling ** 2))))
    stride_limit = KNOBS["vpl_stride"].max
    return replace(quality, supersampling=ss, vpl_stride=min(stride_limit, max(1, pixels * ss * spacing)))


def views_supersampling(supersampling: int, views: int) -> int:
    """The supersampling of each of `views` views of one frame: the smallest s with
    views · s² ≥ supersampling² (1 from supersampling² views on)."""
    s = 1
    while views * s * s < supersampling * supersampling:
        s += 1
    return s


def pixel_jitter(k: int) -> tuple[float, float]:
    """How far the k-th view of depth of field or motion blur moves its samples, in samples
    (−½…½): the R2 sequence, out of step with the lens lattice and the shutter's base-3 order."""
    return (float((0.5 + k / PLASTIC) % 1.0 - 0.5), float((0.5 + k / PLASTIC ** 2) % 1.0 - 0.5))


def time_left(seconds: float, done: int, total: int) -> str:
    """', about 12 s left' from the seconds `done` of `total` equal steps took (nothing before
    the first is done)."""
    if done <= 0 or total <= done:
        return ""
    left = seconds / done * (total - done)
    return f", about {left:.0f} s left" if left >= 1.0 else ", under a second left"


def _render_tiles(renderer, scene, quality, settings, plan, targets, timings, t0, test_break,
                  progress, captures, on_tile, region, reuse):
    if prepare_frame(renderer, scene, quality, plan, targets, captures, test_break, progress,
                     timings, reuse) is None:
        return None
    samples = camera_samples(scene, quality)
    # The views of depth of field or motion blur share the pixel's samples: each is seen at the
    # smallest supersampling whose samples over all views are at least the grid's, each view's
    # grid moved to another place in the pixel.
    jittered = len(samples) > 1
    seen_quality = view_quality(quality, len(samples))
    ss = seen_quality.supersampling
    width, height = scene.camera.width, scene.camera.height
    region = region or (0, 0, width, height)
    tiles = plan_tiles(region, width, height, ss, settings.filter_width, margin=vpl_margin(seen_quality))
    plan["tiles"] = len(tiles)
    pass_indices = np.array([o.pass_index for o in scene.objects] or [0], np.float32)
    gathered = {} if on_tile is None else None
    timings["shading"] = timings["film"] = 0.0
    lens, blur = scene.camera.lens, scene.blur
    plan["lens_samples"] = len(samples) if lens is not None else 0
    plan["shutter_samples"] = len(samples) if blur is not None else 0
    centre = int(np.argmin([(np.hypot(*p) / lens.radius if p is not None else 0.0) +
                            (abs(t) / max(blur.close - blur.open, 1e-9) if t is not None else 0.0)
                            for p, t in samples]))
    for i, tile in enumerate(tiles):
        progress(0.4 + 0.6 * i / len(tiles), f"Shading tile {i + 1} of {len(tiles)}" + time_left(
            timings["shading"] + timings["film"], i, len(tiles)))
        summed, nearest = {}, None
        for k, (point, when) in enumerate(samples):
            t = time.perf_counter()
            seen = scene if when is None else replace(scene, camera=blurmath.camera_at(scene.camera, blur, when))
            # The view nearest the lens's centre and the shutter's middle sees the pixels' centres.
            jitter = pixel_jitter((k - centre) % len(samples)) if jittered else (0.0, 0.0)
            view = camera_view(seen, ss, tile.samples, jitter, lens_point=point)
            if when is not None:
                view = replace(view, shutter=blurmath.weights(blur, when))
            # Each lens point takes another share of the interleaved VPLs, as the viewport's
            # samples do.
            n = max(quality.vpl_interleave, 1)
            origin = (tile.samples[0] + k % n, tile.samples[1] + (k // n) % n)
            shaded = renderer.render_view(view, transparent=settings.film_transparent, origin=origin,
                                          vpl_stride=seen_quality.vpl_stride,
                                          grid=(ss, tile.samples[:2]))
            renderer.motion(shaded, view)
            shaded.wait()
            timings["shading"] += time.perf_counter() - t
            if test_break():
                return None
            t = time.perf_counter()
            filtered, near = renderer.film_sources(shaded, ss, settings.filter_width, settings.passes,
                                                   pixels=tile.pixels, sample_origin=tile.samples[:2],
                                                   jitter=jitter)
            for name, value in filtered.items():
                summed[name] = summed[name] + value if name in summed else (
                    value if len(samples) == 1 else value.astype(np.float64))
            if k == centre:          # depth and object index: the lens point nearest the centre's
                nearest = near
            timings["film"] += time.perf_counter() - t
            del shaded
        t = time.perf_counter()
        mean = summed if len(samples) == 1 else {name: value / len(samples) for name, value in summed.items()}
        passes = compose_pixels(mean, nearest, pass_indices, settings.passes)
        timings["film"] += time.perf_counter() - t
        if gathered is not None:
            gather(gathered, passes, tile, region)
        else:
            on_tile(tile, passes)
    timings["total"] = time.perf_counter() - t0
    vpl_summary(renderer, plan)
    rate_summary(renderer, plan)
    return FrameResult(gathered or {}, timings, plan, list(scene.warnings))
