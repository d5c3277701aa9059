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
    """Cycles' Blackman–Harris filter at offsets x (pixels), support [−width, width]."""
    support = 2.0 * width
    t = 2.0 * np.pi * (x / support + 0.5)
    w = 0.35875 - 0.48829 * np.cos(t) + 0.14128 * np.cos(2 * t) - 0.01168 * np.cos(3 * t)
    return np.where(np.abs(x) < width, w, 0.0)


def filter_matrix(pixels: int, ss: int, width: float) -> np.ndarray:
    """(pixels, pixels·ss) matrix whose rows are the normalised 1-D filter weights."""
    sample_x = (np.arange(pixels * ss) + 0.5) / ss          # in output-pixel units
    centre = np.arange(pixels) + 0.5
    w = blackman_harris(sample_x[None, :] - centre[:, None], width)
    if width <= 0.5 / ss:  # narrower than a sample: take the nearest one
        w = (np.abs(sample_x[None, :] - centre[:, None]) <= 0.5 / ss + 1e-9).astype(np.float64)
    return w / np.maximum(w.sum(axis=1, keepdims=True), 1e-30)


def resolve(samples: np.ndarray, ss: int, width: float = 1.5) -> np.ndarray:
    """Filter supersampled (H·ss, W·ss, C) samples to (H, W, C) pixels."""
    if ss == 1 and width <= 0.5:
        return samples.astype(np.float32)
    hs, ws = samples.shape[:2]
    fy = filter_matrix(hs // ss, ss, width)
    fx = filter_matrix(ws // ss, ss, width)
    out = np.einsum('yi,ijc->yjc', fy, samples.astype(np.float64))
    out = np.einsum('xj,yjc->yxc', fx, out)
    return out.astype(np.float32)


def nearest_sample(samples: np.ndarray, ss: int) -> np.ndarray:
    """The sample nearest each pixel centre (for Depth, which Cycles does not blend)."""
    k = ss // 2
    return samples[k::ss, k::ss].astype(np.float32)
