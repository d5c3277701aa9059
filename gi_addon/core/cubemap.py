"""Cube maps as atlases of six faces, the numpy twin of common.glsl's addressing.

Faces in the order +X, −X, +Y, −Y, +Z, −Z side by side, each oriented as OpenGL orients cube-map
faces (OpenGL 4.5 spec, table 8.19: major axis, then sc, tc): the shadow maps of point samples
and, later, the distance impostors of reflective objects use the same layout.
"""
from __future__ import annotations

import numpy as np


def cube_face_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face index (...,) and face coordinates uv in [0, 1]² (..., 2) of directions d (..., 3)."""
    d = np.asarray(d, dtype=np.float64)
    a = np.abs(d)
    x_major = (a[..., 0] >= a[..., 1]) & (a[..., 0] >= a[..., 2])
    y_major = ~x_major & (a[..., 1] >= a[..., 2])
    face = np.where(x_major, np.where(d[..., 0] > 0, 0, 1),
                    np.where(y_major, np.where(d[..., 1] > 0, 2, 3), np.where(d[..., 2] > 0, 4, 5)))
    sc = np.select([face == 0, face == 1, face == 2, face == 3, face == 4, face == 5],
                   [-d[..., 2], d[..., 2], d[..., 0], d[..., 0], d[..., 0], -d[..., 0]])
    tc = np.select([face == 0, face == 1, face == 2, face == 3, face == 4, face == 5],
                   [-d[..., 1], -d[..., 1], d[..., 2], -d[..., 2], -d[..., 1], -d[..., 1]])
    ma = np.where(x_major, a[..., 0], np.where(y_major, a[..., 1], a[..., 2]))
    ma = np.maximum(ma, 1e-30)
    uv = 0.5 * (np.stack([sc, tc], axis=-1) / ma[..., None] + 1.0)
    return face, uv


def face_direction(face: int, uv: np.ndarray) -> np.ndarray:
    """Unit directions (..., 3) through face coordinates uv (..., 2) of a face (inverse map)."""
    s = 2.0 * uv[..., 0] - 1.0
    t = 2.0 * uv[..., 1] - 1.0
    one = np.ones_like(s)
    d = {0: (one, -t, -s), 1: (-one, -t, s), 2: (s, one, t),
         3: (s, -one, -t), 4: (s, -t, one), 5: (-s, -t, -one)}[face]
    d = np.stack(d, axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)
