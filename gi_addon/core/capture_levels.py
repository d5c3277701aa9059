"""A distance cube map filtered for rough lobes: the numpy twin of shaders/capture_filter.glsl
(making the levels) and shaders/capture_levels.glsl (reading them).

What a lobe rougher than a mirror sees of a capture, read at one direction: the capture's surface
radiance (the sky counts 0: the world pass gives it) convolved with a GGX lobe, and the fraction
of that lobe that sees a surface. Levels:
- a box pyramid of the capture, face sizes S, S/2, … 1, each texel the solid-angle-weighted mean
  of the texels it covers (rgb: surface radiance, a: surface fraction);
- CAPTURE_LEVELS + 1 GGX levels: level 0 is the capture itself (box level 0), level j ≥ 1 the
  capture seen by a lobe of roughness ρ_j = r_m + (1 − r_m)·j/CAPTURE_LEVELS (r_m the mirror
  roughness), face size max(S >> j, min(S, MIN_LEVEL_SIZE)). Each texel of direction d
  integrates the pyramid over GGX_FILTER_SAMPLES Hammersley samples of the lobe with n = v = d
  (the split-sum assumption: the lobe's shape is taken at normal incidence), weighted by n·l,
  each read from the pyramid level whose texels match the sample's share of the lobe (filtered
  importance sampling: Křivánek & Colbert 2008; lod = ½ log2(Ω_sample / Ω_texel) + 1).
A lobe of roughness r reads level (r − r_m)·CAPTURE_LEVELS / (1 − r_m), linear between levels;
at r ≤ r_m the capture itself.

Used by the mirror pass for lobes between the mirror roughness and Glossy Blend Roughness (so a
roughness sweep moves smoothly from the mirror search to the clusters), and by the comparison
methods 'prefiltered' (looked up at the reflected direction, the capture as if infinitely far)
and 'parallax' (looked up where the reflected ray meets a proxy box).
"""
from __future__ import annotations

import numpy as np

from . import brdf
from .clusters import texel_directions, texel_solid_angles
from .cubemap import orthonormal_basis
from .reflections import SKY_TEST, CubeCapture, fetch_bilinear

CAPTURE_LEVELS = 6
MIN_LEVEL_SIZE = 8
GGX_FILTER_SAMPLES = 32


def level_sizes(size: int) -> list[int]:
    """Face sizes of the GGX levels 0..CAPTURE_LEVELS."""
    floor = min(size, MIN_LEVEL_SIZE)
    return [max(size >> j, floor) for j in range(CAPTURE_LEVELS + 1)]


