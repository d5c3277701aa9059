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
    return srgb_bytes_to_linear(encoded), colorspace != SRGB_COLORSPACE


BYTE_LEVELS = np.arange(256, dtype=np.float32) / np.float32(255.0)
SRGB_BYTE_TABLE = srgb_to_linear(BYTE_LEVELS)     # the 256 values a byte image's channel decodes to


def srgb_bytes_to_linear(encoded: np.ndarray) -> np.ndarray:
    """srgb_to_linear of byte values (k/255) by a 256-entry table, bit for bit the curve's (an 8k
    image's 200 M channels in half the curve's time); values that are not k/255 (checked on a
    lattice of them) take the curve."""
    encoded = np.asarray(encoded, np.float32)
    if encoded.size == 0:
        return encoded.copy()
    probe = encoded[tuple(slice(None, None, 61) for _ in range(encoded.ndim))] * np.float32(255.0)
    if np.abs(probe - np.rint(probe)).max() > 1e-3 or probe.min() < 0.0 or probe.max() > 255.0:
        return srgb_to_linear(encoded)
    out = np.empty(encoded.shape, np.float32)
    if encoded.ndim == 0:
        return SRGB_BYTE_TABLE[int(encoded * 255.0 + 0.5)]
    rows = max(1, (1 << 20) // max(encoded[0].size, 1))     # a few MB at a time: no large temporaries
    for i in range(0, len(encoded), rows):
        levels = (encoded[i:i + rows] * np.float32(255.0) + np.float32(0.5)).astype(np.uint8)
        out[i:i + rows] = SRGB_BYTE_TABLE[levels]
    return out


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
