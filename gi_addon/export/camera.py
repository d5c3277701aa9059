"""The scene camera as a `Camera`: Blender's own projection, so our pixels match Cycles'.

The projection comes from `Object.calc_matrix_camera`, which already holds the lens or ortho
scale, sensor fit, shift and pixel aspect; the view matrix is the camera's world matrix with the
scale taken out. Panoramic cameras cannot be rasterised and are refused.
"""
from __future__ import annotations

from dataclasses import replace

import bpy
import numpy as np

from ..scene import Camera, Lens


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
        lens=read_lens(camera_obj, depsgraph),
    )


def read_lens(camera_obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> Lens | None:
    """The camera's depth of field as Cycles syncs it (blender/camera.cpp): aperture radius
    lens / (2 · f-stop) (orthographic: 1 / (2 · f-stop)), the focus object's distance along the
    view axis (a bone of it when Focus Bone names one), else Focus Distance. None when Depth of
    Field is off or its aperture or focus is not a finite positive number."""
    data = camera_obj.data
    dof = data.dof
    if not dof.use_dof:
        return None
    fstop = max(float(dof.aperture_fstop), 1e-5)
    radius = (1.0 if data.type == 'ORTHO' else float(data.lens) * 1e-3) / (2.0 * fstop)
    focus = float(dof.focus_distance)
    target = dof.focus_object
    if target is not None:
        target = target.evaluated_get(depsgraph)
        world_from_target = np.array(target.matrix_world, np.float64)
        bone = target.pose.bones.get(dof.focus_subtarget) if target.pose and dof.focus_subtarget else None
        if bone is not None:
            world_from_target = world_from_target @ np.array(bone.matrix, np.float64)
        world_from_camera = np.array(camera_obj.matrix_world.normalized(), np.float64)
        axis = world_from_camera[:3, 2] / np.linalg.norm(world_from_camera[:3, 2])
        focus = abs(float(axis @ (world_from_camera[:3, 3] - world_from_target[:3, 3])))
    if not (np.isfinite(radius) and radius > 0.0 and np.isfinite(focus)):
        return None
    return Lens(radius=radius, focus_distance=focus, blades=int(dof.aperture_blades),
                rotation=float(dof.aperture_rotation), ratio=max(float(dof.aperture_ratio), 1e-3))


# A perspective depth buffer keeps its precision while clip end / clip start stays below about
# 10⁴; past RASTER_RANGE the raster's near plane moves out to half the distance of the nearest
# geometry (where nothing is lost: nothing lies nearer).
RASTER_RANGE = 1e4


def nearest_geometry(point: np.ndarray, positions: np.ndarray) -> float:
    """A lower bound of the distance from `point` to the triangles (T, 3, 3): per triangle the
    larger of the distance to its plane and to its bounding sphere, both never more than the
    true distance."""
    if len(positions) == 0:
        return float("inf")
    p = positions.astype(np.float64)
    o = np.asarray(point, np.float64)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(n, axis=1)
    plane = np.abs(np.einsum("ij,ij->i", n, o - p[:, 0])) / np.where(length > 0, length, np.inf)
    centre = p.mean(axis=1)
    radius = np.linalg.norm(p - centre[:, None], axis=2).max(axis=1)
    sphere = np.linalg.norm(o - centre, axis=1) - radius
    bound = np.maximum(np.where(length > 0, plane, 0.0), sphere)
    bound = bound[np.isfinite(bound)]
    return float(max(bound.min(), 0.0)) if len(bound) else float("inf")


def with_raster_near(camera: Camera, positions: np.ndarray) -> Camera:
    """The camera with a projection whose near plane keeps the depth buffer precise: Blender's
    clip start where clip end / clip start is below RASTER_RANGE, else half the distance to the
    nearest geometry (a clip start of 10⁻⁶ left the float32 depth row degenerate: black blotches
    on a sphere and the floor's edge moved, where Cycles is right). Orthographic depth is linear
    and needs none."""
    n, f = camera.clip_start, camera.clip_end
    # Blender's default camera (0.1 to 1000 m) sits at the range's edge: nothing to move there.
    if camera.ortho or not (0.0 < n < f) or f / RASTER_RANGE <= n:
        return camera
    nearest = nearest_geometry(np.asarray(camera.world_from_camera)[:3, 3], positions)
    near = max(n, min(0.5 * nearest, f / RASTER_RANGE))
    if near == n:
        return camera
    projection = np.array(camera.projection, np.float64)
    projection[2, 2] = -(f + near) / (f - near)
    projection[2, 3] = -2.0 * f * near / (f - near)
    return replace(camera, projection=projection)
