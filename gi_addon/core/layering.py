"""The Principled BSDF's diffuse base under its specular layer, weighted as Cycles 5.0 weights it.

Cycles (`svm_node_closure_bsdf`, PRINCIPLED; `closure_layering_weight`) weights each lower layer
by 1 − the directional albedo of the layer above it, towards the viewer: after the dielectric
specular lobe of weight W, the diffuse gets W · clamp(1 − max over channels of A / W, 0, 1), with
A / W = d · mix(F0, 1, s̄) where
- F0 = F0(η) × Specular Tint (η the IOR after Specular IOR Level), F90 = 1;
- s̄(roughness, cos θ_v, η) is the lobe's mean of the real dielectric Fresnel remapped to 0..1,
  s = (F(v·h, η) − F0(η)) / (1 − F0(η)), over its visible normals, a reflection that leaves
  below the horizon counting 0 (the expectation of `bsdf_microfacet_estimate_albedo`'s
  ggx_gen_schlick_ior_s table; computed here, `blend_column`);
- d = E + Fms (1 − E) for Multiscatter GGX (the darkening of `microfacet_ggx_preserve_energy`),
  E(α, cos θ_v) the GGX lobe's albedo (core/brdf.albedo_table), Fms = Fss Eavg / (1 − Fss (1 −
  Eavg)), Fss = mix(F0, 1, s_avg), s_avg from the average dielectric Fresnel (Kulla & Conty's
  fit, `fresnel_dielectric_fss`); d = 1 for GGX.
The factor depends on the material and cos θ_v only, so each material keeps it as a curve of
LAYER_SAMPLES values over cos θ_v (`attenuation_curve`), which materials.glsl interpolates.
"""
from __future__ import annotations

import functools

import numpy as np

from . import brdf

BLEND_SIZE = 16            # the mean-blend table's samples along roughness, cos θ_v and z
BLEND_GRID = 48            # half-vector samples a side per table entry
LAYER_SAMPLES = 16         # cos θ_v samples of a material's attenuation curve (j / (N − 1))


def fresnel_dielectric(cos_i, eta):
    """Unpolarized Fresnel reflectance of a dielectric of relative IOR η (> 1) (...)."""
    c = np.abs(np.asarray(cos_i, np.float64))
    g2 = eta * eta - 1.0 + c * c
    g = np.sqrt(np.maximum(g2, 0.0))
    a = (g - c) / np.maximum(g + c, 1e-30)
    b = (c * (g + c) - 1.0) / np.maximum(c * (g - c) + 1.0, 1e-30)
    return np.where(g2 > 0.0, 0.5 * a * a * (1.0 + b * b), 1.0)


def fresnel_dielectric_fss(eta: float) -> float:
    """The cosine-weighted average of the dielectric Fresnel, ∫ 2 cos F dcos, for η ≥ 1 (the fit
    of Kulla & Conty, "Revisiting physically based shading at Imageworks", 2017)."""
    return (eta - 1.0) / (4.08567 + 1.00071 * eta)


def blend_ior(z):
    """The IOR at table coordinate z: F0 = z⁴ (most of the table on IORs 1 to 2)."""
    z2 = np.asarray(z, np.float64) ** 2
    return (1.0 + z2) / (1.0 - z2)


def blend_z(eta: float) -> float:
    """The table coordinate of an IOR: sqrt(|η − 1| / (η + 1))."""
    return float(np.sqrt(abs(eta - 1.0) / (eta + 1.0)))


