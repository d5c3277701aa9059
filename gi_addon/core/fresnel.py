"""Fresnel reflectance of metals (complex IOR n + ik): the exact formula and its approximations.

Numpy twins of `shaders/fresnel.glsl` (docs/design.md, Method I), float64, broadcasting over arrays,
no `bpy`. `cos_theta` is the cosine of the angle between the incident direction and the surface
normal, taken on the outside (air, IOR 1); it is clamped into [0, 1] everywhere. Every function
returns F in [0, 1] and stays finite for n in [0, 1e3], k in [0, 1e2] (below 1e-6, n is read as
1e-6; the change in F is below 1e-5). The GLSL twins carry the same names with the prefix
`fresnel_`: `exact` -> `fresnel_exact`, `schlick` -> `fresnel_schlick`, `lazanyi` ->
`fresnel_lazanyi`, `lazanyi_compensation` -> `fresnel_lazanyi_compensation`,
`lazanyi_compensated` -> `fresnel_lazanyi_compensated`, `f82_tint_b` -> `fresnel_f82_tint_b`,
`f82` -> `fresnel_f82`, `f82_tint` -> `fresnel_f82_tint`, `fitted` -> `fresnel_fitted`
(`f0_from_nk` and `fit` are per-material set-up and exist only here).
"""
from __future__ import annotations

import numpy as np

# Below this n the conductor formula meets 0/0 at normal incidence (eta = 0); F changes by < 1e-5.
N_MIN = 1e-6
# cos(theta) of the F82 angle (about 81.8 degrees), where Hoffman's F82 model is pinned.
F82_COS = 1.0 / 7.0


def _cos(cos_theta):
    return np.clip(np.asarray(cos_theta, dtype=np.float64), 0.0, 1.0)


def _nk(n, k):
    return (np.maximum(np.asarray(n, dtype=np.float64), N_MIN),
            np.maximum(np.asarray(k, dtype=np.float64), 0.0))


def exact(cos_theta, n, k):
    """Unpolarised Fresnel reflectance from air onto a conductor of complex IOR eta = n + ik.

    With c = cos(theta_i), s^2 = 1 - c^2 and the complex cosine of the refracted direction
    cos(theta_t) = sqrt(1 - s^2 / eta^2) (principal root):
        r_par  = (eta c - cos_t) / (eta c + cos_t),
        r_perp = (c - eta cos_t) / (c + eta cos_t),
        F = (|r_par|^2 + |r_perp|^2) / 2.
    Source: pbrt-v4 `FrComplex` (Pharr, Jakob, Humphreys, Physically Based Rendering 4th ed.,
    section 9.3.6); Born & Wolf, Principles of Optics, 14.2. k = 0 gives the dielectric Fresnel,
    including total internal reflection for n < 1. Normal incidence gives
    ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2); grazing gives 1, except for n = 1, k = 0 (no interface),
    where both fractions are 0/0 and F = 0 is returned, its limit along theta.
    """
    c = _cos(cos_theta)
    n, k = _nk(n, k)
    eta = n + 1j * k
    # 1 - sin^2/eta^2 = ((eta^2 - 1) + c^2) / eta^2: for eta = 1 this is c^2 without the rounding
    # of 1 - (1 - c^2), so F = 0 holds down to grazing (n = 1, k = 0: no interface).
    cos_t = np.sqrt((eta * eta - 1.0) + c * c) / eta
    with np.errstate(invalid="ignore", divide="ignore"):
        num_par, den_par = eta * c - cos_t, eta * c + cos_t
        num_perp, den_perp = c - eta * cos_t, c + eta * cos_t
        r2_par = np.where(np.abs(den_par) > 0, np.abs(num_par) ** 2 / np.abs(den_par) ** 2, 0.0)
        r2_perp = np.where(np.abs(den_perp) > 0, np.abs(num_perp) ** 2 / np.abs(den_perp) ** 2, 0.0)
    return np.clip(0.5 * (r2_par + r2_perp), 0.0, 1.0)


def f0_from_nk(n, k):
    """Normal-incidence reflectance F0 = ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2) (= exact(1, n, k)).

    The base colour that Blender's F82 mode (and Schlick) is fed for a measured metal.
    """
    n, k = _nk(n, k)
    return ((n - 1.0) ** 2 + k * k) / ((n + 1.0) ** 2 + k * k)


