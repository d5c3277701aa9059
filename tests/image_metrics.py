"""The numbers gi_addon's images are judged by against Cycles (docs/design.md, "How results are compared").

relMSE on linear values, mean FLIP on clipped sRGB-encoded LDR images, Combined rebuilt from
Cycles' light passes, and silhouette/depth-edge alignment between two depth (or index) maps.
Images are numpy arrays (h, w) or (h, w, c); only the first three channels count as colour.
Numpy only: no bpy; flip-evaluator is imported when `flip_ldr` is called.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Cycles writes this depth where a pixel sees no surface (1e10); anything beyond counts as
# background.
BACKGROUND_DEPTH = 1e9


def _rgb(image) -> np.ndarray:
    image = np.asarray(image, dtype=np.float64)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.shape[2] == 1:
        return np.repeat(image, 3, axis=2)
    return image[:, :, :3]


def interior(index: np.ndarray, radius: int = 1) -> np.ndarray:
    """(h, w) bool: pixels whose (2 radius + 1)² neighbourhood shows one object (an Object
    Index image, rounded): the pixel filter mixes a silhouette pixel's light passes with its
    neighbours', so per-object comparisons leave those out."""
    index = np.rint(np.asarray(index))
    from numpy.lib.stride_tricks import sliding_window_view
    pad = np.pad(index, radius, mode="edge")
    windows = sliding_window_view(pad, (2 * radius + 1, 2 * radius + 1))
    return np.all(windows == index[..., None, None], axis=(-2, -1))


def _pair(x, ref, mask):
    """RGB views of two images of one shape, and their (h, w) bool mask or None;
    a mask of the wrong shape raises."""
    x, ref = _rgb(x), _rgb(ref)
    if x.shape != ref.shape:
        raise ValueError(f"shapes differ: {x.shape} vs {ref.shape}")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != x.shape[:2]:
            raise ValueError(f"mask is {mask.shape}, image {x.shape[:2]}")
    return x, ref, mask


def rel_mse(x, ref, mask=None) -> float:
    """Relative MSE: mean over pixels and RGB channels of (x − r)² / (r² + 0.01).

    Linear scene values. `mask` (h, w) bool selects the pixels that count; an empty mask
    gives nan.
    """
    x, ref, mask = _pair(x, ref, mask)
    err = (x - ref) ** 2 / (ref ** 2 + 0.01)
    if mask is not None:
        if not mask.any():
            return float("nan")
        err = err[mask]
    return float(err.mean())


