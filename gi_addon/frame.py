"""What a frame is, whatever renders it: its settings, its result and the error a user is shown,
and the camera's view of its image samples (no bpy here)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .scene import Scene


class RenderError(RuntimeError):
    """A render that cannot succeed; its message is meant for the user."""


@dataclass
class RenderSettings:
    width: int
    height: int
    filter_width: float = 1.5
    film_transparent: bool = False
    passes: tuple | None = None      # the passes to make (render_passes names); None: all


@dataclass
class FrameResult:
    passes: dict[str, np.ndarray]          # (height, width, channels) float32, row 0 at bottom
    timings: dict[str, float] = field(default_factory=dict)
    plan: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def camera_view(scene: Scene, ss: int, samples: tuple | None = None, jitter=(0.0, 0.0),
                lens_point=None):
    """The camera's view of the image samples (sx0, sy0, sx1, sy1) (default: all of them): the
    camera's projection narrowed to that rectangle, so a tile sees exactly what it would see as
    part of the whole image. jitter: every sample moved by this fraction of a sample (the
    viewport's samples, each at another place in its pixel). lens_point: (x, y) of the camera's
    aperture (scene units, core/lens.py aperture_points) the view is seen from, its plane of
    focus where the pinhole's is; None: the pinhole."""
    from .gpu.gbuffer import View
    cam = scene.camera
    world_from_camera = np.asarray(cam.world_from_camera, dtype=np.float64)
    view_from_world = np.linalg.inv(world_from_camera)
    forward = -world_from_camera[:3, 2]
    forward = forward / np.linalg.norm(forward)
    eye = world_from_camera[:3, 3].copy()
    if lens_point is not None and cam.lens is not None:
        from .core.lens import lens_view_matrix, MIN_FOCUS
        view_from_world = lens_view_matrix(cam.lens, lens_point) @ view_from_world
        offset = world_from_camera[:3, :3] @ np.array([lens_point[0], lens_point[1], 0.0])
        eye = eye + offset
        if cam.ortho:    # the lens point's parallel rays, bent onto the plane of focus
            forward = forward * max(cam.lens.focus_distance, MIN_FOCUS) - offset
            forward = forward / np.linalg.norm(forward)
    w, h = cam.width * ss, cam.height * ss
    sx0, sy0, sx1, sy1 = samples or (0, 0, w, h)
    # NDC of the rectangle's edges, mapped onto [-1, 1] (in clip space, so for perspective and
    # orthographic projections alike).
    jx, jy = jitter
    lo = np.array([2.0 * (sx0 + jx) / w - 1.0, 2.0 * (sy0 + jy) / h - 1.0])
    hi = np.array([2.0 * (sx1 + jx) / w - 1.0, 2.0 * (sy1 + jy) / h - 1.0])
    narrow = np.eye(4)
    narrow[0, 0], narrow[1, 1] = 2.0 / (hi - lo)
    narrow[0, 3], narrow[1, 3] = -(hi + lo) / (hi - lo)
    clip_from_world = narrow @ np.asarray(cam.projection, np.float64) @ view_from_world
    return View(clip_from_world, eye, forward, sx1 - sx0, sy1 - sy0, cam.ortho)


SHADOW_FIT_SIDE = 192   # the coarse camera view shadow cascades are fitted to, its longer side


def coarse_camera_view(scene: Scene):
    """The camera's view at most SHADOW_FIT_SIDE samples a side (its projection unchanged)."""
    view = camera_view(scene, 1)
    scale = min(1.0, SHADOW_FIT_SIDE / max(view.width, view.height))
    view.width, view.height = max(1, round(view.width * scale)), max(1, round(view.height * scale))
    return view
