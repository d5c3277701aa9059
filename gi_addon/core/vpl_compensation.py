"""Screen-space bias compensation of the VPL clamp (twin of vpl_compensation.glsl,
vpl_radiance.glsl and vpl_compensate.glsl)."""
from __future__ import annotations

import numpy as np

from .vpl_filters import points_alike

# Screen-space bias compensation (Novák, Engelhardt and Dachsbacher 2011): the light the clamp
# takes from pairs nearer than d_c, given back from the points the camera sees.
#
# The clamp turns the geometry term cos_x cos_y / d² of the light between two surfaces into
# cos_x cos_y / max(d², d_c²). What it removes, cos_x cos_y (1/d² − 1/d_c²) for d < d_c, falls
# on pairs of surfaces nearer than d_c: corners, contacts. Each point y of the grid is a patch
# of area A_y sending its diffuse radiance L_y = ρ_y × its direct light (diffuse_radiance); the
# point x takes, in Diffuse Indirect's units (E/π),
#     Σ_y L_y A_y w_y cos_x cos_y max(0, 1/max(d², A_y) − 1/d_c²) / π
# over taps y around it (compensation_taps: every point within COMPENSATION_CORE, then
# COMPENSATION_RINGS rings of COMPENSATION_ANGLES taps out to the grid distance d_c spans, at most
# COMPENSATION_REACH points, each tap weighing the grid area w_y it stands for). Each further
# round (Quality.vpl_compensation; at most the light paths' bounces) sends on what the round
# before gave back too: the direct light's next short hop. The VPL light at y is not sent on: it
# is blurred over the interleaving block, brightest where Cycles' light dips at a crease, and
# sending it made the creases too bright (full GI relMSE 0.0041 / 0.0204 on the diffuse and
# Cornell rooms against 0.0037 / 0.0179 without it, bench/vpl.py). Left out: visibility between x
# and y (pairs this near mostly see each other), surfaces the camera does not see, glossy
# radiance.
COMPENSATION_CORE = 2.5
COMPENSATION_RINGS = 6
COMPENSATION_ANGLES = 12
COMPENSATION_REACH = 24
REACH_SCALE = 1.5
# Two neighbouring points are one surface (their step gives the patch's size) from this alike.
ALIKE_STEP = 0.5
GOLDEN = 0.6180339887498949


def point_extent(position, normal) -> tuple[np.ndarray, np.ndarray]:
    """Each point's patch area A (h, w) and spacing (h, w), as vpl_compensation.glsl
    point_extent: along each axis of the grid the step to the next point if it is the same
    surface (points_alike ≥ ALIKE_STEP), else to the one before, else none; A = |step_x × step_y|
    with both, the square of the one with one, 0 with none; the spacing is the shorter step
    (0 with none)."""
    x = np.asarray(position, np.float64)
    nrm = np.asarray(normal, np.float64)
    h, w = nrm.shape[:2]
    covered = nrm[..., 3] > 0.5
    steps = []
    for axis in (1, 0):
        step, found = np.zeros((h, w, 3)), np.zeros((h, w), bool)
        for sign in (1, -1):
            q = np.roll(x, -sign, axis=axis)
            qn = np.roll(nrm, -sign, axis=axis)
            inside = np.ones((h, w), bool)
            edge = (slice(None), -1 if sign > 0 else 0) if axis == 1 else (-1 if sign > 0 else 0, slice(None))
            inside[edge] = False
            alike = inside & (qn[..., 3] > 0.5) & (points_alike(x, nrm[..., :3], q[..., :3], qn[..., :3]) >= ALIKE_STEP)
            take = alike & ~found
            step[take] = (q[..., :3] - x[..., :3])[take]
            found |= take
        steps.append((step, found))
    (sx, fx), (sy, fy) = steps
    lx, ly = np.linalg.norm(sx, axis=-1), np.linalg.norm(sy, axis=-1)
    area = np.where(fx & fy, np.linalg.norm(np.cross(sx, sy), axis=-1),
                    np.where(fx, lx * lx, np.where(fy, ly * ly, 0.0)))
    spacing = np.where(fx & fy, np.minimum(lx, ly), np.where(fx, lx, np.where(fy, ly, 0.0)))
    return np.where(covered, area, 0.0), np.where(covered, spacing, 0.0)


CORE_TAPS = tuple((i, j) for j in range(-2, 3) for i in range(-2, 3)
                  if (i or j) and i * i + j * j <= COMPENSATION_CORE ** 2)


def ring_tap(reach, k: int, m: int):
    """Tap m of ring k of points whose d_c spans `reach` points (arrays or floats): (i, j, grid
    area it stands for), as vpl_compensation.glsl ring_tap. The rings' bounds are geometric from
    COMPENSATION_CORE out to reach; a tap sits at its ring's area-centroid radius, the ring's
    angles turned by the golden ratio a ring, rounded to the grid; area 0 where reach does not
    exceed the core."""
    reach = np.asarray(reach, np.float64)
    span = np.maximum(reach, COMPENSATION_CORE) / COMPENSATION_CORE
    inner = COMPENSATION_CORE * span ** (k / COMPENSATION_RINGS)
    outer = COMPENSATION_CORE * span ** ((k + 1) / COMPENSATION_RINGS)
    r = np.sqrt(0.5 * (inner * inner + outer * outer))
    area = np.pi * (outer * outer - inner * inner) / COMPENSATION_ANGLES
    theta = 2.0 * np.pi * (m + (k * GOLDEN) % 1.0) / COMPENSATION_ANGLES
    return (np.floor(r * np.cos(theta) + 0.5).astype(np.int64), np.floor(r * np.sin(theta) + 0.5).astype(np.int64),
            np.where(reach > COMPENSATION_CORE, area, 0.0))


