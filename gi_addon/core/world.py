"""The world as the shaders see it: radiance by direction, irradiance, prefiltered glossy maps.

Blender's equirectangular convention (Cycles `direction_to_equirectangular` in
kernel/camera/projection.h): u = (atan2(y, x) − π) / (−2π), v = 1 − acos(z) / π, image row 0 at
the bottom (v = 0 looks down). So +X looks at the image's centre (u = ½) and +Y at u = ¼: seen
from inside the sphere the image is not mirrored. Irradiance uses order-2 spherical harmonics convolved with the clamped cosine
(Ramamoorthi & Hanrahan 2001, "An efficient representation for irradiance environment maps"),
exact for a uniform world. Glossy reflections of the world read prefiltered maps: the radiance
convolved with a von Mises–Fisher lobe of concentration κ = 1 / (2α²) around the reflected
direction (α = roughness²), a named approximation of the GGX lobe. The GPU side, under the
same names: `shaders/environment.glsl` (world_map_uv, world_radiance) and
`shaders/world_filtered.glsl` (world_rough_level, world_radiance_rough; its world_irradiance is
`irradiance` here).
"""
from __future__ import annotations

import numpy as np

from ..scene import World
from .sequences import radical_inverse

ROUGH_LEVELS = 4           # prefiltered levels for roughness 0.25, 0.5, 0.75, 1.0
ROUGH_SIZE = (64, 32)      # width, height of each prefiltered level
SH_BAND_SCALE = np.array([np.pi, 2.0 * np.pi / 3.0, np.pi / 4.0])  # Â_l of the clamped cosine


def equirect_uv(d: np.ndarray) -> np.ndarray:
    """Directions (..., 3) to Blender's equirectangular (u, v) in [0, 1]² (..., 2)."""
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-30)
    u = (np.arctan2(d[..., 1], d[..., 0]) - np.pi) / (-2.0 * np.pi)
    v = 1.0 - np.arctan2(np.hypot(d[..., 0], d[..., 1]), d[..., 2]) / np.pi
    return np.stack([u, v], axis=-1)


