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

from .core.planner import (capture_key, capture_plan, plan_captures, world_light_share,
                           world_shadow_samples)
from .core.quality import Quality
from .core.vpl import light_bounces
from .gpu.resources import MAX_TEXTURE_SIZE
from .render_passes import BACKGROUND_DEPTH  # noqa: F401  (re-exported for callers of the frame)
from .scene import Scene

# What a frame holds, in bytes, measured on Mesa llvmpipe (GPU memory is host memory there) by
# tests/memory_probe.py on scenes where each term dominates (tests/test_real_scenes.py):
BYTES_PER_SAMPLE = 21 * 16       # a shaded sample: 4 G-buffer, 16 shading, 1 visibility RGBA32F
BYTES_PER_CLUSTER_SAMPLE = 3 * 16  # and its cluster sums, in views of clustered objects
BYTES_PER_CAPTURE_TEXEL = 32     # a capture's atlas and ids (RGBA32F each)
BYTES_PER_LEVEL_TEXEL = 64       # its box pyramid and GGX levels (two RGBA32F texels per texel)
BYTES_PER_PIXEL = 200            # the film's read-backs, Blender's render result (33 floats)
BYTES_PER_TRIANGLE = 880         # Blender's triangulation, scene arrays, mesh cache, vertex buffer
BYTES_PER_IMAGE_TEXEL = 68       # Blender's buffers, our pixels and atlas, the upload, the texture
TILE_SAMPLES = 1 << 20           # shading samples a camera tile holds at most, with its border
BYTES_PER_TRACED_TRIANGLE = 600  # a BVHTree of the triangles, built once before the workers fork
                                 # (they share its pages: cpu/raytrace.py)
BYTES_PER_VPL = 320              # a VPL's GPU tables (5 RGBA32F), its CPU arrays and their making
BYTES_PER_VPL_POINT = 392        # a point the VPL light is computed at: 19 RGBA32F texels at the
                                 # triage's peak (the points, totals, sums, masks, bits uploaded),
                                 # the read-backs and the triage's words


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


def memory_parts(settings: RenderSettings, quality: Quality, scene: Scene | None = None,
                 targets=None) -> dict[str, int]:
    """Bytes a frame needs, by what holds them: the camera's tile, the film and render result,
    shadow maps, captures, and, once the scene is exported, its geometry and images. Without a
    scene (before export), lights count as one area light and captures as two mirrors."""
    q = quality
    pixels = settings.width * settings.height
    tile = min(pixels * q.supersampling ** 2, TILE_SAMPLES)
    clustered = targets is not None and any(t.clusters for t in targets)
    parts = {"camera tile": tile * (BYTES_PER_SAMPLE + (BYTES_PER_CLUSTER_SAMPLE if clustered else 0)),
             "film and result": pixels * BYTES_PER_PIXEL}
    if scene is not None:
        from .core import lights as lightmath
        emitters = [e for e in (lightmath.emitter_from_light(l) for l in scene.lights) if e]
    else:
        emitters = None
    parts["shadow maps"] = shadow_map_bytes(q, emitters, scene, captures=targets is None or bool(targets))
    per_texel = BYTES_PER_SAMPLE + BYTES_PER_CAPTURE_TEXEL
    parts["captures"] = (sum(6 * t.resolution ** 2 * (per_texel + (BYTES_PER_CLUSTER_SAMPLE if t.clusters else 0)
                                                      + (BYTES_PER_LEVEL_TEXEL if t.levels else 0))
                             for t in (targets or ())) if q.reflection_bounces else 0)
    if q.indirect_light:
        camera_points = tile / max(q.vpl_stride or q.supersampling, 1) ** 2
        capture_points = max((6 * t.resolution ** 2 for t in (targets or ())), default=0) / q.vpl_capture_stride ** 2
        parts["indirect light"] = int(q.vpl_count * BYTES_PER_VPL
                                      + max(camera_points, capture_points) * BYTES_PER_VPL_POINT)
    if scene is not None:
        parts["geometry"] = scene.triangle_count * BYTES_PER_TRIANGLE
        if q.indirect_light:
            parts["ray tracer"] = scene.triangle_count * BYTES_PER_TRACED_TRIANGLE
        parts["images"] = sum(img.pixels.shape[0] * img.pixels.shape[1] for img in scene.images) \
            * BYTES_PER_IMAGE_TEXEL
    return parts


