"""GGX microfacet reflection as the shaders evaluate it (twin of shaders/brdf.glsl, same names).

Trowbridge–Reitz (GGX) distribution D(h) = α² / (π ((n·h)² (α² − 1) + 1)²), α = roughness²
(Walter et al. 2007), height-correlated Smith masking G2 = 1 / (1 + Λ(v) + Λ(l)) with
Λ(θ) = (−1 + sqrt(1 + α² tan²θ)) / 2 (Heitz 2014). `ggx_eval_cos` is the BRDF times cos(l):
weight · F(v·h) · D · G2 / (4 cos v). Lobes sharper than α² ≤ 1e-7 are perfect mirrors, as in
Cycles, and see only extended lights (direct.glsl). `lobe_fresnel` is each lobe's Fresnel by its
mode and the render's Fresnel model.

`ggx_cap_integral` is a lobe integrated over a spherical cap of the sky (a glossy cluster, the
disc of a light): ∫_cap D G2 / (4 cos v) dl, without Fresnel. With h the half vector,
dl = 4 (v·h) dh turns it into ∫ D(h) (n·h) · B(h) dh with B = G2 (v·h) / ((n·v)(n·h)), and
 - the GGX mass P = ∫_region D(h)(n·h) dh of the half vectors that reflect v into the cap is
   exact up to a polygon: GGX is the cosine distribution stretched by α in slope space (Walter
   et al. 2007; the linear-transform view of Heitz et al. 2016), and a stretch maps great circles
   to great circles, so the cap's polygon (CAP_VERTICES, area-preserving, clipped at the
   horizon, each edge cut in CAP_SUBDIVISIONS so its image stays close to a great circle),
   mapped to half vectors and stretched to (h_t/α, h_b/α, h_n), has P = its projected solid
   angle / π (Lambert's formula);
 - B, which varies slowly, is its mean over the lobe's mass in the cap, estimated from two
   sets of points: LOBE_SAMPLES fixed samples of the lobe itself (Hammersley half vectors drawn
   from D(h)(n·h), the same for every cap of a shaded point, so a cap holding much of the lobe
   gets the lobe's own mean), and, counting as POINTS_WEIGHT of them, the lobe-weighted mean
   over a few points of the cap: the point nearest the reflected direction, the centre, the
   point nearest the normal (so a cap mostly below the horizon still has one above it), and
   CAP_RING points at CAP_RING_RADIUS·σ (what a cap too small to hold any sample relies on).
A lobe narrower than the cap is thus integrated over it, not point-sampled: its whole mass
counts where the cap holds it. 'point' integration (the comparison) evaluates the lobe at the
cap's centre times the cap's irradiance (exact for a cap much smaller than the lobe).
"""
from __future__ import annotations

import functools

import numpy as np

from ..scene import FRESNEL_CONDUCTOR, FRESNEL_DIELECTRIC, FRESNEL_F82, FRESNEL_NONE
from . import fresnel
from .cubemap import orthonormal_basis