@functools.lru_cache(maxsize=None)
def blend_column(i: int, k: int, schlick: bool = False) -> np.ndarray:
    """(BLEND_SIZE,) s̄ at roughness grid point i and z grid point k, for cos θ_v at every grid
    point (each axis at j / (N − 1), clamped to [1e-4, 1], z to [1e-4, 0.99], as Cycles makes
    its table). Half vectors are drawn from D(h)(n·h) on a grid of midpoints and weighted by
    G1(v)(v·h) / ((n·v)(n·h)), which makes their mean the visible normals'. With `schlick`, the
    generalized Schlick table instead (Cycles' ggx_gen_schlick_s): s = (1 − v·h)^e, e = 5 (1 −
    z) / z."""
    n = BLEND_SIZE
    rough = max(i / (n - 1.0), 1e-4)
    z = min(max(k / (n - 1.0), 1e-4), 0.99)
    eta = float(blend_ior(z))
    f0 = ((eta - 1.0) / (eta + 1.0)) ** 2
    alpha = max(rough * rough, 1e-8)
    g = (np.arange(BLEND_GRID) + 0.5) / BLEND_GRID
    xi = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    h = brdf.ggx_sample_half(alpha, xi)                       # (S, 3), n = z
    column = np.zeros(n)
    for j in range(n):
        mu = max(j / (n - 1.0), 1e-4)
        v = np.array([np.sqrt(1.0 - mu * mu), 0.0, mu])
        vh = h @ v
        l_z = 2.0 * vh * h[:, 2] - v[2]
        g1 = 1.0 / (1.0 + brdf.ggx_lambda(mu, alpha))
        w = np.where(vh > 0.0, g1 * vh / (mu * np.maximum(h[:, 2], 1e-12)), 0.0)
        if schlick:
            s = np.clip(1.0 - vh, 0.0, 1.0) ** (5.0 * (1.0 - z) / z)
        else:
            s = np.clip((fresnel_dielectric(vh, eta) - f0) / (1.0 - f0), 0.0, 1.0)
        column[j] = np.sum(np.where(l_z > 0.0, w * s, 0.0)) / max(np.sum(w), 1e-30)
    column.setflags(write=False)
    return np.clip(column, 0.0, 1.0)


def mean_blend(roughness: float, cos_v, eta: float, schlick: bool = False) -> np.ndarray:
    """s̄ (...) read trilinearly between the grid points, as Cycles reads its tables (only the
    columns a material needs are made: blend_column). With `schlick`, the generalized Schlick
    table at Cycles' exponent 5 (z = 0.5: F82 metals' albedo estimate) and `eta` unused."""
    n = BLEND_SIZE

    def coord(x):
        x = np.clip(np.asarray(x, np.float64), 0.0, 1.0) * (n - 1)
        i = np.minimum(np.floor(x).astype(int), n - 2)
        return i, x - i

    z = 0.5 if schlick else blend_z(eta)
    (ri, rf), (mi, mf), (zi, zf) = coord(roughness), coord(cos_v), coord(z)
    out = 0.0
    for dz, wz in ((0, 1 - zf), (1, zf)):
        for dr, wr in ((0, 1 - rf), (1, rf)):
            column = blend_column(int(ri) + dr, int(zi) + dz, schlick)
            out = out + wz * wr * (column[mi] * (1 - mf) + column[mi + 1] * mf)
    return out


def layer_albedo(f0: np.ndarray, eta: float, roughness: float, multiscatter: bool, cos_v) -> np.ndarray:
    """A / W (..., 3): the specular layer's albedo towards the viewer over its weight."""
    cos_v = np.asarray(cos_v, np.float64)
    f0 = np.clip(np.asarray(f0, np.float64), 0.0, 1.0)
    s = mean_blend(roughness, cos_v, eta)[..., None]
    reflectance = f0 + (1.0 - f0) * s
    if not multiscatter:
        return reflectance
    alpha = roughness * roughness
    e = brdf.ggx_albedo(alpha, cos_v)[..., None]
    fms = multiscatter_fms(dielectric_fss(f0, eta), alpha)
    return (e + fms * (1.0 - e)) * reflectance


def attenuation(layer, cos_v) -> np.ndarray:
    """clamp(1 − max over channels of A / W, 0, 1) (...): what the diffuse keeps under `layer`
    (scene.SpecularLayer) at cos θ_v; 1 without a layer."""
    if layer is None:
        return np.ones(np.shape(cos_v))
    a = layer_albedo(layer.f0, layer.ior, layer.roughness, layer.multiscatter, np.maximum(cos_v, 0.0))
    return np.clip(1.0 - a.max(axis=-1), 0.0, 1.0)