def shadow_map_bytes(quality: Quality, emitters=None, scene: Scene | None = None,
                     captures: bool = True) -> int:
    """Bytes of the camera's and (with `captures`) the captures' shadow maps (R32F) and their
    depth targets."""
    from .core import lights as lightmath, world as worldmath
    q = quality
    if not q.shadows:
        return 0

    def maps(light_samples, sun_samples, world_samples, res):
        total = 0
        kinds = [e.kind for e in emitters if e.cast_shadow] if emitters is not None else [lightmath.KIND_POLYGON]
        for kind in kinds:
            if kind == lightmath.KIND_DISTANT:
                total += sun_samples * res * res * 4
            else:
                total += (1 if kind == lightmath.KIND_POINT else light_samples) * 6 * res * res * 4
        world = scene is None or not worldmath.is_black(scene.world)
        total += (world_samples if world else 0) * res * res * 4
        return total + 2 * res * res * 4      # depth targets

    camera = maps(q.light_samples, q.sun_samples, q.world_samples, q.shadow_resolution)
    capture = maps(min(q.capture_light_samples or q.light_samples, q.light_samples),
                   min(q.capture_light_samples or q.sun_samples, q.sun_samples),
                   min(q.capture_world_samples or q.world_samples, q.world_samples),
                   min(q.capture_shadow_resolution or q.shadow_resolution, q.shadow_resolution))
    return camera + (capture if q.reflection_bounces and captures else 0)


SHADOW_SHARE = 0.5   # of the memory a frame may use, what shadow maps may take at most


