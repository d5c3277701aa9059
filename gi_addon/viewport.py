"""The viewport's Rendered shading: a session that never holds Blender's draw for long (no bpy
here: engine.py feeds it exported scenes and views, tests drive it the same way).

Blender calls `view_update` when the scene changed and `view_draw` on every redraw. The session
keeps what a frame's pipeline makes (GPU resources, shadow maps, distance cube maps, VPLs) across
both, and turns the frame into small steps:

    update(scene) ─► what changed, found by comparing the exported scenes (`SceneChange`)
                     ─► what it invalidates: the captures that saw a moved object, the shadow maps
                        of the lights it can shadow, one material's row; light paths restart
                        on a thread (the CPU's ray tracer), off the draw
    draw(view)    ─► steps until the redraw's budget is spent (Viewport › Redraw Budget):
                     upload ─► shadow maps ─► a quarter-size image of the direct light at once
                     ─► (light paths, when the thread has them) ─► captures, one a step
                     ─► samples of the full image in bands sized to the budget, each sample at
                        another place in the pixel and another share of the interleaved VPLs,
                        averaged, up to Viewport Samples; then it stops

A view move keeps every capture and shadow map (they do not depend on the view: the viewport's
orthographic shadow maps span the scene rather than the view) and starts the samples again;
a capture is made for a reflective object that comes into view. What each update redid, and
why, is in `redone` and the stats line.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from . import pipeline
from .changes import SceneChange, scene_change, shadow_redo
from .core import lens as lensmath
from .core import mesh_lights
from .core.planner import plan_captures
from .core.quality import Quality
from .core.sequences import ScrambledHalton
from .frame import camera_view
from .plan import indirect_plan
from .scene import Camera, Lens, Scene
from .tiles import TILE_SAMPLES, vpl_margin

FIRST_IMAGE_SCALE = 4               # the first image's pixels are this many a side of the view's
MAX_VIEWPORT_PIXELS = 3840 * 2160   # a larger region renders at a lower resolution, stretched
MIN_BAND_ROWS = 4
FIRST_BAND_ROWS = 32
WAITING = "waiting for light paths"  # a step that yields this gives the redraw back at once
OUT_OF_TIME = "out of time"          # so does one whose next slice would not fit the budget
GOLDEN = 0.6180339887498949


def band_margins(quality: Quality) -> tuple[int, int]:
    """(fewest, most) rows above and below a band that it shades and does not keep, so that its
    VPL light is the whole view's. The most is what the frame's tiles take (tiles.vpl_margin:
    the points a pixel's light is upsampled from, those whose rest visibility it shares, the
    interleaving filter's and bias compensation's reach; 32 rows in the draft preset); a band
    takes as many as its own rows, at least the interleaving filter's reach. Measured against the
    whole view at once: bands of 4 rows (the fewest) differ by a relMSE of 1e-4, bands of 32 or
    more by none (tests/test_viewport.py); each sample's bands meet at other rows, so no seam
    stays."""
    if not quality.indirect_light:
        return 0, 0
    return (quality.vpl_interleave + 1) * max(quality.vpl_stride or 1, 1), vpl_margin(quality)


# --- what the session is given --------------------------------------------------------------
@dataclass(frozen=True)
class ViewState:
    """What the artist looks through: Blender's view and window matrices (region_data) and the
    region's size in pixels."""
    view_from_world: tuple          # 4 × 4, nested tuples (hashable: a view move is a new one)
    clip_from_view: tuple
    width: int
    height: int
    ortho: bool = False
    lens: Lens | None = None        # the scene camera's depth of field, looking through it

    @classmethod
    def of(cls, view_from_world, clip_from_view, width: int, height: int, ortho: bool = False,
           lens: Lens | None = None):
        as_tuple = lambda m: tuple(tuple(float(v) for v in row) for row in np.asarray(m, np.float64))
        return cls(as_tuple(view_from_world), as_tuple(clip_from_view), int(width), int(height),
                   bool(ortho), lens)

    def render_size(self) -> tuple[int, int]:
        """The pixels rendered: the region's, scaled down to MAX_VIEWPORT_PIXELS."""
        scale = min(1.0, math.sqrt(MAX_VIEWPORT_PIXELS / max(self.width * self.height, 1)))
        return max(1, int(self.width * scale)), max(1, int(self.height * scale))

    def camera(self, size=None) -> Camera:
        width, height = size or self.render_size()
        view_from_world = np.array(self.view_from_world)
        projection = np.array(self.clip_from_view)
        a, b = projection[2, 2], projection[2, 3]
        if self.ortho:
            near, far = (b + 1.0) / a, (b - 1.0) / a
        else:
            near, far = b / (a - 1.0), b / (a + 1.0)
        return Camera(np.linalg.inv(view_from_world), projection, width, height,
                      abs(float(near)), abs(float(far)), self.ortho, self.lens)


