"""Colour values as the exporter reads them from Blender, without bpy: RGB triples from socket
values, Rec.709 luminance (Blender's implicit colour → float conversion), the sRGB decoding of
byte images and the colour spaces that need none, and Cycles' rule for image pixels that are not
finite. `gi_addon.export.materials` applies these to what it reads from bpy.
"""
from __future__ import annotations

import numpy as np

# Rec.709 luminance: Blender's implicit colour → float socket conversion (Cycles' rgb_to_gray
# with the default scene-linear space).
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
SRGB_COLORSPACE = 'sRGB'
# Colour spaces whose byte pixels Blender hands out unconverted and that are already linear.
LINEAR_COLORSPACES = {'Linear Rec.709', 'Linear CIE-XYZ E', 'Linear CIE-XYZ D65', 'Non-Color',
                      'Linear FilmLight E-Gamut', 'Linear Rec.2020', 'Linear DCI-P3 D65',
                      'ACEScg', 'ACES2065-1', 'Raw', 'Linear'}


def as_rgb(value) -> np.ndarray:
    """A socket value (float, RGBA, vector) as an RGB triple, float64 (a float is grey)."""
    values = np.asarray(value, np.float64).ravel()
    if values.size == 1:
        return np.full(3, float(values[0]))
    return values[:3].copy()


def luminance(rgb) -> float:
    """Rec.709 luminance of a scene-linear RGB triple."""
    return float(np.dot(LUMINANCE_WEIGHTS, rgb))


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding (the piecewise curve OCIO's 'sRGB' space uses)."""
    encoded = np.asarray(encoded, np.float32)
    return np.where(encoded <= 0.04045, encoded / 12.92,
                    ((np.maximum(encoded, 0.04045) + 0.055) / 1.055) ** 2.4).astype(np.float32)


def decode_byte_rgb(encoded: np.ndarray, colorspace: str) -> tuple[np.ndarray, bool]:
    """Scene-linear RGB of a byte image's pixels (0..1 of the stored values) in `colorspace`.

    Blender converts float images to scene linear when it loads them but hands byte images out as
    stored, so only byte pixels come here. sRGB is decoded, the linear spaces are kept as stored,
    and any other space is decoded as sRGB; the flag says that approximation was made.
    """
    if colorspace in LINEAR_COLORSPACES:
        return np.asarray(encoded, np.float32), False
    return srgb_to_linear(encoded), colorspace != SRGB_COLORSPACE


def zero_nonfinite_pixels(pixels: np.ndarray) -> tuple[np.ndarray, int]:
    """(h, w, 4) pixels with every pixel that has a NaN or infinite channel set to 0 in all four
    channels, and how many were; Cycles' image loader does the same ("to avoid possible
    artifacts caused by fully changed hue"), so such a texel renders black there too."""
    bad = ~np.all(np.isfinite(pixels), axis=-1)
    count = int(np.count_nonzero(bad))
    if count:
        pixels = pixels.copy()
        pixels[bad] = 0.0
    return pixels, count
