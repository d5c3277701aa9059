"""The GPU side of a frame, as steps the pipeline calls (and can put CPU work between).

`FrameRenderer` holds one exported scene's GPU resources (gpu/resources.py) and compiled programs
(gpu/programs.py) for a frame; `build_shadows` renders the lights' and the world's shadow maps
once; `rasterize` makes a view's G-buffer (gpu/gbuffer.py); `shade` runs the shading passes over
it (gpu/passes/: direct light, world light, mirrors, surface colours, then compose) into
`ViewBuffers`; `capture` makes an object's distance cube map with those same passes
(gpu/captures.py) and `set_captures` chooses the maps the mirror pass reads; `film` filters a
view's buffers to the pixel passes of the one pass table (gi_addon/render_passes.py). Runs only
inside a GPU context (an engine's render() or view_draw()).
"""
from __future__ import annotations

import numpy as np

from .. import render_passes
from ..core.vpl import light_bounces
from ..scene import Scene
from ..core.shading_rate import MAX_SHARE
from . import captures as capture_module, shading_rate
from .gbuffer import GBuffer, View, rasterize, rasterize_motion
from .passes import compose, direct, glossy, mirror, refraction, surface, vpl, world
from .passes.film import Film
from .programs import Programs
from ..core.patterns import glsl_programs
from .resources import SceneResources, adding_into, read_texture, wait_for
from .shadows import ShadowFit, ShadowMaps

SHADING_PASSES = frozenset(("lights", "world", "indirect", "mirrors", "surface"))
# Per-sample buffers of a shaded view (RGBA32F): light without colour (diffuse) and radiance with
# colour (glossy) as the light passes add them, what the passes reading the captures add (the
# mirror pass's direct and indirect radiance, the clusters' glossy radiance into the latter and
# their diffuse light, and the light the refraction pass finds through glass; kept apart, so a
# capture round can redo them alone), colours, emission, the world seen, and what compose.glsl
# makes of them all.
ACCUMULATED = ("diffuse_direct", "diffuse_indirect", "glossy_direct", "glossy_indirect",
               "mirror_direct", "mirror_indirect", "capture_diffuse", "transmission")
SURFACE = ("diffuse_color", "glossy_color", "emission", "environment", "transmission_color")
# One capture's clusters summed in batches before cluster_resolve.glsl makes their light.
CLUSTER_SUMS = ("cluster_lobe0", "cluster_lobe1", "cluster_lobe2", "cluster_diffuse")
COMPOSED = ("combined", "diffuse_direct_weighted", "diffuse_indirect_weighted",
            "glossy_direct_total", "glossy_indirect_total")
BUFFERS = ACCUMULATED + SURFACE + COMPOSED


