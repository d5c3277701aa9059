"""The film: from supersampled passes to pixels, filtered the way Cycles filters.

Cycles weights each sample with a Blackman–Harris filter of the render's filter width
(default 1.5 px), and its Blackman–Harris support is twice that width (`scene/film.cpp`); the
filter is applied separably in x and y. We shade `ss × ss` samples per pixel on a regular grid
and reconstruct each pixel as the normalised, separable weighted sum of the samples within the
filter's support, so edges are antialiased like Cycles' and the two compare pixel by pixel.
"""
from __future__ import annotations

import numpy as np


def blackman_harris(x: np.ndarray, width: float) -> np.ndarray:
    """Cycles' Blackman–Harris filter at offsets x (pixels), support [−width, width]; a width of
    0 (Blender allows it) weighs nothing (filter_taps then takes the nearest sample)."""
    if not width > 0.0:
        return np.zeros(np.shape(x))
    support = 2.0 * width
    t = 2.0 * np.pi * (x / support + 0.5)
    w = 0.35875 - 0.48829 * np.cos(t) + 0.14128 * np.cos(2 * t) - 0.01168 * np.cos(3 * t)
    return np.where(np.abs(x) < width, w, 0.0)


def filter_taps(ss: int, width: float, jitter: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Offsets t (in samples, from the pixel's first sample) and weights of the 1-D filter.

    Sample y·ss + t lies (t + 0.5 + jitter − ss/2) / ss pixels from the centre of pixel y: the
    whole grid moved by `jitter` samples (a view of depth of field or motion blur seen at ss 1,
    each at another place in its pixel).
    """
    reach = int(np.ceil(width * ss)) + ss + 1
    t = np.arange(-reach, reach + ss)
    dist = (t + 0.5 + jitter - 0.5 * ss) / ss
    w = blackman_harris(dist, width)
    if not np.any(w > 0):  # narrower than a sample: the nearest one(s)
        w = (np.abs(dist) <= np.abs(dist).min() + 1e-9).astype(np.float64)
    keep = w > 0
    return t[keep], w[keep]


def _filter_axis(a: np.ndarray, axis: int, ss: int, width: float, jitter: float = 0.0) -> np.ndarray:
    """Filter along one axis and keep one value per pixel; borders renormalised."""
    a = np.moveaxis(a, axis, 0)
    n = a.shape[0] // ss
    t, w = filter_taps(ss, width, jitter)
    out = np.zeros((n,) + a.shape[1:])
    norm = np.zeros(n)
    base = np.arange(n) * ss
    for ti, wi in zip(t, w):
        idx = base + ti
        ok = (idx >= 0) & (idx < a.shape[0])
        out[ok] += wi * a[idx[ok]]
        norm[ok] += wi
    out /= norm.reshape((n,) + (1,) * (a.ndim - 1))
    return np.moveaxis(out, 0, axis)


def resolve(samples: np.ndarray, ss: int, width: float = 1.5, jitter=(0.0, 0.0)) -> np.ndarray:
    """Filter supersampled (H·ss, W·ss, C) samples to (H, W, C) pixels (separable); jitter:
    (x, y) by which every sample is moved, in samples."""
    out = _filter_axis(samples.astype(np.float64), 0, ss, width, jitter[1])
    out = _filter_axis(out, 1, ss, width, jitter[0])
    return out.astype(np.float32)


def nearest_sample(samples: np.ndarray, ss: int) -> np.ndarray:
    """The sample nearest each pixel centre (for Depth, which Cycles does not blend)."""
    k = ss // 2
    return samples[k::ss, k::ss].astype(np.float32)
