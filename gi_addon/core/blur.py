"""Motion blur over the shutter, as Cycles times it (blender/object.cpp motion times, scene/
camera.cpp's shutter table), rendered as whole views at times within the shutter (an
accumulation buffer, as depth of field's lens points are: core/lens.py), and the numpy twin of
gbuffer.glsl's moved corners.

Cycles exports each object at the shutter's open, middle and close (Motion Steps 1: three
steps) and interpolates between them; the shutter spans Shutter frames, centred on the frame or
starting or ending at it (Motion Blur Position), and the scene is synced at its middle. Each camera
ray takes a time drawn from the shutter curve. Here each time is a view: every triangle corner
is rasterized where it is at that time (linear between the steps around it, deformation
included), the camera interpolated likewise, and the surface is shaded where it is at the shutter's middle (as REYES
shades a micropolygon once and moves it over the shutter): its lighting, shadows and reflections
are those of the shutter's middle (its normals turn with it), so its shadow stays sharp,
where Cycles blurs both.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..scene import Blur, Camera
from .sequences import radical_inverse

CURVE_POINTS = 256          # Cycles' shutter table size (scene/camera.cpp SHUTTER_TABLE_SIZE)


def shutter_middle(shutter: float, position: str) -> float:
    """The shutter's middle in frames from the frame (Motion Blur Position): Cycles syncs its
    scene there (blender/sync.cpp sync_motion's frame_center_delta) and its motion steps half a
    shutter either side; the surfaces here are shaded there."""
    if position == 'START':
        return 0.5 * shutter
    if position == 'END':
        return -0.5 * shutter
    return 0.0


def shutter_fractions(count: int, curve: np.ndarray | None) -> np.ndarray:
    """`count` fractions of the shutter's span (0 at open, 1 at close) distributed by the shutter
    curve (its values at CURVE_POINTS even fractions; None: flat), by inverting its cumulative
    sum as Cycles' shutter table does. The k-th pass takes the middle of one of `count` equal
    strata, the strata in the order of the base-3 radical inverse (so the times are not in step
    with the lens points, whose lattice runs in order)."""
    order = np.argsort(np.argsort(radical_inverse(np.arange(count), 3), kind="stable"), kind="stable")
    u = (order + 0.5) / count
    if curve is None:
        return u
    c = np.maximum(np.asarray(curve, np.float64), 0.0)
    if c.sum() <= 0.0:
        return u
    x = np.linspace(0.0, 1.0, len(c))
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * np.diff(x))])
    cdf /= cdf[-1]
    keep = np.concatenate([[True], np.diff(cdf) > 0])      # flat stretches draw no time
    return np.interp(u, cdf[keep], x[keep])


def times(blur: Blur, count: int) -> np.ndarray:
    """`count` times within the shutter, in frames from the frame."""
    return blur.open + shutter_fractions(count, blur.curve) * (blur.close - blur.open)


def others(blur: Blur) -> tuple[int, int]:
    """The two steps that are not the frame, in order: the G-buffer's two corner moves."""
    return tuple(i for i in range(3) if i != blur.frame)


def _segment(blur: Blur, t: float) -> tuple[int, float]:
    """(j, f): time t lies between steps j and j + 1, a fraction f of the way."""
    t0, t1, t2 = blur.times
    t = min(max(t, t0), t2)
    j = 0 if t <= t1 else 1
    span = blur.times[j + 1] - blur.times[j]
    return j, (t - blur.times[j]) / span if span > 0.0 else 0.0


def weights(blur: Blur, t: float) -> tuple[float, float]:
    """(w_a, w_b): a corner at time t, linear between the motion steps around t, is at
    P + w_a·(P_a − P) + w_b·(P_b − P), with P its place at the frame and a, b the other two
    steps (`others`)."""
    j, f = _segment(blur, t)
    share = [0.0, 0.0, 0.0]
    share[j], share[j + 1] = 1.0 - f, f
    a, b = others(blur)
    return float(share[a]), float(share[b])


def corners_at(positions: np.ndarray, blur: Blur, t: float) -> np.ndarray:
    """The twin of gbuffer.glsl under MOTION_BLUR: every corner (T, 3, 3) at time t."""
    w_a, w_b = weights(blur, t)
    a, b = others(blur)
    p = np.asarray(positions, np.float64)
    return p + w_a * (np.asarray(blur.positions[a], np.float64) - p) + \
        w_b * (np.asarray(blur.positions[b], np.float64) - p)


def face_normals(positions: np.ndarray) -> np.ndarray:
    """Unit face normals (T, 3) of triangles (T, 3, 3), as gpu/resources.py makes them."""
    p = np.asarray(positions, np.float32)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def normals_at(normals: np.ndarray, blur: Blur, t: float, steps=None) -> np.ndarray:
    """The twin of gbuffer.glsl's normals under MOTION_BLUR: each corner's normal (T, 3, 3) (or
    each face's, (T, 3)) at time t, linear between the steps around it like the corners, then
    made unit (the fragment shader normalizes). steps: the three steps' normals (default the
    blur's corner normals)."""
    steps = steps if steps is not None else blur.normals
    w_a, w_b = weights(blur, t)
    a, b = others(blur)
    n = np.asarray(normals, np.float64)
    out = n + w_a * (np.asarray(steps[a], np.float64) - n) + w_b * (np.asarray(steps[b], np.float64) - n)
    return out / np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-30)


def _quaternion(m: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix (3, 3)."""
    t = np.trace(m)
    if t > 0.0:
        s = 2.0 * np.sqrt(t + 1.0)
        return np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
    q = np.zeros(4)
    q[0] = (m[k, j] - m[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (m[j, i] + m[i, j]) / s
    q[1 + k] = (m[k, i] + m[i, k]) / s
    return q


def _matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def slerp(a: np.ndarray, b: np.ndarray, f: float) -> np.ndarray:
    if np.dot(a, b) < 0.0:
        b = -b
    d = float(np.clip(np.dot(a, b), -1.0, 1.0))
    if d > 0.9995:
        q = a + f * (b - a)
    else:
        angle = np.arccos(d)
        q = (np.sin((1 - f) * angle) * a + np.sin(f * angle) * b) / np.sin(angle)
    return q / np.linalg.norm(q)


def camera_at(camera: Camera, blur: Blur, t: float) -> Camera:
    """The camera at time t: its place interpolated linearly and its rotation spherically between
    the motion steps around t (Cycles decomposes its motion transforms likewise); its projection
    the frame's."""
    j, f = _segment(blur, t)
    ends = [c if c is not None else camera for c in blur.cameras]
    ends[blur.frame] = camera
    if f == 0.0 and ends[j] is camera or f == 1.0 and ends[j + 1] is camera:
        return camera
    a = np.asarray(ends[j].world_from_camera, np.float64)
    b = np.asarray(ends[j + 1].world_from_camera, np.float64)
    m = np.eye(4)
    m[:3, :3] = _matrix(slerp(_quaternion(a[:3, :3]), _quaternion(b[:3, :3]), f))
    m[:3, 3] = a[:3, 3] + f * (b[:3, 3] - a[:3, 3])
    return replace(camera, world_from_camera=m)