# Cycles treats a GGX lobe this sharp as a perfect mirror (bsdf_microfacet: α² ≤ 1e-7).
SINGULAR_ALPHA = 3.2e-4
# Rougher lobes are evaluated with at least this α, so D and G stay finite in float32.
MIN_ALPHA = 1e-3
# A spherical cap as the lobe integral sees it (ggx_cap_integral).
CAP_VERTICES = 8
CAP_SUBDIVISIONS = 3
POLYGON_SUBDIVISIONS = 8   # a light's polygon edge, which may span most of the sky, in pieces
# A mass edge's piece is halved, at most this many times, while its ends' stretched half vectors
# are more than MASS_REFINE_ANGLE radians apart (ggx_polygon_mass).
MASS_REFINE_ROUNDS = 4
MASS_REFINE_ANGLE = 0.5
MASS_REFINE_COS = float(np.cos(MASS_REFINE_ANGLE))
POLYGON_GRID = 4           # the grid over a light (B's mean): POLYGON_GRID² points
ELLIPSE_VERTICES = 8       # an ellipse's polygon, of its area, for its GGX mass
CAP_RING = 6
CAP_RING_RADIUS = 0.6
CAP_INTEGRATIONS = ("lobe", "point")
HORIZON_EPS = 1e-6
LOBE_SAMPLES = 16
POINTS_WEIGHT = 1.0
# A cap farther from the reflected direction than the lobe's reach (lobe_reach) holds none of
# it: the half vectors beyond tan θ_h = LOBE_REACH·α are 1/(1 + LOBE_REACH²) of the lobe's mass.
LOBE_REACH = 10.0
# The directional albedo table (ggx_albedo): ALBEDO_SIZE² cells over (α, cos v), each integrated
# over ALBEDO_GRID² midpoints of the lobe's samples.
ALBEDO_SIZE = 32
ALBEDO_GRID = 96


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
    - FRESNEL_DIELECTRIC (Principled specular, coat): F0' + (1 − F0') s, F0' = param_b (F0 ×
      Specular Tint) and s = clamp((F − F0) / (1 − F0), 0, 1), F the real Fresnel
      (fresnel.exact, n = param_a[0], k = 0) and F0 its value at normal incidence: Cycles'
      generalized Schlick of negative exponent (the real Fresnel when param_b = F0);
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
        eta = a[..., :1]
        f0 = ((eta - 1.0) / (eta + 1.0)) ** 2
        s = np.clip((fresnel.exact(c, eta, 0.0) - f0) / np.maximum(1.0 - f0, 1e-12), 0.0, 1.0)
        return np.broadcast_to(b + (1.0 - b) * s, shape).copy()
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


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _unit(a):
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-30)


def ggx_bracket(alpha, n, v, l):
    """B = G2 (v·h) / ((n·v)(n·h)) (...) for directions l (..., 3): the factor of the lobe
    integral over half vectors; 0 where l or v is below the horizon."""
    nl, nv = _dot(n, l), _dot(n, v)
    h = _unit(v + l)
    g2 = 1.0 / (1.0 + ggx_lambda(nv, alpha) + ggx_lambda(nl, alpha))
    value = g2 * _dot(v, h) / (np.maximum(nv, 1e-4) * np.maximum(_dot(n, h), 1e-4))
    return np.where((nl > 0.0) & (nv > 0.0), value, 0.0)


def ggx_lobe_density(alpha, n, v, l):
    """D(h) (n·h) / (4 v·h) (...): the density over l of the directions the lobe reflects v to."""
    h = _unit(v + l)
    d = ggx_d(np.clip(_dot(n, h), 0.0, None), alpha) * np.clip(_dot(n, h), 0.0, None)
    return np.where(_dot(n, l) > 0.0, d / (4.0 * np.maximum(np.abs(_dot(v, h)), 1e-4)), 0.0)


def cap_nearest(c, cos_s, sin_s, r):
    """The point (..., 3) of a cap (centre c, angular radius σ) nearest the direction r."""
    cos_rc = _dot(r, c)
    side = r - c * cos_rc[..., None]
    side_len = np.linalg.norm(side, axis=-1)
    inside = cos_rc >= cos_s
    edge = cos_s[..., None] * c + sin_s[..., None] * side / np.maximum(side_len, 1e-30)[..., None]
    return np.where(inside[..., None], r, np.where((side_len > 1e-12)[..., None], edge, c))


def cap_polygon(c, cos_s, sin_s):
    """(..., CAP_VERTICES, 3) unit vertices of the polygon standing in for a cap: on a circle
    about c whose tangent-plane radius is scaled so the polygon keeps the disc's area."""
    k = CAP_VERTICES
    scale = np.sqrt(2.0 * np.pi / (k * np.sin(2.0 * np.pi / k)))
    norm = 1.0 / np.sqrt(np.maximum(cos_s * cos_s + scale * scale * sin_s * sin_s, 1e-30))
    cos_sp, sin_sp = cos_s * norm, scale * sin_s * norm
    u, w = orthonormal_basis(c)
    phi = 2.0 * np.pi * np.arange(k) / k
    ring = np.cos(phi)[:, None] * u[..., None, :] + np.sin(phi)[:, None] * w[..., None, :]
    return cos_sp[..., None, None] * c[..., None, :] + sin_sp[..., None, None] * ring


