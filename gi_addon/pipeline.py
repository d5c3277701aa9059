"""One frame from an exported Scene to Cycles-named render passes (no bpy here).

export ─► plan ─► FrameRenderer steps (GPU): shadows ─► capture rounds ─► set captures ─►
camera view ─► film ─► passes (the pass table, gi_addon/render_passes.py). `prepare_frame` runs
the steps every view of a frame needs (shadows, captures) once, for the final render, the
viewport, the tests and the benchmarks alike; captures are kept between frames and reused while
nothing they depend on changed (core/planner.capture_key).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .core.planner import capture_key, plan_captures, world_light_share, world_shadow_samples
from .core.quality import Quality
from .render_passes import BACKGROUND_DEPTH, RENDER_PASSES  # noqa: F401  (re-exported)
from .scene import Scene

# GPU memory per shading sample: 4 G-buffer targets, 12 shading buffers (RGBA32F).
BYTES_PER_SAMPLE = 16 * 16
# Per output pixel: the film's filtered textures and read-backs, and Blender's render result.
BYTES_PER_PIXEL = 4 * 32 * 2
MAX_ATLAS_WIDTH = 16384          # widest texture OpenGL 4.5 drivers commonly allow (llvmpipe's limit)


class CaptureCache:
    """The cube maps of the last frame rendered, by the key of what they depend on."""

    def __init__(self):
        self.key: str | None = None
        self.rounds: list[dict] = []

    def clear(self):
        self.key, self.rounds = None, []


class RenderError(RuntimeError):
    """A render that cannot succeed; its message is meant for the user."""


@dataclass
class RenderSettings:
    width: int
    height: int
    filter_width: float = 1.5
    film_transparent: bool = False


@dataclass
class FrameResult:
    passes: dict[str, np.ndarray]          # (height, width, channels) float32, row 0 at bottom
    timings: dict[str, float] = field(default_factory=dict)
    plan: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def memory_estimate(settings: RenderSettings, quality: Quality) -> int:
    """Bytes the frame will need at least, to refuse a render before allocating anything."""
    samples = settings.width * settings.height * quality.supersampling ** 2
    shadows = quality.shadow_resolution ** 2 * 4 * 6 * max(quality.light_samples, quality.world_samples)
    # A capture shades its six faces at once and keeps each round's atlases (RGBA32F).
    faces = 6 * quality.cube_resolution ** 2
    captures = (faces * BYTES_PER_SAMPLE + 2 * faces * 16) if quality.reflection_bounces else 0
    return samples * BYTES_PER_SAMPLE + settings.width * settings.height * BYTES_PER_PIXEL + shadows + captures


def check_renderable(scene: Scene | None, settings: RenderSettings, quality: Quality,
                     memory_limit: int) -> None:
    """Raise RenderError with a clear message for a frame that cannot be rendered."""
    if settings.width < 1 or settings.height < 1:
        raise RenderError(f"render size {settings.width}×{settings.height} has no pixels")
    need = memory_estimate(settings, quality)
    if need > memory_limit:
        raise RenderError(
            f"a {settings.width}×{settings.height} render at {quality.supersampling}× "
            f"supersampling needs about {need / 2**30:.1f} GiB, more than the {memory_limit / 2**30:.1f} "
            f"GiB available to it; lower the resolution, the supersampling or the cube "
            f"resolution (quality preset)")
    if quality.reflection_bounces and 6 * quality.cube_resolution > MAX_ATLAS_WIDTH:
        raise RenderError(f"a cube resolution of {quality.cube_resolution} is more than the "
                          f"{MAX_ATLAS_WIDTH // 6} a cube-map atlas can hold; lower it")
    if scene is not None and scene.camera is None:
        raise RenderError("the scene has no camera: set one as the scene's active camera")


def plan_frame(scene: Scene, quality: Quality, targets=None) -> dict:
    """What this frame needs: printed and kept with the result. targets: the frame's capture
    targets if already planned (core/planner.plan_captures)."""
    from .core import lights as lightmath, world as worldmath
    emitters = [e for e in (lightmath.emitter_from_light(l) for l in scene.lights) if e]
    shadow_maps = 0
    for e in emitters:
        if not (quality.shadows and e.cast_shadow):
            continue
        if e.kind == lightmath.KIND_DISTANT:
            shadow_maps += 1 if e.radius <= 0 else quality.sun_samples
        elif e.kind == lightmath.KIND_POINT:
            shadow_maps += 1
        else:
            shadow_maps += quality.light_samples
    world_light = not worldmath.is_black(scene.world)
    if targets is None:
        targets = plan_captures(scene, quality)
    return {"triangles": scene.triangle_count, "objects": len(scene.objects),
            "materials": len(scene.materials), "lights": len(emitters),
            "shadow_maps": shadow_maps,
            "world_light": world_light,
            "world_share": round(world_light_share(scene), 4) if world_light else 0.0,
            "world_shadow_maps": world_shadow_samples(scene, quality),
            "reflections": [{"object": t.name, "reference_point": list(t.origin),
                             "resolution": t.resolution} for t in targets],
            "capture_shadows": {"light_samples": quality.capture_light_samples or quality.light_samples,
                                "world_samples": quality.capture_world_samples or quality.world_samples},
            "quality": quality.as_dict()}


def camera_view(scene: Scene, ss: int):
    from .gpu.gbuffer import View
    cam = scene.camera
    world_from_camera = np.asarray(cam.world_from_camera, dtype=np.float64)
    view_from_world = np.linalg.inv(world_from_camera)
    forward = -world_from_camera[:3, 2]
    forward = forward / np.linalg.norm(forward)
    return View(np.asarray(cam.projection, np.float64) @ view_from_world, world_from_camera[:3, 3].copy(),
                forward, cam.width * ss, cam.height * ss, cam.ortho)


def capture_rounds(renderer, targets, bounces: int, test_break=None) -> list[dict] | None:
    """Distance cube maps in rounds: round k is captured seeing round k−1's mirrors (its faces
    shaded once, in the first round; later rounds redo only their mirror pass). Rounds stop
    early once no capture shows another captured object (more would change nothing).
    Returns the rounds (object index -> GPUCapture), None if cancelled."""
    test_break = test_break or (lambda: False)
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
                    t.object_index, np.array(t.origin), t.resolution)
            else:
                current[t.object_index] = renderer.recapture(states[t.object_index])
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
    progress(0.1, "Shadow maps")
    t = time.perf_counter()
    renderer.build_shadows(plan["world_shadow_maps"])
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
            rounds = capture_rounds(renderer, targets, quality.reflection_bounces, test_break)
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
                 ) -> FrameResult | None:
    """Render one frame; must run inside a GPU context. None if cancelled.

    captures: a cache kept between frames (animation), so unchanged cube maps are reused."""
    from .gpu.renderer import FrameRenderer
    test_break = test_break or (lambda: False)
    progress = progress or (lambda fraction, stage: None)
    timings = {}
    t0 = time.perf_counter()
    targets = plan_captures(scene, quality)
    plan = plan_frame(scene, quality, targets)
    renderer = FrameRenderer(scene, quality, test_break)
    timings["upload"] = time.perf_counter() - t0
    if prepare_frame(renderer, scene, quality, plan, targets, captures, test_break, progress,
                     timings) is None:
        return None
    progress(0.4, "Shading")
    t = time.perf_counter()
    ss = quality.supersampling
    shaded = renderer.render_view(camera_view(scene, ss), transparent=settings.film_transparent)
    shaded.wait()
    timings["shading"] = time.perf_counter() - t
    if test_break():
        return None
    progress(0.8, "Film")
    t = time.perf_counter()
    pass_indices = np.array([o.pass_index for o in scene.objects] or [0], np.float32)
    passes = renderer.film(shaded, ss, settings.filter_width, pass_indices=pass_indices)
    timings["film"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    return FrameResult(passes, timings, plan, list(scene.warnings))
