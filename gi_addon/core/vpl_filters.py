"""Sharing the VPL light between points (twin of vpl_filter.glsl, vpl_combine.glsl,
vpl_deinterleave.glsl, vpl_resolve.glsl): the rest's visibility shared over alike neighbours,
interleaved VPL subsets (each point of a k × k block sees one subset of the VPLs; the block's
average gives every point all of them), and upsampling from the points to every sample."""
from __future__ import annotations

import numpy as np

from .vpl import VPLs

# Sharing light between points (vpl_filter.glsl points_alike).
NORMAL_POWER = 8.0
PLANE_SCALE = 0.02


def points_alike(x, n, q, nq) -> np.ndarray:
    """(n·n_q)^NORMAL_POWER (0 facing away) × exp(−(q's distance from x's tangent plane /
    (PLANE_SCALE × x's view depth))²); x (..., 4) holds the view depth in w."""
    x = np.asarray(x, np.float64)
    plane = np.sum(n * (q - x[..., :3]), axis=-1) / (PLANE_SCALE * np.maximum(np.abs(x[..., 3]), 1e-30))
    return np.maximum(np.sum(n * nq, axis=-1), 0.0) ** NORMAL_POWER * np.exp(-plane * plane)


def neighbours(position, normal, radius: int):
    """For each offset (i, j) within `radius`: i, j, the slices of the points `here` whose
    neighbour at that offset lies in the grid, the slices of those neighbours `there`, and how
    alike each pair is (points_alike, 0 where the neighbour is not covered): vpl_filter.glsl
    neighbour_alike over a whole grid of points (position, normal (h, w, 4))."""
    x = np.asarray(position, np.float64)
    nrm = np.asarray(normal, np.float64)
    h, w = nrm.shape[:2]
    for j in range(-radius, radius + 1):
        for i in range(-radius, radius + 1):
            here = (slice(max(0, -j), min(h, h - j)), slice(max(0, -i), min(w, w - i)))
            there = (slice(max(0, j), min(h, h + j)), slice(max(0, i), min(w, w + i)))
            covered = nrm[there][..., 3] > 0.5
            yield i, j, here, there, covered * points_alike(x[here], nrm[here][..., :3], x[there][..., :3],
                                                            nrm[there][..., :3])


def combine(sums, position, normal, mode: str = "estimated", radius: int = 2):
    """Each point's (diffuse light, glossy radiance) (h, w, 3) from the gather's six sums
    (h, w, 4) over points (position (h, w, 4) with view depth, normal (h, w, 4) with coverage in
    w), as vpl_combine.glsl: the significant pairs' light plus the rest × the sampled rest's
    visibility per channel over the points within `radius`, weighted by points_alike (in a
    channel they sampled nothing of, the significant pairs' visibility, else 1). The sums:
    (significant diffuse × V, Σ significant potential × V), (significant glossy × V, Σ
    significant potential), (the rest's diffuse, 0), (the rest's glossy, 0), (Σ sampled
    radiance × V / π, 0), (Σ sampled radiance / π, 0). The rest's light is held at 0 and above
    (the GPU finds it as the totals less the significant pairs', rounding to a little below 0
    where every pair is significant)."""
    td, tg, rd, rg, seen_sum, weight_sum = (np.asarray(s, np.float64) for s in sums)
    if mode == "unshadowed":
        return td[..., :3], tg[..., :3]
    diffuse, glossy = td[..., :3].copy(), tg[..., :3].copy()
    if mode == "dropped":
        return diffuse, glossy
    h, w = td.shape[:2]
    seen, weight = np.zeros((h, w, 3)), np.zeros((h, w, 3))
    for _, _, here, there, a in neighbours(position, normal, radius):
        seen[here] += a[..., None] * seen_sum[there][..., :3]
        weight[here] += a[..., None] * weight_sum[there][..., :3]
    with np.errstate(invalid="ignore", divide="ignore"):
        fallback = np.where(tg[..., 3] > 0, td[..., 3] / tg[..., 3], 1.0)[..., None]
        ratio = np.where(weight > 0, seen / weight, fallback)
    return diffuse + np.maximum(rd[..., :3], 0.0) * ratio, glossy + np.maximum(rg[..., :3], 0.0) * ratio


