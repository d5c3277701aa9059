"""Shadow maps of a frame's lights and world, rendered once and shared by every view.

Orthographic maps (a sun's, the world's) come in cascades fitted to what the camera sees
(core/shadow_fit.py), the last one spanning the scene.

Each light gets shadow maps at a few fixed sample points on it (cube atlases of distances) or,
for a sun and for the world, along a few directions (orthographic depth maps); a receiver's
visible fraction of the light is the weighted mean of their tests (Heitz et al. 2018's ratio
estimator). A light's maps are the layers of one array texture, with each sample's point,
direction and frame in a small table, so one draw of visibility.glsl tests them all. A frame may
hold two sets: the camera's, and fewer samples for the cube captures, whose faces are seen only
in mirrors (the plan chooses: Quality.capture_light_samples, capture_world_samples).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import lights as lightmath
from ..core import shadow_fit
from ..core import world as worldmath
from .gbuffer import CUBE_FACES, matrix_uniform, look_at, perspective
from .programs import ParamBlock, PassProgram
from .passes import MATERIAL_LIBRARIES
from .programs import NORMAL_SAMPLERS
from .resources import texture

VISIBILITY = PassProgram(
    "visibility.glsl", ("lights.glsl",) + MATERIAL_LIBRARIES + ("shadow_compare.glsl",), ("out_visible",),
    ParamBlock("VisibilityParams", (("emitter", "int"), ("count", "int"), ("resolution", "int"),
                                    ("directional", "int"), ("glossy", "int"))))
SHADOW_TABLE_TEXELS = 5   # per sample: point, travel + weight, frame rows x and y, radius


@dataclass
class ShadowSet:
    """The shadow samples of one light (or the world): `count` maps in one array texture of
    S × S layers (a cube map's six faces are six layers, orthographic maps one), and their table."""
    maps: object                  # GPUTexture array (R32F), None without samples
    table: object                 # GPUTexture (SHADOW_TABLE_TEXELS × count, RGBA32F)
    count: int
    directional: bool
    resolution: int
    inputs: np.ndarray | None = None   # what its layers were drawn with (_inputs): kept while equal


@dataclass
class ShadowMaps:
    """The shadow sets of each emitter (in SceneResources.emitters order) and of the world."""
    lights: list[ShadowSet] = field(default_factory=list)
    world: ShadowSet | None = None
    resolution: int = 1
    rendered: list = field(default_factory=list)   # what build() rendered (the rest was kept)

    def build(self, resources, programs, quality, light_samples: int, sun_samples: int,
              world_samples: int, resolution: int, sky_samples: int | None = None,
              sun_fit: ShadowFit | None = None, world_fit: ShadowFit | None = None,
              seen: ShadowFit | None = None, test_break=lambda: False,
              kept: 'ShadowMaps | None' = None, redo=None, progress=None):
        """Render each light's maps at `light_samples` points (`sun_samples` directions for a
        sun, more for a wide one: as many as `sky_samples` spread over the sphere would put on
        it; one point for a point light) and `world_samples` world directions, each map
        `resolution` texels a side (a face, for cube maps). sun_fit, world_fit: cascades for
        the orthographic maps, fitted to what the camera sees (default: one frame, the scene);
        seen: what the camera sees, for the cube maps' depth range (default: the scene's).
        kept: maps made before for the same emitters (the viewport's before its scene changed,
        an animation's frame before): an emitter's set (or the world's) whose index (or "world")
        is not in `redo`, the sets whose geometry changed, is kept where its frames are those
        this build would render (each layer's uniforms the same: the scene's bounds and what the
        camera sees did not move them), so a kept set is the set it would render. `rendered`
        lists what was rendered (emitter indices, "world"). progress(fraction, words) after each
        emitter's set and the world's."""
        self.resolution = size = resolution
        self.lights, self.rendered = [], []
        renderer = ShadowRenderer(resources, programs, size)
        redo = set(redo or ())
        for i, e in enumerate(resources.emitters):
            shadows = quality.shadows and e.cast_shadow and resources.has_geometry
            candidate = kept.lights[i] if kept is not None and i not in redo and i < len(kept.lights) else None
            renderer.candidate = candidate
            if shadows and e.kind == lightmath.KIND_DISTANT:
                count = lightmath.sun_shadow_samples(e, sun_samples, sky_samples or quality.world_samples)
                dirs = lightmath.sun_sample_directions(e, count)
                self.lights.append(renderer.ortho_set(dirs, np.ones(len(dirs)), sun_fit,
                                                      resources.blocker_geometry(e),
                                                      spread=lightmath.cone_spread(e, len(dirs))))
            elif shadows:
                count = lightmath.shadow_sample_count(e, light_samples)
                facing = e.direction if e.kind == lightmath.KIND_POLYGON and not e.two_sided else None
                # A mesh light's own surface (every emissive one) stays out of its maps; a
                # shadow-linked light's maps hold its blockers alone.
                geometry = resources.unlit_geometry if e.mesh else resources.blocker_geometry(e)
                self.lights.append(renderer.cube_set(lightmath.shadow_sample_points(e, count), seen,
                                                     facing, geometry))
            else:
                self.lights.append(ShadowSet(None, None, 0, False, size))
            if shadows and self.lights[-1] is not candidate:
                self.rendered.append(i)
            if progress is not None:
                progress((i + 1) / (len(resources.emitters) + 1),
                         f"Shadow maps: {e.name} ({i + 1} of {len(resources.emitters)})")
            if test_break():
                return
        self.world = None
        renderer.candidate = kept.world if kept is not None and "world" not in redo else None
        if not resources.world_black and quality.shadows and resources.has_geometry and world_samples:
            dirs, weights = worldmath.shadow_directions(resources.scene.world, resources.scene.images,
                                                        world_samples)
            keep = weights > 0.0
            if keep.any():
                self.world = renderer.ortho_set(-dirs[keep], weights[keep], world_fit)
                if self.world is not renderer.candidate:
                    self.rendered.append("world")


class ShadowRenderer:
    def __init__(self, resources, programs, size: int):
        import gpu
        self.gpu, self.resources, self.size = gpu, resources, size
        # Surfaces with an opacity program cast shadows through it (MATERIAL_OPACITY).
        self.opacity = any(m.opacity_texture >= 0 for m in resources.scene.materials) and \
            programs.normal_patterns is not None
        self.program = programs.geometry("shadow.glsl", normals=self.opacity)
        self._depth = {}
        self.candidate: ShadowSet | None = None   # a kept set the next set may be (build())

    def _target(self, w, h, layers):
        if (w, h) not in self._depth:
            self._depth[(w, h)] = self.gpu.types.GPUTexture((w, h), format='DEPTH_COMPONENT32F')
        return self.gpu.types.GPUTexture((w, h), layers=layers, format='R32F'), self._depth[(w, h)]

    def _begin(self, fb):
        gpu = self.gpu
        fb.clear(color=(3.0e38, 0.0, 0.0, 0.0), depth=1.0)
        gpu.state.depth_test_set('LESS')
        gpu.state.depth_mask_set(True)
        gpu.state.face_culling_set('NONE')
        self.program.bind()
        if self.opacity:
            textures = self.resources.textures()
            for name in NORMAL_SAMPLERS:
                self.program.uniform_sampler(name, textures[name])

    def cube_set(self, points: np.ndarray, fit=None, facing: np.ndarray | None = None,
                 geometry="scene") -> ShadowSet:
        """Cube maps of distances from each point: six layers a point (OpenGL's face order), so a
        face may be as large as a texture (a 6-face atlas would cap it at a sixth of that), of
        `geometry` (a batch, None: nothing casts a shadow; default: the whole scene's)."""
        gpu, size, res = self.gpu, self.size, self.resources
        geometry = res.geometry if geometry == "scene" else geometry
        fars = []
        for point in points:
            far = float(np.linalg.norm(point - res.centre) + res.radius) * 1.01 + 1e-6
            if fit is not None and len(fit.points):
                # The surfaces the camera sees are all the receivers these maps serve: reaching
                # only them keeps a distant stray object from pushing the near plane (1e-5 of
                # the far one, for the depth buffer's precision) past the geometry by the light.
                far = float(np.linalg.norm(fit.points - point, axis=1).max()) * 1.02 + 1e-6
            fars.append(_rounded_up(far))
        layers = [(point, proj_view, rect) for point, far in zip(points, fars)
                  for proj_view, rect in self._cube_faces(point, far, facing)]
        inputs = _inputs(size, [(p, (0.0, 0.0, 0.0), m, r) for p, m, r in layers])
        if self.candidate is not None and _same_inputs(self.candidate, inputs):
            return self.candidate
        maps, depth = self._target(size, size, 6 * len(points))
        table = np.zeros((len(points), SHADOW_TABLE_TEXELS, 4), np.float32)
        for index, (point, far) in enumerate(zip(points, fars)):
            proj = perspective(0.5 * np.pi, 1.0, far * 1e-5, far)
            for face, (f, up) in enumerate(CUBE_FACES):
                rect = (0, 0, size, size) if facing is None else front_texels(f, up, facing, size)
                if rect is None:
                    continue   # a one-sided light lights nothing this face could show
                fb = gpu.types.GPUFrameBuffer(depth_slot=depth,
                                              color_slots=({"texture": maps, "layer": 6 * index + face},))
                with fb.bind():
                    gpu.state.viewport_set(0, 0, size, size)
                    gpu.state.scissor_set(rect[0], rect[1], rect[2] - rect[0], rect[3] - rect[1])
                    gpu.state.scissor_test_set(True)
                    try:
                        self._begin(fb)
                        self.program.uniform_float("origin", (*point, 0.0))
                        self.program.uniform_float("travel", (0.0, 0.0, 0.0, 0.0))
                        self.program.uniform_float("clip_from_world", matrix_uniform(proj @ look_at(point, f, up)))
                        if geometry is not None:
                            geometry.draw(self.program)
                    finally:
                        gpu.state.scissor_test_set(False)
                        gpu.state.depth_test_set('NONE')
            table[index, 0, :3] = point
            table[index, 1, 3] = 1.0
        return ShadowSet(maps, texture(table), len(points), False, size, inputs)

    def _cube_faces(self, point, far, facing):
        """(clip_from_world, the texels drawn) of each face of a point's cube map drawn."""
        proj = perspective(0.5 * np.pi, 1.0, far * 1e-5, far)
        for f, up in CUBE_FACES:
            rect = (0, 0, self.size, self.size) if facing is None else front_texels(f, up, facing, self.size)
            if rect is not None:
                yield proj @ look_at(point, f, up), rect

    def ortho_set(self, travels: np.ndarray, weights: np.ndarray, fit=None, geometry="scene",
                  spread: float = 0.0) -> ShadowSet:
        """Orthographic depth maps along each direction light travels: the frames `fit` gives
        for a direction (ShadowFit: cascades fitted to what the camera sees, then the scene),
        or one frame framing the scene. The table marks each direction's last frame. spread:
        tan of the half-angle of the cone each direction stands for (a sun's share of its cap;
        0: a direction alone), tested as a soft shadow of that cone (core/lights.py
        cone_shadow_compare); blockers lie no nearer than the scene's bounding sphere."""
        gpu, size, res = self.gpu, self.size, self.resources
        geometry = res.geometry if geometry == "scene" else geometry
        radius = res.radius * 1.01
        frames = []
        for travel, weight in zip(travels, weights):
            travel = travel / np.linalg.norm(travel)
            per = (fit.frames(travel, size) if fit is not None
                   else [shadow_fit.scene_frame(travel, res.centre, radius)])
            frames += [(travel, weight, f, i == len(per) - 1) for i, f in enumerate(per)]
        inputs = _inputs(size, [(res.centre, travel * weight, f.shadow_from_world, (f.half_size, last, spread))
                                for travel, weight, f, last in frames])
        if self.candidate is not None and _same_inputs(self.candidate, inputs):
            return self.candidate
        maps, depth = self._target(size, size, len(frames))
        table = np.zeros((len(frames), SHADOW_TABLE_TEXELS, 4), np.float32)
        for layer, (travel, weight, frame, last) in enumerate(frames):
            fb = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=({"texture": maps, "layer": layer},))
            with fb.bind():
                self._begin(fb)
                gpu.state.viewport_set(0, 0, size, size)
                self.program.uniform_float("origin", (*res.centre, 1.0))
                self.program.uniform_float("travel", (*travel, 0.0))
                self.program.uniform_float("clip_from_world", matrix_uniform(frame.shadow_from_world))
                if geometry is not None:
                    geometry.draw(self.program)
                gpu.state.depth_test_set('NONE')
            table[layer, 0, :3] = res.centre
            table[layer, 1] = (*travel, weight)
            table[layer, 2], table[layer, 3] = frame.shadow_from_world[0], frame.shadow_from_world[1]
            table[layer, 4] = frame.half_size, float(last), spread, -radius
        return ShadowSet(maps, texture(table), len(frames), True, size, inputs)


