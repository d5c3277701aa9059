"""The render engine Blender calls: F12, `blender -b -E LOCALIZED_GI`, and our CLI.

render() runs the frame pipeline inside Blender's GPU context and writes Cycles-named passes
into the render result. It fails fast, before allocating anything, on what cannot succeed (no
camera, a frame too large for memory), checks for cancellation between stages, and turns every
error into a report and a cancelled result, so a failed render never looks like a success.
"""
from __future__ import annotations

import atexit
import math
import os
import time
import traceback
import warnings

import bpy
import numpy as np

from . import cost, pipeline
from .frame import RenderError, RenderSettings
from .properties import CUSTOM
from .memory import BYTES_PER_TRIANGLE, check_renderable, fit_shadow_memory
from .plan import plan_frame, time_limit_words
from .export.camera import UnsupportedCameraError, render_size
from .core.quality import MATERIAL_PREVIEW, SettingError
from .render_passes import RENDER_PASSES
from .export.depsgraph import counted, export_scene, listed
from .export.mesh import MeshCache

ENGINE_ID = "LOCALIZED_GI"

# Meshes survive between renders (animation frames, re-renders): the cache re-reads only
# what changed. One per Blender session is enough: it is keyed by object and mesh names.
_MESH_CACHE = MeshCache()
# What the last frame made (its renderer: geometry, images, shadow maps, light paths; its
# distance cube maps), reused by the next one where nothing it depends on changed.
_FRAME_CACHE = pipeline.FrameCache()


def forget_caches() -> None:
    """Free what is kept across frames (meshes, images, cube maps, world maps): at unregister,
    and at exit, before Blender's own exit handler (registered earlier, so run later) frees the
    GPU: the cached cube maps are GPU textures, which Blender reported as "Not freed memory
    blocks" after every render with mirrors."""
    from .core import world
    _MESH_CACHE.clear()
    _FRAME_CACHE.clear()
    world.forget_maps()


atexit.register(forget_caches)


# Set by a caller that stops renders itself (our CLI, on Ctrl-C: a KeyboardInterrupt raised at an
# arbitrary point, in an at-fork handler of the ray tracer's workers for one, was printed and
# ignored, and the render went on); the frame then ends at its next stage as interrupted.
interrupt_requested = False


def request_interrupt() -> None:
    global interrupt_requested
    interrupt_requested = True


# Set by a caller that prints each render's outcome itself (our CLI): the engine then reports
# nothing to the console, so every message is printed once.
caller_prints_reports = False

# The outcome of the last render() call, for the CLI and tests:
# The ladder point the last frame rendered under a time limit chose, by (scene, preset, limit,
# size): the next frame under the same keeps it while it fits (cost.choose's `previous`).
_LIMITED: dict = {}
# {"status": "FINISHED" | "CANCELLED" | "FAILED", "message": str, "timings": {...}, "plan": {...}}
# and, once finished, "quality" (the Quality rendered with) and "preview" (a preview's render)
last_render: dict = {}