@dataclass(frozen=True)
class SceneUpdate:
    """One of Blender's depsgraph updates (the id's name and type, what was updated)."""
    name: str
    kind: str                       # 'Object', 'Material', 'Light', 'World', 'Mesh', 'Scene', …
    transform: bool = False
    geometry: bool = False
    shading: bool = False

    def said(self) -> str:
        what = [w for w, on in (("moved", self.transform), ("geometry", self.geometry),
                                ("shading", self.shading)) if on]
        return f"{self.name} ({', '.join(what) or 'updated'})"


# --- light paths off the draw -------------------------------------------------------------
class LightPaths:
    """A frame's light paths traced on a thread (pipeline.trace_light_paths); cancel() stops it
    between its rounds and closes what it started."""

    def __init__(self, scene: Scene, quality: Quality, indirect: dict, centre, radius):
        self.indirect = indirect
        self.result = None            # (VPLs, tracer) once traced
        self.error: BaseException | None = None
        self._cancelled = False
        self._thread = threading.Thread(target=self._run, name="gi_addon light paths", daemon=True,
                                        args=(scene, quality, centre, radius))
        self._thread.start()

    def _run(self, scene, quality, centre, radius):
        try:
            traced = pipeline.trace_light_paths(scene, quality, self.indirect, centre, radius,
                                                lambda: self._cancelled)
            if traced is not None and self._cancelled and traced[1] is not None:
                traced[1].close()
                traced = None
            self.result = traced
        except BaseException as exc:   # said by the session, at the next draw
            self.error = exc

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def take(self):
        """(indirect plan, VPLs, tracer) once done: the caller owns the tracer from now on."""
        if self.error is not None:
            raise RuntimeError(f"light paths failed: {type(self.error).__name__}: {self.error}")
        result, self.result = self.result, None
        return (self.indirect, *(result or (None, None)))

    def cancel(self):
        self._cancelled = True
        self._thread.join()
        if self.result is not None and self.result[1] is not None:
            self.result[1].close()
        self.result = None


# --- the session ----------------------------------------------------------------------------
@dataclass
class Kept:
    """A capture kept between updates: its map, the state a later round redoes it from, its
    target and the names of the objects it shows."""
    capture: object
    state: object
    target: object
    seen: frozenset