def attenuation_curve(layer) -> np.ndarray:
    """(LAYER_SAMPLES,) attenuation at cos θ_v = j / (N − 1): the curve a material keeps."""
    return attenuation(layer, np.arange(LAYER_SAMPLES) / (LAYER_SAMPLES - 1.0))


def attenuation_at(curve: np.ndarray, cos_v) -> np.ndarray:
    """The curve read linearly at cos θ_v (...), as materials.glsl reads it."""
    x = np.clip(np.asarray(cos_v, np.float64), 0.0, 1.0) * (LAYER_SAMPLES - 1)
    i = np.minimum(np.floor(x).astype(int), LAYER_SAMPLES - 2)
    f = x - i
    return curve[i] * (1.0 - f) + curve[i + 1] * f


# --- Multiscatter GGX ---------------------------------------------------------------------------
# Cycles' Multiscatter GGX is the single-scattering lobe scaled towards the viewer by
# 1 + Fms (1 − E) / E (`microfacet_ggx_preserve_energy`): E(α, cos θ_v) the lobe's albedo, Fms =
# Fss Eavg / (1 − Fss (1 − Eavg)) the energy that comes back after bounces between microfacets,
# Fss the lobe's average Fresnel. Each lobe keeps Fss (SpecularLobe.multiscatter; None: GGX).

def e_average(alpha: float) -> float:
    """Eavg = ∫ 2 cos E(α, cos) dcos, from core/brdf.albedo_table."""
    mus = (np.arange(brdf.ALBEDO_SIZE) + 0.5) / brdf.ALBEDO_SIZE
    return float(np.mean(2.0 * mus * brdf.ggx_albedo(alpha, mus)))


def multiscatter_fms(fss, alpha: float) -> np.ndarray:
    """Fms (3,) of a lobe of average Fresnel Fss (3,) and α."""
    fss = np.clip(np.asarray(fss, np.float64), 0.0, 1.0)
    e_avg = e_average(alpha)
    return fss * e_avg / (1.0 - fss * (1.0 - e_avg))


def missing_curve(alpha: float) -> np.ndarray:
    """(LAYER_SAMPLES,) (1 − E) / E at cos θ_v = j / (N − 1): the share of energy single
    scattering loses, over what it keeps."""
    e = np.maximum(brdf.ggx_albedo(alpha, np.arange(LAYER_SAMPLES) / (LAYER_SAMPLES - 1.0)), 1e-4)
    return (1.0 - e) / e


def multiscatter_scale(lobe, cos_v) -> np.ndarray:
    """(..., 3) what a lobe's weight is multiplied by towards a viewer at cos θ_v: 1 + Fms (1 −
    E) / E for Multiscatter GGX (the curve read as materials.glsl reads it), 1 for GGX."""
    cos_v = np.asarray(cos_v, np.float64)
    if lobe.multiscatter is None:
        return np.ones(cos_v.shape + (3,))
    alpha = max(lobe.roughness * lobe.roughness, brdf.MIN_ALPHA)
    missing = attenuation_at(missing_curve(alpha), cos_v)[..., None]
    return 1.0 + multiscatter_fms(lobe.multiscatter, alpha) * missing


def f82_fss(f0, b) -> np.ndarray:
    """The average of the F82 Fresnel of F0 and B: mix(F0, 1, 1/21) − B/126 (Cycles
    `fresnel_f82_Fss`, the closed form of the model's cosine-weighted mean)."""
    f0 = np.asarray(f0, np.float64)
    return np.clip(f0 + (1.0 - f0) / 21.0 - np.asarray(b, np.float64) / 126.0, 0.0, 1.0)


_F82_F = 6.0 / 7.0
_F82_F5 = _F82_F ** 5


def f82_b_from_tint(f0, tint) -> np.ndarray:
    """B of the F82-tint model: Schlick at cos = 1/7 times (1 − tint), over the model's term there."""
    schlick = np.asarray(f0, np.float64) + (1.0 - np.asarray(f0, np.float64)) * _F82_F5
    return schlick * (7.0 / (_F82_F5 * _F82_F)) * (1.0 - np.asarray(tint, np.float64))