def compensation_taps(reach: float) -> list[tuple[int, int, float]]:
    """(i, j, grid area) of every tap of a point whose d_c spans `reach` points: CORE_TAPS (the
    points within COMPENSATION_CORE, area 1 each), then, if reach exceeds the core,
    COMPENSATION_RINGS rings of COMPENSATION_ANGLES taps (ring_tap). Their areas add up to the
    disc of radius max(reach, COMPENSATION_CORE) less the point's own, roughly."""
    taps = [(i, j, 1.0) for i, j in CORE_TAPS]
    if reach > COMPENSATION_CORE:
        for k in range(COMPENSATION_RINGS):
            for m in range(COMPENSATION_ANGLES):
                i, j, area = ring_tap(reach, k, m)
                taps.append((int(i), int(j), float(area)))
    return taps


def compensation_reach(spacing, d_clamp: float) -> np.ndarray:
    """The grid distance (points) d_c spans at points of `spacing`, at most COMPENSATION_REACH
    (0 where the spacing is unknown)."""
    spacing = np.asarray(spacing, np.float64)
    return np.where(spacing > 0, np.minimum(REACH_SCALE * d_clamp / np.maximum(spacing, 1e-300), COMPENSATION_REACH), 0.0)


def diffuse_radiance(given, direct, albedo, area) -> np.ndarray:
    """(h, w, 4): each point's diffuse radiance ρ (direct + what the rounds before gave back,
    `given`) and its patch area in w (vpl_radiance.glsl: the VPL light itself is not sent on)."""
    rad = np.asarray(albedo, np.float64)[..., :3] * (np.asarray(direct, np.float64)[..., :3]
                                                      + np.asarray(given, np.float64)[..., :3])
    return np.concatenate([rad, np.asarray(area, np.float64)[..., None]], axis=-1)


def compensation(radiance, position, normal, d_clamp: float, spacing=None) -> np.ndarray:
    """(h, w, 3): the light (E/π) each point takes from its taps' radiance (h, w, 4, area in w)
    that the clamp removed (vpl_compensate.glsl; see the block comment above); spacing: the
    points' (point_extent's; made here if not given)."""
    x = np.asarray(position, np.float64)
    nrm = np.asarray(normal, np.float64)
    rad = np.asarray(radiance, np.float64)
    h, w = nrm.shape[:2]
    covered = nrm[..., 3] > 0.5
    if spacing is None:
        _, spacing = point_extent(position, normal)
    reach = compensation_reach(spacing, d_clamp)
    out = np.zeros((h, w, 3))
    inv_dc2 = 1.0 / (d_clamp * d_clamp)
    at = covered & (spacing > 0)
    py, px = np.nonzero(at)
    xa, na, r = x[py, px, :3], nrm[py, px, :3], reach[py, px]
    acc = np.zeros((len(py), 3))
    taps = [(i, j, 1.0) for i, j in CORE_TAPS] + [ring_tap(r, k, m) for k in range(COMPENSATION_RINGS)
                                                   for m in range(COMPENSATION_ANGLES)]
    for i, j, cell in taps:
        qy, qx = py + j, px + i
        inside = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
        qy, qx = np.clip(qy, 0, h - 1), np.clip(qx, 0, w - 1)
        t = x[qy, qx, :3] - xa
        d2 = np.sum(t * t, axis=-1)
        ln = t / np.sqrt(np.maximum(d2, 1e-30))[:, None]
        cos_x = np.maximum(np.sum(na * ln, axis=-1), 0.0)
        cos_y = np.maximum(-np.sum(nrm[qy, qx, :3] * ln, axis=-1), 0.0)
        a = rad[qy, qx, 3]
        g = cos_x * cos_y * np.maximum(1.0 / np.maximum(np.maximum(d2, a), 1e-30) - inv_dc2, 0.0) * a * cell
        g = np.where(inside & (nrm[qy, qx, 3] > 0.5), g, 0.0)
        acc += rad[qy, qx, :3] * g[:, None]
    out[py, px] = acc / np.pi
    return out


def compensate(light, direct, albedo, position, normal, d_clamp: float, rounds: int = 1) -> np.ndarray:
    """(h, w, 3): each point's diffuse light with what the clamp removed given back, over
    `rounds` rounds (each sending on the direct light and what the round before gave back)."""
    light = np.asarray(light, np.float64)[..., :3]
    if d_clamp <= 0.0:
        return light               # no clamp: nothing to give back
    area, spacing = point_extent(position, normal)
    out = light
    for _ in range(rounds):
        out = light + compensation(diffuse_radiance(out - light, direct, albedo, area), position, normal, d_clamp,
                                   spacing)
    return out