def _clip_horizon(poly, n, middle):
    """A convex polygon (..., k, 3) clipped at the plane ⟂ n: (..., 3k, 3) slots and which hold
    a vertex. Where the polygon leaves the upper side, the middle of the horizon's arc inside it
    follows the crossing, so the horizon edge that closes the clipped polygon runs through it in
    two arcs of less than 90° each: the short way from where it leaves to where it comes back
    (a convex polygon in a hemisphere meets the horizon in an arc under 180°; the other way
    round, through the horizon point nearest its centre, took a large light's outside for its
    inside), or through `middle` (..., 3) where the two are opposite (a hemisphere's cap).
    Empty slots are filled with the vertex before them (cyclically), so every edge between
    slots is an edge of the clipped polygon or has length 0."""
    a = poly
    b = np.roll(poly, -1, axis=-2)
    # A vertex on the horizon up to rounding (a hemisphere's) counts as above it.
    ha, hb = _dot(a, n[..., None, :]) + HORIZON_EPS, _dot(b, n[..., None, :]) + HORIZON_EPS
    keep = ha >= 0.0
    cross = keep != (hb >= 0.0)
    t = (ha / np.where(cross, ha - hb, 1.0))[..., None]
    crossing = a + (b - a) * t
    ends = np.where(cross[..., None], crossing, 0.0).sum(axis=-2)
    ends = ends - n * _dot(ends, n)[..., None]
    length = np.linalg.norm(ends, axis=-1, keepdims=True)
    middle = np.where(length > 1e-6, ends / np.maximum(length, 1e-30), middle)
    mid = np.broadcast_to(middle[..., None, :], a.shape)
    k = poly.shape[-2]
    slots = np.stack([a, crossing, mid], axis=-2).reshape(poly.shape[:-2] + (3 * k, 3))
    valid = np.stack([keep, cross, cross & keep], axis=-1).reshape(poly.shape[:-2] + (3 * k,))
    index = np.where(valid, np.arange(valid.shape[-1]), -1)
    filled = np.maximum.accumulate(index, axis=-1)
    filled = np.maximum(np.where(filled < 0, filled[..., -1:], filled), 0)
    return np.take_along_axis(slots, filled[..., None], axis=-2), valid


def horizon_middle(n, c):
    """The point of the horizon of n nearest the direction c (any horizon point if c = ±n)."""
    m = c - n * _dot(c, n)[..., None]
    t, _ = orthonormal_basis(n)
    return np.where((np.linalg.norm(m, axis=-1) > 1e-9)[..., None], _unit(m), t)


def ggx_cap_mass(alpha, n, v, c, cos_s, sin_s):
    """P (...): the GGX mass of the half vectors reflecting v into the cap, n·l > 0 (module
    docstring)."""
    return ggx_polygon_mass(alpha, n, v, cap_polygon(c, cos_s, sin_s), c, CAP_SUBDIVISIONS)


