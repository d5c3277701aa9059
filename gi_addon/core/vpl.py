"""Virtual point lights (method IV): what one VPL gives a shaded point, and the triage of which
pairs get a shadow ray (the numpy twin of shaders/vpl_common.glsl and vpl_*.glsl, same names).

A VPL is a point p on a surface (normal n_p, facing the side the light came from, from the
direction ω_i) that received flux Φ along a light path (cpu/vpl.py). It re-emits its BRDF × Φ:
per steradian along o, I(o) = Φ·ρ/π·max(0, n_p·o) (its diffuse part, `intensity` I = Φ·ρ/π)
plus Φ·weight·F(n_p·ω_i)·D(h)·G2/(4 n_p·ω_i) (its strongest lobe at least
Quality.vpl_glossy_roughness rough, `glossy`; Fresnel taken at the incoming angle). At a
shaded point x (normal n, towards the viewer v) at distance d, direction l = (p − x)/d:

    diffuse light (Cycles' Diffuse Indirect before its colour, as direct.glsl keeps it: E/π)
        = I(−l) · max(0, n·l) / max(d², d_c²) / π
    glossy radiance (Glossy Indirect, colour included)
        = I(−l) / max(d², d_c²) · Σ_lobes f_lobe(v, l) (n·l)

The clamp d_c = Quality.vpl_clamp × the scene's bounding radius bounds what one VPL can give
(I / (π d_c²)) where its 1/d² would spike: near a VPL, in corners. It removes energy, which the
potential pass measures (`clamped_energy`). d_c is a fraction of the scene's size, so the same
scene at any scale renders the same.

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
unoccluded; even that ratio known exactly for every point left the diffuse room's Diffuse
Indirect 0.0009 (relMSE against brute force), where the per-channel estimate from the sampled
rest reaches 0.00016 (the Cornell room: 0.0010 and 0.0006).

Why in proportion to the potential: the pairs that carry most of the rest's light are the ones
its estimate needs most. Against every 16th VPL at about the same shadow rays, it left the
Cornell room's Diffuse Indirect (full GI, against Cycles) 3.3 % above brute force's error
instead of 10.4 % (seed 0; seeds 0-3: 2.1-3.4 %). Its samples are not a random part of the
rest (they lean to the brighter pairs), so they stand for the whole rest and are not added
apart with their own visibility: that was 0.1–0.7 % too bright here.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import brdf
from .color import LUMINANCE_WEIGHTS as LUMINANCE
from .quality import VPL_REST



@dataclass
class VPLs:
    """A frame's virtual point lights, world space (float64)."""
    position: np.ndarray            # (N, 3)
    normal: np.ndarray              # (N, 3) unit, facing the side the light came from
    intensity: np.ndarray           # (N, 3) Φ·ρ/π, W/sr along the normal
    bounce: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # surfaces met before (0: lit by an emitter)
    paths: int = 0                  # light paths traced
    emitted: np.ndarray = field(default_factory=lambda: np.zeros(3))  # flux the paths started with (W)
    sources: dict = field(default_factory=dict)   # emitter name -> paths started there
    glossy: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))   # (N, 4) Φ·weight·F(n·ω_i), α (0: none)
    towards: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) ω_i, towards the light
    path: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (N,) the light path it came of

    @property
    def count(self) -> int:
        return int(len(self.position))

    def __post_init__(self):
        n = len(self.position)
        if len(self.glossy) != n:
            self.glossy = np.zeros((n, 4))
        if len(self.towards) != n:
            self.towards = np.array(self.normal, np.float64, copy=True).reshape(n, 3)
        if len(self.bounce) != n:
            self.bounce = np.zeros(n, np.int32)
        if len(self.path) != n:
            self.path = np.arange(n)

    @classmethod
    def empty(cls) -> VPLs:
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))

    def subset(self, index) -> VPLs:
        return VPLs(self.position[index], self.normal[index], self.intensity[index],
                    self.bounce[index], self.paths, self.emitted, dict(self.sources),
                    self.glossy[index], self.towards[index], self.path[index])

    def of_paths(self, count: int) -> VPLs:
        """The VPLs of about `count` VPLs' worth of whole paths, every m-th path, their light
        scaled by paths / paths kept: the same light from fewer VPLs (what captures shade with).
        m is 7-smooth, so the paths kept start as evenly as all (core/sequences.py)."""
        from .sequences import smooth_at_least
        if self.count <= count or self.paths == 0:
            return self
        m = smooth_at_least(int(np.ceil(self.count / max(count, 1))))
        kept = -(-self.paths // m)
        out = self.subset(self.path % m == 0)
        scale = self.paths / kept
        out.intensity = out.intensity * scale
        out.glossy = np.concatenate([out.glossy[:, :3] * scale, out.glossy[:, 3:]], axis=1)
        return out


def light_bounces(scene, quality) -> int:
    """Surfaces a light path meets at most: Light Bounces (Quality.vpl_bounces), or (0) as many
    as the scene's Light Paths allow diffuse bounces (Scene.diffuse_bounces)."""
    return quality.vpl_bounces or scene.diffuse_bounces


def clamp_distance(clamp: float, scene_radius: float) -> float:
    """d_c: the distance below which a VPL's 1/d² stops growing."""
    return float(clamp) * float(scene_radius)


def _rows(a) -> np.ndarray:
    return np.asarray(a, np.float64).reshape(-1, 3)


def emitted_towards(vpls: VPLs, o: np.ndarray) -> np.ndarray:
    """Each VPL's radiant intensity (M, N, 3) along unit directions o (M, N, 3) leaving it:
    I·max(0, n_p·o) for its diffuse part, plus for its glossy one (colour c = Φ·weight·F, α)
    c·D(h)·G2 / (4 n_p·ω_i), h = normalize(ω_i + o) (its BRDF × cos o × Φ)."""
    n = vpls.normal[None]
    cos_o = np.sum(n * o, axis=-1)
    out = vpls.intensity[None] * np.maximum(cos_o, 0.0)[..., None]
    glossy = vpls.glossy[:, 3] > 0
    if glossy.any():
        g = vpls.glossy[None, :, :3]
        alpha = np.maximum(vpls.glossy[None, :, 3], brdf.MIN_ALPHA)
        wi = vpls.towards[None]
        cos_i = np.sum(n * wi, axis=-1)
        h = wi + o
        h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-30)
        g2 = 1.0 / (1.0 + brdf.ggx_lambda(cos_i, alpha) + brdf.ggx_lambda(cos_o, alpha))
        value = brdf.ggx_d(np.clip(np.sum(n * h, axis=-1), 0.0, None), alpha) * g2 / (4.0 * np.maximum(cos_i, 1e-30))
        on = glossy[None] & (cos_o > 0) & (cos_i > 0)
        out = out + np.where(on[..., None], g * value[..., None], 0.0)
    return out