class ViewBuffers:
    """The shading buffers of one G-buffer, and the framebuffers the passes draw into."""

    def __init__(self, gbuffer: GBuffer, lighting_only: bool = False):
        """lighting_only: the light passes' buffers alone (ACCUMULATED), for samples whose
        colours and composition are another view's (adaptive shading's compact view)."""
        import gpu
        self.gpu = gpu
        self.gbuffer = gbuffer
        self.width, self.height = w, h = gbuffer.width, gbuffer.height
        self.textures = {n: gpu.types.GPUTexture((w, h), format='RGBA32F')
                         for n in (ACCUMULATED if lighting_only else BUFFERS)}
        t = self.textures
        self.visibility = gpu.types.GPUTexture((w, h), format='RGBA32F')
        self.visibility_fb = gpu.types.GPUFrameBuffer(color_slots=(self.visibility,))
        self._direct_fb = gpu.types.GPUFrameBuffer(color_slots=(t["diffuse_direct"], t["glossy_direct"]))
        self._indirect_fb = gpu.types.GPUFrameBuffer(color_slots=(t["diffuse_indirect"], t["glossy_indirect"]))
        self._mirror_fb = gpu.types.GPUFrameBuffer(color_slots=(t["mirror_direct"], t["mirror_indirect"]))
        self._refraction_fb = gpu.types.GPUFrameBuffer(color_slots=(t["transmission"],))
        self._cluster_fb = gpu.types.GPUFrameBuffer(color_slots=(t["mirror_indirect"], t["capture_diffuse"]))
        self._sums_fb = None   # made by the first cluster_sums()
        self._world_fb = gpu.types.GPUFrameBuffer(color_slots=(t["diffuse_direct"], t["glossy_direct"],
                                                               t["mirror_direct"]))
        # The rows a pass for one object draws (object -> [(y0, y1)]): all of them, but in an
        # adaptive compact view (gpu/shading_rate.py Layout.spans).
        self.spans = lambda obj: [(0, h)]
        self.lit = self.rate_plan = None   # a capture's compact view and its layout (shade)
        self.surface_fb = self.compose_fb = None
        if not lighting_only:
            self.surface_fb = gpu.types.GPUFrameBuffer(color_slots=tuple(t[n] for n in SURFACE))
            self.compose_fb = gpu.types.GPUFrameBuffer(color_slots=tuple(t[n] for n in COMPOSED))
        for fb in (self._direct_fb, self._indirect_fb, self._cluster_fb, self._mirror_fb,
                   self._refraction_fb, self.surface_fb):
            if fb is not None:
                self._clear(fb)

    @staticmethod
    def _clear(fb):
        with fb.bind():
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))

    def clear_lighting(self):
        """Forget what every light pass but the VPLs' added."""
        for fb in (self._world_fb, self._cluster_fb, self._refraction_fb):
            self._clear(fb)

    def clear_mirrors(self):
        """Forget what the passes reading the captures added (a capture round redoing only them)."""
        self._clear(self._cluster_fb)
        self._clear(self._mirror_fb)
        self._clear(self._refraction_fb)

    def _adding(self, fb):
        return adding_into(fb, self.width, self.height)

    def direct_light(self):
        """Draws inside add into (Diffuse Direct light, Glossy Direct radiance)."""
        return self._adding(self._direct_fb)

    def world_light(self):
        """Draws inside add into (Diffuse Direct light, Glossy Direct radiance, the mirror
        pass's direct radiance: the world a pending capture's lobes see meanwhile)."""
        return self._adding(self._world_fb)

    def indirect_light(self):
        """Draws inside add into (Diffuse Indirect light, Glossy Indirect radiance): the VPLs'."""
        return self._adding(self._indirect_fb)

    def mirror_light(self):
        """Draws inside add into the mirror pass's (direct, indirect) radiance."""
        return self._adding(self._mirror_fb)

    def refraction_light(self):
        """Draws inside add into the light seen through glass (Transmission Indirect radiance)."""
        return self._adding(self._refraction_fb)

    def cluster_light(self):
        """Draws inside add into (the captures' glossy indirect radiance, their diffuse light)."""
        return self._adding(self._cluster_fb)

    def cluster_sums(self):
        """Draws inside add into one capture's cluster sums (CLUSTER_SUMS, made the first time:
        views without clusters do without them), cleared first."""
        if self._sums_fb is None:
            for n in CLUSTER_SUMS:
                self.textures[n] = self.gpu.types.GPUTexture((self.width, self.height), format='RGBA32F')
            self._sums_fb = self.gpu.types.GPUFrameBuffer(color_slots=tuple(self.textures[n] for n in CLUSTER_SUMS))
        self._clear(self._sums_fb)
        return self._adding(self._sums_fb)

    def over(self, obj: int):
        """Iterate once per row span a pass drawing object `obj` needs, the viewport set to it
        (inside one of the drawing contexts above); the whole view's viewport after."""
        for y0, y1 in self.spans(obj):
            self.gpu.state.viewport_set(0, y0, self.width, y1 - y0)
            yield
        self.gpu.state.viewport_set(0, 0, self.width, self.height)

    def wait(self):
        """Block until the shading is done (stage timings)."""
        wait_for(self.textures["combined" if "combined" in self.textures else "diffuse_direct"])

    def read(self, name: str) -> np.ndarray:
        """One buffer (or G-buffer target) as (h, w, 4) float32."""
        if name in self.gbuffer.textures:
            return self.gbuffer.read(name)
        return read_texture(self.textures[name], self.width, self.height)

    def numpy(self) -> dict[str, np.ndarray]:
        """Every buffer and G-buffer target read back (tests, the CPU's exact reference)."""
        return {n: self.read(n) for n in (*BUFFERS, *self.gbuffer.textures)}