def fit_shadow_memory(scene: Scene, quality: Quality, memory_limit: int) -> tuple[Quality, str | None]:
    """The quality with shadow maps that fit SHADOW_SHARE of `memory_limit`: halving the shadow
    resolution (down to 128) first, then the light samples (down to 4); and a note of what was
    lowered, None when nothing had to be."""
    from .core import lights as lightmath
    emitters = [e for e in (lightmath.emitter_from_light(l) for l in scene.lights) if e]
    budget = SHADOW_SHARE * memory_limit
    fitted = quality
    while shadow_map_bytes(fitted, emitters, scene) > budget:
        if fitted.shadow_resolution > 128:
            fitted = fitted.with_(shadow_resolution=fitted.shadow_resolution // 2)
        elif fitted.light_samples > 4:
            fitted = fitted.with_(light_samples=max(4, fitted.light_samples // 2))
        else:
            break
    if fitted == quality:
        return quality, None
    before = shadow_map_bytes(quality, emitters, scene) / 2**30
    after = shadow_map_bytes(fitted, emitters, scene) / 2**30
    return fitted, (f"the shadow maps of {len(emitters)} lights at {quality.light_samples} samples and "
                    f"{quality.shadow_resolution}² would take {before:.1f} GiB: rendered at "
                    f"{fitted.light_samples} samples and {fitted.shadow_resolution}² ({after:.1f} GiB)")


def memory_estimate(settings: RenderSettings, quality: Quality, scene: Scene | None = None,
                    targets=None) -> int:
    """Bytes the frame will need (memory_parts' total), to refuse a render before allocating."""
    return sum(memory_parts(settings, quality, scene, targets).values())


def check_renderable(scene: Scene | None, settings: RenderSettings, quality: Quality,
                     memory_limit: int) -> None:
    """Raise RenderError with a clear message for a frame that cannot be rendered: no pixels, too
    much memory (naming what takes it and what to lower), a texture past the GPU's limits, no
    camera."""
    if settings.width < 1 or settings.height < 1:
        raise RenderError(f"render size {settings.width}×{settings.height} has no pixels")
    if quality.reflection_bounces and 6 * quality.cube_resolution > MAX_TEXTURE_SIZE:
        raise RenderError(f"a Cube Resolution of {quality.cube_resolution} is more than the "
                          f"{MAX_TEXTURE_SIZE // 6} a cube-map atlas can hold; lower it")
    if quality.shadow_resolution > MAX_TEXTURE_SIZE:
        raise RenderError(f"a Shadow Resolution of {quality.shadow_resolution} is more than the "
                          f"{MAX_TEXTURE_SIZE} texels a GPU texture may have; lower it")
    targets = plan_captures(scene, quality) if scene is not None and scene.camera is not None else None
    parts = memory_parts(settings, quality, scene, targets)
    need = sum(parts.values())
    if need > memory_limit:
        largest = sorted(parts.items(), key=lambda kv: -kv[1])[:2]
        advice = {"film and result": "lower the resolution",
                  "camera tile": "lower the supersampling",
                  "shadow maps": "lower Shadow Resolution or Light Samples",
                  "captures": "lower Cube Resolution or Mirror Bounces",
                  "geometry": "simplify the scene (fewer triangles: modifiers, particles)",
                  "indirect light": "lower VPLs or raise Indirect Stride",
                  "ray tracer": "simplify the scene or turn Indirect Light off",
                  "images": "use smaller image textures"}
        raise RenderError(
            f"a {settings.width}×{settings.height} render at {quality.supersampling}× supersampling "
            f"needs about {_size(need)}, more than the {_size(memory_limit)} available to it (most "
            f"for " + " and ".join(f"{k}: {_size(v)}" for k, v in largest) + "); " +
            "; ".join(advice[k] for k, _ in largest) + " (quality preset or Custom settings)")
    if scene is not None and scene.camera is None:
        raise RenderError("the scene has no camera: set one as the scene's active camera")


def _size(nbytes: float) -> str:
    return f"{nbytes / 2**30:.1f} GiB" if nbytes >= 2**30 else f"{nbytes / 2**20:.0f} MiB"


def indirect_plan(scene: Scene, quality: Quality) -> dict:
    """Whether the frame computes indirect light with VPLs, and with what; or why not."""
    q = quality
    if not q.indirect_light:
        return {"enabled": False, "reason": "Indirect Light is off"}
    from .cpu.vpl import emitter_sources
    lo, hi = scene.bounds()
    if scene.triangle_count == 0:
        return {"enabled": False, "reason": "the scene has no surfaces"}
    used = np.unique(scene.material_index)
    diffuse = [m for m in used if np.any(np.asarray(scene.materials[int(m)].diffuse_color) > 0)]
    if not diffuse:
        return {"enabled": False, "reason": "no surface has a diffuse colour: no VPL can hold light "
                                            "and none receives it (the VPL pass is skipped)"}
    sources = emitter_sources(scene, 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)))
    if not sources:
        return {"enabled": False, "reason": "nothing emits light"}
    bounces = light_bounces(scene, q)
    if bounces == 0:
        return {"enabled": False, "reason": "the scene's Light Paths allow no diffuse bounce"}
    return {"enabled": True, "vpls": q.vpl_count, "bounces": bounces, "seed": q.vpl_seed,
            "sources": [s.name for s in sources], "visibility": q.vpl_visibility,
            "threshold": q.vpl_threshold, "rest": q.vpl_rest, "rest_rate": q.vpl_rest_rate,
            "stride": q.vpl_stride or q.supersampling, "interleave": q.vpl_interleave, "clamp": q.vpl_clamp,
            "compensation": q.vpl_compensation, "capture_visibility": q.vpl_capture_visibility}


def prepare_vpls(renderer, scene: Scene, quality: Quality, plan: dict, test_break=None) -> bool:
    """Trace the frame's light paths and give the renderer their VPLs (plan["indirect"] says
    whether); False if cancelled. The ray tracer stays open for the shadow rays, until
    renderer.close()."""
    from .core.vpl import clamp_distance
    from .cpu.raytrace import RayTracer
    from .cpu.vpl import generate
    indirect = plan.get("indirect") or indirect_plan(scene, quality)
    plan["indirect"] = indirect
    if not indirect["enabled"]:
        renderer.set_vpls(None, None, 0.0)
        return True
    res = renderer.resources
    # Every call goes to the worker processes where there are any; the tree is built here once,
    # before they fork, and they share its pages (about BYTES_PER_TRACED_TRIANGLE a triangle).
    tracer = RayTracer(scene, min_pool_batch=1)
    vpls = generate(scene, tracer, quality, indirect["bounces"], res.centre, res.radius, test_break)
    if vpls is None:
        tracer.close()
        return False
    indirect.update(made=vpls.count, paths=vpls.paths, paths_from=dict(vpls.sources),
                    clamp_distance=clamp_distance(quality.vpl_clamp, res.radius))
    renderer.set_vpls(vpls, tracer, clamp_distance(quality.vpl_clamp, res.radius))
    return True


def vpl_summary(renderer, plan: dict) -> None:
    """The VPL passes' counts and seconds into plan["indirect"] (after the frame)."""
    indirect = plan.get("indirect")
    if indirect and indirect.get("enabled"):
        for role, stats in renderer.vpl_stats.items():
            indirect[role] = stats.as_dict()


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
            shadow_maps += lightmath.sun_shadow_samples(e, quality.sun_samples, quality.world_samples)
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
                             "resolution": t.resolution, "reasons": list(t.reasons),
                             "clusters": t.clusters} for t in targets],
            "no_reflections": capture_plan(scene, quality)[1],
            "indirect": indirect_plan(scene, quality),
            "capture_shadows": {"light_samples": quality.capture_light_samples or quality.light_samples,
                                "world_samples": quality.capture_world_samples or quality.world_samples},
            "memory": memory_parts(RenderSettings(scene.camera.width, scene.camera.height)
                                   if scene.camera is not None else RenderSettings(1, 1),
                                   quality, scene, targets),
            "quality": quality.as_dict()}