def upsample(light, point_position, point_normal, position, normal, stride: int, origin=(0, 0), blocks=(0, 0)):
    """Each sample's light (a tuple of (h, w, 3)) from the points' (a tuple of (ph, pw, 3)), as
    vpl_resolve.glsl: at stride 1 the sample is its own point; above, it takes the 2 × 2 points
    around it on the image's grid (sample s of the image at (s + ½)/stride − ½), weighted
    bilinearly × points_alike, normalized; where that weight is under 1e-6, the most alike
    point's; 0 where no point is covered or the sample is not. position, normal: the samples'
    (h, w, 4) (view depth, coverage in w); origin: the view's first sample in the image, blocks
    its first point in the grid."""
    normal = np.asarray(normal, np.float64)
    covered = normal[..., 3] > 0.5
    light = [np.asarray(l, np.float64) for l in light]
    if stride <= 1:
        return tuple(np.where(covered[..., None], l, 0.0) for l in light)
    x = np.asarray(position, np.float64)
    pp, pn = np.asarray(point_position, np.float64), np.asarray(point_normal, np.float64)
    h, w = covered.shape
    ph, pw = pn.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    fx = (xx + origin[0] + 0.5) / stride - 0.5 - blocks[0]
    fy = (yy + origin[1] + 0.5) / stride - 0.5 - blocks[1]
    bx, by = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = fx - bx, fy - by
    sums = [np.zeros((h, w, 3)) for _ in light]
    weight = np.zeros((h, w))
    best = np.full((h, w), -1.0)
    best_x, best_y = np.clip(bx, 0, pw - 1), np.clip(by, 0, ph - 1)
    for j in (0, 1):
        for i in (0, 1):
            qx, qy = np.clip(bx + i, 0, pw - 1), np.clip(by + j, 0, ph - 1)
            seen = pn[qy, qx, 3] > 0.5
            alike = points_alike(x, normal[..., :3], pp[qy, qx, :3], pn[qy, qx, :3])
            wt = np.where(seen, (tx if i else 1.0 - tx) * (ty if j else 1.0 - ty) * alike, 0.0)
            for acc, l in zip(sums, light):
                acc += wt[..., None] * l[qy, qx]
            weight += wt
            better = seen & (alike > best)
            best = np.where(better, alike, best)
            best_x, best_y = np.where(better, qx, best_x), np.where(better, qy, best_y)
    out = []
    for acc, l in zip(sums, light):
        value = np.where((weight > 1e-6)[..., None], acc / np.maximum(weight, 1e-300)[..., None],
                         np.where((best >= 0.0)[..., None], l[best_y, best_x], 0.0))
        out.append(np.where(covered[..., None], value, 0.0))
    return tuple(out)


# Interleaved sampling (Keller and Heidrich 2001; Segovia et al. 2006): neighbouring points
# see different VPLs, and a filter over the neighbourhood gives each point all of them.

def interleave_factor(k: int, paths: int) -> int:
    """The k actually used: at most √paths, so that each of the k² subsets has a path."""
    return max(1, min(int(k), int(np.sqrt(max(paths, 1)))))


def interleaved(vpls: VPLs, k: int) -> tuple[VPLs, int, int]:
    """The VPL table for k × k interleaving, the rows each point sees (`size`) and the k used
    (interleave_factor).

    The light paths are dealt into k² subsets, path i to subset i mod k². Subset s holds
    P_s = |{i < P : i ≡ s}| of the P paths; its light is scaled by P / P_s, so that each subset
    alone is an estimate of all the light. The table is k² blocks of `size` rows: subset s at
    rows [s·size, s·size + its VPLs), the remainder of each block rows of no light (they have no
    potential, so they are neither traced nor counted). The point at (x, y) of the image's grid
    of points sees one subset (`point_subset`); `deinterleave` then averages each point's
    neighbourhood, which holds every subset equally weighted. k = 1 gives `vpls` unchanged."""
    k = interleave_factor(k, vpls.paths)
    if k == 1 or vpls.count == 0:
        return vpls, vpls.count, 1
    parts = k * k
    subset = vpls.path % parts
    counts = np.bincount(subset, minlength=parts)
    size = int(counts.max())
    order = np.argsort(subset, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(vpls.count) - np.repeat(starts, counts)
    row = np.empty(vpls.count, np.int64)
    row[order] = subset[order] * size + rank
    paths_in = np.array([len(range(s, vpls.paths, parts)) for s in range(parts)], np.float64)
    scale = (vpls.paths / paths_in)[subset]

    rows = parts * size

    def table(values, fill):
        out = np.empty((rows,) + values.shape[1:], values.dtype)
        out[:] = fill
        out[row] = values
        return out

    glossy = vpls.glossy.copy()
    glossy[:, :3] *= scale[:, None]
    out = VPLs(table(vpls.position, vpls.position[0]), table(vpls.normal, vpls.normal[0]),
               table(vpls.intensity * scale[:, None], 0.0), table(vpls.bounce, 0), vpls.paths,
               vpls.emitted, dict(vpls.sources), table(glossy, 0.0), table(vpls.towards, vpls.normal[0]),
               table(vpls.path, -1))
    return out, size, k


def point_subset(x, y, k: int) -> np.ndarray:
    """The subset the point at (x, y) of the image's grid of points sees (vpl_common.glsl
    vpl_first_row): (x mod k) + k (y mod k)."""
    return np.asarray(x) % k + k * (np.asarray(y) % k)


def deinterleave(light, position, normal, k: int):
    """Each point's light (a tuple of (h, w, 3)) averaged over the points within k − 1 of it, as
    vpl_deinterleave.glsl: tent weights (k − |i|)(k − |j|), under which every one of the k²
    subsets weighs k², × points_alike (its own point weighs k²: never empty). Points not
    covered (normal's w) stay as they are."""
    nrm = np.asarray(normal, np.float64)
    light = [np.asarray(l, np.float64) for l in light]
    sums = [np.zeros_like(l) for l in light]
    weight = np.zeros(nrm.shape[:2])
    for i, j, here, there, a in neighbours(position, normal, k - 1):
        a = (k - abs(i)) * (k - abs(j)) * a
        weight[here] += a
        for total, l in zip(sums, light):
            total[here] += a[..., None] * l[there]
    covered = (nrm[..., 3] > 0.5) & (weight > 0)
    return tuple(np.where(covered[..., None], s / np.where(covered, weight, 1.0)[..., None], l)
                 for s, l in zip(sums, light))