def scene_patterns(scene: Scene, normals: bool = False) -> str | None:
    """The GLSL of the scene's node programs that the shading passes read (their materials'
    colours, weights and roughnesses), or with `normals` those the G-buffer and shadow maps
    read (shading normals, opacities); None without any. Cached on the scene."""
    if not scene.patterns:
        return None
    key = "normals_glsl" if normals else "patterns_glsl"
    if key not in scene.derived:
        used = {i for m in scene.materials for i in (m.normal_texture, m.opacity_texture)} if normals else \
            {i for m in scene.materials for i in (m.diffuse_texture, m.emission_texture, *(
                t for l in m.lobes for t in (l.texture, l.weight_texture, l.roughness_texture)))}
        scene.derived[key] = glsl_programs(scene.patterns, pattern_tables_start(scene), used)
    return scene.derived[key]


def pattern_tables_start(scene: Scene) -> int:
    """The image index of the first node program's constants table (they go last)."""
    return len(scene.images) - len(scene.patterns)


class FrameRenderer:
    """GPU resources and steps of one frame of one exported scene."""

    def __init__(self, scene: Scene, quality, test_break=None):
        self.scene = scene
        self.quality = quality
        self.test_break = test_break or (lambda: False)
        self.resources = SceneResources(scene, quality)
        from ..core.quality import FRESNEL_MODELS
        self.programs = Programs({"FRESNEL_MODEL": FRESNEL_MODELS.index(quality.fresnel_model)},
                                 scene_patterns(scene), scene_patterns(scene, normals=True))
        self.shadows = ShadowMaps()
        self.capture_shadow_maps = self.shadows
        self.captures: dict = {}
        self.vpls: vpl.GPUVPLs | None = None   # set by set_vpls, once a frame
        self.capture_vpls: vpl.GPUVPLs | None = None   # the fewer the captures shade with
        self.vpl_stats = {"camera": vpl.VPLStats(), "captures": vpl.VPLStats()}
        self.rate_stats: list[dict] = []     # adaptive shading's layouts (Layout.stats), a view each

    def set_vpls(self, vpls, tracer, clamp_distance: float):
        """The frame's virtual point lights (core/vpl.py VPLs, None: no indirect light) and the
        ray tracer their shadow rays go to (kept until close())."""
        q = self.quality
        if getattr(self, "_tracer", None) is not None and self._tracer is not tracer:
            self._tracer.close()          # the light paths before (the viewport's scene changed)
        self.vpls = (vpl.GPUVPLs(vpls, tracer, clamp_distance, q.vpl_interleave)
                     if vpls is not None and vpls.count else None)
        self.capture_vpls = self.vpls
        if self.vpls is not None and (vpls.count > q.vpl_capture_count or self.vpls.interleave > 1):
            # Captures shade every texel with all of theirs (no interleaving).
            self.capture_vpls = vpl.GPUVPLs(vpls.of_paths(q.vpl_capture_count), tracer, clamp_distance)
        self._tracer = tracer

    def reuse(self, scene: Scene, test_break=None, materials=()):
        """This renderer for the next frame of its scene, whose geometry, lights and world are the
        same (an animation's): its camera, and the materials numbered `materials` edited; the VPL
        counts start again."""
        self.test_break = test_break or (lambda: False)
        self.scene = self.resources.scene = scene
        if len(materials):
            self.resources.update_materials(scene, list(materials))
        self.programs.patterns = scene_patterns(scene)
        self.programs.normal_patterns = scene_patterns(scene, normals=True)
        self.vpl_stats = {"camera": vpl.VPLStats(), "captures": vpl.VPLStats()}
        self.rate_stats = []

    def release(self):
        """Keep only the shadow maps (for a renderer of the next frame to keep): the ray
        tracer's workers stop, the uploads (geometry, images, tables), VPLs and captures go."""
        self.close()
        self.resources = self.vpls = self.capture_vpls = None
        self.captures = {}

    def close(self):
        """Stop what the frame started outside the GPU (the ray tracer's worker processes)."""
        tracer = getattr(self, "_tracer", None)
        if tracer is not None:
            tracer.close()
            self._tracer = None

    # --- steps --------------------------------------------------------------------------------
    def seen_points(self, view: View) -> np.ndarray:
        """World positions (N, 3) of the surfaces a (coarse) view sees: what shadow cascades fit."""
        gbuffer = self.rasterize([view])
        covered = gbuffer.read("g_normal")[..., 3] > 0.5
        return gbuffer.read("g_position")[..., :3][covered].astype(np.float64)

    def build_shadows(self, world_samples: int | None = None, camera: View | None = None,
                      captures: bool = True, kept: 'FrameRenderer | None' = None, redo=None,
                      progress=None):
        """Render every light's shadow maps and `world_samples` world directions (default the
        quality's), once per frame; every view reuses them. `camera`: a coarse view of what the
        camera sees, to fit the orthographic maps' cascades to (Quality.shadow_cascades,
        world_cascades). Captures (when the frame has any) get their own, fewer samples, their
        maps spanning the scene (Quality.capture_*; 0: the camera's). kept: a renderer of the
        same emitters before its scene changed (the viewport's, an animation's previous frame),
        whose maps are kept but for the emitters (and "world") in `redo` (their geometry changed)
        and those whose frames moved (ShadowMaps.build). progress(fraction, words) after each
        emitter's set (the camera's, then the captures')."""
        q = self.quality
        world_samples = q.world_samples if world_samples is None else world_samples
        fits = {}
        res = self.resources
        if camera is not None and res.has_geometry:
            points = self.seen_points(camera)
            eye = np.asarray(camera.eye, np.float64)
            fits = {key: ShadowFit(points, eye, count, res.centre, res.radius * 1.01)
                    for key, count in (("seen", 0), ("sun", q.shadow_cascades),
                                       ("world", q.world_cascades)) if count or key == "seen"}
        camera_counts = (q.light_samples, q.sun_samples, world_samples, q.shadow_resolution)
        capture = (min(q.capture_light_samples or q.light_samples, q.light_samples),
                   min(q.capture_light_samples or q.sun_samples, q.sun_samples),
                   min(q.capture_world_samples or world_samples, world_samples),
                   min(q.capture_shadow_resolution or q.shadow_resolution, q.shadow_resolution))
        separate = captures and not (capture == camera_counts and not fits)   # the captures' own set
        # The kept maps as they are now (kept may be this renderer, an animation's frame before).
        kept_maps = (kept.shadows, kept.capture_shadow_maps) if kept is not None else (None, None)
        self.shadows = ShadowMaps()
        self.shadows.build(self.resources, self.programs, q, *camera_counts, q.world_samples,
                           sun_fit=fits.get("sun"), world_fit=fits.get("world"),
                           seen=fits.get("seen") if q.fit_shadow_range else None,
                           test_break=self.test_break, kept=kept_maps[0], redo=redo,
                           progress=progress and (lambda done, words: progress(0.5 * done if separate else done, words)))
        if not separate:
            self.capture_shadow_maps = self.shadows
        else:
            before = None if kept_maps[1] is kept_maps[0] else kept_maps[1]
            self.capture_shadow_maps = ShadowMaps()
            self.capture_shadow_maps.build(self.resources, self.programs, q, *capture,
                                           min(q.capture_world_samples or q.world_samples, q.world_samples),
                                           test_break=self.test_break, kept=before,
                                           redo=redo if before is not None else None,
                                           progress=progress and (lambda done, words: progress(
                                               0.5 + 0.5 * done, words + " (for the captures)")))
        for maps in (self.shadows, self.capture_shadow_maps):
            for key, s in [*enumerate(maps.lights), ("world", maps.world)]:
                if s is not None and s.count and key in maps.rendered:
                    wait_for(s.maps, (s.count if s.directional else 6 * s.count) - 1)

    def rasterize(self, views: list[View], exclude_object: int = -1) -> GBuffer:
        return rasterize(self.resources, self.programs, views, exclude_object)

    def shade(self, gbuffer: GBuffer, passes=SHADING_PASSES, shadows: ShadowMaps | None = None,
              transparent: bool = False, role: str = "camera", origin=(0, 0),
              vpl_stride: int | None = None, grid: tuple | None = None) -> ViewBuffers:
        """Every shading pass over a G-buffer, then compose: the view's buffers, on the GPU.

        passes: which of SHADING_PASSES run (the benchmark times and compares them apart);
        shadows: the shadow samples to use (default: all of the frame's); role: 'camera',
        'captures' (a cube map's texels: the VPLs' light with Quality.vpl_capture_visibility
        and the captures' VPLs and stride) or 'samples' (samples that are no image, each its own
        point: as captures, at stride 1); origin: the view's first sample in the image (a
        tile's: its VPL points are the image's); grid: (ss, first sample) of a camera view whose
        pixels are ss × ss samples from that image sample on, which with
        Quality.adaptive_shading lights each pixel once where its samples see one surface
        (core/shading_rate.py; the surface pass first, then the light passes over the compact
        view, written back before the VPLs' light)."""
        shadows = shadows or self.shadows
        buffers = ViewBuffers(gbuffer)
        res = self.resources
        lit = buffers         # the samples the light passes shade
        if grid is None and role == "captures":
            grid = (1, (0, 0))    # a cube map's texels: each its own pixel, the sky's skipped
        # A camera view at one sample a pixel has nothing to share (memory.py counts the compact
        # view of one at more).
        adaptive = (grid is not None and self.quality.adaptive_shading and res.has_geometry and
                    "surface" in passes and (role == "captures" or (role == "camera" and grid[0] > 1)))
        if adaptive:
            surface.run(self, buffers)
            plan = shading_rate.layout(shading_rate.classify(self, buffers, *grid), grid[0],
                                       gbuffer.width, gbuffer.height, grid[1])
            # A capture's compact view is never larger than it (one slot a texel, sorted by
            # object); a camera's holds at most MAX_SHARE of its samples (more is no saving,
            # and memory.py counts that much).
            if plan.share <= (MAX_SHARE if role == "camera" else 1.0):
                lit = ViewBuffers(shading_rate.compact(self, gbuffer, plan), lighting_only=True)
                lit.spans = plan.spans
        if not self._light(lit, passes, shadows):
            return buffers
        if lit is not buffers:
            shading_rate.scatter(self, lit, buffers, plan)
            if role == "captures":     # a later capture round redoes its mirror passes there
                buffers.lit, buffers.rate_plan = lit, plan
            elif grid[0] > 1:          # coherent pixels whose light varies across them, again
                refined = shading_rate.refine(self, buffers, plan)
                if refined.any():
                    del lit
                    again = shading_rate.refined_layout(plan, refined, gbuffer.width, gbuffer.height)
                    plan.refined = int(refined.sum())
                    if again.share <= MAX_SHARE:
                        lit = ViewBuffers(shading_rate.compact(self, gbuffer, again), lighting_only=True)
                        lit.spans = again.spans
                        if not self._light(lit, passes, shadows):
                            return buffers
                        shading_rate.scatter(self, lit, buffers, again)
                    else:              # most of the view: every sample lit after all
                        lit = buffers
                        buffers.clear_lighting()
                        if not self._light(buffers, passes, shadows):
                            return buffers
            del lit
        if adaptive and role == "camera":
            self.rate_stats.append(plan.stats())
        if res.has_geometry and "indirect" in passes and self.vpls is not None:
            q = self.quality
            camera = role == "camera"
            visibility = q.vpl_visibility if camera else q.vpl_capture_visibility
            stride = (vpl_stride or q.vpl_stride or q.supersampling) if camera else (
                q.vpl_capture_stride if role == "captures" else 1)
            lights = self.vpls if camera else self.capture_vpls
            # Bias compensation needs the direct light of the points it gathers from (camera only).
            compensation = q.vpl_compensation if camera and "lights" in passes else 0
            if visibility != "none" and not vpl.run(self, lights, buffers, visibility, stride,
                                                    self.vpl_stats["camera" if camera else "captures"],
                                                    origin, compensation, light_bounces(self.scene, q)):
                return buffers
        if "surface" in passes and not adaptive:
            surface.run(self, buffers)
        compose.run(self, buffers, transparent)
        return buffers

    def _light(self, lit: ViewBuffers, passes, shadows) -> bool:
        """The light passes (direct light, the world, mirrors, clusters, glass) over `lit`;
        False if cancelled."""
        res = self.resources
        if res.has_geometry and "lights" in passes:
            if not direct.run(self, lit, shadows, self.test_break):
                return False
        if res.has_geometry and "world" in passes and not res.world_black:
            world.run(self, lit, shadows)
        if res.has_geometry and "mirrors" in passes and self.captures:
            mirror.run(self, lit, self.captures)
            glossy.run(self, lit, self.captures)
            refraction.run(self, lit, self.captures)
        return True

    def render_view(self, view: View, passes=SHADING_PASSES, transparent: bool = False,
                    origin=(0, 0), vpl_stride: int | None = None, grid: tuple | None = None) -> ViewBuffers:
        """Rasterize and shade one view with all of the frame's shadow samples; origin: its first
        sample in the image (a tile's); vpl_stride: the samples between the view's VPL points,
        where it is not Quality's (a view at other supersampling, one of many views of a frame:
        pipeline.view_quality); grid: (ss, first image sample) for adaptive shading (shade)."""
        return self.shade(self.rasterize([view]), passes, transparent=transparent, origin=origin,
                          vpl_stride=vpl_stride, grid=grid)

    def motion(self, buffers: ViewBuffers, view: View) -> None:
        """The Vector pass's samples of a shaded camera view, into its buffers ("motion" and
        "motion_weight"), when the scene has motion (Scene.motion)."""
        if self.scene.motion is not None:
            buffers.textures["motion"], buffers.textures["motion_weight"] = rasterize_motion(
                self.resources, self.programs, view)

    def capture(self, object_index: int, origin: np.ndarray, size: int, clusters: int = 0,
                levels: bool = False):
        """The distance cube map of one object (with `clusters` clusters, 0 none) and the state a later
        round redoes it from (gpu/captures.py), shaded with the captures' shadow samples."""
        return capture_module.capture(self, object_index, origin, size, self.capture_shadow_maps,
                                      clusters, levels)

    def recapture(self, state):
        """A capture again, seeing the cube maps set now: only its mirror pass is redone."""
        return capture_module.recapture(self, state)

    def set_captures(self, captures: dict, pending=()):
        """The cube maps the mirror pass reads from now on (object index -> GPUCapture, or a
        numpy CubeCapture, which is uploaded); `pending`: objects whose first map is being made,
        whose sharp lobes see the world meanwhile."""
        self.captures = {obj: (c if isinstance(c, capture_module.GPUCapture)
                               else capture_module.GPUCapture.upload(c))
                         for obj, c in captures.items()}
        q = self.quality
        share = (q.mirror_roughness, max(q.glossy_blend_roughness, q.mirror_roughness))
        self.resources.set_object_captures({obj: share for obj in captures},
                                           {obj: share for obj in pending if obj not in captures})

    def film(self, buffers: ViewBuffers, ss: int, filter_width: float, names=None,
             pass_indices: np.ndarray | None = None, pixels: tuple | None = None,
             sample_origin: tuple = (0, 0)) -> dict[str, np.ndarray]:
        """The pixel passes (h, w, c) of a shaded view, by the pass table; `names` (default all).

        pixels: (x0, y0, x1, y1), the image pixels this view is to make (a tile; default the
        whole view's), its first sample being image sample `sample_origin`."""
        filtered, nearest = self.film_sources(buffers, ss, filter_width, names, pixels, sample_origin)
        return render_passes.compose_pixels(filtered, nearest, pass_indices, names)

    def film_sources(self, buffers: ViewBuffers, ss: int, filter_width: float, names=None,
                     pixels: tuple | None = None, sample_origin: tuple = (0, 0), jitter=(0.0, 0.0)):
        """What `film` composes the passes from: the filtered buffers {source: (h, w, 4)}, linear
        in the samples (views of one image average them, as depth of field's lens points do),
        and the centre samples (h, w, 2) (depth, object index + 1); jitter: the view's samples'
        move, in samples (frame.camera_view's)."""
        if pixels is None:
            pixels = (0, 0, buffers.width // ss, buffers.height // ss)
        x0, y0, x1, y1 = pixels
        f = Film(self.programs, x1 - x0, y1 - y0, ss, filter_width, (buffers.width, buffers.height),
                 (x0, y0), sample_origin, jitter)
        sources = {**buffers.textures, "normal": buffers.gbuffer.textures["g_normal"]}
        filtered = {s: f.read(f.filter(sources[s])) for s in render_passes.filtered_sources(names)
                    if s in sources}       # "motion" only with Scene.motion
        return filtered, f.read(f.nearest(buffers.gbuffer))

    def shade_samples(self, arrays: dict) -> dict[str, np.ndarray]:
        """Shade G-buffer samples made elsewhere (the CPU's exact reflection hits, which stand
        for what a capture's texels see) as a capture shades: arrays (h, w, 4) named like the
        G-buffer targets; every buffer read back."""
        return self.shade(GBuffer.from_arrays(arrays), shadows=self.capture_shadow_maps,
                          role="samples").numpy()
