"""Motion vectors: the Vector pass as Cycles writes it without motion blur (kernel/camera/camera.h
camera_motion_vector, kernel/geom/primitive.h primitive_motion_vector), and the numpy twin of
shaders/motion.glsl.

A surface point P of the current frame was at P_pre in the frame before and will be at P_post in
the frame after (its triangle's corners then, at the same barycentric coordinates: object motion
and deformation alike). With R, R_pre and R_post the cameras' world-to-raster projections of the
three frames (raster: pixels, x to the right, y up, the image's lower left corner at 0),

    Vector = (r(R_pre, P_pre) − r(R, P),  r(R, P) − r(R_post, P_post)),   r(M, X) = (M X)_xy / (M X)_w

in pixels: for a point moving right by d pixels a frame, (−d, 0, −d, 0). Where a sample sees
the world, Cycles 5.0 writes 0 (its background writes data passes only on a transparent film,
and no motion there; kernel/film/data_passes.h film_write_data_passes_background).

Cycles' world-to-raster and ours differ only in their depth row: both map a camera-space point
to (x, y, w) with w the distance along the view axis (1 for orthographic), so the vectors agree.
"""
from __future__ import annotations

import numpy as np

from ..scene import Camera, Motion, Scene


def raster_from_world(camera: Camera) -> np.ndarray:
    """(4, 4): world → raster (x, y in pixels, row 0 at the bottom) in homogeneous coordinates:
    x_r = W/2 (x_clip + w_clip), y_r = H/2 (y_clip + w_clip), w_r = w_clip (the z row is clip z)."""
    to_raster = np.array([[camera.width / 2.0, 0.0, 0.0, camera.width / 2.0],
                          [0.0, camera.height / 2.0, 0.0, camera.height / 2.0],
                          [0.0, 0.0, 1.0, 0.0],
                          [0.0, 0.0, 0.0, 1.0]])
    view_from_world = np.linalg.inv(np.asarray(camera.world_from_camera, np.float64))
    return to_raster @ np.asarray(camera.projection, np.float64) @ view_from_world


def project(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Raster x, y (n, 2) of world points (n, 3) under raster_from_world m."""
    h = np.concatenate([np.asarray(points, np.float64), np.ones((len(points), 1))], axis=1) @ m.T
    return h[:, :2] / h[:, 3:4]


def surface_vectors(scene: Scene, p: np.ndarray, p_pre: np.ndarray, p_post: np.ndarray) -> np.ndarray:
    """The Vector pass (n, 4) of surface points p (n, 3) that were at p_pre and will be at p_post."""
    m = scene.motion
    centre = project(raster_from_world(scene.camera), p)
    pre = project(raster_from_world(m.camera_pre), p_pre)
    post = project(raster_from_world(m.camera_post), p_post)
    return np.concatenate([pre - centre, centre - post], axis=1)


def matched(current: Scene, other: Scene, field: str = "positions") -> np.ndarray:
    """`field` (positions or normals, (T, 3, 3)) of `current`'s triangles as `other` has them:
    each object's triangles there where it has the same name and as many triangles, else its
    own."""
    out = getattr(current, field).copy()
    theirs = {o.name: o for o in other.objects}
    values = getattr(other, field)
    for o in current.objects:
        t = theirs.get(o.name)
        if t is not None and t.triangle_count == o.triangle_count:
            out[o.first_triangle:o.first_triangle + o.triangle_count] = \
                values[t.first_triangle:t.first_triangle + t.triangle_count]
    return out


def between(current: Scene, before: Scene, after: Scene) -> Motion:
    """Motion of `current` from the same scene exported a frame before and a frame after: each
    object's triangles then where it has the same name and as many triangles, else its own."""
    return Motion(matched(current, before), matched(current, after), before.camera or current.camera,
                  after.camera or current.camera)


def still(scene: Scene) -> Motion:
    """No motion: every Vector zero (a scene rendered without its neighbouring frames)."""
    return Motion(scene.positions, scene.positions, scene.camera, scene.camera)