def _rounded_up(far: float) -> float:
    """A cube map's far distance rounded up to a step of 2^(1/8) (at most 9 % more): what the
    camera sees moves it a little from frame to frame, and a map whose range did not move is
    kept (ShadowMaps.build)."""
    return float(2.0 ** (np.ceil(8.0 * np.log2(max(far, 1e-30))) / 8.0))


def _inputs(size: int, layers) -> np.ndarray:
    """Everything a set's layers are drawn with, as one array: the resolution, then each
    layer's origin, travel, clip_from_world and extra values (its texels, its frame's size)."""
    rows = [np.array([size], np.float64)]
    for origin, travel, matrix, extra in layers:
        rows += [np.asarray(origin, np.float64).ravel(), np.asarray(travel, np.float64).ravel(),
                 np.asarray(matrix, np.float64).ravel(), np.asarray(extra, np.float64).ravel()]
    return np.concatenate(rows)


def _same_inputs(kept: 'ShadowSet', inputs: np.ndarray) -> bool:
    return kept.inputs is not None and kept.inputs.shape == inputs.shape and np.array_equal(kept.inputs, inputs)


# Texels a cube face's front region is widened by (front_texels): a receiver's lookup moves by
# its normal offset (1.5 texels at the face's centre, up to √3 times that at its corners) and
# reads 2 × 2 texels around it.
FRONT_MARGIN = 6