def emission_terms(vpls: VPLs, x: np.ndarray, d_clamp: float):
    """For points x (M, 3) and every VPL: unit directions l (M, N, 3) towards the VPL, the VPL's
    intensity towards x over the clamped squared distance, emitted_towards(−l) / max(d², d_c²)
    (M, N, 3), and the unclamped one (M, N, 3)."""
    to = vpls.position[None, :, :] - _rows(x)[:, None, :]
    d2 = np.sum(to * to, axis=-1)
    d = np.sqrt(d2)
    l = to / np.maximum(d, 1e-30)[..., None]
    emitted = emitted_towards(vpls, -l)
    clamped = emitted / np.maximum(np.maximum(d2, d_clamp * d_clamp), 1e-30)[..., None]
    unclamped = emitted / np.maximum(d2, 1e-30)[..., None]
    return l, clamped, unclamped


def diffuse_light(vpls: VPLs, x, n, d_clamp: float, visibility=None) -> np.ndarray:
    """Σ over VPLs of I·G/π (M, 3): the Diffuse Indirect light before the colour; `visibility`
    (M, N) multiplies each pair (default 1: unoccluded)."""
    pairs = diffuse_pairs(vpls, x, n, d_clamp)
    if visibility is not None:
        pairs = pairs * np.asarray(visibility, np.float64)[..., None]
    return pairs.sum(axis=1)