def schlick(cos_theta, f0):
    """Schlick's approximation F = F0 + (1 - F0)(1 - cos theta)^5.

    Source: C. Schlick, "An Inexpensive BRDF Model for Physically-based Rendering", Computer
    Graphics Forum 13(3), 1994.
    """
    s = 1.0 - _cos(cos_theta)
    f0 = np.asarray(f0, dtype=np.float64)
    return np.clip(f0 + (1.0 - f0) * s ** 5, 0.0, 1.0)


def lazanyi(cos_theta, n, k):
    """Schlick's form rescaled for a conductor: exact at 0 and 90 degrees.

    F_S = [(n - 1)^2 + 4n(1 - cos theta)^5 + k^2] / [(n + 1)^2 + k^2]
        = F0 + (1 - F0)(1 - cos theta)^5 with F0 = f0_from_nk(n, k).
    Source: I. Lazányi, L. Szirmay-Kalos, "Fresnel term approximations for metals", WSCG 2005
    (short papers).
    """
    s = 1.0 - _cos(cos_theta)
    n, k = _nk(n, k)
    return np.clip(((n - 1.0) ** 2 + 4.0 * n * s ** 5 + k * k) / ((n + 1.0) ** 2 + k * k), 0.0, 1.0)


def lazanyi_compensation(n, k, alpha=6.0):
    """Coefficient a of the compensated Lazányi-Schlick model, from its boundary conditions.

    The model is F = F_S(theta) - a cos(theta) (1 - cos(theta))^alpha. The correction term
    g(c) = c (1 - c)^alpha vanishes at c = 1 and c = 0, so F(0 deg) = F0 and F(90 deg) = 1 stay
    exact whatever a is. g'(c) = (1 - c)^(alpha - 1) (1 - (1 + alpha) c) = 0 puts its peak at
    c_bar = 1 / (1 + alpha), where the model is made exact: F_S(c_bar) - a g(c_bar) = F(c_bar), so
        a = [F_S(c_bar) - F(c_bar)] / [c_bar (1 - c_bar)^alpha],  F the exact conductor Fresnel.
    Source: Lazányi & Szirmay-Kalos, WSCG 2005; with alpha = 6, c_bar = 1/7 (about 81.8 degrees),
    the same pin point as Hoffman's F82 model.
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    c_bar = 1.0 / (1.0 + alpha)
    return (lazanyi(c_bar, n, k) - exact(c_bar, n, k)) / (c_bar * (1.0 - c_bar) ** alpha)


def lazanyi_compensated(cos_theta, n, k, alpha=6.0, a=None):
    """Lazányi-Schlick with its error compensated: F = F_S(theta) - a cos(theta)(1 - cos theta)^alpha.

    a defaults to lazanyi_compensation(n, k, alpha) (see there for the derivation); a renderer
    computes it once per material and passes it in.
    Source: Lazányi & Szirmay-Kalos, "Fresnel term approximations for metals", WSCG 2005.
    """
    c = _cos(cos_theta)
    if a is None:
        a = lazanyi_compensation(n, k, alpha)
    return np.clip(lazanyi(c, n, k) - a * c * (1.0 - c) ** alpha, 0.0, 1.0)


def f82_tint_b(f0, tint):
    """Cycles' precomputed B of the F82-tint model, from base colour F0 and edge tint.

    Requiring F(cos = 1/7) = tint * F_Schlick(1/7) in F = F_Schlick - B cos (1 - cos)^6 gives
        B = F_Schlick(1/7) * 7 / (6/7)^6 * (1 - tint),  F_Schlick(1/7) = F0 + (1 - F0)(6/7)^5.
    Source: N. Hoffman, "Fresnel Equations Considered Harmful", EGSR 2019 Workshop on Material
    Appearance Modeling; the tint form of Kutz, Hasan, Edmondson, "Novel aspects of the Adobe
    Standard Material", 2021; as written in Cycles
    `fresnel_f82tint_B` (intern/cycles/kernel/closure/bsdf_util.h), which also sets B = 0 for
    tint = 1 exactly, as this formula does.
    """
    f0 = np.asarray(f0, dtype=np.float64)
    tint = np.asarray(tint, dtype=np.float64)
    f = 6.0 / 7.0
    f5 = f ** 5
    return (f0 + (1.0 - f0) * f5) * (7.0 / (f5 * f)) * (1.0 - tint)


def f82(cos_theta, f0, b):
    """The F82 metal model F = clamp(F0 + (1 - F0)(1 - c)^5 - B c (1 - c)^6, 0, 1).

    Source: Cycles `fresnel_f82` (intern/cycles/kernel/closure/bsdf_util.h), B from f82_tint_b.
    """
    c = _cos(cos_theta)
    s = 1.0 - c
    s5 = s ** 5
    f0 = np.asarray(f0, dtype=np.float64)
    return np.clip(f0 + (1.0 - f0) * s5 - np.asarray(b, dtype=np.float64) * c * s5 * s, 0.0, 1.0)


def f82_tint(cos_theta, f0, tint):
    """Blender's F82-tint metal Fresnel (Principled BSDF metallic, Metallic BSDF in F82 mode).

    F = clamp(F_Schlick(c) - B c (1 - c)^6, 0, 1), B = f82_tint_b(F0, tint): the user's base
    colour is F0 and edge tint scales Schlick's value at cos = 1/7. Exactly Cycles' computation.
    """
    return f82(cos_theta, f0, f82_tint_b(f0, tint))


# Angles the per-material minimax fit is taken over: uniform in theta on [0, 90] degrees.
_FIT_COS_THETA = np.cos(np.linspace(0.0, 0.5 * np.pi, 1025))
FIT_PARAMS = 4


def fit(n, k, iterations=100):
    """Per-channel parameters (..., 4) of `fitted`, a minimax fit of exact(., n, k) over all angles.

    The model is linear in its parameters, so the minimax (Chebyshev) fit over 1025 angles uniform
    in theta is found by Lawson's iteratively reweighted least squares: solve the weighted least
    squares problem, multiply each angle's weight by its absolute error, renormalise, repeat; the
    weights concentrate on the equioscillation points and the solution tends to the minimax one.
    Source: C. L. Lawson, "Contributions to the theory of linear least maximum approximation",
    PhD thesis, UCLA, 1961; see also Rice & Usow, Math. Comp. 22 (1968).
    Done once per material (n, k per RGB channel broadcast over the leading axes).
    """
    n, k = _nk(n, k)
    n, k = np.broadcast_arrays(n, k)
    c = _FIT_COS_THETA
    s5 = (1.0 - c) ** 5
    # Columns of the linear model F - s^5 = f0 (1 - s^5) + q1 s^5 c + q2 s^5 c^2 + q3 s^5 c^3.
    basis = np.stack([1.0 - s5, s5 * c, s5 * c * c, s5 * c ** 3], axis=-1)       # (M, 4)
    target = exact(c, n[..., None], k[..., None]) - s5                              # (..., M)
    weights = np.full(target.shape, 1.0 / c.size)
    params = np.zeros(target.shape[:-1] + (FIT_PARAMS,))
    for _ in range(iterations):
        normal = np.einsum("...m,mi,mj->...ij", weights, basis, basis)
        rhs = np.einsum("...m,mi,...m->...i", weights, basis, target)
        params = np.linalg.solve(normal + 1e-15 * np.eye(FIT_PARAMS), rhs[..., None])[..., 0]
        error = np.abs(params @ basis.T - target)
        weights = weights * error
        # A floor keeps every angle in play (weights would otherwise underflow to exactly 0).
        weights = np.maximum(weights / weights.sum(axis=-1, keepdims=True), 1e-12)
        weights /= weights.sum(axis=-1, keepdims=True)
    return params


def fitted(cos_theta, params):
    """Our per-material fitted Fresnel: a Schlick-like curve with a fitted grazing polynomial.

    With s = 1 - cos theta and params = (f0, q1, q2, q3) from `fit`:
        F = f0 + s^5 [(1 - f0) + c (q1 + c (q2 + c q3))].
    F(90 deg) = 1 always; f0 is fitted along with the q's (it lands within the error bound of the
    exact F0). The s^5 c^j terms are the dip below Schlick near grazing that metals show
    (Lazányi & Szirmay-Kalos's c (1 - c)^alpha correction with a cubic instead of a constant), so
    cost stays at a Horner cubic on top of Schlick. Over the ten preset metals' RGB channels the
    worst error is about 0.002 (bench/results/fresnel.md); it is meant for metals (k >= 1), not
    for dielectrics, whose sharp grazing rise a cubic does not follow.
    """
    c = _cos(cos_theta)
    params = np.asarray(params, dtype=np.float64)
    f0, q1, q2, q3 = (params[..., i] for i in range(FIT_PARAMS))
    s = 1.0 - c
    s5 = s ** 5
    return np.clip(f0 + s5 * ((1.0 - f0) + c * (q1 + c * (q2 + c * q3))), 0.0, 1.0)
