"""Depth of field: Cycles' thin lens (kernel/camera/camera.h camera_sample_aperture and the
perspective and orthographic cameras' ray set-up), rendered as whole views from points of the
aperture (an accumulation buffer, Haeberli and Akeley 1990).

Cycles starts each camera ray at a point of the lens and bends it through the point of the plane
of focus its pixel sees through the lens's centre. All rays from one lens point are a pinhole
view from that point whose projection is sheared so that the plane of focus keeps its pixels:
in the camera's space (looking down −z), a point p seen from lens point l = (lx, ly, 0) lies at
p − l, and the shear x ↦ x − lx·z/F, y ↦ y − ly·z/F (F: the focus distance) brings the plane
z = −F back onto the pinhole's pixels. The same shear holds for an orthographic camera, whose
lens points move the image plane. A frame with depth of field renders one such view per lens
point (Lens Samples) and averages what the film filters, as Cycles averages its samples.
"""
from __future__ import annotations

import numpy as np

from ..scene import Lens

GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
MIN_FOCUS = 1e-5            # Cycles' smallest focal distance (scene/camera.cpp)
MIN_BLADES = 3              # fewer blades is a round aperture, as in Cycles


def concentric_disk(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shirley and Chiu's concentric map of the unit square onto the unit disc (Cycles'
    sample_uniform_disk): (..., 2)."""
    a, b = 2.0 * np.asarray(u, np.float64) - 1.0, 2.0 * np.asarray(v, np.float64) - 1.0
    wide = a * a > b * b
    safe_a = np.where(a == 0.0, 1.0, a)
    safe_b = np.where(b == 0.0, 1.0, b)
    r = np.where(wide, a, b)
    phi = np.where(wide, np.pi / 4.0 * (b / safe_a), np.pi / 2.0 - np.pi / 4.0 * (a / safe_b))
    centre = (a == 0.0) & (b == 0.0)
    return np.where(centre[..., None], 0.0, np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1))


def regular_polygon(corners: int, rotation: float, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cycles' regular_polygon_sample: a uniform point of the regular polygon with `corners`
    corners on the unit circle, turned by `rotation` (..., 2)."""
    u = np.asarray(u, np.float64) * corners
    corner = np.floor(u)
    u = np.sqrt(u - corner)
    v = np.asarray(v, np.float64) * u
    u = 1.0 - u
    angle = np.pi / corners
    px, py = (u + v) * np.cos(angle), (u - v) * np.sin(angle)
    turn = rotation + corner * 2.0 * angle
    c, s = np.cos(turn), np.sin(turn)
    return np.stack([c * px - s * py, s * px + c * py], axis=-1)


def aperture_points(lens: Lens, count: int) -> np.ndarray:
    """`count` points of the aperture (count, 2), in the camera's x and y, scene units: a
    Fibonacci lattice of the unit square (stratified, the same every frame) mapped as Cycles maps
    its lens samples (a disc, or a polygon of Blades ≥ 3 turned by Rotation; x divided by Ratio),
    times the aperture's radius."""
    i = np.arange(count, dtype=np.float64)
    u, v = (i + 0.5) / count, (0.5 + i * GOLDEN) % 1.0
    if lens.blades >= MIN_BLADES:
        p = regular_polygon(lens.blades, lens.rotation, u, v)
    else:
        p = concentric_disk(u, v)
    p[:, 0] /= lens.ratio
    return p * lens.radius


def lens_view_matrix(lens: Lens, point) -> np.ndarray:
    """(4, 4): the camera's space to the sheared space of lens point `point` (scene units), whose
    pinhole projection by the camera's own projection is that lens point's view: the plane of
    focus keeps its pixels."""
    focus = max(lens.focus_distance, MIN_FOCUS)
    moved = np.eye(4)                    # the camera's space to the lens point's
    moved[0, 3], moved[1, 3] = -point[0], -point[1]
    shear = np.eye(4)
    shear[0, 2], shear[1, 2] = -point[0] / focus, -point[1] / focus
    return shear @ moved


def lens_ray(lens: Lens, point, pixel_direction: np.ndarray, ortho: bool = False):
    """Cycles' ray for one lens point, for the twin tests: (origin, unit direction) in the
    camera's space for a pinhole direction (x, y, −1) (orthographic: the image plane's point
    (x, y, 0) and direction (0, 0, −1))."""
    focus = max(lens.focus_distance, MIN_FOCUS)
    lens_point = np.array([point[0], point[1], 0.0])
    d = np.asarray(pixel_direction, np.float64)
    if ortho:
        origin = np.array([d[0], d[1], 0.0])
        target = origin + np.array([0.0, 0.0, -focus])
    else:
        origin = np.zeros(3)
        target = d * (focus / -d[2])
    start = origin + lens_point
    direction = target - start
    return start, direction / np.linalg.norm(direction)
