"""The VPL triage (method IV; twin of vpl_common.glsl vpl_inclusion, pair_uniform and
vpl_mask.glsl, vpl_combine.glsl): which pairs (point, VPL) get a shadow ray, and the light of
those that do not.

The radiance of a pair is its unoccluded contribution to the pixel, diffuse light × diffuse
colour + glossy radiance (RGB); its potential is that radiance's luminance. Triage: a pair
whose potential exceeds Quality.vpl_threshold × the point's total T is significant and gets a
shadow ray. Of the rest, each pair gets one with the probability π = min(1, r·N·potential / T)
(`inclusion`; r = Quality.vpl_rest_rate, N the VPLs the point sees: a pair of the mean potential
T/N is traced at rate r, the others in proportion to their potential), decided by a hash of
the point and the VPL. The whole rest, sampled pairs included, is then added with the
visibility those samples had, channel by channel, each sample weighing 1/π (`rest_visibility`,
the Hájek ratio Σ radiance·V/π / Σ radiance/π over the samples in each of R, G, B; where a
channel has none, Σ potential·V / Σ potential over the significant pairs; else 1) when
Quality.vpl_rest = 'estimated', or left out ('dropped', which samples none). Threshold 0 makes
every pair of positive potential significant: brute force, exactly.

Why channel by channel: the rest's VPLs have different colours (a red wall's, a white
ceiling's), and which of them a point sees depends on what stands between. One ratio for all
three channels, weighted by luminance, gives the rest the colour of what the point would see
unoccluded: five times the error of the per-channel estimate on the diffuse room, even with
that ratio known exactly (bench/results/design_notes.md).

Why in proportion to the potential: the pairs that carry most of the rest's light are the ones
its estimate needs most; against every 16th VPL at about the same shadow rays it has a third of
the error above brute force's (bench/results/design_notes.md). Its samples are not a random part
of the rest (they lean to the brighter pairs), so they stand for the whole rest and are not
added apart with their own visibility: that was too bright.
"""
from __future__ import annotations

import numpy as np

from .quality import VPL_REST


def inclusion(potential: np.ndarray, rate: float) -> np.ndarray:
    """(M, N) the probability π that a pair of the rest gets a shadow ray, for potentials
    (M, N): min(1, rate · N · potential / the point's total) (vpl_common.glsl vpl_inclusion)."""
    potential = np.asarray(potential, np.float64)
    total = potential.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0.0, np.minimum(1.0, rate * potential.shape[1] * potential / total), 0.0)


def pixel_hash(index) -> np.ndarray:
    """A 32-bit integer hash of a point's index (vpl_common.glsl pixel_hash: PCG's output
    permutation)."""
    s = (np.asarray(index, np.uint64) * np.uint64(747796405) + np.uint64(2891336453)) & np.uint64(0xFFFFFFFF)
    word = (((s >> ((s >> np.uint64(28)) + np.uint64(4))) ^ s) * np.uint64(277803737)) & np.uint64(0xFFFFFFFF)
    return ((word >> np.uint64(22)) ^ word) & np.uint64(0xFFFFFFFF)


def pair_uniform(index, k) -> np.ndarray:
    """A number in [0, 1) for the pair of point `index` and VPL `k` (broadcast), 24 bits of
    hash(hash(index) + k) (vpl_common.glsl pair_uniform)."""
    first = pixel_hash(index)
    word = pixel_hash((first + np.asarray(k, np.uint64)) & np.uint64(0xFFFFFFFF))
    return (word >> np.uint64(8)).astype(np.float64) / 16777216.0


def triage(potential: np.ndarray, threshold: float, rate: float, point_index=None,
           brute_force: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(significant, sampled rest) (M, N) bool of pairs with potentials (M, N): significant where
    the potential exceeds threshold × the point's total (and is positive); of the rest with a
    positive potential, those whose pair_uniform(point, k) < inclusion (rate 0: none)."""
    potential = np.asarray(potential, np.float64)
    m, n = potential.shape
    positive = potential > 0.0
    if brute_force:
        return positive, np.zeros_like(positive)
    total = potential.sum(axis=1, keepdims=True)
    significant = positive & (potential > threshold * total)
    if rate <= 0.0:
        return significant, np.zeros_like(significant)
    index = np.arange(m) if point_index is None else np.asarray(point_index)   # y · 65536 + x
    u = pair_uniform(np.asarray(index, np.uint64)[:, None], np.arange(n, dtype=np.uint64)[None, :])
    return significant, positive & ~significant & (u < inclusion(potential, rate))


def rest_visibility(potential, radiance, significant, sampled, visible, rate: float) -> np.ndarray:
    """(M, 3) the visibility the rest is added with, per channel: Σ radiance·V/π / Σ radiance/π
    (radiance (M, N, 3), π = inclusion(potential, rate)) over the sampled rest; in a channel
    where that has none, the potential-weighted mean visibility of the significant pairs; else 1."""
    p = np.asarray(potential, np.float64)
    v = np.asarray(visible, np.float64)
    out = np.ones(p.shape[:1] + (3,))
    weight = np.where(significant, p, 0.0).sum(axis=1)
    has = weight > 0.0
    out[has] = (np.where(significant, p * v, 0.0).sum(axis=1)[has] / weight[has])[:, None]
    pi = inclusion(p, rate)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):   # the unsampled pairs' π may be 0
        r = np.where(np.asarray(sampled)[..., None], np.asarray(radiance, np.float64) / pi[..., None], 0.0)
    weight = r.sum(axis=1)
    seen = (r * v[..., None]).sum(axis=1)
    has = weight > 0.0                          # the sampled rest wins where it has any
    out[has] = seen[has] / weight[has]
    return out


def triaged_sum(pairs: np.ndarray, potential, radiance, significant, sampled, visible, rate: float,
                rest: str = "estimated") -> np.ndarray:
    """Σ over VPLs of a contribution (M, N, 3) with the triage: significant pairs × their
    visibility, the rest (sampled pairs included) × rest_visibility ('estimated') or left out
    ('dropped')."""
    significant = np.asarray(significant)
    v = np.asarray(visible, np.float64)
    out = np.where(significant[..., None], pairs * v[..., None], 0.0).sum(axis=1)
    if rest == "estimated":
        ratio = rest_visibility(potential, radiance, significant, sampled, visible, rate)
        out = out + np.where(significant[..., None], 0.0, pairs).sum(axis=1) * ratio
    elif rest != "dropped":
        raise ValueError(f"unknown VPL rest {rest!r}; choose one of {', '.join(VPL_REST)}")
    return out
