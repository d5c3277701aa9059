"""Mirror reflections from distance cube maps: the numpy twin of shaders/mirror.glsl.

A capture of a reflective object holds, per cube texel, the radiance its surroundings send
towards the reference point o and the distance from o to the surface seen (SKY_DISTANCE where the
world is seen). A reflection ray x + R·d (x relative to o, R unit) is solved against that stored
surface with ρ(p) = |p| / dist(p): ρ < 1 is in front of the stored surface (undershoot), ρ ≥ 1
behind it (overshoot). The methods (Szirmay-Kalos et al. 2005; Umenhoffer et al., GPU Gems 3
ch. 17), each returning the ray parameter d of the hit and whether the ray escapes to the sky:

- classic: the environment is infinitely far (d = ∞): look up direction R.
- parallax: one step, d = dist(R) − x·R (exact for a plane perpendicular to R).
- iteration: from the parallax guess, d ← max(d + rl·(1 − ρ(x + R·d)), 0), rl = dist(R), which
  is exact in one step for the plane o sees along R; once two guesses bracket the surface it
  switches to secant steps. `steps` evaluations of ρ.
- linear_secant: a linear search over d(t) = a·t / (1 − t·(1 − a/d_end)), t = i/N, a = |x|,
  d_end = |x| + the farthest stored distance (so the last step lies behind every stored
  surface), N between MIN and MAX by the angle between x and R, until ρ crosses 1; then
  `secant_steps` secant steps (exact for a plane in one step, since ρ is linear in d on a plane).
  A bracket that ends far from the stored surface (|ρ − 1| > HIT_TOLERANCE) straddles a depth
  edge, the ray passing behind something the map shows: the search goes on past it, and comes
  back to the first such bracket if it finds nothing else, unless that bracket began on sky.

Every quantity the searches compare is a ratio (ρ, t, a/d_end), so an image does not depend on
the scene's scale. Lookups are nearest-texel for distances and bilinear within a face for
radiance, exactly as the shader does them with texelFetch.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .cubemap import cube_face_uv, oct_decode, oct_encode
from .quality import REFLECTION_METHODS as METHODS

METHOD_IDS = {name: i for i, name in enumerate(METHODS)}
SKY_DISTANCE = 1.0e30        # stored where a texel sees the world (float32-safe, squares overflow)
SKY_TEST = 1.0e29            # a stored distance at least this is sky
MIN_START = 1.0e-4           # the linear search's scale a ≥ MIN_START · d_end (a ratio)
SKY_RHO = 1.0e-20            # ρ below this: the point's texel is sky (|p| / SKY_DISTANCE)
HIT_TOLERANCE = 0.1          # |ρ − 1| at an accepted linear-search hit (texel quantization)


@dataclass
class CubeCapture:
    """One object's distance cube map: an atlas (S, 6S, 4) of radiance RGB and distance."""
    atlas: np.ndarray                  # float32, rows bottom-first like the GPU texture
    origin: np.ndarray                 # (3,) reference point o, world
    object_index: int
    max_distance: float                # farthest finite stored distance (0 if only sky)
    ids: np.ndarray | None = None      # (S, 6S) object index + 1 seen per texel, 0 for sky
    seen: frozenset = field(default_factory=frozenset)   # object indices visible in it
    normals: np.ndarray | None = None  # (S, 6S, 3) unit normals of the surfaces seen (0 for sky)

    @property
    def size(self) -> int:
        return int(self.atlas.shape[0])