def ggx_polygon_mass(alpha, n, v, poly, c, subdivisions: int):
    """P (...): the GGX mass of the half vectors reflecting v into a convex spherical polygon
    (unit vertices poly (..., k, 3), either winding, about the direction c), n·l > 0: each of
    its edges mapped to the lobe's stretched half vectors in `subdivisions` pieces, a piece
    halved (at most MASS_REFINE_ROUNDS times) while its ends lie more than MASS_REFINE_ANGLE
    apart there. Near a narrow lobe's reflected direction the image turns fast: a cap holding
    it at a grazing view lost up to 0.92 of its mass with the pieces of equal length."""
    slots, valid = _clip_horizon(poly, n, horizon_middle(n, c))
    shape, k = slots.shape[:-2], slots.shape[-2]
    count = int(np.prod(shape, dtype=np.int64))
    a = slots.reshape(count, k, 3)
    b = np.roll(slots, -1, axis=-2).reshape(count, k, 3)
    t, bt = orthonormal_basis(np.broadcast_to(n, shape + (3,)))
    frame = np.stack([t, bt, np.broadcast_to(n, shape + (3,))], axis=-2).reshape(count, 3, 3)
    vs = np.broadcast_to(v, shape + (3,)).reshape(count, 3)
    scale = np.stack([1.0 / np.broadcast_to(np.asarray(alpha, np.float64), shape).reshape(count)] * 2
                     + [np.ones(count)], axis=-1)
    fine = subdivisions << MASS_REFINE_ROUNDS          # a piece's ends, in fine steps of an edge

    def stretched(e, j, i):
        """The stretched half vector of edge j of element e at fine step i."""
        f = (i / fine)[:, None]
        h = _unit(vs[e] + _unit(a[e, j] * (1.0 - f) + b[e, j] * f))
        return _unit(np.einsum("mij,mj->mi", frame[e], h) * scale[e])

    e, j = (x.reshape(-1) for x in np.meshgrid(np.arange(count), np.arange(k), indexing="ij"))
    e, j = np.repeat(e, subdivisions), np.repeat(j, subdivisions)
    i0 = np.tile(np.arange(subdivisions) << MASS_REFINE_ROUNDS, count * k)
    i1 = i0 + (1 << MASS_REFINE_ROUNDS)
    p0, p1 = stretched(e, j, i0), stretched(e, j, i1)
    total = np.zeros(count)
    for level in range(MASS_REFINE_ROUNDS + 1):
        done = (_dot(p0, p1) >= MASS_REFINE_COS) | (level == MASS_REFINE_ROUNDS)
        total += np.bincount(e[done], lambert_edges(p0[done], p1[done])[..., 2], minlength=count)
        split = ~done
        if not split.any():
            break
        e, j, i0, i1, p0, p1 = (x[split] for x in (e, j, i0, i1, p0, p1))
        im = (i0 + i1) // 2
        pm = stretched(e, j, im)
        e, j = np.concatenate([e, e]), np.concatenate([j, j])
        i0, i1 = np.concatenate([i0, im]), np.concatenate([im, i1])
        p0, p1 = np.concatenate([p0, pm]), np.concatenate([pm, p1])
    mass = (np.abs(0.5 * total) / np.pi).reshape(shape)
    return np.where(valid[..., 0::3].any(axis=-1), np.clip(mass, 0.0, 1.0), 0.0)


def lambert_edges(p, q):
    """Each edge's term (..., 3) of Lambert's formula, θ normalize(p × q) for unit p, q (...,
    3), θ the angle between them (0 for an edge of no length): half their sum over a polygon's
    edges is ∫ l dω over it (lambert_edge in caps.glsl)."""
    cr = np.cross(p, q)
    s = np.linalg.norm(cr, axis=-1)
    theta = np.arctan2(s, _dot(p, q))
    return np.where((s > 1e-12)[..., None], (theta / np.maximum(s, 1e-30))[..., None] * cr, 0.0)


def _arc_nearest(a, b, r):
    """The point (..., 3) of the great-circle arc from unit a to unit b (..., 3) nearest unit r."""
    w = np.cross(a, b)
    w = w / np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), 1e-30)
    p = r - w * _dot(r, w)[..., None]
    p = p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-30)
    on_arc = (_dot(np.cross(a, p), w) >= 0.0) & (_dot(np.cross(p, b), w) >= 0.0)
    ends = np.where((_dot(a, r) >= _dot(b, r))[..., None], a, b)
    return np.where(on_arc[..., None], p, ends)


def polygon_nearest(poly, inside_r, r):
    """The point (..., 3) of a convex spherical polygon (unit vertices (..., k, 3)) nearest the
    unit direction r (..., 3): r itself where it lies inside (inside_r), else the nearest point
    of its edges."""
    nxt = np.roll(poly, -1, axis=-2)
    near = _arc_nearest(poly, nxt, r[..., None, :])                    # (..., k, 3)
    best = np.argmax(_dot(near, r[..., None, :]), axis=-1)
    edge = np.take_along_axis(near, best[..., None, None], axis=-2)[..., 0, :]
    return np.where(inside_r[..., None], r, edge)


def polygon_holds(poly, l):
    """Whether unit directions l (..., M, 3) lie inside a convex spherical polygon (unit
    vertices (..., k, 3), either winding): on one side of every edge's plane."""
    nxt = np.roll(poly, -1, axis=-2)
    w = np.cross(poly, nxt)                                              # (..., k, 3)
    side = np.einsum('...kc,...mc->...mk', w, l)
    return np.all(side >= 0.0, axis=-1) | np.all(side <= 0.0, axis=-1)