def diffuse_pairs(vpls: VPLs, x, n, d_clamp: float, clamped: bool = True) -> np.ndarray:
    """Each pair's diffuse light (M, N, 3)."""
    l, emitted, unclamped = emission_terms(vpls, x, d_clamp)
    cos_x = np.maximum(np.sum(_rows(n)[:, None, :] * l, axis=-1), 0.0)
    return (emitted if clamped else unclamped) * (cos_x / np.pi)[..., None]


def glossy_pairs(vpls: VPLs, x, n, v, lobe, d_clamp: float, model: str = "exact",
                 clamped: bool = True) -> np.ndarray:
    """Each pair's glossy radiance (M, N, 3) of one lobe (scene.SpecularLobe, its texture
    already applied), at least brdf.MIN_ALPHA: I·cos_p / max(d², d_c²) · f(v, l)(n·l)."""
    l, emitted, unclamped = emission_terms(vpls, x, d_clamp)
    n, v = _rows(n)[:, None, :], _rows(v)[:, None, :]
    alpha = max(lobe.roughness ** 2, brdf.MIN_ALPHA)
    nl, nv = np.sum(n * l, axis=-1), np.sum(n * v, axis=-1)
    h = l + v
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-30)
    g2 = 1.0 / (1.0 + brdf.ggx_lambda(nv, alpha) + brdf.ggx_lambda(nl, alpha))
    f = brdf.lobe_fresnel(lobe.fresnel_mode, lobe.param_a, lobe.param_b,
                          np.clip(np.sum(v * h, axis=-1), 0.0, None), model)
    value = np.asarray(lobe.weight) * f * (brdf.ggx_d(np.clip(np.sum(n * h, axis=-1), 0.0, None), alpha)
                                           * g2 / (4.0 * np.maximum(nv, 1e-30)))[..., None]
    value = np.where(((nl > 0) & (nv > 0))[..., None], value, 0.0)
    return (emitted if clamped else unclamped) * value


def radiances(diffuse: np.ndarray, glossy: np.ndarray, diffuse_color) -> np.ndarray:
    """Each pair's radiance (M, N, 3): its diffuse light × the point's diffuse colour (M, 3) plus
    its glossy radiance."""
    return diffuse * _rows(diffuse_color)[:, None, :] + glossy


def potentials(diffuse: np.ndarray, glossy: np.ndarray, diffuse_color) -> np.ndarray:
    """Each pair's potential (M, N): the luminance of its radiance."""
    return radiances(diffuse, glossy, diffuse_color) @ LUMINANCE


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
    with np.errstate(invalid="ignore", divide="ignore"):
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


def sample_pairs(vpls: VPLs, scene, x, n, v, material, uv, d_clamp: float, min_roughness: float,
                 captured=frozenset(), objects=None, model: str = "exact"):
    """Every pair's diffuse light and glossy radiance (M, N, 3) and potential (M, N) at shaded
    samples (x, n, v (M, 3), material (M,), uv (M, 2)), as vpl_common.glsl computes them: the
    lobes rougher than min_roughness of objects (M,) not in `captured`, textures applied."""
    from .textures import image_rgb
    material = np.asarray(material, np.int64)
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    diffuse = diffuse_pairs(vpls, x, n, d_clamp)
    glossy = np.zeros_like(diffuse)
    albedo = np.zeros((len(material), 3))
    lit = np.ones(len(material), bool) if objects is None else ~np.isin(objects, list(captured))
    for m in np.unique(material):
        sel = np.flatnonzero(material == m)
        mat = scene.materials[int(m)]
        albedo[sel] = np.asarray(mat.diffuse_color) * image_rgb(scene.images, np.full(len(sel), mat.diffuse_texture), uv[sel])
        rows = sel[lit[sel]]
        for lobe in [l for l in mat.lobes if l.roughness > min_roughness][:2]:
            if lobe.texture < 0:
                glossy[rows] += glossy_pairs(vpls, x[rows], n[rows], v[rows], lobe, d_clamp, model)
                continue
            for r in rows:      # a textured lobe, one sample at a time
                glossy[r:r + 1] += glossy_pairs(vpls, x[r:r + 1], n[r:r + 1], v[r:r + 1],
                                                _textured(lobe, scene, uv[r]), d_clamp, model)
    return diffuse, glossy, potentials(diffuse, glossy, albedo), albedo