@dataclass(frozen=True)
class Tile:
    """A rectangle of image pixels [x0, x1) × [y0, y1) (row 0 at the bottom) and the image
    samples rendered for it: its own and a border as wide as the pixel filter reaches (clipped
    at the image), so tiles filter seamlessly."""
    x0: int
    y0: int
    x1: int
    y1: int
    samples: tuple      # (sx0, sy0, sx1, sy1) image samples

    @property
    def pixels(self) -> tuple:
        return (self.x0, self.y0, self.x1, self.y1)


def filter_reach(ss: int, filter_width: float) -> int:
    """Samples beyond a pixel's own that its filter reads (core/film.filter_taps)."""
    return int(np.ceil(filter_width * ss)) + ss


def vpl_margin(quality: Quality) -> int:
    """Samples beyond the filter's reach a tile's border needs so that its VPL light is the
    whole image's: the points a pixel's light is upsampled from, and those their rest's
    visibility is shared over (Quality.vpl_rest_radius), and the interleaving filter's
    (vpl_interleave − 1), bias compensation's taps (core/vpl.py COMPENSATION_REACH) and one more
    for a block the border cuts."""
    if not quality.indirect_light:
        return 0
    from .core.vpl import COMPENSATION_REACH
    points = quality.vpl_rest_radius + quality.vpl_interleave + 1
    if quality.vpl_compensation:
        points += COMPENSATION_REACH
    return points * max(quality.vpl_stride or quality.supersampling, 1)


