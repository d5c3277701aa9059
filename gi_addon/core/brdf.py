"""GGX microfacet reflection as the shaders evaluate it (twin of shaders/brdf.glsl, same names).

Trowbridge–Reitz (GGX) distribution D(h) = α² / (π ((n·h)² (α² − 1) + 1)²), α = roughness²
(Walter et al. 2007), height-correlated Smith masking G2 = 1 / (1 + Λ(v) + Λ(l)) with
Λ(θ) = (−1 + sqrt(1 + α² tan²θ)) / 2 (Heitz 2014). `ggx_eval_cos` is the BRDF times cos(l):
weight · F(v·h) · D · G2 / (4 cos v). Lobes sharper than α² ≤ 1e-7 are perfect mirrors, as in
Cycles, and see only extended lights (direct.glsl). `lobe_fresnel` is each lobe's Fresnel by its
mode and the render's Fresnel model.
"""
from __future__ import annotations

import numpy as np

from ..scene import FRESNEL_CONDUCTOR, FRESNEL_DIELECTRIC, FRESNEL_F82, FRESNEL_NONE
from . import fresnel

# Cycles treats a GGX lobe this sharp as a perfect mirror (bsdf_microfacet: α² ≤ 1e-7).
SINGULAR_ALPHA = 3.2e-4
# Rougher lobes are evaluated with at least this α, so D and G stay finite in float32.
MIN_ALPHA = 1e-3


def ggx_d(cos_h, alpha):
    a2 = np.asarray(alpha, np.float64) ** 2
    d = np.asarray(cos_h, np.float64) ** 2 * (a2 - 1.0) + 1.0
    return a2 / (np.pi * d * d)


def ggx_lambda(cos_theta, alpha):
    c2 = np.maximum(np.asarray(cos_theta, np.float64) ** 2, 1e-12)
    t2 = (1.0 - c2) / c2
    return 0.5 * (-1.0 + np.sqrt(1.0 + np.asarray(alpha, np.float64) ** 2 * t2))


def ggx_eval_cos(weight, n_ior, k_ior, alpha, n, v, l):
    """BRDF × cos(l) (..., 3) of a conductor lobe (exact Fresnel) for unit vectors (..., 3)."""
    nl = np.sum(n * l, axis=-1)
    nv = np.sum(n * v, axis=-1)
    h = v + l
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-30)
    g2 = 1.0 / (1.0 + ggx_lambda(nv, alpha) + ggx_lambda(nl, alpha))
    f = fresnel.exact(np.clip(np.sum(v * h, axis=-1), 0.0, None)[..., None], n_ior, k_ior)
    value = weight * f * (ggx_d(np.clip(np.sum(n * h, axis=-1), 0.0, None), alpha) * g2
                          / (4.0 * np.maximum(nv, 1e-30)))[..., None]
    return np.where(((nl > 0) & (nv > 0))[..., None], value, 0.0)


def lobe_fresnel(mode, param_a, param_b, cos_theta, model='exact', fit_params=None):
    """Fresnel (..., 3) of a lobe at cos_theta (...) as brdf.glsl lobe_fresnel computes it.

    mode (gi_addon.scene FRESNEL_*) and the lobe's parameters param_a, param_b (..., 3):
    - FRESNEL_NONE (Glossy BSDF): 1;
    - FRESNEL_DIELECTRIC (Principled specular): fresnel.exact with n = param_a[0] on every
      channel, k = 0;
    - FRESNEL_CONDUCTOR, n = param_a, k = param_b, by the render's Fresnel `model`
      (quality.FRESNEL_MODELS, fixed when the program is built): 'exact'; 'schlick' with
      F0 = exact(1, n, k); 'lazanyi'; 'lazanyi_compensated' with α = 6; 'fitted' with
      `fit_params` (..., 3, P) from fresnel.fit(n, k) (computed here when not given);
    - FRESNEL_F82 (Principled metallic, Metallic BSDF F82): fresnel.f82_tint with F0 = param_a and
      edge tint = param_b.
    The formulas and their sources are in core/fresnel.py.
    """
    a = np.asarray(param_a, np.float64)
    b = np.asarray(param_b, np.float64)
    c = np.asarray(cos_theta, np.float64)[..., None]
    shape = np.broadcast_shapes(a.shape, b.shape, c.shape)
    if mode == FRESNEL_NONE:
        return np.ones(shape)
    if mode == FRESNEL_DIELECTRIC:
        return np.broadcast_to(fresnel.exact(c, a[..., :1], 0.0), shape).copy()
    if mode == FRESNEL_F82:
        return fresnel.f82_tint(c, a, b)
    if mode != FRESNEL_CONDUCTOR:
        raise ValueError(f"unknown Fresnel mode {mode!r}")
    if model == 'exact':
        return fresnel.exact(c, a, b)
    if model == 'schlick':
        return fresnel.schlick(c, fresnel.exact(1.0, a, b))
    if model == 'lazanyi':
        return fresnel.lazanyi(c, a, b)
    if model == 'lazanyi_compensated':
        return fresnel.lazanyi_compensated(c, a, b, 6.0)
    if model == 'fitted':
        params = fresnel.fit(a, b) if fit_params is None else np.asarray(fit_params, np.float64)
        return fresnel.fitted(c, params)
    raise ValueError(f"unknown Fresnel model {model!r}")
