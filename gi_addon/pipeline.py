"""One frame from an exported Scene to Cycles-named render passes (no bpy here).

export ─► plan ─► FrameRenderer (GPU: shadows, cube captures in rounds, camera view) ─► film
(filter) ─► passes. Captures are kept between frames and reused while nothing they depend on
changed (core/planner.capture_key).
The passes follow Cycles' names and meanings: light passes hold light without the surface
colour, Color passes hold the colour, and Combined = Diffuse Direct × Diffuse Color +
Glossy Direct × Glossy Color + Emission + Environment (no indirect light yet).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .core import film
from .core.planner import capture_key, plan_captures
from .core.quality import Quality
from .scene import Scene

PASS_CHANNELS = {  # Blender pass name: (channel count, channel ids)
    "Combined": (4, "RGBA"),
    "Depth": (1, "Z"),
    "Object Index": (1, "X"),
    "Normal": (3, "XYZ"),
    "Diffuse Direct": (3, "RGB"),
    "Diffuse Color": (3, "RGB"),
    "Glossy Direct": (3, "RGB"),
    "Glossy Color": (3, "RGB"),
    "Emission": (3, "RGB"),
    "Environment": (3, "RGB"),
}
BACKGROUND_DEPTH = 1.0e10        # what Cycles writes to Depth where a pixel sees the world
BYTES_PER_SAMPLE = 16 * 16       # GPU buffers per shading sample (RGBA32F targets + read-back)
BYTES_PER_PIXEL = 4 * 32 * 2     # film buffers and render result per output pixel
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
    # A capture renders one face at a time and keeps each round's atlases (RGBA32F).
    faces = quality.cube_resolution ** 2
    captures = (faces * BYTES_PER_SAMPLE + 2 * 6 * faces * 16) if quality.reflection_bounces else 0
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
            "world_shadow_maps": quality.world_samples if (world_light and quality.shadows) else 0,
            "reflections": [{"object": t.name, "reference_point": list(t.origin),
                             "resolution": t.resolution} for t in targets],
            "quality": quality.as_dict()}


def camera_view(scene: Scene, ss: int):
    from .gpu.renderer import View
    cam = scene.camera
    world_from_camera = np.asarray(cam.world_from_camera, dtype=np.float64)
    view_from_world = np.linalg.inv(world_from_camera)
    forward = -world_from_camera[:3, 2]
    forward = forward / np.linalg.norm(forward)
    return View(np.asarray(cam.projection, np.float64) @ view_from_world, world_from_camera[:3, 3].copy(),
                forward, cam.width * ss, cam.height * ss, cam.ortho)


def capture_rounds(renderer, targets, bounces: int, test_break=None) -> list[dict] | None:
    """Distance cube maps in rounds: round k is captured seeing round k−1's mirrors. Rounds stop
    early once no capture shows another captured object (more would change nothing).
    Returns the rounds (object index -> CubeCapture), None if cancelled."""
    test_break = test_break or (lambda: False)
    rounds, current = [], {}
    indices = {t.object_index for t in targets}
    for k in range(bounces):
        renderer.set_captures(current)
        current = {}
        for t in targets:
            current[t.object_index] = renderer.capture(t.object_index, np.array(t.origin), t.resolution)
            if test_break():
                return None
        rounds.append(current)
        if not any(c.seen & (indices - {obj}) for obj, c in current.items()):
            break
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
    progress(0.1, "Shadow maps")
    t = time.perf_counter()
    renderer.build_shadows()
    timings["shadows"] = time.perf_counter() - t
    if test_break():
        return None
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
    progress(0.4, "Shading")
    t = time.perf_counter()
    ss = quality.supersampling
    samples = renderer.render_view(camera_view(scene, ss))
    timings["shading"] = time.perf_counter() - t
    if test_break():
        return None
    progress(0.8, "Film")
    t = time.perf_counter()
    pass_indices = np.array([o.pass_index for o in scene.objects] or [0], np.float32)
    passes = compose_passes(samples, ss, settings, pass_indices)
    timings["film"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    return FrameResult(passes, timings, plan, list(scene.warnings))


def compose_passes(samples: dict[str, np.ndarray], ss: int, settings: RenderSettings,
                   pass_indices: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per-sample buffers to filtered pixel passes with Cycles' names and meanings.

    pass_indices: each object's pass index, for Object Index (0 where none is given)."""
    covered = samples["normal"][..., 3:4] > 0.5
    diffuse_light = samples["diffuse_light"][..., :3]
    diffuse_color = samples["diffuse_color"][..., :3]
    glossy_radiance = samples["glossy_radiance"][..., :3]
    glossy_color = samples["glossy_color"][..., :3]
    emission = samples["emission"][..., :3]
    environment = samples["environment"][..., :3]
    glossy_light = np.divide(glossy_radiance, glossy_color, out=np.zeros_like(glossy_radiance),
                             where=glossy_color > 1e-8)
    combined = diffuse_light * diffuse_color + glossy_radiance + emission + environment
    alpha = covered.astype(np.float32) if settings.film_transparent else np.ones_like(covered, np.float32)
    if settings.film_transparent:
        combined = combined - environment
    normal = np.where(covered, samples["normal"][..., :3], 0.0)
    width = settings.filter_width
    stack = np.concatenate([combined, alpha, normal, diffuse_light, diffuse_color, glossy_light,
                            glossy_color, emission, environment], axis=-1)
    f = film.resolve(stack, ss, width)
    depth = np.where(covered[..., 0], samples["position"][..., 3], BACKGROUND_DEPTH)
    passes = {
        "Combined": f[..., 0:4],
        "Normal": f[..., 4:7],
        "Diffuse Direct": f[..., 7:10],
        "Diffuse Color": f[..., 10:13],
        "Glossy Direct": f[..., 13:16],
        "Glossy Color": f[..., 16:19],
        "Emission": f[..., 19:22],
        "Environment": f[..., 22:25],
        "Depth": film.nearest_sample(depth[..., None], ss),
    }
    # Object Index: the pass index of the object at the pixel centre, 0 for the world (Cycles
    # writes it from the first sample, unfiltered).
    objects = np.rint(samples["ids"][..., 3]).astype(np.int64) - 1
    if pass_indices is None:
        pass_indices = np.zeros(max(int(objects.max(initial=-1)) + 1, 1), np.float32)
    index = np.where(covered[..., 0] & (objects >= 0),
                     pass_indices[np.clip(objects, 0, len(pass_indices) - 1)], 0.0)
    passes["Object Index"] = film.nearest_sample(index[..., None], ss)
    return {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in passes.items()}