def f82_b_from_f82(f0, f82) -> np.ndarray:
    """B of the F82 model that passes through F82 at cos = 1/7."""
    schlick = np.asarray(f0, np.float64) + (1.0 - np.asarray(f0, np.float64)) * _F82_F5
    return (7.0 / (_F82_F5 * _F82_F)) * (schlick - np.asarray(f82, np.float64))


def conductor_fss(n, k) -> np.ndarray:
    """A conductor's Fss through the F82 model fitted at 0° and at cos = 1/7 (as Cycles does)."""
    from . import fresnel
    f0 = fresnel.exact(np.ones((1, 1)), np.asarray(n, np.float64), np.asarray(k, np.float64))[0]
    f82 = fresnel.exact(np.full((1, 1), 1.0 / 7.0), np.asarray(n, np.float64), np.asarray(k, np.float64))[0]
    return f82_fss(f0, f82_b_from_f82(f0, f82))


def dielectric_fss(f0, eta: float) -> np.ndarray:
    """The Principled specular layer's Fss: mix(F0, 1, s_avg), s_avg the real Fresnel's average
    remapped to F0(η)..1."""
    f0_real = ((eta - 1.0) / (eta + 1.0)) ** 2
    s_avg = np.clip((fresnel_dielectric_fss(eta) - f0_real) / max(1.0 - f0_real, 1e-12), 0.0, 1.0)
    f0 = np.asarray(f0, np.float64)
    return f0 + (1.0 - f0) * s_avg


# --- the coat -----------------------------------------------------------------------------------
# Cycles' coat (`svm_node_closure_bsdf`, PRINCIPLED, "Second layer: Coat"): a GGX lobe of α =
# roughness², the real dielectric Fresnel at the coat's IOR, weight coat weight × W, always
# energy-compensated (`bsdf_microfacet_setup_fresnel_dielectric`: Fss the dielectric average);
# then what lies under it (emission, metal, transmission, dielectric layer, diffuse) is layered,
# W ← W · clamp(1 − w A(cos θ_v), 0, 1), A the coat's albedo mix(F0(η), 1, s̄) × (E + Fms (1 − E)),
# and tinted, W ← W · mix(1, tint^(1 / cos θ_t), w), θ_t the view direction refracted into the
# coat: the tint is the coat's transmittance at normal incidence, its path 1 / cos θ_t long.

def coat_lobe_albedo(coat, cos_v) -> np.ndarray:
    """(...) the coat lobe's albedo towards the viewer over its weight (one value: a
    dielectric's Fresnel is grey)."""
    eta = max(float(coat.ior), 1.0)
    f0 = ((eta - 1.0) / (eta + 1.0)) ** 2
    return layer_albedo(np.full(3, f0), eta, coat.roughness, True, cos_v)[..., 0]


def coat_attenuation(coat, cos_v) -> np.ndarray:
    """clamp(1 − w A(cos θ_v), 0, 1) (...): the share of what lies under the coat it leaves."""
    cos_v = np.maximum(np.asarray(cos_v, np.float64), 0.0)
    if coat is None or coat.ior <= 1.0:       # Cycles: a coat of IOR 1 reflects nothing
        return np.ones(cos_v.shape)
    return np.clip(1.0 - coat.weight * coat_lobe_albedo(coat, cos_v), 0.0, 1.0)


def coat_attenuation_curve(coat) -> np.ndarray:
    """(LAYER_SAMPLES,) coat_attenuation at cos θ_v = j / (N − 1): the curve a material keeps."""
    return coat_attenuation(coat, np.arange(LAYER_SAMPLES) / (LAYER_SAMPLES - 1.0))


