"""The exact reflection, for measuring the cube-map searches: trace each reflection ray with
Blender's BVHTree against the scene and shade the true hit with the same GPU routine that shaded
the capture (FrameRenderer.shade_samples), seen from the direction the ray arrives from.

So a search method's error against this reference is the error of the search alone: both sides
use the same shading, lights, shadows and capture round; only where the ray is found differs.
"""
from __future__ import annotations

import numpy as np

from ..core.cubemap import oct_encode
from ..core.reflections import shaded_radiance
from ..core.world import world_radiance
from ..scene import Scene
from .raytrace import Hits, RayTracer


def trace(scene: Scene, origins: np.ndarray, directions: np.ndarray, exclude_object: int = -1) -> Hits:
    """Nearest hits of rays (origins and unit directions (N, 3), world) with the scene."""
    with RayTracer(scene) as tracer:
        return tracer.closest_hits(origins, directions, exclude_object=exclude_object)


def _barycentric(tri: np.ndarray, p: np.ndarray) -> np.ndarray:
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.sum(v0 * v0, -1)
    d01 = np.sum(v0 * v1, -1)
    d11 = np.sum(v1 * v1, -1)
    d20 = np.sum(v2 * v0, -1)
    d21 = np.sum(v2 * v1, -1)
    denom = np.where(np.abs(d00 * d11 - d01 * d01) > 0, d00 * d11 - d01 * d01, 1.0)
    v = (d11 * d20 - d01 * d21) / denom
    w = (d00 * d21 - d01 * d20) / denom
    return np.stack([1.0 - v - w, v, w], axis=-1)


def surface_at(scene: Scene, triangle: np.ndarray, position: np.ndarray, to_viewer: np.ndarray):
    """The surface at points (N, 3) on scene triangles (N,), seen from directions to_viewer (N, 3):
    shading and geometric normals (unit, both turned to face the viewer by the geometric normal,
    as gbuffer.glsl does) and the UV, interpolated barycentrically."""
    corners = scene.positions[triangle].astype(np.float64)
    bary = _barycentric(corners, np.asarray(position, np.float64))
    shading = np.einsum('nk,nkj->nj', bary, scene.normals[triangle].astype(np.float64))
    shading /= np.maximum(np.linalg.norm(shading, axis=1, keepdims=True), 1e-30)
    geometric = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    geometric /= np.maximum(np.linalg.norm(geometric, axis=1, keepdims=True), 1e-30)
    facing = np.where(np.sum(geometric * to_viewer, axis=1) < 0.0, -1.0, 1.0)[:, None]
    uv = np.einsum('nk,nkj->nj', bary, scene.uvs[triangle].astype(np.float64))
    return shading * facing, geometric * facing, uv


def hit_gbuffer(scene: Scene, hits: Hits, directions: np.ndarray, width: int = 512) -> dict:
    """G-buffer arrays (h, width, 4) of the hits, laid out row by row, seen from −direction."""
    n = len(directions)
    height = max(1, -(-n // width))
    g = {k: np.zeros((height * width, 4), np.float32)
         for k in ("g_position", "g_normal", "g_geometric", "g_uv")}
    idx = np.flatnonzero(hits.hit)
    if idx.size:
        tri = hits.triangle[idx]
        to_viewer = -directions[idx]
        shading, geometric, uv = surface_at(scene, tri, hits.position[idx], to_viewer)
        g["g_position"][idx, :3] = hits.position[idx]
        g["g_position"][idx, 3] = hits.distance[idx]
        g["g_normal"][idx, :3] = shading
        g["g_normal"][idx, 3] = scene.material_index[tri] + 1.0
        g["g_geometric"][idx, :3] = geometric
        g["g_geometric"][idx, 3] = scene.object_index[tri] + 1.0
        g["g_uv"][idx, :2] = uv
        g["g_uv"][idx, 2:] = oct_encode(to_viewer)
    return {k: v.reshape(height, width, 4) for k, v in g.items()}


def exact_radiance(renderer, scene: Scene, origins: np.ndarray, directions: np.ndarray,
                   exclude_object: int = -1) -> np.ndarray:
    """Radiance (N, 3) arriving along each ray: its true hit shaded by `renderer` (with the
    cube maps it has set: those the capture being measured saw), or the world for a miss."""
    origins = np.asarray(origins, np.float64)
    directions = np.asarray(directions, np.float64)
    hits = trace(scene, origins, directions, exclude_object)
    g = hit_gbuffer(scene, hits, directions)
    shaded = shaded_radiance(renderer.shade_samples(g)).reshape(-1, 3)[:len(directions)]
    sky = world_radiance(scene.world, scene.images, directions)[..., :3]
    return np.where(hits.hit[:, None], shaded, sky)