def ggx_polygon_integral(alpha, n, v, rel, grid, facing, samples=None):
    """∫ D G2 / (4 n·v) dl (...) of a GGX lobe over a convex planar light seen from the shaded
    point, without Fresnel, and the direction (..., 3) to take the Fresnel at (the light's point
    nearest the mirror direction). The light: its polygon rel (..., k, 3) (vertices relative to
    the point, in order; at most MASS_VERTICES), points of it that each stand for the same area
    grid (..., G, 3) (relative too) and its plane's normal facing (..., 3). As the cap integral
    (module docstring) with the polygon for the cap: its GGX mass mapped to half vectors, exact
    up to the edges' subdivision (POLYGON_SUBDIVISIONS), times B's mean over the lobe's mass in
    it, from the lobe samples inside it and the grid's points weighted by the lobe's density and
    their solid angle, counted as the grid's effective number of points, (Σw)² / Σw², times the
    share of the lobe's mass the grid found (one point where a narrow lobe falls near one, none
    where it falls between them, all where a wide lobe spans the light). A cap of the light's
    solid angle loses the lobe where it falls near the light's edge, as on a floor just under a
    large light."""
    n, v = np.asarray(n, np.float64), np.asarray(v, np.float64)
    alpha = np.asarray(alpha, np.float64)
    poly = _unit(np.asarray(rel, np.float64))
    c = _unit(poly.sum(axis=-2))
    r = 2.0 * _dot(n, v)[..., None] * n - v
    rep = polygon_nearest(poly, polygon_holds(poly, r[..., None, :])[..., 0], r)
    beyond = np.arccos(np.clip(_dot(rep, r), -1.0, 1.0)) > lobe_reach(alpha)
    pts = np.asarray(grid, np.float64)
    facing = np.broadcast_to(np.asarray(facing, np.float64), pts.shape[:-2] + (3,))
    dist2 = np.maximum(_dot(pts, pts), 1e-30)
    l = pts / np.sqrt(dist2)[..., None]
    nb, vb = n[..., None, :], v[..., None, :]
    w = (ggx_lobe_density(alpha[..., None], nb, vb, l) * np.abs(_dot(l, facing[..., None, :])) / dist2)
    bracket = ggx_bracket(alpha[..., None], nb, vb, l)
    total = w.sum(axis=-1)
    grid_mean = np.where(total > 0.0, (w * bracket).sum(axis=-1) / np.maximum(total, 1e-300), 0.0)
    mass = ggx_polygon_mass(alpha, n, v, poly, c, POLYGON_SUBDIVISIONS)
    found = np.clip(total / np.maximum(mass, 1e-30), 0.0, 1.0)
    grid_count = np.where(total > 0.0, total * total / np.maximum((w * w).sum(axis=-1), 1e-300), 0.0) * found
    ls, bs = samples if samples is not None else lobe_samples(alpha, n, v)
    inside = polygon_holds(poly, ls) & (bs > 0.0)
    held = inside.sum(axis=-1)
    mean = np.where(held + grid_count > 0.0,
                    (np.where(inside, bs, 0.0).sum(axis=-1) + grid_count * grid_mean)
                    / np.maximum(held + grid_count, 1e-30), 0.0)
    return np.where(beyond, 0.0, mass * mean), rep


def hammersley(count: int) -> np.ndarray:
    """(count, 2) Hammersley points ((i + ½)/N, the radical inverse of i in base 2)."""
    i = np.arange(count, dtype=np.uint32)
    r = i.copy()
    r = ((r << 16) | (r >> 16)) & 0xFFFFFFFF
    r = ((r & 0x55555555) << 1) | ((r & 0xAAAAAAAA) >> 1)
    r = ((r & 0x33333333) << 2) | ((r & 0xCCCCCCCC) >> 2)
    r = ((r & 0x0F0F0F0F) << 4) | ((r & 0xF0F0F0F0) >> 4)
    r = ((r & 0x00FF00FF) << 8) | ((r & 0xFF00FF00) >> 8)
    return np.stack([(i + 0.5) / count, r.astype(np.float64) * 2.3283064365386963e-10], axis=-1)


def ggx_sample_half(alpha, xi):
    """Half vectors (..., 3) in the normal's frame (z = n) drawn from D(h)(n·h) at points xi
    (..., 2) of the unit square."""
    a2 = np.asarray(alpha, np.float64) ** 2
    x1, x2 = xi[..., 0], xi[..., 1]
    cos_h = np.sqrt((1.0 - x1) / (1.0 + (a2 - 1.0) * x1))
    sin_h = np.sqrt(np.maximum(1.0 - cos_h * cos_h, 0.0))
    phi = 2.0 * np.pi * x2
    return np.stack([sin_h * np.cos(phi), sin_h * np.sin(phi), cos_h], axis=-1)