def equirect_directions(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Texel-centre directions (h, w, 3) of an equirectangular map and their solid angles (h, w)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi = np.pi - 2.0 * np.pi * u          # inverse of u = (atan2(y, x) - π) / (-2π)
    theta = np.pi * (1.0 - v)              # polar angle from +Z
    th, ph = np.meshgrid(theta, phi, indexing='ij')
    d = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    solid_angle = np.sin(th) * (np.pi / height) * (2.0 * np.pi / width)
    return d, solid_angle


def world_map_uv(world: World, d: np.ndarray, width: int) -> np.ndarray:
    """Texture coordinates (..., 2) of world directions d (..., 3) in the world map as the GPU
    holds it: `width` texels plus one wrapped column on either side (gpu/resources.py), so
    u' = (fract(u)·width + 1) / (width + 2) and v as equirect_uv gives them, (u, v) those of the
    map direction R^T d (R = world_from_texture). Twin of environment.glsl world_map_uv."""
    uv = equirect_uv(np.asarray(d, np.float64) @ np.asarray(world.world_from_texture))  # R^T d
    return np.stack([(uv[..., 0] % 1.0 * width + 1.0) / (width + 2.0), uv[..., 1]], axis=-1)


def bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray, wrap_x: bool = False) -> np.ndarray:
    """Bilinear samples (..., C) of img (h, w, C) at continuous texel coordinates x, y (texel i's
    centre at i + ½, so x = u·w, y = v·h), as GPU texture filtering computes them: the four
    texels around (x − ½, y − ½), weighted by the fractions; outside the image clamped to its edge
    texels (clamp-to-edge), or wrapped around in x with `wrap_x` (repeat)."""
    h, w = img.shape[:2]
    px, py = np.asarray(x, np.float64) - 0.5, np.asarray(y, np.float64) - 0.5
    x0, y0 = np.floor(px), np.floor(py)
    fx, fy = (px - x0)[..., None], (py - y0)[..., None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    if wrap_x:
        x0, x1 = x0 % w, (x0 + 1) % w
    else:
        x0, x1 = np.clip(x0, 0, w - 1), np.clip(x0 + 1, 0, w - 1)
    y0, y1 = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    texel = lambda row, col: img[row, col].astype(np.float64)
    bottom = texel(y0, x0) * (1.0 - fx) + texel(y0, x1) * fx
    top = texel(y1, x0) * (1.0 - fx) + texel(y1, x1) * fx
    return bottom * (1.0 - fy) + top * fy


def world_radiance(world: World, images, d: np.ndarray) -> np.ndarray:
    """World radiance (..., 3) seen along directions d (..., 3), exactly as environment.glsl
    world_radiance samples it: the uniform colour, or the equirectangular map (times the
    strength) at the map direction R^T d (R = world_from_texture), filtered bilinearly with
    texel centres at ((i + ½)/w, (j + ½)/h), wrapping around in u (the GPU's padding columns of
    world_map_uv) and clamped to the edge rows in v (clamp-to-edge filtering)."""
    if world.texture < 0:
        return np.broadcast_to(world.color, d.shape).astype(np.float64)
    img = images[world.texture].pixels[..., :3]
    h, w = img.shape[:2]
    uv = equirect_uv(np.asarray(d, np.float64) @ np.asarray(world.world_from_texture))  # R^T d
    return bilinear(img, uv[..., 0] % 1.0 * w, uv[..., 1] * h, wrap_x=True) * world.strength


def world_rough_level(levels: np.ndarray, uv: np.ndarray, level: int) -> np.ndarray:
    """Prefiltered level `level` (1..ROUGH_LEVELS) of the stacked maps `levels`
    (prefiltered_levels) at equirectangular uv (..., 2), as world_filtered.glsl reads it: level l
    holds rows [(l − 1)/L, l/L) of the stack, v is kept half a texel inside that band so no two
    levels mix, and the lookup is bilinear, wrapping around in u (the GPU's stack carries one
    wrapped column on either side, gpu/resources.py) and clamped to the edge in v."""
    rows, width = levels.shape[:2]
    band = 1.0 / ROUGH_LEVELS
    half_texel = 0.5 / rows
    v = np.clip(uv[..., 1] * band, half_texel, band - half_texel) + (level - 1) * band
    return bilinear(levels[..., :3], uv[..., 0] % 1.0 * width, v * rows, wrap_x=True)


def world_radiance_rough(world: World, images, r: np.ndarray, roughness) -> np.ndarray:
    """The world (..., 3) a glossy lobe of Blender `roughness` (...) sees around its reflected
    direction r (..., 3), as world_filtered.glsl world_radiance_rough makes it: with
    level = clamp(roughness, 0, 1)·L (L = ROUGH_LEVELS), lo = ⌊level⌋ and f = level − lo,
    mix(a, b, f) with a the map itself (world_radiance) for lo = 0 or prefiltered level lo, and
    b level min(lo + 1, L), levels times the strength (prefiltered_levels: the map convolved with
    a von Mises–Fisher lobe of κ = 1/(2α²), a named approximation of GGX). A uniform world is its
    colour at every roughness."""
    r = np.asarray(r, np.float64)
    if world.texture < 0:
        return np.broadcast_to(world.color, r.shape).astype(np.float64)
    levels = prefiltered_levels(world, images)
    level = np.clip(np.asarray(roughness, np.float64), 0.0, 1.0) * ROUGH_LEVELS
    level = np.broadcast_to(level, r.shape[:-1])
    lo = np.floor(level).astype(np.int64)
    f = (level - lo)[..., None]
    uv = equirect_uv(r @ np.asarray(world.world_from_texture))
    by_level = [world_radiance(world, images, r)] + [
        world_rough_level(levels, uv, l) * world.strength for l in range(1, ROUGH_LEVELS + 1)]
    stack = np.stack(by_level)                                        # (L + 1, ..., 3)
    pick = lambda index: np.take_along_axis(stack, index[None, ..., None], axis=0)[0]
    return pick(lo) * (1.0 - f) + pick(np.minimum(lo + 1, ROUGH_LEVELS)) * f


def _sh_basis(d: np.ndarray) -> np.ndarray:
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x,
                     1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1),
                     1.092548 * x * z, 0.546274 * (x * x - y * y)], axis=-1)


def irradiance_sh(world: World, images) -> np.ndarray:
    """Nine RGB coefficients (9, 3), in map space, of the world's irradiance E(n) = Σ c_i Y_i(n)."""
    if world.texture < 0:
        c = np.zeros((9, 3))
        c[0] = world.color * np.pi / 0.282095   # E = π L for a uniform world
        return c
    img = images[world.texture].pixels[..., :3].astype(np.float64) * world.strength
    img = downsample_equirect(img, 128)
    h, w = img.shape[:2]
    d, sa = equirect_directions(w, h)
    basis = _sh_basis(d)
    coeff = np.einsum('hwi,hwc,hw->ic', basis, img, sa)
    band = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
    return coeff * SH_BAND_SCALE[band][:, None]


