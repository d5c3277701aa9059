"""The scene camera as a `Camera`: Blender's own projection, so our pixels match Cycles'.

The projection comes from `Object.calc_matrix_camera`, which already holds the lens or ortho
scale, sensor fit, shift and pixel aspect; the view matrix is the camera's world matrix with the
scale taken out. Panoramic cameras cannot be rasterised and are refused.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..scene import Camera


class UnsupportedCameraError(ValueError):
    """The scene camera is of a kind this engine cannot render (panoramic)."""


def render_size(render: bpy.types.RenderSettings) -> tuple[int, int]:
    """Output size in pixels after resolution_percentage, rounded as Blender does."""
    percentage = render.resolution_percentage
    return (max(1, render.resolution_x * percentage // 100),
            max(1, render.resolution_y * percentage // 100))


def read_camera(depsgraph: bpy.types.Depsgraph) -> Camera | None:
    """The evaluated scene camera, or None when the scene has none."""
    scene = depsgraph.scene
    if scene.camera is None:
        return None
    camera_obj = scene.camera.evaluated_get(depsgraph)
    data = camera_obj.data
    if not isinstance(data, bpy.types.Camera):
        raise UnsupportedCameraError(f"Scene camera '{camera_obj.name}' is not a camera object")
    if data.type == 'PANO':
        raise UnsupportedCameraError(
            f"Camera '{camera_obj.name}' is panoramic: Localized GI renders only perspective "
            "and orthographic cameras")
    world_from_camera = np.array(camera_obj.matrix_world.normalized(), np.float64)
    if not np.all(np.isfinite(world_from_camera)) or abs(np.linalg.det(world_from_camera[:3, :3])) < 1e-6:
        raise UnsupportedCameraError(
            f"Camera '{camera_obj.name}' has a zero scale, so it has no viewing direction: give "
            "it a scale other than 0 (Object Properties › Transform)")
    width, height = render_size(scene.render)
    projection = camera_obj.calc_matrix_camera(
        depsgraph, x=width, y=height,
        scale_x=scene.render.pixel_aspect_x, scale_y=scene.render.pixel_aspect_y)
    return Camera(
        world_from_camera=world_from_camera,
        projection=np.array(projection, np.float64),
        width=width,
        height=height,
        clip_start=float(data.clip_start),
        clip_end=float(data.clip_end),
        ortho=data.type == 'ORTHO',
    )
