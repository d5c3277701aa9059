"""Virtual point lights (method IV): what one VPL gives a shaded point (the numpy twin of
shaders/vpl_common.glsl and vpl_*.glsl, same names).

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

The clamp d_c = Quality.vpl_clamp × the scene's bounding radius (or, where the light lands in a
region far smaller than the scene, that region's: `lit_radius`) bounds what one VPL can give
(I / (π d_c²)) where its 1/d² would spike: near a VPL, in corners. It removes energy, which the
potential pass measures (`clamped_energy`). d_c is a fraction of the scene's size, so the same
scene at any scale renders the same.

The triage of which pairs get a shadow ray is core/vpl_triage.py; sharing light between the
points (combine, upsample, interleaving) core/vpl_filters.py; bias compensation of the clamp
core/vpl_compensation.py.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import brdf
from .color import LUMINANCE_WEIGHTS as LUMINANCE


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


# The clamp's scale: the scene's bounding radius, unless the light lands in a region far smaller
# than the scene (the VPLs' radius, 95 % of them around their median, times LIT_REACH is still
# less): a sphere 10⁷ m away made d_c 6.6·10⁵ m and took nearly all the indirect light of the
# room it was seen from. On the sample scenes the VPLs' radius is 0.49–1.5 of the scene's, so
# their clamp is the scene's.
LIT_REACH = 2.2


def lit_radius(positions: np.ndarray, scene_radius: float) -> float:
    """The radius the clamp is a fraction of: min(scene radius, LIT_REACH × the radius that
    holds 95 % of the VPLs around their median)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    if len(p) < 20:
        return float(scene_radius)
    d = np.linalg.norm(p - np.median(p, axis=0), axis=1)
    reach = LIT_REACH * float(np.quantile(d, 0.95))
    return float(scene_radius) if not reach > 0.0 else min(float(scene_radius), reach)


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