def front_texels(forward: np.ndarray, up: np.ndarray, facing: np.ndarray, size: int):
    """The texels (x0, y0, x1, y1) of a size² cube face (look_at(point, forward, up), 90°) that a
    one-sided light shining along `facing` can need: the bounding box of the face's directions d
    with d · facing > 0, widened by FRONT_MARGIN texels; None where there are none. A receiver
    the light reaches lies in front of it, and visibility.glsl tests no sample it is behind, so
    the texels outside are never read: they are neither cleared nor drawn."""
    view = look_at(np.zeros(3), forward, up)         # the face's rows: right, up, −forward
    r, u, f = view[0, :3], view[1, :3], -view[2, :3]
    n = np.asarray(facing, np.float64)
    # The direction through NDC (x, y) is x·r + y·u + f: in front where a + b·x + c·y > 0.
    a, b, c = float(f @ n), float(r @ n), float(u @ n)
    square = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    value = [a + b * x + c * y for x, y in square]
    inside = []            # the square clipped to the half-plane (Sutherland–Hodgman, one edge)
    for i, (p, vp) in enumerate(zip(square, value)):
        q, vq = square[(i + 1) % 4], value[(i + 1) % 4]
        if vp > 0.0:
            inside.append(p)
        if (vp > 0.0) != (vq > 0.0):
            t = vp / (vp - vq)
            inside.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    if not inside:
        return None
    xs, ys = np.array(inside).T
    to_texel = lambda v: (v + 1.0) * 0.5 * size
    x0, x1 = to_texel(xs.min()), to_texel(xs.max())
    y0, y1 = to_texel(ys.min()), to_texel(ys.max())
    clip = lambda v: int(min(max(v, 0), size))
    rect = (clip(np.floor(x0) - FRONT_MARGIN), clip(np.floor(y0) - FRONT_MARGIN),
            clip(np.ceil(x1) + FRONT_MARGIN), clip(np.ceil(y1) + FRONT_MARGIN))
    return rect if rect[2] > rect[0] and rect[3] > rect[1] else None