def srgb_encode(linear) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function of linear values (negative values clamp to 0)."""
    linear = np.maximum(np.asarray(linear, dtype=np.float64), 0.0)
    return np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * np.power(linear, 1.0 / 2.4) - 0.055)


def flip_ldr(x, ref, mask=None) -> float:
    """Mean LDR-FLIP error of image `x` against `ref`, both linear, clipped to [0, 1], sRGB-encoded.

    flip_evaluator.evaluate(reference, test, "LDR") takes (h, w, 3) float32 arrays in [0, 1]
    which it assumes sRGB-encoded (inputsRGB=True), at 67 pixels per degree by default, and
    returns (error map, mean error, parameters). With `mask` (h, w) bool the error map of the
    whole images is averaged over the masked pixels only (FLIP's filters still see their
    neighbours); an empty mask gives nan.
    """
    import flip_evaluator as flip

    x, ref, mask = _pair(x, ref, mask)
    if mask is not None and not mask.any():
        return float("nan")
    test_srgb = np.ascontiguousarray(srgb_encode(np.clip(x, 0.0, 1.0)), dtype=np.float32)
    ref_srgb = np.ascontiguousarray(srgb_encode(np.clip(ref, 0.0, 1.0)), dtype=np.float32)
    error_map, mean_error, _ = flip.evaluate(ref_srgb, test_srgb, "LDR", inputsRGB=True,
                                             applyMagma=False, computeMeanError=True)
    if mask is None:
        return float(mean_error)
    error_map = np.asarray(error_map, dtype=np.float64)
    if error_map.ndim == 3:
        error_map = error_map[..., 0]
    return float(error_map[mask].mean())


def _pass(passes, name, shape):
    image = passes.get(name)
    if image is None:
        return np.zeros(shape)
    return _rgb(image)


def combined_from_passes(passes: dict) -> np.ndarray:
    """Cycles' Combined from its light passes (EXR names as tests/exr_io.py reads them).

    (DiffDir + DiffInd) × DiffCol + (GlossDir + GlossInd) × GlossCol + Emission + Environment;
    a missing pass counts as 0 ("Emit" is accepted for "Emission"). Returns (h, w, 3) float64.
    """
    names = ("Diffuse Direct", "Diffuse Indirect", "Diffuse Color", "Glossy Direct",
             "Glossy Indirect", "Glossy Color", "Emission", "Emit", "Environment")
    present = [passes[n] for n in names if passes.get(n) is not None]
    if not present:
        raise ValueError("no light passes to combine")
    shape = _rgb(present[0]).shape

    def get(name):
        return _pass(passes, name, shape)

    emission = get("Emission") if passes.get("Emission") is not None else get("Emit")
    return ((get("Diffuse Direct") + get("Diffuse Indirect")) * get("Diffuse Color")
            + (get("Glossy Direct") + get("Glossy Indirect")) * get("Glossy Color")
            + emission + get("Environment"))


@dataclass
class EdgeMismatch:
    """Where two depth maps disagree, and how far each disagreement is from a matching pixel."""
    mismatch: np.ndarray       # (h, w) bool: the test disagrees with the reference here
    distance_px: np.ndarray    # (h, w) float: 0 where they agree; else the chessboard distance
                               # to the nearest reference pixel that agrees with the test value
                               # (inf if none within max_radius)
    count: int                 # number of mismatching pixels
    max_distance_px: float     # 0 when nothing mismatches

    def within(self, pixels: float) -> bool:
        """True when every mismatch lies at most `pixels` from where the reference agrees."""
        return self.max_distance_px <= pixels


def _flat(depth) -> np.ndarray:
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim == 3:
        depth = depth[:, :, 0]
    return depth


def _agree(test, ref, rel_tol, background):
    test_bg = ~(test < background)     # nan and inf count as background
    ref_bg = ~(ref < background)
    both_fg = ~test_bg & ~ref_bg
    close = np.abs(test - ref) <= rel_tol * np.abs(ref)
    return (test_bg & ref_bg) | (both_fg & close)


def edge_mismatch(depth_test, depth_ref, rel_tol: float = 0.02,
                  background: float = BACKGROUND_DEPTH, max_radius: int = 8) -> EdgeMismatch:
    """Compare silhouettes and depth edges of `depth_test` against `depth_ref`, in pixels.

    A pixel mismatches when one map sees background (value ≥ `background`, inf or nan) and the
    other a surface, or when both see surfaces whose depths differ by more than `rel_tol`
    relative to the reference. For each mismatching pixel p the result holds the chessboard
    distance to the nearest reference pixel q that agrees with the test's value at p, i.e. how
    far the reference's edge must move to explain p. A silhouette shifted by s pixels gives
    distances of at most s; "aligned within one pixel" is `edge_mismatch(...).within(1)`.
    With `rel_tol=0` it compares label maps such as the Object Index pass exactly.
    """
    test, ref = _flat(depth_test), _flat(depth_ref)
    if test.shape != ref.shape:
        raise ValueError(f"shapes differ: {test.shape} vs {ref.shape}")
    h, w = ref.shape
    mismatch = ~_agree(test, ref, rel_tol, background)
    distance = np.where(mismatch, np.inf, 0.0)

    # Pad the reference with values that never agree (nan fails both tests) so shifted views
    # of it stay inside the array.
    r = int(max_radius)
    padded = np.full((h + 2 * r, w + 2 * r), np.nan)
    padded[r:r + h, r:r + w] = ref
    padded_bg = np.zeros_like(padded, dtype=bool)
    padded_bg[r:r + h, r:r + w] = ~(ref < background)
    ys, xs = np.nonzero(mismatch)
    if ys.size:
        values = test[ys, xs]
        values_bg = ~(values < background)
        found = np.full(ys.shape, np.inf)
        for radius in range(1, r + 1):
            todo = ~np.isfinite(found)
            if not todo.any():
                break
            for dy in range(-radius, radius + 1):
                for dx in range(-radius, radius + 1):
                    if max(abs(dy), abs(dx)) != radius:
                        continue
                    qy, qx = ys[todo] + r + dy, xs[todo] + r + dx
                    q = padded[qy, qx]
                    q_bg = padded_bg[qy, qx]
                    v, v_bg = values[todo], values_bg[todo]
                    ok = (v_bg & q_bg) | (~v_bg & ~q_bg & ~np.isnan(q)
                                          & (np.abs(v - q) <= rel_tol * np.abs(q)))
                    idx = np.flatnonzero(todo)[ok]
                    found[idx] = np.minimum(found[idx], radius)
        distance[ys, xs] = found
    count = int(mismatch.sum())
    return EdgeMismatch(mismatch=mismatch, distance_px=distance, count=count,
                        max_distance_px=float(distance.max()) if count else 0.0)