def memory_limit() -> int:
    """Bytes a frame may use: what the machine has, with room for Blender itself."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 8 * 2**30
    return int(total * 0.6)


class LocalizedGIEngine(bpy.types.RenderEngine):
    bl_idname = ENGINE_ID
    bl_label = "Localized GI"
    bl_use_gpu_context = True
    bl_use_shading_nodes_custom = False
    bl_use_preview = True           # material, world and light previews, at MATERIAL_PREVIEW

    def update_render_passes(self, scene=None, renderlayer=None):
        if scene is None or renderlayer is None:
            return
        for p in RENDER_PASSES:
            if p.view_layer_property is None or getattr(renderlayer, p.view_layer_property):
                self.register_pass(scene, renderlayer, p.name, len(p.channels), p.channels, p.kind)

    def render(self, depsgraph):
        """Render the frame into the render result (see `_render`). Floating-point errors of the
        arrays (numpy's RuntimeWarnings) never reach the console: what is not finite is checked
        for and said in words (the export's warnings). Ctrl-C ends the render as interrupted,
        its workers and GPU memory freed and nothing written."""
        global last_render
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                self._render(depsgraph)
        except KeyboardInterrupt:
            last_render = {"status": "INTERRUPTED", "message": "interrupted (Ctrl-C)", "timings": {}, "plan": {}}
            try:
                result = self.begin_result(0, 0, 1, 1)
                self.end_result(result, cancel=True)
            except Exception:
                pass

    def _stopped(self) -> bool:
        """Esc in Blender, or an interrupt the caller asked for (`request_interrupt`: our CLI's
        Ctrl-C), checked between the frame's stages."""
        return interrupt_requested or self.test_break()

    def _render(self, depsgraph):
        global last_render
        scene = depsgraph.scene
        width, height = render_size(scene.render)
        last_render = {"status": "FAILED", "message": "", "timings": {}, "plan": {}}
        try:
            # The film makes only the passes the view layer has on.
            layer = depsgraph.view_layer
            wanted = tuple(p.name for p in RENDER_PASSES
                           if p.view_layer_property is None or getattr(layer, p.view_layer_property, False))
            settings = RenderSettings(width, height, float(scene.render.filter_size),
                                      bool(scene.render.film_transparent), wanted)
            quality = MATERIAL_PREVIEW if self.is_preview else scene.gi_addon.quality()
            check_renderable(None, settings, quality, memory_limit())
            triangles = count_triangles(depsgraph)
            geometry = triangles * BYTES_PER_TRIANGLE
            if geometry > memory_limit():
                raise RenderError(
                    f"the scene has {triangles / 1e6:.1f} million triangles, which need about "
                    f"{geometry / 2**30:.1f} GiB, more than the {memory_limit() / 2**30:.1f} GiB "
                    "available: simplify it (fewer subdivisions, particles or instances)")
            self.update_stats("Localized GI", "Exporting scene")
            exporting = time.perf_counter()
            # Previews render on a thread of Blender's while the viewport may export: they keep
            # nothing (their meshes are small), so the caches are never shared between threads.
            previewing = self.is_preview
            if not previewing and scene.render.use_motion_blur:
                exported = self._export_blurred(depsgraph)      # Cycles writes no Vector with it
            else:
                exported = export_scene(depsgraph, MeshCache() if previewing else _MESH_CACHE)
                if not previewing and depsgraph.view_layer.use_pass_vector:
                    self._export_motion(depsgraph, exported)
            export_seconds = time.perf_counter() - exporting
            region = render_region(scene.render, width, height)
            limited = None
            if quality.time_limit > 0.0 and not previewing:
                chosen = scene.gi_addon.preset
                size = (region[2] - region[0], region[3] - region[1])
                top = None if chosen == CUSTOM else chosen.lower()
                key = (scene.name, top, quality.time_limit, size)
                quality, limited = cost.choose(exported, quality, *size, top,
                                               previous=_LIMITED.get(key))
                _LIMITED.clear()
                _LIMITED[key] = limited["chose"]
                self._report({'INFO'}, time_limit_words(limited))
            quality, shadow_note = fit_shadow_memory(exported, quality, memory_limit())
            if shadow_note:
                exported.warnings.append(shadow_note)
            check_renderable(exported, settings, quality, memory_limit())
            for message in exported.warnings:
                self._report({'WARNING'}, message)
            if self._stopped():
                return self._cancel(width, height)
            engine_warnings = []
            emitting = _emissive_materials(exported)
            if emitting and quality.mesh_lights == 0:
                engine_warnings.append(
                    f"{counted(emitting, 'emissive material')} ({listed(emitting, 3)}) and Mesh Lights "
                    "0: emissive surfaces light the scene only through their light's bounces (VPLs); "
                    "Cycles lights it directly, so the image is darker")
                self._report({'WARNING'}, engine_warnings[-1])
            elif not emitting and not exported.lights and plan_frame(exported, quality)["world_light"] is False:
                engine_warnings.append("The scene has no lights, no emissive surfaces and a black world: "
                                       "the image is black")
                self._report({'WARNING'}, engine_warnings[-1])

            def progress(fraction, stage):
                self.update_progress(fraction)
                self.update_stats("Localized GI", stage)

            layer_name = depsgraph.view_layer.name
            writing = {"seconds": 0.0}

            def write_tile(tile, passes):
                start = time.perf_counter()
                self._write_tile(tile, passes, region, layer_name)
                writing["seconds"] += time.perf_counter() - start

            frame = pipeline.render_frame(exported, quality, settings, self._stopped, progress,
                                         None if previewing else _FRAME_CACHE, on_tile=write_tile,
                                         region=region)
            if frame is None:
                return self._cancel(width, height)
            frame.timings["write"] = writing["seconds"]
            frame.timings["export"] = export_seconds
            if limited is not None:
                frame.plan["time_limit"] = limited
                cost.observe(cost.features(exported, quality, *size), frame.timings,
                             cost.redone_stages(frame.plan))
            last_render = {"status": "FINISHED", "message": "", "timings": frame.timings,
                           "plan": frame.plan, "warnings": frame.warnings + engine_warnings,
                           "quality": quality, "preview": previewing}
            self.update_stats("Localized GI", stage_summary(frame.timings))
            self.update_progress(1.0)
        except Exception as exc:  # render() would swallow it and save an empty image
            user_error = isinstance(exc, (RenderError, UnsupportedCameraError, SettingError))
            message = str(exc) if user_error else f"Localized GI failed: {type(exc).__name__}: {exc}"
            if not user_error:
                traceback.print_exc()
            last_render = {"status": "FAILED", "message": message, "timings": {}, "plan": {}}
            self._report({'ERROR'}, message)
            if not bpy.app.background:   # the render window shows it; in background it prints twice
                self.error_set(message)
            try:
                result = self.begin_result(0, 0, 1, 1)
                self.end_result(result, cancel=True)
            except Exception:
                pass

    def _export_motion(self, depsgraph, exported) -> None:
        """The Vector pass's frames: the scene exported a frame before and a frame after
        (RenderEngine.frame_set, as Cycles does for its motion pass), then the frame set back."""
        from .core import motion
        self.update_stats("Localized GI", "Exporting the frames before and after (Vector pass)")
        shifted = self._at_times(depsgraph, (-1.0, 1.0), lambda t: export_scene(depsgraph, _MESH_CACHE))
        exported.motion = motion.between(exported, shifted[-1.0], shifted[1.0])

    def _at_times(self, depsgraph, offsets, read) -> dict:
        """read(offset) with the scene at each of `offsets` frames from the current frame and
        subframe (RenderEngine.frame_set), in order, then the frame set back: {offset: what read
        gave}."""
        scene = depsgraph.scene
        frame, subframe = scene.frame_current, scene.frame_subframe
        out, now = {}, (frame, subframe)
        try:
            for t in offsets:
                shift = subframe + t
                whole = math.floor(shift)
                when = (frame + int(whole), subframe if float(t).is_integer() else shift - whole)
                if when != now:
                    self.frame_set(*when)
                    now = when
                out[t] = read(t)
        finally:
            if now != (frame, subframe):
                self.frame_set(frame, subframe)
        return out

    def _export_blurred(self, depsgraph):
        """The scene for a frame with motion blur: exported at the shutter's middle (the frame,
        or half a shutter after or before it for Motion Blur Position Start or End, where Cycles
        syncs its scene too), then at the shutter's open and close (Cycles' three motion steps),
        then the frame set back."""
        from .core import blur, motion
        from .scene import Blur
        scene = depsgraph.scene
        render = scene.render
        shutter = max(float(render.motion_blur_shutter), 0.0)
        middle = blur.shutter_middle(shutter, render.motion_blur_position)
        steps = (-0.5 * shutter, 0.0, 0.5 * shutter)
        # Objects whose Deformation box is off move rigidly: their matrices at each step.
        rigid = [o.name for o in scene.objects if o.type == 'MESH'
                 and not getattr(getattr(o, "cycles", None), "use_deform_motion", True)]

        def read(t):
            if t != middle:
                self.update_stats("Localized GI", "Exporting the shutter's open and close (motion blur)")
            return export_scene(depsgraph, _MESH_CACHE), {
                name: np.array(bpy.data.objects[name].evaluated_get(depsgraph).matrix_world, np.float64)
                for name in rigid}

        used = (0.0, steps[0], steps[2]) if shutter > 0.0 else (0.0,)
        read_at = self._at_times(depsgraph, [middle + step for step in used], read)
        exports = {step: read_at[middle + step][0] for step in used}
        matrices = {step: read_at[middle + step][1] for step in used}
        exported = exports[0.0]
        if shutter <= 0.0:
            return exported
        positions, normals, cameras = [], [], []
        for t in steps:
            if t == 0.0:
                positions.append(exported.positions)
                normals.append(exported.normals)
                cameras.append(None)
                continue
            positions.append(motion.matched(exported, exports[t], "positions"))
            normals.append(motion.matched(exported, exports[t], "normals"))
            cameras.append(exports[t].camera or exported.camera)
        for o in exported.objects:      # Object Properties › Motion Blur off: it stays put
            source = bpy.data.objects.get(o.source or o.name)
            settings = getattr(source, "cycles", None) if source is not None else None
            rows = slice(o.first_triangle, o.first_triangle + o.triangle_count)
            if settings is not None and not getattr(settings, "use_motion_blur", True):
                for i in (0, 2):
                    positions[i][rows] = exported.positions[rows]
                    normals[i][rows] = exported.normals[rows]
            elif o.name in matrices[0.0]:   # Deformation off: the middle's mesh, moved rigidly
                for i, t in ((0, steps[0]), (2, steps[2])):
                    move = matrices[t][o.name] @ np.linalg.inv(matrices[0.0][o.name])
                    here = exported.positions[rows].astype(np.float64)
                    positions[i][rows] = (here @ move[:3, :3].T + move[:3, 3]).astype(np.float32)
                    turn = np.linalg.inv(move[:3, :3]).T
                    n = exported.normals[rows].astype(np.float64) @ turn.T
                    normals[i][rows] = (n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-30)).astype(np.float32)
        exported.blur = Blur(steps, tuple(positions), tuple(cameras), _shutter_curve(render),
                             tuple(normals))
        cycles = getattr(scene, "cycles", None)
        if getattr(cycles, "rolling_shutter_type", 'NONE') != 'NONE':
            exported.warnings.append("Rolling Shutter is left out: the whole frame sees the same "
                                     "times (Cycles shifts them down the image)")
        stepped = sorted({o.source or o.name for o in exported.objects
                          if getattr(getattr(bpy.data.objects.get(o.source or o.name), "cycles", None),
                                     "motion_steps", 1) > 1})
        if stepped:
            exported.warnings.append(
                f"Motion Steps above 1 on {counted(stepped, 'object')} ({listed(stepped, 3)}): they "
                "move in straight lines between the shutter's open, middle and close (Cycles "
                "follows their curved paths)")
        if depsgraph.view_layer.use_pass_vector:
            exported.motion = motion.still(exported)     # Cycles' Vector under motion blur: 0
        return exported

    # --- viewport (Rendered shading): gi_addon/viewport.py does the work in slices -----------
    def view_update(self, context, depsgraph):
        """The scene changed: export it (the mesh cache re-reads only what changed) and tell the
        session, which keeps what the change did not touch. Nothing is rendered here."""
        from .viewport import SceneUpdate, ViewportSession
        self._view_error = None          # a changed scene may render: its error is new news
        try:
            settings = depsgraph.scene.gi_addon
            updates = [SceneUpdate(u.id.name, type(u.id).__name__, u.is_updated_transform,
                                   u.is_updated_geometry, u.is_updated_shading) for u in depsgraph.updates]
            quality = settings.viewport()
            exported = export_scene(depsgraph, _MESH_CACHE, camera=False)
            session = getattr(self, "_view_session", None)
            if session is None:
                session = self._view_session = ViewportSession(quality, settings.viewport_samples,
                                                               settings.viewport_budget / 1000.0)
            session.update(exported, updates, quality, settings.viewport_samples,
                           settings.viewport_budget / 1000.0)
        except Exception as exc:
            self._view_report(f"Localized GI viewport: {exc}")

    def _view_report(self, message: str):
        """An error of the viewport, reported once until the scene changes (view_draw runs on
        every redraw: it was reported on each)."""
        if getattr(self, "_view_error", None) != message:
            self._view_error = message
            self.report({'ERROR'}, message)

    def _drop_view_session(self):
        session = getattr(self, "_view_session", None)
        self._view_session = None
        if session is not None:
            session.close()

    def __del__(self):
        # The viewport closed or the engine was freed: stop the light paths and the ray
        # tracer's worker processes, free the GPU resources.
        try:
            self._drop_view_session()
        except Exception:
            pass

    def view_draw(self, context, depsgraph):
        """Draw the session's latest image in display space after a slice of its work (at most
        the redraw budget); ask for another redraw while it refines."""
        import gpu
        from gpu_extras.presets import draw_texture_2d
        from .viewport import ViewState
        session = getattr(self, "_view_session", None)
        region, rv3d = context.region, context.region_data
        if session is None or region.width < 1 or region.height < 1:
            return
        try:
            view = ViewState.of(rv3d.view_matrix, rv3d.window_matrix, region.width, region.height,
                                not rv3d.is_perspective, _camera_view_lens(context, rv3d, depsgraph))
            texture = session.draw(view)
        except Exception as exc:          # the session catches its steps' errors; this is the rest
            self._view_report(f"Localized GI viewport: {type(exc).__name__}: {exc}")
            return
        if session.error:
            self._view_report(session.error)
        else:
            self._view_error = None
        self.update_stats("Localized GI", session.stats())
        if not session.done:
            self.tag_redraw()
        if texture is None:
            return
        # As Blender's RenderEngine template draws: scene-linear texture, display transform bound.
        gpu.state.blend_set('ALPHA_PREMULT')
        self.bind_display_space_shader(depsgraph.scene)
        draw_texture_2d(texture, (0, 0), region.width, region.height)
        self.unbind_display_space_shader()
        gpu.state.blend_set('NONE')

    def _report(self, kind, message):
        """A message for the user, unless our CLI prints it itself, or it is a warning about
        Blender's own preview scene (every preview would repeat it)."""
        if caller_prints_reports and bpy.app.background:
            return
        if self.is_preview and 'ERROR' not in kind:
            return
        self.report(kind, message)

    def _cancel(self, width, height):
        global last_render
        last_render = ({"status": "INTERRUPTED", "message": "interrupted (Ctrl-C)", "timings": {}, "plan": {}}
                       if interrupt_requested else
                       {"status": "CANCELLED", "message": "cancelled", "timings": {}, "plan": {}})
        result = self.begin_result(0, 0, 1, 1)
        self.end_result(result, cancel=True)

    def _write_tile(self, tile, passes, region, layer_name):
        """One tile's passes into the render result. Blender calls render() once per view layer,
        each with its own depsgraph: the tile goes into that layer (result.layers[0] is the one
        rendering). With a Render Region the result holds the region only: its coordinates
        start at the region's corner."""
        x0, y0 = region[0], region[1]
        result = self.begin_result(tile.x0 - x0, tile.y0 - y0, tile.x1 - tile.x0, tile.y1 - tile.y0,
                                   layer=layer_name)
        for rpass in result.layers[0].passes:
            data = passes.get(rpass.name)
            if data is None:
                continue
            data = np.ascontiguousarray(data[..., :rpass.channels], dtype=np.float32)
            rpass.rect.foreach_set(data.reshape(-1))
        self.end_result(result)


def _emissive_materials(scene) -> list[str]:
    """Names of the materials some triangle of the scene uses that emit light."""
    used = np.unique(scene.material_index) if scene.triangle_count else []
    return [scene.materials[int(m)].name for m in used
            if np.any(np.asarray(scene.materials[int(m)].emission) > 0.0)]


def count_triangles(depsgraph) -> int:
    """Triangles the scene will export, counted before anything is read: each mesh instance's
    loops minus twice its faces (a face of n corners makes n − 2 triangles)."""
    total = 0
    counts: dict[int, int] = {}     # by mesh: the instances of one mesh are counted once
    for instance in depsgraph.object_instances:
        data = instance.object.data
        if isinstance(data, bpy.types.Mesh) and instance.show_self:
            pointer = data.as_pointer()
            count = counts.get(pointer)
            if count is None:
                count = counts[pointer] = max(len(data.loops) - 2 * len(data.polygons), 0)
            total += count
    return total


def render_region(render, width: int, height: int) -> tuple[int, int, int, int]:
    """The pixels (x0, y0, x1, y1) to render, row 0 at the bottom: the Render Region when it is
    on, truncated to pixels as Blender truncates it (render_init_from_main), else all."""
    if not render.use_border:
        return (0, 0, width, height)
    x0, x1 = int(render.border_min_x * width), int(render.border_max_x * width)
    y0, y1 = int(render.border_min_y * height), int(render.border_max_y * height)
    if x1 <= x0 or y1 <= y0:
        raise RenderError("the Render Region has no pixels: widen it, or turn it off "
                                   "(Output Properties › Format › Render Region)")
    return (x0, y0, x1, y1)


def enable_all_passes(view_layer) -> None:
    """Turn on every pass this engine writes (the CLI does this in memory, never saved), but
    those written only on request (Vector: it exports the frames before and after)."""
    for p in RENDER_PASSES:
        if p.view_layer_property is not None and not p.on_request:
            setattr(view_layer, p.view_layer_property, True)


STAGES = ("export", "upload", "light paths", "shadows", "captures", "shading", "film", "write")


def stage_summary(timings: dict) -> str:
    """'upload 0.01 s · shadows 0.20 s · …' for the stages a frame ran, in order, and the part
    of them spent compiling programs (a process's first frames)."""
    line = " · ".join(f"{name} {timings[name]:.2f} s" for name in STAGES if name in timings)
    if timings.get("compile", 0.0) >= 0.005:
        line += f" (compiling programs {timings['compile']:.2f} s of it)"
    return line


classes = (LocalizedGIEngine,)

register, unregister = bpy.utils.register_classes_factory(classes)


def _camera_view_lens(context, rv3d, depsgraph):
    """The scene camera's depth of field where the viewport looks through it (Cycles draws depth
    of field only there), else None."""
    from .export.camera import read_lens
    if rv3d.view_perspective != 'CAMERA':
        return None
    camera = context.scene.camera
    if camera is None or not isinstance(camera.data, bpy.types.Camera):
        return None
    return read_lens(camera.evaluated_get(depsgraph), depsgraph)


def _shutter_curve(render):
    """The shutter curve at blur.CURVE_POINTS even fractions of the shutter, None where it is
    flat (Blender's default)."""
    from .core.blur import CURVE_POINTS
    mapping = render.motion_blur_shutter_curve
    try:
        mapping.initialize()
        curve = mapping.curves[0]
        values = np.array([mapping.evaluate(curve, x) for x in np.linspace(0.0, 1.0, CURVE_POINTS)])
    except Exception:               # no curve to read: Cycles' default, a flat shutter
        return None
    if not np.all(np.isfinite(values)) or np.ptp(values) < 1e-6:
        return None
    return values