@dataclass
class ShadowFit:
    """What the camera sees, to fit orthographic shadow frames to (core/shadow_fit.py): surface
    points of a coarse camera view, the eye, and how many cascades a sun and the world get."""
    points: np.ndarray
    eye: np.ndarray
    cascades: int
    scene_centre: np.ndarray
    scene_radius: float

    def frames(self, travel: np.ndarray, resolution: int):
        return shadow_fit.fit_frames(travel, self.points, self.eye, self.cascades, resolution,
                                     self.scene_centre, self.scene_radius)


def accumulate_visibility(programs, fb, width: int, height: int, textures: dict,
                          shadows: ShadowSet | None, emitter_index: int, glossy: bool = False):
    """(Σ w·v, Σ w) over a light's shadow samples into fb's target, in one draw; with `glossy`
    (the world) also the same weighted by the glossy lobe around the reflected direction."""
    import gpu
    with fb.bind():
        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        if shadows is None or shadows.count == 0:
            return
        gpu.state.viewport_set(0, 0, width, height)
        programs.draw(VISIBILITY, {**textures, "shadow_maps": shadows.maps, "shadow_table": shadows.table},
                      {"emitter": emitter_index, "count": shadows.count,
                       "resolution": shadows.resolution, "directional": int(shadows.directional),
                       "glossy": int(glossy)})
