"""Orthographic shadow frames fitted to what the camera sees (cascades), for suns and the world.

A frame that spans the whole scene spreads its texels over everything: under a 1000 m ground
plane a 1 m object's shadow gets a texel or less. Instead, for each direction light travels, a
few nested frames are fitted to the surface points the camera sees (sample distribution shadow
maps, Lauritzen et al. 2010, with cascades nested by distance from the eye as in parallel-split
shadow maps, Zhang et al. 2006): frame k holds the points nearer than d_k, d_k spaced
logarithmically from the nearest to the farthest seen, the last holding them all (or the
scene's frame, where they are as wide as the scene). visibility.glsl tests each receiver in the
finest frame that holds it. No bpy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lights import light_basis

CASCADE_MARGIN = 4.0   # texels kept free at a frame's edges (filter taps, normal offsets)


@dataclass(frozen=True)
class Frame:
    """An orthographic shadow frame: clip = (x·t − u, x·b − v) / half_size, depth by `travel`."""
    shadow_from_world: np.ndarray   # (4, 4): rows x, y map into [-1, 1]; z spans the scene
    half_size: float                # world units from the frame's centre to its edge


def frame_for(travel: np.ndarray, centre_uv: np.ndarray, half_size: float,
              scene_centre: np.ndarray, scene_radius: float) -> Frame:
    """The frame looking along `travel`, centred at light-space (u, v) = centre_uv."""
    t, b = light_basis(travel[None, :])
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = t[0] / half_size, b[0] / half_size, travel / scene_radius
    m[0, 3], m[1, 3] = -centre_uv[0] / half_size, -centre_uv[1] / half_size
    m[2, 3] = -float(travel @ scene_centre) / scene_radius
    return Frame(m, float(half_size))


def scene_frame(travel: np.ndarray, scene_centre: np.ndarray, scene_radius: float) -> Frame:
    """The frame spanning the whole scene (its bounding sphere)."""
    t, b = light_basis(travel[None, :])
    centre_uv = np.array([t[0] @ scene_centre, b[0] @ scene_centre])
    return frame_for(travel, centre_uv, scene_radius, scene_centre, scene_radius)


def cascade_distances(points: np.ndarray, eye: np.ndarray, cascades: int) -> np.ndarray:
    """The distances d_1 … d_K from the eye that cascades 1 … K reach: logarithmic from the
    nearest seen point (its 0.5 percentile, so a stray sample does not set it) to the farthest,
    which the last cascade reaches, so every seen point is in one."""
    dist = np.linalg.norm(points - eye, axis=1)
    far = float(dist.max())
    near = max(np.percentile(dist, 0.5), far * 1e-4, 1e-12)
    far = max(far, near)
    reach = near * (far / near) ** (np.arange(1, cascades + 1) / cascades)
    reach[-1] = far
    return reach


def fit_frames(travel: np.ndarray, points: np.ndarray, eye: np.ndarray, cascades: int,
               resolution: int, scene_centre: np.ndarray, scene_radius: float) -> list[Frame]:
    """Frames for one direction, finest first: `cascades` nested ones fitted to the seen
    points, the last holding all of them (one no larger than the one before it, or larger than
    the scene's, is left out); the scene's frame alone without seen points or cascades.
    A receiver outside every frame (none that the camera sees) is taken as lit."""
    travel = travel / np.linalg.norm(travel)
    whole = scene_frame(travel, scene_centre, scene_radius)
    if cascades < 1 or len(points) == 0:
        return [whole]
    t, b = light_basis(travel[None, :])
    uv = np.stack([points @ t[0], points @ b[0]], axis=1)
    dist = np.linalg.norm(points - eye, axis=1)
    frames: list[Frame] = []
    pad = 1.0 + 2.0 * CASCADE_MARGIN / resolution
    for reach in cascade_distances(points, eye, cascades):
        held = uv[dist <= reach]
        if len(held) == 0:
            continue
        lo, hi = held.min(axis=0), held.max(axis=0)
        half = 0.5 * float(np.max(hi - lo)) * pad + scene_radius * 1e-6
        if half >= whole.half_size:
            break
        if frames and half <= frames[-1].half_size * 1.001:
            continue
        frames.append(frame_for(travel, 0.5 * (lo + hi), half, scene_centre, scene_radius))
    if not frames or frames[-1].half_size < 0.5 * float(np.max(uv.max(axis=0) - uv.min(axis=0))):
        frames.append(whole)   # the seen points are as wide as the scene: its frame holds them
    return frames