def box_sizes(size: int) -> list[int]:
    """Face sizes of the box pyramid: S, S/2, … 1."""
    out = [size]
    while out[-1] > 1:
        out.append(out[-1] // 2)
    return out


def level_roughness(j, mirror_roughness: float):
    return mirror_roughness + (1.0 - mirror_roughness) * np.asarray(j, np.float64) / CAPTURE_LEVELS


def surface_texels(capture: CubeCapture) -> np.ndarray:
    """(S, 6S, 4): the capture's surface radiance (0 for the sky) and surface flag."""
    atlas = np.asarray(capture.atlas, np.float64)
    surface = atlas[..., 3] < SKY_TEST
    out = np.zeros(atlas.shape)
    out[..., :3] = np.where(surface[..., None], atlas[..., :3], 0.0)
    out[..., 3] = surface
    return out


def box_pyramid(capture: CubeCapture) -> list[np.ndarray]:
    """The box levels (s, 6s, 4) of the capture's surface texels (module docstring)."""
    size = capture.size
    base = surface_texels(capture)
    omega = np.tile(texel_solid_angles(size), (1, 6))
    out = []
    for s in box_sizes(size):
        b = size // s
        w = omega.reshape(s, b, 6 * s, b).sum(axis=(1, 3))
        v = (base * omega[..., None]).reshape(s, b, 6 * s, b, 4).sum(axis=(1, 3))
        out.append(v / w[..., None])
    return out


def box_lookup(pyramid: list[np.ndarray], d: np.ndarray, lod: np.ndarray) -> np.ndarray:
    """The pyramid at directions d and levels of detail lod (clamped), linear between levels."""
    top = len(pyramid) - 1
    lod = np.clip(np.asarray(lod, np.float64), 0.0, top)
    lo = np.floor(lod).astype(np.int64)
    hi = np.minimum(lo + 1, top)
    f = (lod - lo)[..., None]
    out = np.zeros(np.shape(d)[:-1] + (4,))
    for k in np.unique(np.concatenate([lo.ravel(), hi.ravel()])):
        value = fetch_bilinear(pyramid[k], d)
        out += np.where((lo == k)[..., None], value * (1 - f), 0.0)
        out += np.where((hi == k)[..., None], value * f, 0.0)
    return out


def ggx_filtered(pyramid: list[np.ndarray], d: np.ndarray, alpha: float, size: int) -> np.ndarray:
    """RGBA (..., 4): the pyramid seen by a GGX lobe of `alpha` about d (n = v = d)."""
    d = np.asarray(d, np.float64)
    t, b = orthonormal_basis(d)
    a2 = alpha * alpha
    omega_texel = 4.0 * np.pi / (6.0 * size * size)
    top = len(pyramid) - 1
    total = np.zeros(d.shape[:-1] + (4,))
    weight = np.zeros(d.shape[:-1])
    for xi1, xi2 in brdf.hammersley(GGX_FILTER_SAMPLES):
        cos_h = np.sqrt((1.0 - xi1) / (1.0 + (a2 - 1.0) * xi1))
        sin_h = np.sqrt(max(1.0 - cos_h * cos_h, 0.0))
        phi = 2.0 * np.pi * xi2
        h = (t * (sin_h * np.cos(phi)) + b * (sin_h * np.sin(phi)) + d * cos_h)
        l = 2.0 * cos_h * h - d                  # d·h = cos_h
        nl = np.sum(d * l, axis=-1)
        pdf = brdf.ggx_d(cos_h, alpha) / 4.0      # D (n·h) / (4 v·h) with n = v
        lod = np.clip(0.5 * np.log2(1.0 / (GGX_FILTER_SAMPLES * pdf * omega_texel)) + 1.0, 0.0, top)
        value = box_lookup(pyramid, l, np.full(d.shape[:-1], lod))
        w = np.where(nl > 0.0, nl, 0.0)
        total += value * w[..., None]
        weight += w
    return total / np.maximum(weight, 1e-30)[..., None]


def capture_levels(capture: CubeCapture, mirror_roughness: float) -> list[np.ndarray]:
    """The GGX levels 0..CAPTURE_LEVELS, (s_j, 6 s_j, 4) each (module docstring)."""
    size = capture.size
    pyramid = box_pyramid(capture)
    out = [pyramid[0]]
    for j, s in enumerate(level_sizes(size)[1:], start=1):
        d = texel_directions(s)
        alpha = max(float(level_roughness(j, mirror_roughness)) ** 2, brdf.MIN_ALPHA)
        out.append(ggx_filtered(pyramid, d, alpha, size))
    return out


def proxy_of(origin, size: int, distance: np.ndarray, surface: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned box of every surface point a capture shows (its distances (S, 6S) and
    which texels show a surface): the box a user would fit a parallax-corrected probe to (the
    room around the object). Without surfaces, a point."""
    o = np.asarray(origin, np.float64)
    if not surface.any():
        return o.copy(), o.copy()
    points = o + texel_directions(size)[surface] * np.asarray(distance, np.float64)[surface][:, None]
    return points.min(axis=0), points.max(axis=0)


def parallax_direction(x: np.ndarray, r: np.ndarray, origin: np.ndarray, lo: np.ndarray,
                       hi: np.ndarray) -> np.ndarray:
    """Direction from o to where the ray x + t·r leaves the proxy box [lo, hi] (x inside; a
    point outside uses r itself), the parallax correction of box-projected probes."""
    x, r = np.asarray(x, np.float64), np.asarray(r, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = (hi - x) / r
        t_lo = (lo - x) / r
    t_exit = np.where(r > 0, t_hi, np.where(r < 0, t_lo, np.inf)).min(axis=-1)
    inside = np.all((x >= lo) & (x <= hi), axis=-1)
    hit = x + r * np.maximum(t_exit, 0.0)[..., None]
    d = hit - origin
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    ok = inside[..., None] & (norm > 1e-12) & np.isfinite(d)
    return np.where(ok, d / np.where(norm > 0, norm, 1.0), r)


def needs_levels(quality) -> bool:
    """Whether captures are filtered for rough lobes: for the mirror pass's hand-over to the
    clusters, or for the comparison methods that read the filtered map."""
    return (quality.glossy_blend_roughness > quality.mirror_roughness or
            quality.glossy_method in ("prefiltered", "parallax"))