def irradiance(world: World, images, n: np.ndarray) -> np.ndarray:
    """Irradiance (..., 3) of an unoccluded receiver with world normals n (..., 3)."""
    coeff = irradiance_sh(world, images)
    m = n @ np.asarray(world.world_from_texture)
    return np.maximum(_sh_basis(m) @ coeff, 0.0)


_MAP_CACHE: dict = {}      # per world image: what is derived from its pixels, across frames
_MAP_CACHE_SIZE = 8


def forget_maps() -> None:
    """Free the maps derived from world images."""
    _MAP_CACHE.clear()


def _map_key(world: World, images) -> bytes:
    """A digest of the world image's pixels (10 ms for a 1K HDRI, against the 0.3 s its
    prefiltering takes): renders and animation frames of one world derive it once."""
    import hashlib
    h = hashlib.blake2b(np.ascontiguousarray(images[world.texture].pixels).view(np.uint8), digest_size=16)
    return h.digest()


def _cached(kind: str, world: World, images, compute, *args):
    key = (kind, _map_key(world, images), *args)
    if key not in _MAP_CACHE:
        if len(_MAP_CACHE) >= _MAP_CACHE_SIZE:
            _MAP_CACHE.pop(next(iter(_MAP_CACHE)))
        _MAP_CACHE[key] = compute()
    return _MAP_CACHE[key]


def prefiltered_levels(world: World, images) -> np.ndarray:
    """Prefiltered glossy maps stacked vertically: (ROUGH_LEVELS · h, w, 4) float32.

    Level l (1..ROUGH_LEVELS) holds the radiance convolved with a vMF lobe for roughness
    l / ROUGH_LEVELS; row 0 at the bottom, level 1 first. Each level sums a source map only as
    fine as its lobe needs (texels at most half the lobe's angular width 1/√κ, at most 128 wide),
    in float32: the wide lobes of the rough levels need a few hundred source texels, not 8192.
    """
    w, h = ROUGH_SIZE
    if world.texture < 0:
        out = np.ones((ROUGH_LEVELS * h, w, 4), dtype=np.float32)
        return out
    # Strength multiplies the levels in the shader: cached on the pixels alone.
    return _cached("levels", world, images, lambda: _prefilter(images[world.texture].pixels))


def _prefilter(pixels: np.ndarray) -> np.ndarray:
    w, h = ROUGH_SIZE
    out = np.zeros((ROUGH_LEVELS * h, w, 4), dtype=np.float32)
    full = pixels[..., :3].astype(np.float64)
    dd, _ = equirect_directions(w, h)
    dd = dd.reshape(-1, 3).astype(np.float32)
    for level in range(1, ROUGH_LEVELS + 1):
        alpha = (level / ROUGH_LEVELS) ** 2
        kappa = 1.0 / (2.0 * alpha * alpha)
        width = int(min(128, max(32, 2 ** np.ceil(np.log2(4.0 * np.pi * np.sqrt(kappa))))))
        src = downsample_equirect(full, width)
        sd, ssa = equirect_directions(src.shape[1], src.shape[0])
        sd = sd.reshape(-1, 3).astype(np.float32)
        weights = np.exp(np.float32(kappa) * (dd @ sd.T - np.float32(1.0))) * ssa.ravel().astype(np.float32)
        rad = (weights @ src.reshape(-1, 3).astype(np.float32)) / weights.sum(axis=1, keepdims=True)
        out[(level - 1) * h:level * h, :, :3] = rad.reshape(h, w, 3)
        out[(level - 1) * h:level * h, :, 3] = 1.0
    return out


LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
# The widest a glossy lobe's weighting of the world shadow directions may be, as κ per direction:
# κ ≤ WORLD_LOBE_DENSITY · K keeps a few of K directions inside the lobe (visibility.glsl).
WORLD_LOBE_DENSITY = 0.15
SHADOW_MAP_WIDTH = 256     # luminance map the world's shadow directions are drawn from


