"""Distance cube maps of reflective objects, captured and kept on the GPU.

`capture` renders an object's surroundings from its reference point into one atlas G-buffer of
six faces (without the object itself), shades it with the frame's passes (and the shadow samples
the plan gives captures), and packs the outgoing radiance and the distance from the reference
point into the atlas the mirror pass searches (capture.glsl). Only the object ids and distances
come back to the CPU, to plan the next round (which captured objects this map shows) and for the
search's farthest distance; `GPUCapture.numpy()` reads the whole atlas for tests and the CPU twin.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import capture_levels as levelmath
from ..core.clusters import texel_directions
from ..core.cubemap import oct_decode, oct_encode
from ..core.reflections import SKY_TEST, CubeCapture
from .gbuffer import cube_views, rasterize
from .programs import ParamBlock, PassProgram
from .resources import read_texture, texture

CAPTURE = PassProgram("capture.glsl", (), ("out_atlas", "out_ids"),
                      ParamBlock("CaptureParams", (("origin", "vec4"),)))


@dataclass
class SelfMap:
    """A refractive object alone seen from its reference point (core/refraction.py): an atlas
    (6S × S, RGBA32F) of its surface's outward normal and distance, on the GPU."""
    texture: object
    size: int
    max_distance: float


def self_map(renderer, object_index: int, origin: np.ndarray, size: int) -> SelfMap:
    """The self map of one object: its faces alone rasterized from origin into six faces, each
    texel's distance and the normal turned away from origin (the G-buffer turns it to face
    the viewer there: the inside's)."""
    from ..core.refraction import self_map_from_arrays
    from ..core.reflections import SKY_DISTANCE
    res = renderer.resources
    far = float(np.linalg.norm(origin - res.centre) + res.radius) * 1.01 + 1e-30
    gbuffer = rasterize(res, renderer.programs, cube_views(origin, size, far), only_object=object_index)
    normal, position = gbuffer.read("g_normal"), gbuffer.read("g_position")
    covered = normal[..., 3] > 0.5
    distance = np.where(covered, np.linalg.norm(position[..., :3] - origin, axis=-1), SKY_DISTANCE)
    made = self_map_from_arrays(distance, np.where(covered[..., None], -normal[..., :3], 0.0), origin, object_index)
    return SelfMap(texture(made.atlas), size, made.max_distance)


@dataclass
class GPUCapture:
    """One object's distance cube map on the GPU: atlas (6S × S, RGBA32F: radiance, distance)."""
    texture: object
    origin: np.ndarray                 # (3,) reference point, world
    object_index: int
    size: int                          # face size S
    max_distance: float                # farthest finite stored distance (0 if only sky)
    ids: np.ndarray | None = None      # (S, 6S) object index + 1 seen per texel, 0 for sky
    seen: frozenset = field(default_factory=frozenset)
    ids_texture: object = None         # (6S × S) object id + 1, distance, octahedral normal
    normals: np.ndarray | None = None  # (S, 6S, 3) the surfaces' normals (0 for sky)
    clusters: object = None            # its glossy clusters on the GPU (gpu/clusters.py), if made
    levels: object = None              # its filtered levels (gpu/capture_levels.py), if made
    proxy: tuple | None = None         # (lo, hi) the box of what it shows, for 'parallax' 
    self_map: SelfMap | None = None    # a refractive object's own surface (refraction.glsl)
    _atlas: np.ndarray | None = None

    def numpy(self) -> CubeCapture:
        """The capture as the numpy twin reads it (the atlas read back once)."""
        if self._atlas is None:
            self._atlas = read_texture(self.texture, 6 * self.size, self.size)
        return CubeCapture(self._atlas, self.origin, self.object_index, self.max_distance,
                           self.ids, self.seen, self.normals)

    @classmethod
    def upload(cls, c: CubeCapture) -> GPUCapture:
        """A numpy capture (made or edited on the CPU) on the GPU."""
        ids = np.zeros(c.atlas.shape, np.float32)
        if c.ids is not None:
            ids[..., 0] = c.ids
        ids[..., 1] = np.where(c.atlas[..., 3] < SKY_TEST, c.atlas[..., 3], 0.0)
        # Without normals, surfaces face o (as core/clusters.py assumes then).
        normals = c.normals if c.normals is not None else -texel_directions(c.size)
        ids[..., 2:] = np.where(np.linalg.norm(normals, axis=-1, keepdims=True) > 0,
                                oct_encode(normals), 0.0)
        return cls(texture(c.atlas), np.asarray(c.origin, np.float64), c.object_index, c.size,
                   c.max_distance, c.ids, c.seen, texture(ids), c.normals,
                   _atlas=np.asarray(c.atlas, np.float32))