def lobe_samples(alpha, n, v):
    """The lobe's LOBE_SAMPLES fixed samples at a shaded point: directions l (..., M, 3) and
    their B (..., M), 0 below the horizon."""
    n, v = np.asarray(n, np.float64), np.asarray(v, np.float64)
    t, b = orthonormal_basis(n)
    h_local = ggx_sample_half(np.asarray(alpha, np.float64)[..., None], hammersley(LOBE_SAMPLES))
    h = (t[..., None, :] * h_local[..., 0:1] + b[..., None, :] * h_local[..., 1:2]
         + n[..., None, :] * h_local[..., 2:3])
    l = 2.0 * _dot(v[..., None, :], h)[..., None] * h - v[..., None, :]
    return l, ggx_bracket(np.asarray(alpha, np.float64)[..., None], n[..., None, :], v[..., None, :], l)


@functools.lru_cache(maxsize=None)
def albedo_table() -> np.ndarray:
    """(ALBEDO_SIZE, ALBEDO_SIZE) float32: the GGX lobe's directional albedo without Fresnel,
    ∫ D G2 / (4 n·v) dl over the upper hemisphere, at α = i/(N − 1) (rows, at least MIN_ALPHA)
    and cos v = (j + ½)/N (columns): the mean of B over half vectors drawn from D(h)(n·h) at a grid of midpoints
    (below the horizon B is 0). The shaders read it as a texture (ggx_albedo_lut)."""
    size, grid = ALBEDO_SIZE, ALBEDO_GRID
    centres = (np.arange(size) + 0.5) / size
    alphas = np.arange(size) / (size - 1.0)
    g = (np.arange(grid) + 0.5) / grid
    xi = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    # ggx_bracket with n = z and v = (sin, 0, cos), written out by component: the same
    # operations in the same order as the vector form (so the same table to the bit), without
    # its reductions over axes of 3, which made this 2.4 s of every process's first frame.
    sin_v, cos_v = np.sqrt(1.0 - centres ** 2)[:, None], centres[:, None]
    table = np.zeros((size, size))
    for i, alpha in enumerate(np.maximum(alphas, MIN_ALPHA)):
        hx, hy, hz = (c[None] for c in ggx_sample_half(alpha, xi).T)
        twice = 2.0 * (hx * sin_v + hy * 0.0 + hz * cos_v)
        lx, ly, lz = twice * hx - sin_v, twice * hy - 0.0, twice * hz - cos_v
        wx, wy, wz = sin_v + lx, 0.0 + ly, cos_v + lz
        length = np.maximum(np.sqrt(wx * wx + wy * wy + wz * wz), 1e-30)
        ux, uy, uz = wx / length, wy / length, wz / length
        g2 = 1.0 / (1.0 + ggx_lambda(cos_v, alpha) + ggx_lambda(lz, alpha))
        value = g2 * (sin_v * ux + 0.0 * uy + cos_v * uz) / (np.maximum(cos_v, 1e-4) * np.maximum(uz, 1e-4))
        table[i] = np.where((lz > 0.0) & (cos_v > 0.0), value, 0.0).mean(axis=-1)
    return table.astype(np.float32)


def ggx_albedo(alpha, cos_v):
    """The directional albedo without Fresnel (...): albedo_table read bilinearly, clamped to
    its rows and cell centres (twin of ggx_albedo in caps.glsl)."""
    table = albedo_table().astype(np.float64)
    size = table.shape[0]
    a = np.clip(np.asarray(alpha, np.float64) * (size - 1.0), 0.0, size - 1.0)
    m = np.clip(np.asarray(cos_v, np.float64) * size - 0.5, 0.0, size - 1.0)
    a0, m0 = np.minimum(np.floor(a).astype(int), size - 2), np.minimum(np.floor(m).astype(int), size - 2)
    fa, fm = a - a0, m - m0
    top = table[a0, m0] * (1 - fm) + table[a0, m0 + 1] * fm
    bottom = table[a0 + 1, m0] * (1 - fm) + table[a0 + 1, m0 + 1] * fm
    return top * (1 - fa) + bottom * fa