def luminance_distribution(world: World, images, max_width: int = SHADOW_MAP_WIDTH):
    """The world map's luminance per texel (h, w), texel directions (h, w, 3) and solid angles
    (h, w), box-downsampled to at most max_width so energy is kept, in world space."""
    img = images[world.texture].pixels[..., :3].astype(np.float64) * world.strength
    img = downsample_equirect(img, max_width)
    h, w = img.shape[:2]
    d, sa = equirect_directions(w, h)
    d = d @ np.asarray(world.world_from_texture).T       # map directions to world
    return np.maximum(img @ LUMINANCE, 0.0), d, sa


def shadow_directions(world: World, images, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions (K, 3) towards the world for its shadow maps and their weights (K,): a
    receiver's visible fraction of the world is Σ w·cos·v / Σ w·cos over them (visibility.glsl).

    A uniform world: a spherical Fibonacci set, equal weights. An image: half a Fibonacci set and
    half drawn from the map's luminance × solid angle (stratified: Hammersley points through the
    marginal and conditional inverse CDFs), each weighted L(d) / pdf(d) with pdf the mixture of
    both strategies (the balance heuristic, Veach 1997), so a small sun that a uniform set would
    miss still casts its shadow with the weight of its share of the light.
    """
    from .lights import fibonacci_sphere
    if world.texture < 0:
        d = fibonacci_sphere(count)
        lum = world_radiance(world, images, d) @ LUMINANCE
        return d, np.maximum(lum, 0.0)
    lum, dirs, sa = luminance_distribution(world, images)
    h, w = lum.shape
    energy = lum * sa
    total = energy.sum()
    if total <= 0.0:
        return fibonacci_sphere(count), np.zeros(count)
    uniform_count = count // 2
    drawn_count = count - uniform_count
    u = fibonacci_sphere(uniform_count) if uniform_count else np.zeros((0, 3))
    # Drawn: row by the marginal CDF, column by that row's conditional CDF; the fraction left
    # inside the CDF step places the direction inside its texel.
    i = np.arange(drawn_count)
    u1, u2 = (i + 0.5) / max(drawn_count, 1), radical_inverse(i, 2)
    row_cdf = np.cumsum(energy.sum(axis=1)) / total
    rows = np.minimum(np.searchsorted(row_cdf, u1, side='right'), h - 1)
    drawn = np.zeros((drawn_count, 3))
    for k, (r, v) in enumerate(zip(rows, u2)):
        row = energy[r]
        cdf = np.cumsum(row) / max(row.sum(), 1e-300)
        c = int(min(np.searchsorted(cdf, v, side='right'), w - 1))
        lo = cdf[c - 1] if c > 0 else 0.0
        frac = (v - lo) / max(cdf[c] - lo, 1e-300)
        below = row_cdf[r - 1] if r > 0 else 0.0
        vfrac = (u1[k] - below) / max(row_cdf[r] - below, 1e-300)
        # Texel (r, c) spans u ∈ [c, c+1)/w, v ∈ [r, r+1)/h; its direction by the map's own formula.
        uu, vv = (c + np.clip(frac, 0, 1)) / w, (r + np.clip(vfrac, 0, 1)) / h
        phi, theta = np.pi - 2.0 * np.pi * uu, np.pi * (1.0 - vv)
        local = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
        drawn[k] = np.asarray(world.world_from_texture) @ local
    d = np.concatenate([u, drawn])
    # Texel of each direction, for its luminance and its density under the drawn strategy.
    uv = equirect_uv(d @ np.asarray(world.world_from_texture))
    tc = np.clip((uv[:, 0] % 1.0 * w).astype(int), 0, w - 1)
    tr = np.clip((uv[:, 1] * h).astype(int), 0, h - 1)
    pdf_drawn = energy[tr, tc] / total / sa[tr, tc]
    pdf = (uniform_count / count) / (4.0 * np.pi) + (drawn_count / count) * pdf_drawn
    return d, lum[tr, tc] / pdf


def is_black(world: World) -> bool:
    if world.texture >= 0:
        return world.strength <= 0.0
    return not np.any(np.asarray(world.color) > 0.0)


def downsample_equirect(img: np.ndarray, max_width: int) -> np.ndarray:
    """Box-downsample an equirect image (h, w, c) by an integer factor to at most max_width."""
    h, w = img.shape[:2]
    f = max(1, int(np.ceil(w / max_width)))
    while (h % f or w % f) and f > 1:
        f -= 1
    if f == 1:
        return img
    return img.reshape(h // f, f, w // f, f, -1).mean(axis=(1, 3))