def shadow_mapped(vpls: VPLs, first: int, diffuse, glossy, potential, x, ng, maps, size: int, seen=None):
    """The 'shadow_maps' comparison (vpl_shadowed.glsl): Σ over the VPLs [first, first + L),
    L = len(maps) / 6, of each pair's diffuse light and glossy radiance (diffuse, glossy
    (M, N, 3) and potential (M, N) over all N VPLs: sample_pairs) × its cube shadow map's
    bilinear test (core/lights.py shadow_compare; VPL first + j's six faces are layers
    6j … 6j + 5 of `maps`, size² texels). The receiver is the point x (M, 3) moved along its
    geometric normal ng (turned towards the VPL) by 1.5 texels × its distance, its bias a texel ×
    its distance from the VPL. Pairs of no potential, and with `seen` (M, N) those a point does
    not see (interleaving), add nothing. Returns (diffuse, glossy) (M, 3)."""
    from .cubemap import cube_face_uv
    from .lights import shadow_compare
    x, ng = _rows(x), _rows(ng)
    texel = 2.0 / size
    out = [np.zeros((len(x), 3)), np.zeros((len(x), 3))]
    for j in range(len(maps) // 6):
        k = first + j
        on = np.asarray(potential)[:, k] > 0.0
        if seen is not None:
            on &= np.asarray(seen)[:, k]
        to = vpls.position[k] - x
        dist = np.linalg.norm(to, axis=1)
        towards = np.sum(ng * to, axis=1) >= 0.0
        r = x + np.where(towards, 1.0, -1.0)[:, None] * ng * (1.5 * texel * dist)[:, None] - vpls.position[k]
        face, uv = cube_face_uv(r)
        receiver = np.linalg.norm(r, axis=1)
        lit = np.where(on, shadow_compare(maps, uv, 6 * j + face, size, receiver, texel * receiver), 0.0)
        out[0] += lit[:, None] * np.asarray(diffuse)[:, k]
        out[1] += lit[:, None] * np.asarray(glossy)[:, k]
    return tuple(out)


def _textured(lobe, scene, uv):
    """The lobe with its image texture applied at one uv (images.glsl lobe_apply_texture)."""
    from dataclasses import replace
    from ..scene import FRESNEL_F82
    from .textures import image_rgb
    if lobe.texture < 0:
        return lobe
    c = image_rgb(scene.images, np.array([lobe.texture]), np.asarray(uv).reshape(1, 2))[0]
    if lobe.fresnel_mode == FRESNEL_F82:
        return replace(lobe, param_a=np.asarray(lobe.param_a) * c)
    return replace(lobe, weight=np.asarray(lobe.weight) * c)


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


# Screen-space bias compensation (Novák, Engelhardt and Dachsbacher 2011): the light the clamp
# takes from pairs nearer than d_c, given back from the points the camera sees.
#
# The clamp turns the geometry term cos_x cos_y / d² of the light between two surfaces into
# cos_x cos_y / max(d², d_c²). What it removes, cos_x cos_y (1/d² − 1/d_c²) for d < d_c, falls
# on pairs of surfaces nearer than d_c: corners, contacts. Each point y of the grid is a patch
# of area A_y sending its diffuse radiance L_y = ρ_y × its direct light (diffuse_radiance); the
# point x takes, in Diffuse Indirect's units (E/π),
#     Σ_y L_y A_y w_y cos_x cos_y max(0, 1/max(d², A_y) − 1/d_c²) / π
# over taps y around it (compensation_taps: every point within COMPENSATION_CORE, then
# COMPENSATION_RINGS rings of COMPENSATION_ANGLES taps out to the grid distance d_c spans, at most
# COMPENSATION_REACH points, each tap weighing the grid area w_y it stands for). Each further
# round (Quality.vpl_compensation; at most the light paths' bounces) sends on what the round
# before gave back too: the direct light's next short hop. The VPL light at y is not sent on: it
# is blurred over the interleaving block, brightest where Cycles' light dips at a crease, and
# sending it made the creases too bright (full GI relMSE 0.0041 / 0.0204 on the diffuse and
# Cornell rooms against 0.0037 / 0.0179 without it, bench/vpl.py). Left out: visibility between x
# and y (pairs this near mostly see each other), surfaces the camera does not see, glossy
# radiance.
COMPENSATION_CORE = 2.5
COMPENSATION_RINGS = 6
COMPENSATION_ANGLES = 12
COMPENSATION_REACH = 24
REACH_SCALE = 1.5
# Two neighbouring points are one surface (their step gives the patch's size) from this alike.
ALIKE_STEP = 0.5
GOLDEN = 0.6180339887498949


def point_extent(position, normal) -> tuple[np.ndarray, np.ndarray]:
    """Each point's patch area A (h, w) and spacing (h, w), as vpl_compensation.glsl
    point_extent: along each axis of the grid the step to the next point if it is the same
    surface (points_alike ≥ ALIKE_STEP), else to the one before, else none; A = |step_x × step_y|
    with both, the square of the one with one, 0 with none; the spacing is the shorter step
    (0 with none)."""
    x = np.asarray(position, np.float64)
    nrm = np.asarray(normal, np.float64)
    h, w = nrm.shape[:2]
    covered = nrm[..., 3] > 0.5
    steps = []
    for axis in (1, 0):
        step, found = np.zeros((h, w, 3)), np.zeros((h, w), bool)
        for sign in (1, -1):
            q = np.roll(x, -sign, axis=axis)
            qn = np.roll(nrm, -sign, axis=axis)
            inside = np.ones((h, w), bool)
            edge = (slice(None), -1 if sign > 0 else 0) if axis == 1 else (-1 if sign > 0 else 0, slice(None))
            inside[edge] = False
            alike = inside & (qn[..., 3] > 0.5) & (points_alike(x, nrm[..., :3], q[..., :3], qn[..., :3]) >= ALIKE_STEP)
            take = alike & ~found
            step[take] = (q[..., :3] - x[..., :3])[take]
            found |= take
        steps.append((step, found))
    (sx, fx), (sy, fy) = steps
    lx, ly = np.linalg.norm(sx, axis=-1), np.linalg.norm(sy, axis=-1)
    area = np.where(fx & fy, np.linalg.norm(np.cross(sx, sy), axis=-1),
                    np.where(fx, lx * lx, np.where(fy, ly * ly, 0.0)))
    spacing = np.where(fx & fy, np.minimum(lx, ly), np.where(fx, lx, np.where(fy, ly, 0.0)))
    return np.where(covered, area, 0.0), np.where(covered, spacing, 0.0)


CORE_TAPS = tuple((i, j) for j in range(-2, 3) for i in range(-2, 3)
                  if (i or j) and i * i + j * j <= COMPENSATION_CORE ** 2)


def ring_tap(reach, k: int, m: int):
    """Tap m of ring k of points whose d_c spans `reach` points (arrays or floats): (i, j, grid
    area it stands for), as vpl_compensation.glsl ring_tap. The rings' bounds are geometric from
    COMPENSATION_CORE out to reach; a tap sits at its ring's area-centroid radius, the ring's
    angles turned by the golden ratio a ring, rounded to the grid; area 0 where reach does not
    exceed the core."""
    reach = np.asarray(reach, np.float64)
    span = np.maximum(reach, COMPENSATION_CORE) / COMPENSATION_CORE
    inner = COMPENSATION_CORE * span ** (k / COMPENSATION_RINGS)
    outer = COMPENSATION_CORE * span ** ((k + 1) / COMPENSATION_RINGS)
    r = np.sqrt(0.5 * (inner * inner + outer * outer))
    area = np.pi * (outer * outer - inner * inner) / COMPENSATION_ANGLES
    theta = 2.0 * np.pi * (m + (k * GOLDEN) % 1.0) / COMPENSATION_ANGLES
    return (np.floor(r * np.cos(theta) + 0.5).astype(np.int64), np.floor(r * np.sin(theta) + 0.5).astype(np.int64),
            np.where(reach > COMPENSATION_CORE, area, 0.0))


def compensation_taps(reach: float) -> list[tuple[int, int, float]]:
    """(i, j, grid area) of every tap of a point whose d_c spans `reach` points: CORE_TAPS (the
    points within COMPENSATION_CORE, area 1 each), then, if reach exceeds the core,
    COMPENSATION_RINGS rings of COMPENSATION_ANGLES taps (ring_tap). Their areas add up to the
    disc of radius max(reach, COMPENSATION_CORE) less the point's own, roughly."""
    taps = [(i, j, 1.0) for i, j in CORE_TAPS]
    if reach > COMPENSATION_CORE:
        for k in range(COMPENSATION_RINGS):
            for m in range(COMPENSATION_ANGLES):
                i, j, area = ring_tap(reach, k, m)
                taps.append((int(i), int(j), float(area)))
    return taps


def compensation_reach(spacing, d_clamp: float) -> np.ndarray:
    """The grid distance (points) d_c spans at points of `spacing`, at most COMPENSATION_REACH
    (0 where the spacing is unknown)."""
    spacing = np.asarray(spacing, np.float64)
    return np.where(spacing > 0, np.minimum(REACH_SCALE * d_clamp / np.maximum(spacing, 1e-300), COMPENSATION_REACH), 0.0)


def diffuse_radiance(given, direct, albedo, area) -> np.ndarray:
    """(h, w, 4): each point's diffuse radiance ρ (direct + what the rounds before gave back,
    `given`) and its patch area in w (vpl_radiance.glsl: the VPL light itself is not sent on)."""
    rad = np.asarray(albedo, np.float64)[..., :3] * (np.asarray(direct, np.float64)[..., :3]
                                                      + np.asarray(given, np.float64)[..., :3])
    return np.concatenate([rad, np.asarray(area, np.float64)[..., None]], axis=-1)


def compensation(radiance, position, normal, d_clamp: float, spacing=None) -> np.ndarray:
    """(h, w, 3): the light (E/π) each point takes from its taps' radiance (h, w, 4, area in w)
    that the clamp removed (vpl_compensate.glsl; see the block comment above); spacing: the
    points' (point_extent's; made here if not given)."""
    x = np.asarray(position, np.float64)
    nrm = np.asarray(normal, np.float64)
    rad = np.asarray(radiance, np.float64)
    h, w = nrm.shape[:2]
    covered = nrm[..., 3] > 0.5
    if spacing is None:
        _, spacing = point_extent(position, normal)
    reach = compensation_reach(spacing, d_clamp)
    out = np.zeros((h, w, 3))
    inv_dc2 = 1.0 / (d_clamp * d_clamp)
    at = covered & (spacing > 0)
    py, px = np.nonzero(at)
    xa, na, r = x[py, px, :3], nrm[py, px, :3], reach[py, px]
    acc = np.zeros((len(py), 3))
    taps = [(i, j, 1.0) for i, j in CORE_TAPS] + [ring_tap(r, k, m) for k in range(COMPENSATION_RINGS)
                                                   for m in range(COMPENSATION_ANGLES)]
    for i, j, cell in taps:
        qy, qx = py + j, px + i
        inside = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
        qy, qx = np.clip(qy, 0, h - 1), np.clip(qx, 0, w - 1)
        t = x[qy, qx, :3] - xa
        d2 = np.sum(t * t, axis=-1)
        ln = t / np.sqrt(np.maximum(d2, 1e-30))[:, None]
        cos_x = np.maximum(np.sum(na * ln, axis=-1), 0.0)
        cos_y = np.maximum(-np.sum(nrm[qy, qx, :3] * ln, axis=-1), 0.0)
        a = rad[qy, qx, 3]
        g = cos_x * cos_y * np.maximum(1.0 / np.maximum(np.maximum(d2, a), 1e-30) - inv_dc2, 0.0) * a * cell
        g = np.where(inside & (nrm[qy, qx, 3] > 0.5), g, 0.0)
        acc += rad[qy, qx, :3] * g[:, None]
    out[py, px] = acc / np.pi
    return out


def compensate(light, direct, albedo, position, normal, d_clamp: float, rounds: int = 1) -> np.ndarray:
    """(h, w, 3): each point's diffuse light with what the clamp removed given back, over
    `rounds` rounds (each sending on the direct light and what the round before gave back)."""
    light = np.asarray(light, np.float64)[..., :3]
    if d_clamp <= 0.0:
        return light               # no clamp: nothing to give back
    area, spacing = point_extent(position, normal)
    out = light
    for _ in range(rounds):
        out = light + compensation(diffuse_radiance(out - light, direct, albedo, area), position, normal, d_clamp,
                                   spacing)
    return out
