"""Material images as the shaders read them: the numpy twin of shaders/images.glsl.

A material's Image Texture is looked up as Cycles' Image Texture node does with its defaults
(Linear interpolation, Repeat extension; intern/cycles/kernel/device/cpu/image.h): the uv
coordinates wrap into [0, 1), the texel centres sit at ((i + ½)/w, (j + ½)/h), and the four
texels around a point are weighted bilinearly, wrapping around the image's edges on both axes,
so a tiled image has no seam. On the GPU every image lies in one atlas (gpu/resources.py
pack_atlas) and images.glsl filters by hand inside each image's rectangle; where an image is
stored does not change what it returns, so the twin reads the images themselves.
"""
from __future__ import annotations

import numpy as np


def image_rgb(images, index, uv) -> np.ndarray:
    """RGB (N, 3) of images[index] at uv (N, 2): image_rgba's first three channels."""
    return image_rgba(images, index, uv)[:, :3]


def image_rgba(images, index, uv) -> np.ndarray:
    """RGBA (N, 4) of images[index] (scene.Image, pixels (h, w, 4), row 0 at the bottom) at uv (N, 2).

    With p = fract(uv)·(w, h) − ½, i0 = ⌊p⌋ and f = p − i0: texels t0 = i0 mod (w, h) and
    t1 = (t0 + 1) mod (w, h) mixed as mix(mix(c00, c10, f_x), mix(c01, c11, f_x), f_y).
    index (N,) int; a negative index (no image) gives 1.
    """
    index = np.asarray(index, np.int64).reshape(-1)
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    out = np.ones((index.size, 4))
    for i in np.unique(index[index >= 0]):
        sel = index == i
        pixels = images[int(i)].pixels
        h, w = pixels.shape[:2]
        p = (uv[sel] % 1.0) * (w, h) - 0.5
        i0 = np.floor(p)
        f = p - i0
        x0, y0 = i0[:, 0].astype(np.int64) % w, i0[:, 1].astype(np.int64) % h
        x1, y1 = (x0 + 1) % w, (y0 + 1) % h
        texel = lambda row, col: pixels[row, col, :4].astype(np.float64)
        fx, fy = f[:, :1], f[:, 1:]
        bottom = texel(y0, x0) * (1.0 - fx) + texel(y0, x1) * fx
        top = texel(y1, x0) * (1.0 - fx) + texel(y1, x1) * fx
        out[sel] = bottom * (1.0 - fy) + top * fy
    return out
