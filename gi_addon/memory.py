"""The memory model of a frame: what it holds, by part, measured on Mesa llvmpipe (GPU memory is
host memory there); the frame refused before it allocates when it cannot fit, and shadow maps
lowered to their share (no bpy here). The constants are measured by tests/memory_probe.py on
scenes where each part dominates (tests/test_real_scenes.py, bench/results/memory.md)."""
from __future__ import annotations

from .core.planner import plan_captures
from .core.quality import Quality
from .core.shading_rate import MAX_SHARE
from .frame import RenderError, RenderSettings
from .gpu.resources import MAX_TEXTURE_SIZE
from .scene import Scene
from .tiles import TILE_SAMPLES

# What a frame holds, in bytes, measured on Mesa llvmpipe (GPU memory is host memory there) by
# tests/memory_probe.py on scenes where each term dominates (tests/test_real_scenes.py):
BYTES_PER_SAMPLE = 23 * 16       # a shaded sample: 4 G-buffer, 18 shading, 1 visibility RGBA32F
BYTES_PER_CLUSTER_SAMPLE = 4 * 16  # and its cluster sums, in views of clustered objects
BYTES_PER_RATE_SLOT = 13 * 16   # adaptive shading's compact view: 4 G-buffer, 8 light, 1
                                 # visibility RGBA32F and the layout's textures, at most MAX_SHARE
                                 # of a camera tile's samples and at most a capture's texels
                                 # (estimated from the buffers, not probed)
BYTES_PER_CAPTURE_TEXEL = 32     # a capture's atlas and ids (RGBA32F each)
BYTES_PER_LEVEL_TEXEL = 64       # its box pyramid and GGX levels (two RGBA32F texels per texel)
BYTES_PER_PIXEL = 200            # the film's read-backs, Blender's render result (33 floats)
BYTES_PER_TRIANGLE = 880         # Blender's triangulation, scene arrays, mesh cache, vertex buffer
BYTES_PER_IMAGE_TEXEL = 68       # Blender's buffers, our pixels and atlas, the upload, the texture
BYTES_PER_TRACED_TRIANGLE = 230  # a BVHTree of the triangles, built once before the workers fork
                                 # (they share its pages: cpu/raytrace.py), at its build's peak
                                 # (the input lists of the distinct vertices: 1.2 M triangles
                                 # +274 MB while built, +162 MB after)
BYTES_PER_BLURRED_TRIANGLE = 870  # motion blur: the shutter's two other exports, the moved
                                  # corners and normals and their vertex buffer (estimated from
                                  # the arrays, not probed)
BYTES_PER_AVERAGED_PIXEL = 640   # depth of field or motion blur: the film's float64 sums of the
                                 # views (20 RGBA buffers a pixel)
BYTES_PER_VPL = 320              # a VPL's GPU tables (5 RGBA32F), its CPU arrays and their making
BYTES_PER_VPL_POINT = 392        # a point the VPL light is computed at: 19 RGBA32F texels at the
                                 # triage's peak (the points, totals, sums, masks, bits uploaded),
                                 # the read-backs and the triage's words


def memory_parts(settings: RenderSettings, quality: Quality, scene: Scene | None = None,
                 targets=None) -> dict[str, int]:
    """Bytes a frame needs, by what holds them: the camera's tile, the film and render result,
    shadow maps, captures, and, once the scene is exported, its geometry and images. Without a
    scene (before export), lights count as one area light and captures as two mirrors."""
    q = quality
    pixels = settings.width * settings.height
    tile = min(pixels * q.supersampling ** 2, TILE_SAMPLES)
    clustered = targets is not None and any(t.clusters for t in targets)
    per_sample = BYTES_PER_SAMPLE + (BYTES_PER_CLUSTER_SAMPLE if clustered else 0)
    if q.adaptive_shading and q.supersampling > 1:
        per_sample += MAX_SHARE * (BYTES_PER_RATE_SLOT + (BYTES_PER_CLUSTER_SAMPLE if clustered else 0))
    parts = {"camera tile": int(tile * per_sample), "film and result": pixels * BYTES_PER_PIXEL}
    if scene is not None:
        from .core import mesh_lights
        emitters = mesh_lights.scene_emitters(scene, q.mesh_lights)
    else:
        emitters = None
    parts["shadow maps"] = shadow_map_bytes(q, emitters, scene, captures=targets is None or bool(targets))
    per_texel = BYTES_PER_SAMPLE + BYTES_PER_CAPTURE_TEXEL
    if q.adaptive_shading:    # each capture's compact view, kept for its later rounds
        per_texel += BYTES_PER_RATE_SLOT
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
        if scene.tangents is not None:
            # The tangent frames: the scene's array and the vertex buffer's copy.
            parts["geometry"] += 2 * scene.tangents.nbytes
        if scene.blur is not None:
            parts["motion blur"] = scene.triangle_count * BYTES_PER_BLURRED_TRIANGLE
        if scene.blur is not None or (scene.camera is not None and scene.camera.lens is not None):
            parts["views averaged"] = min(pixels, tile) * BYTES_PER_AVERAGED_PIXEL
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
        if emitters is None:          # before export: one area light
            layers = [6 * light_samples]
        else:
            layers = [sun_samples if e.kind == lightmath.KIND_DISTANT
                      else 6 * lightmath.shadow_sample_count(e, light_samples) for e in emitters if e.cast_shadow]
        total = sum(layers) * res * res * 4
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
    from .core import mesh_lights
    emitters = mesh_lights.scene_emitters(scene, quality.mesh_lights)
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
                  "images": "use smaller image textures",
                  "motion blur": "simplify the scene or turn Motion Blur off (Output Properties)",
                  "views averaged": "lower the resolution"}
        raise RenderError(
            f"a {settings.width}×{settings.height} render at {quality.supersampling}× supersampling "
            f"needs about {_size(need)}, more than the {_size(memory_limit)} available to it (most "
            f"for " + " and ".join(f"{k}: {_size(v)}" for k, v in largest) + "); " +
            "; ".join(advice[k] for k, _ in largest) + " (quality preset or Custom settings)")
    if scene is not None and scene.camera is None:
        raise RenderError("the scene has no camera: set one as the scene's active camera")


def _size(nbytes: float) -> str:
    return f"{nbytes / 2**30:.1f} GiB" if nbytes >= 2**30 else f"{nbytes / 2**20:.0f} MiB"