@dataclass
class CaptureState:
    """A capture's six faces, shaded: what a later round redoes only the mirror pass on."""
    object_index: int
    origin: np.ndarray
    size: int
    shaded: object                     # ViewBuffers
    clusters: int = 0                  # K, its clusters (Quality.clustering); 0: not clustered
    levels: bool = False               # whether it is filtered for rough lobes
    self_map: SelfMap | None = None    # a refractive object's (made once: the object is still)
    first: GPUCapture | None = None    # the first round's map: its ids, distances and normals hold


def capture(renderer, object_index: int, origin: np.ndarray, size: int,
            shadows, clusters: int = 0, levels: bool = False) -> tuple[GPUCapture, CaptureState]:
    """The distance cube map of one object, shaded by the same passes as the camera with the
    captures set by renderer.set_captures and the given shadow samples, and its state; with
    `clusters`, clustered too (gpu/clusters.py), with `levels` filtered (gpu/capture_levels.py)."""
    res = renderer.resources
    origin = np.asarray(origin, np.float64)
    far = float(np.linalg.norm(origin - res.centre) + res.radius) * 1.01 + 1e-30
    gbuffer = renderer.rasterize(cube_views(origin, size, far), object_index)
    state = CaptureState(object_index, origin, size, renderer.shade(gbuffer, shadows=shadows, role="captures"), clusters,
                         levels)
    if object_index in res.refractive_objects:
        state.self_map = self_map(renderer, object_index, origin, size)
    state.first = _pack(renderer, state)
    return state.first, state


def recapture(renderer, state: CaptureState) -> GPUCapture:
    """The capture again with the cube maps set now: a round sees the previous round's mirrors,
    and only what its mirror pass finds changes (lights, world and colours are as before)."""
    from .passes import compose, glossy, mirror, refraction
    from . import shading_rate
    shaded = state.shaded
    lit = shaded.lit if shaded.lit is not None else shaded    # its compact view, if it had one
    lit.clear_mirrors()
    mirror.run(renderer, lit, renderer.captures)
    glossy.run(renderer, lit, renderer.captures)
    refraction.run(renderer, lit, renderer.captures)
    if lit is not shaded:
        shading_rate.scatter(renderer, lit, shaded, shaded.rate_plan)
    compose.run(renderer, shaded)
    return _pack(renderer, state, state.first)


def _pack(renderer, state: CaptureState, first: GPUCapture | None = None) -> GPUCapture:
    """The capture's atlas (its radiance and distances) made from its shaded faces; its ids,
    distances' range and normals read back, or, for a later round, the first round's (`first`:
    the geometry is the same, only the radiance changed)."""
    import gpu
    gbuffer, shaded, size, origin = state.shaded.gbuffer, state.shaded, state.size, state.origin
    w, h = 6 * size, size
    atlas = gpu.types.GPUTexture((w, h), format='RGBA32F')
    ids = gpu.types.GPUTexture((w, h), format='RGBA32F')
    fb = gpu.types.GPUFrameBuffer(color_slots=(atlas, ids))
    with fb.bind():
        gpu.state.viewport_set(0, 0, w, h)
        renderer.programs.draw(CAPTURE, {**gbuffer.textures, "shaded_combined": shaded.textures["combined"]},
                               {"origin": (*origin, 0.0)})
    if first is not None:
        made = GPUCapture(atlas, origin, state.object_index, size, first.max_distance, first.ids,
                          first.seen, first.ids_texture, first.normals, self_map=state.self_map)
        made.proxy = first.proxy
        return _finish(renderer, state, made)
    back = read_texture(ids, w, h)
    object_ids = np.rint(back[..., 0]).astype(np.int32)
    covered = object_ids > 0
    seen = frozenset(int(i) - 1 for i in np.unique(object_ids[covered]))
    max_distance = float(back[..., 1][covered].max()) if covered.any() else 0.0
    normals = np.where(covered[..., None], oct_decode(back[..., 2:4].astype(np.float64)), 0.0).astype(np.float32)
    made = GPUCapture(atlas, origin, state.object_index, size, max_distance, object_ids, seen,
                      ids, normals, self_map=state.self_map)
    if renderer.quality.glossy_method == "parallax":
        made.proxy = levelmath.proxy_of(origin, size, back[..., 1], covered)
    return _finish(renderer, state, made)


def _finish(renderer, state: CaptureState, made: GPUCapture) -> GPUCapture:
    """A packed capture's clusters and filtered levels, where it has them."""
    q = renderer.quality
    if state.clusters:
        from . import clusters
        made.clusters = clusters.build(renderer.programs, made, q.clustering, state.clusters)
    if state.levels:
        from . import capture_levels
        made.levels = capture_levels.build(renderer.programs, made, q.mirror_roughness)
    return made