def lobe_reach(alpha):
    """The angle (...) from the reflected direction beyond which a GGX lobe is negligible:
    twice the half-vector angle where tan θ_h = LOBE_REACH·α."""
    return 2.0 * np.arctan(LOBE_REACH * np.asarray(alpha, np.float64))


def ggx_cap_integral(alpha, n, v, c, sin2_s, integration="lobe", samples=None):
    """∫_cap D G2 / (4 n·v) dl (...) of a GGX lobe over caps (centre c (..., 3), sin²σ (...),
    σ ≤ 90°), without Fresnel, and the direction (..., 3) to take the Fresnel at (module
    docstring). integration 'lobe' or 'point'. samples: lobe_samples(alpha, n, v) if already
    made (they depend on the shaded point only, not on the cap)."""
    n, v, c = (np.asarray(a, np.float64) for a in (n, v, c))
    alpha = np.asarray(alpha, np.float64)
    s2 = np.clip(np.asarray(sin2_s, np.float64), 0.0, 1.0)
    sin_s, cos_s = np.sqrt(s2), np.sqrt(1.0 - s2)
    shape = np.broadcast_shapes(n.shape, v.shape, c.shape, s2.shape + (3,), alpha.shape + (3,))
    n, v, c = (np.broadcast_to(a, shape) for a in (n, v, c))
    sin_s, cos_s = (np.broadcast_to(a, shape[:-1]) for a in (sin_s, cos_s))
    alpha = np.broadcast_to(alpha, shape[:-1])
    r = 2.0 * _dot(n, v)[..., None] * n - v
    # Caps beyond the lobe's reach hold none of it (the shaders skip them).
    beyond = (np.arctan2(np.linalg.norm(np.cross(c, r), axis=-1), _dot(c, r))
              - np.arctan2(sin_s, cos_s)) > lobe_reach(alpha)
    if integration == "point":
        from .lights import cap_irradiance
        nc = _dot(n, c)
        # density × B = D G2 / (4 n·v): the lobe at the centre, per unit of cos(l).
        value = ggx_lobe_density(alpha, n, v, c) * ggx_bracket(alpha, n, v, c)
        return value / np.maximum(nc, 1e-4) * cap_irradiance(nc, s2), c
    if integration != "lobe":
        raise ValueError(f"unknown cap integration {integration!r}; choose one of {', '.join(CAP_INTEGRATIONS)}")
    rep = cap_nearest(c, cos_s, sin_s, r)
    u, w = orthonormal_basis(c)
    ring_angle = CAP_RING_RADIUS * np.arctan2(sin_s, cos_s)
    points = [rep, c, cap_nearest(c, cos_s, sin_s, n)]
    for i in range(CAP_RING):
        phi = 2.0 * np.pi * i / CAP_RING
        points.append(np.cos(ring_angle)[..., None] * c + np.sin(ring_angle)[..., None]
                      * (np.cos(phi) * u + np.sin(phi) * w))
    pts = np.stack(points, axis=-2)
    nb, vb = n[..., None, :], v[..., None, :]
    weight = ggx_lobe_density(alpha[..., None], nb, vb, pts)
    bracket = ggx_bracket(alpha[..., None], nb, vb, pts)
    total = weight.sum(axis=-1)
    near = np.where(total > 0.0, (weight * bracket).sum(axis=-1) / np.maximum(total, 1e-300), 0.0)
    l, b = samples if samples is not None else lobe_samples(alpha, n, v)
    l, b = np.broadcast_to(l, shape[:-1] + l.shape[-2:]), np.broadcast_to(b, shape[:-1] + b.shape[-1:])
    inside = (_dot(l, c[..., None, :]) >= cos_s[..., None]) & (b > 0.0)
    held = inside.sum(axis=-1)
    weight_near = np.where(total > 0.0, POINTS_WEIGHT, 0.0)
    mean = np.where(held + weight_near > 0.0,
                    (np.where(inside, b, 0.0).sum(axis=-1) + weight_near * near)
                    / np.maximum(held + weight_near, 1e-30), 0.0)
    return np.where(beyond, 0.0, ggx_cap_mass(alpha, n, v, c, cos_s, sin_s) * mean), rep
