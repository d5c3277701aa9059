"""Measure the mirror searches on one exported scene (shared by tests and bench/reflections.py).

Inside one GPU context: the frame's steps (pipeline.prepare_frame: shadows, the distance cube maps
in rounds), the camera's G-buffer, then for each search setting the mirror pass alone (GLSL,
timed) and its numpy twin on the same cube maps, and the exact reflection of the same samples
(BVHTree rays, hits shaded by the same GPU routine with the cube maps the last capture round
saw). Mirror terms are Fresnel × radiance (the mirror pass's Glossy Direct + Indirect).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from gi_addon import pipeline
from gi_addon.frame import camera_view
from gi_addon.plan import plan_frame
from gi_addon.core import reflections as refl
from gi_addon.core.cubemap import oct_decode
from image_metrics import rel_mse
from gi_addon.core.planner import plan_captures
from gi_addon.core.quality import Quality
from gi_addon.core.world import world_radiance
from gi_addon.cpu.reflections import exact_radiance
from gi_addon.export.depsgraph import export_scene
from gpu_context import run_in_gpu_context


@dataclass
class Setting:
    method: str
    steps: int = 0
    secant_steps: int = 0

    @property
    def label(self) -> str:
        if self.method in ("classic", "parallax"):
            return self.method
        if self.method == "iteration":
            return f"iteration {self.steps}"
        return f"linear_secant {self.steps}/{self.secant_steps}"


@dataclass
class Measurement:
    samples: dict                     # the camera view, fully shaded (final captures)
    mask: np.ndarray                  # (h, w) samples on captured objects with a sharp lobe
    reflectance: np.ndarray           # (h, w, 3) Σ weight·F of the sharp lobes
    exact: np.ndarray                 # (h, w, 3) reflectance × exact radiance
    gpu: dict = field(default_factory=dict)      # label -> (h, w, 3) mirror pass
    twin: dict = field(default_factory=dict)     # label -> (h, w, 3) numpy twin
    pass_ms: dict = field(default_factory=dict)  # label -> ms of the mirror pass
    capture_ms: float = 0.0           # per cube map (six faces), mean over the captures
    captures: list = field(default_factory=list)  # the final round's CubeCaptures
    rounds: int = 0


# Radiance of a light seen in a mirror (the Cornell area light's is 38, walls about 0.5): one
# sub-texel highlight found or missed swings relMSE by 1e5 and hides everything else.
from engine_render import HIGHLIGHT  # noqa: E402  (re-exported: the tests import it from here)


def rel_mse_without_highlights(m: Measurement, image: np.ndarray) -> tuple[float, int]:
    """relMSE of a mirror term against the exact one on the reflective samples where neither
    shows a light's highlight, and how many samples that leaves out."""
    keep = m.mask & (np.max(image, axis=-1) < HIGHLIGHT) & (np.max(m.exact, axis=-1) < HIGHLIGHT)
    return rel_mse(image, m.exact, keep), int(m.mask.sum() - keep.sum())


def export_sample(name: str, width: int | None = None, height: int | None = None):
    from engine_render import open_sample
    scene = open_sample(name)
    if width is not None:
        scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    return export_scene(bpy.context.evaluated_depsgraph_get())


def _unit_capture(c) -> refl.CubeCapture:
    atlas = np.ones((c.size, 6 * c.size, 4), np.float32)
    return refl.CubeCapture(atlas, c.origin, c.object_index, 1.0)


def mirror_term(buffers) -> np.ndarray:
    """(h, w, 3) what the mirror pass added: the sky it found (Glossy Direct) and the surfaces
    (Glossy Indirect), when it ran alone."""
    return (buffers.read("mirror_direct") + buffers.read("mirror_indirect"))[..., :3]


def measure(scene, quality: Quality, settings: list[Setting], exact: bool = True,
            capture_settings: Setting | None = None, repeats: int = 3) -> Measurement:
    """capture_settings: the search the capture rounds use (default: the quality's)."""
    return run_in_gpu_context(_measure, scene, quality, settings, exact, capture_settings, repeats)


def _with(quality: Quality, s: Setting) -> Quality:
    return quality.with_(reflection_method=s.method, search_steps=s.steps, secant_steps=s.secant_steps)


def _measure(scene, quality, settings, exact, capture_settings, repeats):
    from gi_addon.gpu.renderer import FrameRenderer
    # Without indirect light: the captures compute it at every other texel, the exact hits each
    # at its own point, and the search's error is to be measured alone.
    q1 = quality.with_(supersampling=1, indirect_light=False)
    if capture_settings is not None:
        q1 = _with(q1, capture_settings)
    renderer = FrameRenderer(scene, q1)
    targets = plan_captures(scene, q1)
    plan = plan_frame(scene, q1, targets)
    timings = {}
    rounds = pipeline.prepare_frame(renderer, scene, q1, plan, targets, timings=timings) or [{}]
    count = sum(len(r) for r in rounds)
    capture_ms = 1e3 * timings.get("captures", 0.0) / max(count, 1)
    final = rounds[-1]
    view = camera_view(scene, 1)
    shaded = renderer.render_view(view)
    samples = shaded.numpy()
    ids = np.rint(samples["g_geometric"][..., 3]).astype(int) - 1
    covered = samples["g_normal"][..., 3] > 0.5

    renderer.set_captures({obj: _unit_capture(c) for obj, c in final.items()})
    renderer.quality = _with(q1, Setting("classic"))
    reflectance = mirror_term(renderer.render_view(view, passes={"mirrors"}))
    mask = covered & np.isin(ids, list(final)) & (reflectance.max(axis=-1) > 0)

    numpy_final = {obj: c.numpy() for obj, c in final.items()}
    m = Measurement(samples, mask, reflectance, np.zeros_like(reflectance), capture_ms=capture_ms,
                    captures=list(numpy_final.values()), rounds=len(rounds))
    renderer.set_captures(final)
    x = samples["g_position"][..., :3].astype(np.float64)
    v = oct_decode(samples["g_uv"][..., 2:4])
    n = samples["g_normal"][..., :3].astype(np.float64)
    r = 2.0 * np.sum(n * v, axis=-1, keepdims=True) * n - v
    r /= np.linalg.norm(r, axis=-1, keepdims=True)
    sky = lambda d: world_radiance(scene.world, scene.images, d)[..., :3]
    for s in settings:
        renderer.quality = _with(q1, s)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            out = mirror_term(renderer.render_view(view, passes={"mirrors"}))
            times.append(time.perf_counter() - t)
        m.gpu[s.label] = out
        m.pass_ms[s.label] = 1e3 * min(times)
        twin = np.zeros_like(reflectance, dtype=np.float64)
        for obj, c in numpy_final.items():
            sel = mask & (ids == obj)
            twin[sel] = reflectance[sel] * refl.reflected_radiance(
                c, x[sel] - c.origin, r[sel], s.method, sky, s.steps, s.secant_steps)
        m.twin[s.label] = twin
    renderer.quality = q1
    if exact:
        renderer.set_captures(rounds[-2] if len(rounds) > 1 else {})
        for obj in final:
            sel = mask & (ids == obj)
            m.exact[sel] = reflectance[sel] * exact_radiance(renderer, scene, x[sel], r[sel], obj)
        renderer.set_captures(final)
    return m