def coat_transmittance(coat, cos_v) -> np.ndarray:
    """(..., 3) mix(1, tint^(1 / cos θ_t), w): the tint of a path through the coat towards the
    viewer (cos θ_t = sqrt(1 − (1 − cos² θ_v) / η²); η ≥ 1, so never total reflection)."""
    cos_v = np.clip(np.asarray(cos_v, np.float64), 0.0, 1.0)[..., None]
    eta = max(float(coat.ior), 1.0)
    # At η = 1 and grazing the path is infinitely long: floored, tint^(1e6) (0 for a tint < 1).
    cos_t = np.maximum(np.sqrt(1.0 - (1.0 - cos_v * cos_v) / (eta * eta)), 1e-6)
    tint = np.maximum(np.asarray(coat.tint, np.float64), 0.0)
    return 1.0 + coat.weight * (tint ** (1.0 / cos_t) - 1.0)


def coat_factor(coat, cos_v) -> np.ndarray:
    """(..., 3) what the coat leaves of what lies under it towards a viewer at cos θ_v: the
    attenuation curve read as materials.glsl reads it, times the transmittance; 1 without one."""
    cos_v = np.asarray(cos_v, np.float64)
    if coat is None:
        return np.ones(cos_v.shape + (3,))
    return attenuation_at(coat_attenuation_curve(coat), cos_v)[..., None] * coat_transmittance(coat, cos_v)


# --- the Glossy Color pass ----------------------------------------------------------------------
# Cycles' Glossy Color is each glossy closure's albedo estimate (`bsdf_albedo`): its weight (after
# Multiscatter GGX's darkening, E + Fms (1 − E) of the single-scattering weight) times the
# Fresnel's mean over the lobe, mix(F0, F90, s̄) from the tables for the Principled dielectric
# layer and the coat (the real Fresnel's s̄) and for F82 metals (Schlick's s̄ at exponent 5, the
# B term left out as in Cycles), the Fresnel at n·v for a physical conductor, the colour for a
# Glossy BSDF. A lobe's weight as lobe_fetch gives it is w (1 + Fms (1 − E) / E); times E it is
# Cycles' darkened weight.

def glossy_blend_curve(lobe) -> np.ndarray:
    """(LAYER_SAMPLES,) s̄ of a lobe at cos θ_v = j / (N − 1), for its albedo estimate (zeros for
    the Fresnel modes that need none)."""
    from ..scene import FRESNEL_DIELECTRIC, FRESNEL_F82
    mu = np.arange(LAYER_SAMPLES) / (LAYER_SAMPLES - 1.0)
    if lobe.fresnel_mode == FRESNEL_DIELECTRIC and lobe.param_a[0] != 1.0:
        return mean_blend(lobe.roughness, mu, float(lobe.param_a[0]))
    if lobe.fresnel_mode == FRESNEL_F82:
        return mean_blend(lobe.roughness, mu, 1.0, schlick=True)
    return np.zeros(LAYER_SAMPLES)


def glossy_albedo(lobe, cos_v, model='exact') -> np.ndarray:
    """(..., 3) a constant lobe's Glossy Color towards a viewer at cos θ_v, as materials.glsl
    lobe_albedo computes it from lobe_fetch's weight (coat and textures aside)."""
    from ..scene import FRESNEL_CONDUCTOR, FRESNEL_DIELECTRIC, FRESNEL_F82
    from . import brdf as _brdf
    cos_v = np.asarray(cos_v, np.float64)
    weight = lobe.weight * multiscatter_scale(lobe, cos_v)
    s = attenuation_at(glossy_blend_curve(lobe), cos_v)[..., None]
    if lobe.fresnel_mode == FRESNEL_DIELECTRIC:
        r = lobe.param_b + (1.0 - lobe.param_b) * s
    elif lobe.fresnel_mode == FRESNEL_F82:
        r = lobe.param_a + (1.0 - lobe.param_a) * s
    elif lobe.fresnel_mode == FRESNEL_CONDUCTOR:
        r = _brdf.lobe_fresnel(FRESNEL_CONDUCTOR, lobe.param_a, lobe.param_b, np.clip(cos_v, 0.0, 1.0), model)
    else:
        r = np.ones(cos_v.shape + (3,))
    if lobe.multiscatter is not None:
        alpha = max(lobe.roughness * lobe.roughness, _brdf.MIN_ALPHA)
        weight = weight / (1.0 + attenuation_at(missing_curve(alpha), cos_v)[..., None])
    return weight * r
