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


def oct_encode(d: np.ndarray) -> np.ndarray:
    """Octahedral coordinates (..., 2) in [-1, 1]² of unit vectors (twin of common.glsl)."""
    d = np.asarray(d, dtype=np.float64)
    p = d[..., :2] / np.maximum(np.abs(d).sum(axis=-1, keepdims=True), 1e-30)
    sign = np.where(p >= 0.0, 1.0, -1.0)
    folded = (1.0 - np.abs(p[..., ::-1])) * sign
    return np.where(d[..., 2:3] < 0.0, folded, p)


def oct_decode(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64)
    z = 1.0 - np.abs(p).sum(axis=-1, keepdims=True)
    sign = np.where(p >= 0.0, 1.0, -1.0)
    xy = np.where(z < 0.0, (1.0 - np.abs(p[..., ::-1])) * sign, p)
    d = np.concatenate([xy, z], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def orthonormal_basis(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (..., 3) orthogonal to unit w (..., 3) and each other (Duff et al. 2017,
    "Building an orthonormal basis, revisited"; twin of common.glsl)."""
    w = np.asarray(w, np.float64)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    s = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (s + z)
    c = x * y * a
    t = np.stack([1.0 + s * x * x * a, s * c, -s * x], axis=-1)
    b = np.stack([c, s + y * y * a, -y], axis=-1)
    return t, b