class ViewportSession:
    """The viewport of one engine instance: update() on a scene change, draw() on a redraw."""

    def __init__(self, quality: Quality, samples: int = 16, budget_s: float = 0.1):
        self.quality = quality.with_(supersampling=1)   # the samples replace supersampling
        self.samples, self.budget_s = max(int(samples), 1), max(float(budget_s), 1e-4)
        self.scene: Scene | None = None
        self.view: ViewState | None = None
        self.renderer = None
        self.error: str | None = None
        self.redone: dict = self._nothing_redone()
        self.reasons: list[str] = []
        self.sample = 0                 # samples of the full image finished
        self.image: np.ndarray | None = None      # what draw() shows, (h, w, 4), row 0 at the bottom
        self.first_image_at: float | None = None  # seconds from the last change to each
        self.full_quality_at: float | None = None
        self._captures: dict[str, Kept] = {}
        self._capture_redo: set | None = None     # names to capture again; None: all
        self._shadow_redo: set | None = None      # emitter indices, "world"; None: all
        self._paths: LightPaths | None = None
        self._paths_needed = False      # light paths to trace once the renderer knows the bounds
        self._accumulated = self._rows_done = None   # the samples' sum and each row's count
        self._band_samples = 0          # shading samples of the last band
        self._new_renderer = True
        self._old_renderer = None
        self._material_redo: list[int] = []
        self._work = None
        self._texture = None
        self._texture_stale = False
        self._changed_at = time.perf_counter()
        self._band_cost = None          # seconds a shading sample, from the last band
        self._deadline, self._first_step = 0.0, True   # this redraw's end; nothing done in it yet
        self._samples_started = None    # when the samples began (the time left, in the stats)

    @staticmethod
    def _nothing_redone() -> dict:
        return {"uploads": 0, "materials": 0, "shadow_maps": [], "captures": [], "light_paths": 0,
                "samples": 0}

    # --- what Blender tells it -----------------------------------------------------------------
    def update(self, scene: Scene, updates=(), quality: Quality | None = None,
               samples: int | None = None, budget_s: float | None = None) -> SceneChange | None:
        """The scene changed (view_update): keep what it did not change. `updates`: Blender's
        depsgraph updates (SceneUpdate), for the reasons said. A new quality (the settings
        changed) redoes everything. Returns what changed (None: a first scene or new settings)."""
        settings_changed = False
        if quality is not None and quality.with_(supersampling=1) != self.quality:
            self.quality, settings_changed = quality.with_(supersampling=1), True
        if samples is not None and max(int(samples), 1) != self.samples:
            self.samples = max(int(samples), 1)
            self._restart_work()
        if budget_s is not None:
            self.budget_s = max(float(budget_s), 1e-4)
        old = self.scene
        self.error = None           # a changed scene may render: its error is new news
        if old is None or settings_changed:
            self._reset(scene, ["settings changed" if settings_changed else "first scene"])
            return None
        change = scene_change(old, scene, self.quality.mesh_lights)
        if change.nothing:
            self.scene = self._with_view(scene)
            return change
        self.redone = self._nothing_redone()
        self.reasons = [u.said() for u in updates][:4] or ["the scene changed"]
        if change.layout or change.images:
            self._reset(scene, self.reasons)
            return change
        geometry = bool(change.objects)
        if geometry or change.emitters or change.world:
            # A new renderer for the new geometry and lights; the maps that still hold are kept.
            self._new_renderer = True
            self._add_shadow_redo(shadow_redo(change, mesh_lights.scene_emitters(scene, self.quality.mesh_lights)))
            self._restart_paths()
        elif change.materials:
            self._material_redo += change.materials
            self._restart_paths()      # the bounces' colours
        # Captures: those of changed objects, those that show them or their materials, and all
        # when the light changed (they hold it).
        if change.emitters or change.world:
            self._capture_redo = None
        elif self._capture_redo is not None:
            edited = {o.name for o in scene.objects
                      if np.isin(scene.material_index[o.first_triangle:o.first_triangle + o.triangle_count],
                                 change.materials).any()} if change.materials else set()
            touched = change.objects | edited
            self._capture_redo |= {name for name, kept in self._captures.items()
                                   if name in touched or kept.seen & touched}
        self.scene = self._with_view(scene)
        self._restart_work()
        return change

    def draw(self, view: ViewState):
        """One redraw: steps until the budget is spent; the image to show (GPU texture, the
        region's size or less, to be stretched over it), or None before the first one."""
        if view != self.view:
            self._view_moved(view)
        start = time.perf_counter()
        self._deadline, self._first_step = start + self.budget_s, True
        while self._work is not None and self.error is None:
            try:
                step = next(self._work)
                self._first_step = False
            except StopIteration:
                self._work = None
                break
            except Exception as exc:
                self.error = f"Localized GI viewport: {type(exc).__name__}: {exc}" if not str(exc).startswith(
                    "Localized GI") else str(exc)
                self._work = None
                break
            if step in (WAITING, OUT_OF_TIME) or time.perf_counter() >= self._deadline:
                break
        return self.texture()

    @property
    def done(self) -> bool:
        """Nothing left to do until the scene or the view changes (before the first view,
        everything is)."""
        return self._work is None and (self.view is not None or self.scene is None)

    def texture(self):
        if self.image is None:
            return None
        if self._texture is None or self._texture_stale:
            from .gpu.resources import texture
            self._texture, self._texture_stale = texture(self.image), False
        return self._texture

    def stats(self) -> str:
        """The stats line: where the refinement is, and what the last update redid and why."""
        if self.error:
            return self.error
        if self.scene is None:
            return "Localized GI: waiting for the scene"
        r = self.redone
        redid = [f"{n} {what}" for n, what in (
            (r["uploads"], "upload"), (r["materials"], "material"), (len(r["shadow_maps"]), "shadow map set"),
            (len(r["captures"]), "capture"), (r["light_paths"], "light paths")) if n]
        state = ("done" if self.done else WAITING if self._paths is not None and not self._paths.done
                 else "refining")
        line = f"Sample {self.sample}/{self.samples} · {state}"
        if not self.done and self.sample and self._samples_started is not None:
            each = (time.perf_counter() - self._samples_started) / self.sample
            line += f" · about {each * (self.samples - self.sample):.0f} s left"
        if redid:
            line += f" · redid {', '.join(redid)} ({'; '.join(self.reasons)})"
        return line

    def close(self):
        """The viewport closed or the engine is freed: stop the light paths and the ray tracer's
        workers, and let go of every GPU resource."""
        self._stop()
        self._work, self._texture, self.image = None, None, None

    # --- bookkeeping ---------------------------------------------------------------------------
    def _stop(self):
        """Cancel the light paths, close the renderers (their ray tracers' workers) and forget the
        captures."""
        if self._paths is not None:
            self._paths.cancel()
            self._paths = None
        for renderer in (self.renderer, self._old_renderer):
            if renderer is not None:
                renderer.close()
        self.renderer, self._old_renderer, self._captures = None, None, {}

    def _reset(self, scene: Scene, reasons):
        self._stop()
        self._new_renderer, self._capture_redo, self._shadow_redo = True, None, None
        self._material_redo = []
        self.redone, self.reasons = self._nothing_redone(), list(reasons)
        self.scene = self._with_view(scene) if self.view is not None else scene
        self._restart_paths()
        self._restart_work()

    def _add_shadow_redo(self, keys):
        if self._shadow_redo is not None:
            self._shadow_redo |= set(keys)

    def _restart_paths(self):
        if self._paths is not None:
            self._paths.cancel()
        self._paths = None            # started by the work, once the renderer knows the bounds
        self._paths_needed = True

    def _restart_work(self):
        self._samples_started = None
        # Bands are sized anew by each change's first band (so equal scenes and views give equal
        # bands, and equal images, whatever came before).
        self._changed_at, self._band_cost = time.perf_counter(), None
        self.first_image_at = self.full_quality_at = None
        self.sample, self._accumulated, self._rows_done = 0, None, None
        self._work = self._steps() if self.scene is not None and self.view is not None else None

    def _with_view(self, scene: Scene) -> Scene:
        if self.view is None:
            return scene
        return replace(scene, camera=self.view.camera())

    def _view_moved(self, view: ViewState):
        self.view = view
        if self.scene is not None:
            self.scene = self._with_view(self.scene)
            self._restart_work()

    # --- the steps ---------------------------------------------------------------------------
    def _steps(self):
        from .gpu.renderer import FrameRenderer
        q, scene = self.quality, self.scene
        if self._new_renderer or self.renderer is None:
            yield from self._own_redraw()
            # The last finished renderer lends its maps; one made since and left unfinished (the
            # scene or view changed again before its shadow maps) is closed.
            if self._old_renderer is None:
                self._old_renderer = self.renderer
            elif self.renderer is not None:
                self.renderer.close()
            self.renderer = FrameRenderer(scene, q)
            self.redone["uploads"] += 1
            yield "upload"
            yield from self._own_redraw()
            old = self._old_renderer
            redo = None if old is None or self._shadow_redo is None else self._shadow_redo
            self.renderer.build_shadows(None, None, captures=True, kept=old if redo is not None else None,
                                        redo=redo)
            self.redone["shadow_maps"] += [self._emitter_name(k) for k in self.renderer.shadows.rendered]
            self._shadow_redo, self._new_renderer, self._material_redo = set(), False, []
            if old is not None:
                old.close()
            self._old_renderer = None
            yield "shadow maps"
        elif self._material_redo:
            changed = sorted(set(self._material_redo))
            self.renderer.resources.update_materials(scene, changed)
            self.renderer.scene = scene
            self.redone["materials"] += len(changed)
            self._material_redo = []
            yield "materials"
        renderer = self.renderer
        renderer.scene = renderer.resources.scene = scene      # the view's camera
        width, height = scene.camera.width, scene.camera.height
        if self.sample == 0:
            self._first_image(width, height)
            yield "first image"
        if self._paths_needed:
            self._paths_needed = False
            indirect = indirect_plan(scene, q)
            if indirect["enabled"]:
                res = renderer.resources
                self._paths = LightPaths(scene, q, indirect, res.centre, res.radius)
            else:
                pipeline.set_light_paths(renderer, indirect, None, None)
        if self._paths is not None:
            while not self._paths.done:
                yield WAITING
            yield from self._own_redraw()
            indirect, vpls, tracer = self._paths.take()
            self._paths = None
            pipeline.set_light_paths(renderer, indirect, vpls, tracer)
            self.redone["light_paths"] += 1
            yield "light paths"
        yield from self._capture_steps()
        margins = band_margins(q)
        self._samples_started = time.perf_counter()
        # Looking through a camera with depth of field, each sample sees from another lens point.
        lens = scene.camera.lens
        points = lensmath.aperture_points(lens, self.samples) if lens is not None else [None] * self.samples
        for k in range(self.sample, self.samples):
            jitter = (0.0, 0.0) if k == 0 else tuple(ScrambledHalton(0, 2).points([k])[0] - 0.5)
            shift = (k % max(q.vpl_interleave, 1), (k // max(q.vpl_interleave, 1)) % max(q.vpl_interleave, 1))
            y = 0
            while y < height:
                if not self._band_fits(width, margins) and not self._first_step:
                    yield OUT_OF_TIME          # the next redraw starts it
                rows, margin = self._band_rows(width, height, margins)
                if y == 0 and k > 0:        # each sample's bands meet at other rows
                    rows = max(MIN_BAND_ROWS, int(rows * ((0.5 + k * GOLDEN) % 1.0)))
                y1 = min(height, y + rows)
                sy0, sy1 = max(0, y - margin), min(height, y1 + margin)
                start = time.perf_counter()
                view = camera_view(scene, 1, (0, sy0, width, sy1), jitter, lens_point=points[k])
                shaded = renderer.render_view(view, origin=(shift[0], sy0 + shift[1]))
                combined = shaded.read("combined")[y - sy0:y1 - sy0]
                del shaded
                self._band_samples = width * (sy1 - sy0)
                self._band_cost = (time.perf_counter() - start) / max(self._band_samples, 1)
                self._accumulate(y, y1, combined, width, height)
                y = y1
                yield "band"
            self.sample = k + 1
            self.redone["samples"] += 1
        self.full_quality_at = time.perf_counter() - self._changed_at

    def _capture_steps(self):
        """Captures of the reflective objects the view needs: kept ones stay, missing and
        invalidated ones are made, one a step (all in order when the map of another must be
        seen: Mirror Bounces above 1)."""
        renderer, q = self.renderer, self.quality
        targets = plan_captures(self.scene, q)
        by_name = {t.name: t for t in targets}
        if self._capture_redo is None:
            self._capture_redo = set(by_name)
        redo = self._capture_redo
        missing = [t for t in targets if t.name in redo or t.name not in self._captures
                   or not _same_target(self._captures[t.name].target, t)]
        if not missing:
            self._capture_redo = set()
            renderer.set_captures({by_name[n].object_index: k.capture for n, k in self._captures.items()
                                   if n in by_name})
            return
        indices = {t.object_index for t in targets}
        renderer.set_captures({}, pending=indices)
        for t in missing:
            yield from self._own_redraw()
            capture, state = renderer.capture(t.object_index, np.array(t.origin), t.resolution, t.clusters,
                                              t.levels)
            names = frozenset(self.scene.objects[i].name for i in capture.seen if 0 <= i < len(self.scene.objects))
            self._captures[t.name] = Kept(capture, state, t, names)
            self._capture_redo.discard(t.name)      # done, should the work start again
            self.redone["captures"].append(t.name)
            yield f"capture {t.name}"
        for _ in range(1, q.reflection_bounces):
            current = {by_name[n].object_index: k.capture for n, k in self._captures.items() if n in by_name}
            if not any(k.capture.seen & (indices - {by_name[n].object_index})
                       for n, k in self._captures.items() if n in by_name):
                break
            renderer.set_captures(current)
            for name in by_name:
                yield from self._own_redraw()
                kept = self._captures[name]
                kept.capture = renderer.recapture(kept.state)
                yield f"recapture {name}"
        self._capture_redo = set()
        renderer.set_captures({by_name[n].object_index: k.capture for n, k in self._captures.items()
                               if n in by_name})

    def _own_redraw(self):
        """A step whose time cannot be foretold (an upload, shadow maps, a capture) starts a
        redraw of its own, so no redraw holds it and other work."""
        if not self._first_step:
            yield OUT_OF_TIME

    def _first_image(self, width: int, height: int):
        """The direct light (with the world and whatever captures are set) at a quarter of the
        size, at once, while the rest is made."""
        w, h = max(1, width // FIRST_IMAGE_SCALE), max(1, height // FIRST_IMAGE_SCALE)
        camera = replace(self.scene.camera, width=w, height=h)
        view = camera_view(replace(self.scene, camera=camera), 1)
        passes = frozenset(("lights", "world", "mirrors", "surface"))
        small = self.renderer.render_view(view, passes).read("combined")
        rows = np.minimum((np.arange(height) * h) // height, h - 1)
        cols = np.minimum((np.arange(width) * w) // width, w - 1)
        self.image = small[rows][:, cols]
        self._texture_stale = True
        self.first_image_at = time.perf_counter() - self._changed_at

    def _band_rows(self, width: int, height: int, margins: tuple[int, int]) -> tuple[int, int]:
        """(rows, margin) of the next band: as many rows as what is left of this redraw's budget
        shades with their margins, by the last band's cost a sample: the tiles' margins where
        they are at most a third of it, else the fewest."""
        if self._band_cost is None:       # the first band after a change: a small one
            rows = max(MIN_BAND_ROWS, min(height // 8, FIRST_BAND_ROWS))
            return rows, margins[1] if rows >= margins[1] else margins[0]
        fewest, most = margins
        left = max(self._deadline - time.perf_counter(), 0.0)
        # At most twice the last band's samples: a band of sky costs less than one of surfaces
        # (a band sized by the sky above took 3 s where the budget was 0.1 s).
        total = min(int(left / (self._band_cost * width)), TILE_SAMPLES // max(width, 1),
                    2 * self._band_samples // max(width, 1))
        margin = most if total >= 3 * most else fewest
        return max(MIN_BAND_ROWS, min(total - 2 * margin, height)), margin

    def _band_fits(self, width: int, margins: tuple[int, int]) -> bool:
        """Whether the smallest band fits what is left of this redraw's budget (by the last
        band's cost)."""
        if self._band_cost is None:
            return True
        smallest = self._band_cost * width * (MIN_BAND_ROWS + 2 * margins[0])
        return time.perf_counter() + smallest <= self._deadline

    def _accumulate(self, y0: int, y1: int, combined: np.ndarray, width: int, height: int):
        if self._accumulated is None:
            self._accumulated = np.zeros((height, width, 4), np.float32)
            self._rows_done = np.zeros(height, np.int32)
        self._accumulated[y0:y1] += combined
        self._rows_done[y0:y1] += 1
        # Rows with a sample show their mean; the others the image before (a first image or the
        # mean of the samples before).
        done = self._rows_done[y0:y1, None, None]
        self.image[y0:y1] = self._accumulated[y0:y1] / done
        self._texture_stale = True

    def _emitter_name(self, key) -> str:
        if key == "world":
            return "world"
        emitters = self.renderer.resources.emitters
        return emitters[key].name if 0 <= key < len(emitters) else str(key)


def _same_target(a, b) -> bool:
    """A kept capture serves a target made again for a new view: same object, origin and kind
    (its resolution may differ, by the view: kept as it is)."""
    return (a.object_index, a.origin, a.clusters, a.levels, a.reasons) == \
        (b.object_index, b.origin, b.clusters, b.levels, b.reasons)