def plan_tiles(region: tuple, width: int, height: int, ss: int, filter_width: float,
               max_samples: int | None = None, margin: int = 0) -> list[Tile]:
    """Tiles covering the pixel region (x0, y0, x1, y1) of a width × height image, each at most
    max_samples (default TILE_SAMPLES) shading samples with its border of the filter's reach
    (and `margin` samples more beyond it), in rows from the bottom (Blender's order)."""
    max_samples = max_samples or TILE_SAMPLES
    # The tiles' pixels are laid out by the filter's reach alone; the margin widens their borders
    # (a few per cent more samples), so turning it on moves no tile.
    side = max(int(np.sqrt(max_samples)) - 2 * filter_reach(ss, filter_width), ss) // ss   # pixels a tile side
    reach = filter_reach(ss, filter_width) + margin
    x0, y0, x1, y1 = region
    tiles = []
    for ty in range(y0, y1, side):
        for tx in range(x0, x1, side):
            px = (tx, ty, min(tx + side, x1), min(ty + side, y1))
            tiles.append(Tile(*px, (max(0, px[0] * ss - reach), max(0, px[1] * ss - reach),
                                    min(width * ss, px[2] * ss + reach),
                                    min(height * ss, px[3] * ss + reach))))
    return tiles


def camera_view(scene: Scene, ss: int, samples: tuple | None = None):
    """The camera's view of the image samples (sx0, sy0, sx1, sy1) (default: all of them): the
    camera's projection narrowed to that rectangle, so a tile sees exactly what it would see as
    part of the whole image."""
    from .gpu.gbuffer import View
    cam = scene.camera
    world_from_camera = np.asarray(cam.world_from_camera, dtype=np.float64)
    view_from_world = np.linalg.inv(world_from_camera)
    forward = -world_from_camera[:3, 2]
    forward = forward / np.linalg.norm(forward)
    w, h = cam.width * ss, cam.height * ss
    sx0, sy0, sx1, sy1 = samples or (0, 0, w, h)
    # NDC of the rectangle's edges, mapped onto [-1, 1] (in clip space, so for perspective and
    # orthographic projections alike).
    lo = np.array([2.0 * sx0 / w - 1.0, 2.0 * sy0 / h - 1.0])
    hi = np.array([2.0 * sx1 / w - 1.0, 2.0 * sy1 / h - 1.0])
    narrow = np.eye(4)
    narrow[0, 0], narrow[1, 1] = 2.0 / (hi - lo)
    narrow[0, 3], narrow[1, 3] = -(hi + lo) / (hi - lo)
    clip_from_world = narrow @ np.asarray(cam.projection, np.float64) @ view_from_world
    return View(clip_from_world, world_from_camera[:3, 3].copy(), forward, sx1 - sx0, sy1 - sy0,
                cam.ortho)


SHADOW_FIT_SIDE = 192   # the coarse camera view shadow cascades are fitted to, its longer side


def coarse_camera_view(scene: Scene):
    """The camera's view at most SHADOW_FIT_SIDE samples a side (its projection unchanged)."""
    view = camera_view(scene, 1)
    scale = min(1.0, SHADOW_FIT_SIDE / max(view.width, view.height))
    view.width, view.height = max(1, round(view.width * scale)), max(1, round(view.height * scale))
    return view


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
                    t.object_index, np.array(t.origin), t.resolution, t.clusters, t.levels)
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
            _gather(gathered, passes, tile, region)
        else:
            on_tile(tile, passes)
    timings["total"] = time.perf_counter() - t0
    vpl_summary(renderer, plan)
    return FrameResult(gathered or {}, timings, plan, list(scene.warnings))


def _gather(gathered: dict, passes: dict, tile: Tile, region: tuple) -> None:
    rx0, ry0, rx1, ry1 = region
    for name, data in passes.items():
        if name not in gathered:
            gathered[name] = np.zeros((ry1 - ry0, rx1 - rx0, data.shape[-1]), np.float32)
        gathered[name][tile.y0 - ry0:tile.y1 - ry0, tile.x0 - rx0:tile.x1 - rx0] = data