def atlas_texel(d: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of the atlas texel holding direction d (twin of cube_atlas_texel)."""
    face, uv = cube_face_uv(d)
    t = np.clip(np.floor(uv * size).astype(np.int64), 0, size - 1)
    return t[..., 1], face * size + t[..., 0]


def fetch_nearest(atlas: np.ndarray, d: np.ndarray) -> np.ndarray:
    row, col = atlas_texel(d, atlas.shape[0])
    return atlas[row, col]


def fetch_bilinear(atlas: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Every channel of an atlas (s, 6s, C) at directions d, bilinear within d's face, clamped at
    the face's edges (twin of common.glsl atlas_bilinear)."""
    size = atlas.shape[0]
    face, uv = cube_face_uv(d)
    f = uv * size - 0.5
    i0 = np.floor(f)
    w = f - i0
    i0 = i0.astype(np.int64)
    x0, y0 = np.clip(i0[..., 0], 0, size - 1), np.clip(i0[..., 1], 0, size - 1)
    x1, y1 = np.clip(i0[..., 0] + 1, 0, size - 1), np.clip(i0[..., 1] + 1, 0, size - 1)
    base = face * size
    c00, c10 = atlas[y0, base + x0], atlas[y0, base + x1]
    c01, c11 = atlas[y1, base + x0], atlas[y1, base + x1]
    wx, wy = w[..., 0:1], w[..., 1:2]
    return (c00 * (1 - wx) + c10 * wx) * (1 - wy) + (c01 * (1 - wx) + c11 * wx) * wy


def _rho(atlas, p):
    dist = fetch_nearest(atlas, p)[..., 3]
    return np.linalg.norm(p, axis=-1) / np.maximum(dist, 1e-30)


def _secant(lo_d, lo_r, hi_d, hi_r):
    d = lo_d + (hi_d - lo_d) * (1.0 - lo_r) / np.maximum(hi_r - lo_r, 1e-6)
    return np.clip(d, np.minimum(lo_d, hi_d), np.maximum(lo_d, hi_d))


def min_linear_steps(max_steps: int) -> int:
    """MIN of the linear search for a given MAX: a third of it (GPU Gems 3 used 10 and 30)."""
    return -(-max_steps // 3)


def linear_step_count(x: np.ndarray, r: np.ndarray, min_steps: int, max_steps: int) -> np.ndarray:
    """MAX steps for rays across the map, MIN for rays along x (the ray's image is short)."""
    length = np.linalg.norm(x, axis=-1)
    along = np.abs(np.sum(x * r, axis=-1)) / np.maximum(length, 1e-30)
    along = np.where(length > 0, along, 1.0)
    return np.floor(max_steps + (min_steps - max_steps) * along + 0.5).astype(np.int64)


def search(capture: CubeCapture, x: np.ndarray, r: np.ndarray, method: str, steps: int = 0,
           secant_steps: int = 0, min_steps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lookup directions (..., 3) (relative to o) of the hits of rays x + R·d, and a sky mask.

    x: ray origins relative to the reference point; r: unit directions. For 'linear_secant',
    `steps` is MAX and `min_steps` MIN (default ⌈MAX/3⌉).
    """
    atlas = capture.atlas
    x = np.asarray(x, np.float64)
    r = np.asarray(r, np.float64)
    rl = fetch_nearest(atlas, r)[..., 3]
    sky_r = rl >= SKY_TEST
    if method == 'classic':
        return r, sky_r
    if method == 'parallax':
        d = np.maximum(rl - np.sum(x * r, axis=-1), 0.0)
        p = x + r * np.where(sky_r, 0.0, d)[..., None]
        sky = sky_r | (fetch_nearest(atlas, p)[..., 3] >= SKY_TEST)
        return np.where(sky[..., None], r, p), sky
    if method == 'iteration':
        return _iteration(atlas, capture.max_distance, x, r, rl, steps)
    if method == 'linear_secant':
        lo_steps = min_steps if min_steps is not None else min_linear_steps(steps)
        return _linear_secant(atlas, capture.max_distance, x, r, lo_steps, steps, secant_steps)
    raise ValueError(f"unknown reflection method {method!r}; choose one of {', '.join(METHODS)}")


def _iteration(atlas, max_distance, x, r, rl, steps):
    # Where o sees sky along R the first guess has no surface: start from the farthest one.
    rl = np.where(rl >= SKY_TEST, max(max_distance, 1e-30), rl)
    d = np.maximum(rl - np.sum(x * r, axis=-1), 0.0)
    lo_d, lo_r = np.zeros_like(d), np.full_like(d, -1.0)   # lo_r < 0: no undershoot yet
    hi_d, hi_r = np.zeros_like(d), np.full_like(d, -1.0)   # hi_r < 0: no overshoot yet
    for _ in range(steps):
        rho = _rho(atlas, x + r * d[..., None])
        under = rho < 1.0
        lo_d, lo_r = np.where(under, d, lo_d), np.where(under, rho, lo_r)
        hi_d, hi_r = np.where(under, hi_d, d), np.where(under, hi_r, rho)
        bracketed = (lo_r >= 0.0) & (hi_r >= 0.0)
        d = np.where(bracketed, _secant(lo_d, lo_r, hi_d, hi_r),
                     np.maximum(d + rl * (1.0 - rho), 0.0))
    p = x + r * d[..., None]
    sky = fetch_nearest(atlas, p)[..., 3] >= SKY_TEST
    return np.where(sky[..., None], r, p), sky


def _linear_secant(atlas, max_distance, x, r, min_steps, max_steps, secant_steps):
    length = np.linalg.norm(x, axis=-1)
    d_end = length + max_distance
    a = np.maximum(length, MIN_START * d_end)
    count = linear_step_count(x, r, min_steps, max_steps)
    prev_d = np.zeros_like(length)
    prev_r = _rho(atlas, x)
    inside = prev_r < 1.0    # else x is already behind the stored surface: the hit is x itself
    found = ~inside
    hit_d = np.zeros_like(length)
    fallback = np.full_like(length, -1.0)   # the first rejected hit not at a sky edge
    for i in range(1, int(count.max(initial=0)) + 1):
        active = ~found & (i <= count)
        if not active.any():
            break
        t = i / np.maximum(count, 1)
        d = a * t / (1.0 - t * (1.0 - a / np.maximum(d_end, 1e-30)))
        rho = _rho(atlas, x + r * d[..., None])
        cross = np.flatnonzero(active & (prev_r < 1.0) & (rho >= 1.0))
        if cross.size:
            refined, ok, sky_edge = _refine(atlas, x[cross], r[cross], prev_d[cross],
                                            prev_r[cross], d[cross], rho[cross], secant_steps)
            hit_d[cross[ok]] = refined[ok]
            found[cross[ok]] = True
            keep = ~ok & ~sky_edge & (fallback[cross] < 0.0)
            fallback[cross[keep]] = refined[keep]
        prev_d, prev_r = np.where(active, d, prev_d), np.where(active, rho, prev_r)
    use_fallback = ~found & (fallback >= 0.0)
    hit_d = np.where(use_fallback, fallback, hit_d)
    found |= use_fallback
    p = x + r * hit_d[..., None]
    sky = ~found | (fetch_nearest(atlas, p)[..., 3] >= SKY_TEST)
    return np.where(sky[..., None], r, p), sky


def _refine(atlas, x, r, lo_d, lo_r, hi_d, hi_r, secant_steps):
    """Secant steps inside a bracket. Returns the hit, whether it is on the stored surface
    (|ρ − 1| ≤ HIT_TOLERANCE; if not, the bracket spans a depth edge and the search goes on), and
    whether the bracket's near end is sky (the ray passed behind an edge against the sky: never
    a hit, while other rejected brackets stand in if the search finds nothing better)."""
    for _ in range(secant_steps):
        # ρ of a sky texel says nothing about where the surface is: halve such a bracket.
        d = np.where(lo_r < SKY_RHO, 0.5 * (lo_d + hi_d), _secant(lo_d, lo_r, hi_d, hi_r))
        rho = _rho(atlas, x + r * d[..., None])
        under = rho < 1.0
        lo_d, lo_r = np.where(under, d, lo_d), np.where(under, rho, lo_r)
        hi_d, hi_r = np.where(under, hi_d, d), np.where(under, hi_r, rho)
    d = _secant(lo_d, lo_r, hi_d, hi_r)
    ok = np.abs(_rho(atlas, x + r * d[..., None]) - 1.0) <= HIT_TOLERANCE
    return d, ok, lo_r < SKY_RHO


def reflected_radiance(capture: CubeCapture, x: np.ndarray, r: np.ndarray, method: str,
                       sky_radiance, steps: int = 0, secant_steps: int = 0,
                       min_steps: int | None = None) -> np.ndarray:
    """Radiance (..., 3) arriving along the rays: the capture at the hit, the world for sky.

    sky_radiance(directions (..., 3)) -> (..., 3) is the world's radiance.
    """
    direction, sky = search(capture, x, r, method, steps, secant_steps, min_steps)
    found = fetch_bilinear(capture.atlas, direction)[..., :3]
    return np.where(sky[..., None], sky_radiance(np.asarray(r, np.float64)), found)


def shaded_radiance(samples: dict) -> np.ndarray:
    """Outgoing radiance (h, w, 3) of shaded samples (a view's buffers, gpu/renderer.py), as
    compose.glsl makes it: (Diffuse Direct + Indirect + the clusters') light × Diffuse Color + Glossy Direct +
    Glossy Indirect (with what the mirror pass found) + the light through glass + Emission + Environment. What a
    capture stores, and what the exact reference shades its hits to."""
    diffuse = samples["diffuse_direct"][..., :3] + samples["diffuse_indirect"][..., :3]
    if "capture_diffuse" in samples:
        diffuse = diffuse + samples["capture_diffuse"][..., :3]
    glossy = sum(samples[k][..., :3] for k in ("glossy_direct", "glossy_indirect",
                                               "mirror_direct", "mirror_indirect"))
    through = samples["transmission"][..., :3] if "transmission" in samples else 0.0
    return (diffuse * samples["diffuse_color"][..., :3] + glossy + through + samples["emission"][..., :3] +
            samples["environment"][..., :3])


def capture_from_samples(f: dict, origin: np.ndarray, object_index: int) -> CubeCapture:
    """A capture from the shaded atlas of six faces (+X … −Z side by side; a view's buffers and
    G-buffer targets): radiance as the faces saw it, distance from o, object ids, the surfaces'
    normals (as their octahedral code keeps them). The twin of capture.glsl."""
    covered = f["g_normal"][..., 3] > 0.5
    atlas = np.empty(covered.shape + (4,), np.float32)
    atlas[..., :3] = shaded_radiance(f)
    dist = np.linalg.norm(f["g_position"][..., :3].astype(np.float64) - origin, axis=-1)
    atlas[..., 3] = np.where(covered, dist, SKY_DISTANCE)
    ids = np.where(covered, np.rint(f["g_geometric"][..., 3]), 0).astype(np.int32)
    finite = atlas[..., 3][covered]
    seen = frozenset(int(i) - 1 for i in np.unique(ids) if i > 0)
    normals = np.where(covered[..., None], oct_decode(oct_encode(f["g_normal"][..., :3])), 0.0)
    return CubeCapture(atlas, np.asarray(origin, np.float64), object_index,
                       float(finite.max()) if finite.size else 0.0, ids, seen, normals)


def mirror_share(roughness, limit: float, end: float):
    """The share of a lobe of `roughness` the mirror pass gives a captured object (objects.glsl):
    1 up to the mirror roughness `limit`, 0 from `end`, smoothstep between; the clusters (or the
    world, for objects without clusters) give the rest."""
    r = np.asarray(roughness, np.float64)
    if end <= limit:
        return np.where(r <= limit, 1.0, 0.0)
    t = np.clip((r - limit) / (end - limit), 0.0, 1.0)
    return np.where(r <= limit, 1.0, 1.0 - t * t * (3.0 - 2.0 * t))
