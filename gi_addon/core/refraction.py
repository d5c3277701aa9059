"""Refraction through distance impostors: the numpy twin of shaders/refraction_search.glsl.

The third use of distance cube maps in Szirmay-Kalos et al., "Approximate ray-tracing on the GPU
with distance impostors" (EG 2005). A refractive object gets two maps from its reference point o:
its environment capture (the surroundings without the object, as a mirror's: core/reflections.py)
and its *self map*, the object alone, holding per texel the distance from o to the object's own
surface and that surface's normal. A ray that enters the object at x (relative to o) along t is
inside while ρ(p) = |p| / dist(p) < 1; it leaves where ρ passes 1 again. `exit_search` finds that
point by a linear search along x + t·s, s up to twice the farthest stored distance (no chord of
the stored surface is longer), skipping the samples before the ray is inside (the entry point
lies on the stored surface to the map's precision), then `secant_steps` secant steps. At the exit
the ray refracts out with the exit normal (`refract`; total internal reflection reflects it
inside and the search runs again, up to INTERNAL_BOUNCES times), and the outgoing ray is solved in
the environment capture as a reflection ray is (reflections.search). The share the exit's Fresnel
reflects back inside is followed too, once, to where it leaves: through a glass sphere under an
HDRI, that second path carries a third of the light (the sun seen by it), the paths after it
less than 2 % (measured with the exact sphere, `tests/test_glass.py`).

A self map is exact for objects whose surface o sees once in every direction (star-shaped from o:
spheres, blocks, lenses, bottles without handles); otherwise it holds the nearest surface o sees.

The ray's weight is the transmission at each interface, (1 − F) by the glass's Fresnel (Cycles'
generalized Schlick of negative exponent: mix(F0 · tint, 1, s), s the real Fresnel remapped from
F0(η) to 1, seen from inside with the relative IOR 1/η), times the transmission tint at each
interface (a Glass BSDF's colour, √(base colour) for the Principled BSDF's transmission); an
internal reflection multiplies by the reflection tint (F = 1 there).
"""
from __future__ import annotations

import numpy as np

from .layering import fresnel_dielectric
from .reflections import SKY_TEST, CubeCapture, fetch_bilinear, fetch_nearest

INTERNAL_BOUNCES = 4       # total internal reflections followed before a ray is given up (black)
EDGE_COS = 0.995           # bilinear and nearest exit normals further apart than this: an edge
START = 1.0e-3             # the exit search's first step, as a share of its length


def refract(d: np.ndarray, n: np.ndarray, eta) -> tuple[np.ndarray, np.ndarray]:
    """(t, total): d (..., 3) unit, going into the surface (d·n < 0), bent by the relative IOR
    eta = n_from / n_to (GLSL refract); where total internal reflection is, t is d reflected."""
    eta = np.asarray(eta, np.float64)[..., None] if np.ndim(eta) else eta
    c = -np.sum(d * n, axis=-1, keepdims=True)
    k = 1.0 - eta * eta * (1.0 - c * c)
    t = eta * d + (eta * c - np.sqrt(np.maximum(k, 0.0))) * n
    reflected = d + 2.0 * c * n
    total = k[..., 0] < 0.0
    return np.where(total[..., None], reflected, t), total


def transmission(cos_theta, eta, f0_tinted) -> np.ndarray:
    """(..., 3) 1 − F at an interface of relative IOR eta (η entering, 1/η leaving), F = F0' +
    (1 − F0') s with s = clamp((F_real − F0) / (1 − F0), 0, 1) (the lobe's tinted F0 F0')."""
    c = np.abs(np.asarray(cos_theta, np.float64))
    eta = np.asarray(eta, np.float64)
    f0 = ((eta - 1.0) / (eta + 1.0)) ** 2
    s = np.clip((fresnel_dielectric(c, eta) - f0) / np.maximum(1.0 - f0, 1e-12), 0.0, 1.0)[..., None]
    f0t = np.asarray(f0_tinted, np.float64)
    return 1.0 - (f0t + (1.0 - f0t) * s)


def _rho(atlas, p):
    stored = fetch_nearest(atlas, p)[..., 3]
    return np.linalg.norm(p, axis=-1) / np.maximum(stored, 1e-30)


def exit_search(self_map: CubeCapture, x: np.ndarray, t: np.ndarray, steps: int,
                secant_steps: int) -> np.ndarray:
    """(...) the ray parameter s where x + t·s (relative to o) leaves the stored surface; 0 where
    the ray never gets inside (a grazing entry)."""
    atlas = self_map.atlas
    length = 2.0 * max(self_map.max_distance, 1e-30)
    shape = x.shape[:-1]
    lo_s, lo_r = np.zeros(shape), np.full(shape, -1.0)
    hit = np.full(shape, -1.0)
    hi_s, hi_r = np.zeros(shape), np.zeros(shape)
    inside = np.zeros(shape, bool)
    for i in range(1, steps + 1):
        s = length * (START + (1.0 - START) * (i - 1) / max(steps - 1, 1))
        r = _rho(atlas, x + t * s[..., None] if np.ndim(s) else x + t * s)
        crossed = inside & (r >= 1.0) & (hit < 0.0)
        hi_s, hi_r = np.where(crossed, s, hi_s), np.where(crossed, r, hi_r)
        hit = np.where(crossed, 1.0, hit)
        now_inside = (r < 1.0) & (hit < 0.0)
        lo_s, lo_r = np.where(now_inside, s, lo_s), np.where(now_inside, r, lo_r)
        inside |= r < 1.0
    for _ in range(secant_steps):
        mid = _secant(lo_s, lo_r, hi_s, hi_r)
        r = _rho(atlas, x + t * mid[..., None])
        below = r < 1.0
        lo_s, lo_r = np.where(below, mid, lo_s), np.where(below, r, lo_r)
        hi_s, hi_r = np.where(below, hi_s, mid), np.where(below, hi_r, r)
    s = _secant(lo_s, lo_r, hi_s, hi_r)
    # Never inside: the entry point itself; inside but never out: the search's end.
    return np.where(hit > 0.0, s, np.where(inside, length, 0.0))


def _secant(lo_s, lo_r, hi_s, hi_r):
    s = lo_s + (hi_s - lo_s) * (1.0 - lo_r) / np.maximum(hi_r - lo_r, 1e-6)
    return np.clip(s, np.minimum(lo_s, hi_s), np.maximum(lo_s, hi_s))


def self_normal(self_map: CubeCapture, p: np.ndarray) -> np.ndarray:
    """The stored surface's unit normal in direction p: the self map's rgb read bilinearly within
    p's face (a nearest texel's normal is off by up to half a texel's angle, which at an exit
    near the critical angle turns a refraction into a total internal reflection), but the
    nearest texel's where the two differ by more than EDGE_COS (an edge of the object)."""
    n = fetch_bilinear(self_map.atlas, p)[..., :3].astype(np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-30)
    # Across an edge of the object (a cube's) the taps' normals disagree: the nearest is right.
    near = fetch_nearest(self_map.atlas, p)[..., :3].astype(np.float64)
    near = near / np.maximum(np.linalg.norm(near, axis=-1, keepdims=True), 1e-30)
    return np.where(np.sum(n * near, axis=-1, keepdims=True) < EDGE_COS, near, n)


def _leave(self_map: CubeCapture, p, t, w, eta, f0_tinted, tint, reflection_tint, steps, secant_steps):
    """From p inside along t with throughput w: (where the ray leaves, the direction it leaves
    along, its throughput, whether it left (not lost inside), and its partial reflection back
    inside where it left: direction and throughput)."""
    out, back, w_back = np.zeros_like(p), np.zeros_like(p), np.zeros_like(w)
    done = np.zeros(p.shape[:-1], bool)
    for _ in range(INTERNAL_BOUNCES + 1):
        s = exit_search(self_map, p, t, steps, secant_steps)
        q = p + t * s[..., None]
        m = self_normal(self_map, q)
        m = np.where(np.sum(m * t, axis=-1, keepdims=True) < 0.0, -m, m)   # faces where t goes
        t2, total = refract(t, -m, eta)
        leaving = ~done & ~total
        through = transmission(np.sum(m * t, axis=-1), 1.0 / eta, f0_tinted)
        reflected = t - 2.0 * np.sum(m * t, axis=-1, keepdims=True) * m
        out = np.where(leaving[..., None], t2, out)
        back = np.where(leaving[..., None], reflected, back)
        w_back = np.where(leaving[..., None], w * (1.0 - through) * reflection_tint, w_back)
        w = np.where(leaving[..., None], w * through * tint,
                     np.where((~done & total)[..., None], w * reflection_tint, w))
        p = np.where(done[..., None], p, q)
        t = np.where(total[..., None], t2, t)
        done |= leaving
    return p, out, np.where(done[..., None], w, 0.0), done, back, w_back


def trace_through(self_map: CubeCapture, x: np.ndarray, n: np.ndarray, v: np.ndarray, eta: float,
                  f0_tinted, tint, reflection_tint, steps: int, secant_steps: int):
    """The camera ray through the object, and its first partial reflection inside followed to
    where it leaves too: ((exit point relative to o (..., 3), direction (..., 3), throughput
    (..., 3)) of each), for samples at x (relative to o) with normal n facing the viewer
    direction v; a throughput is 0 where its ray is lost inside."""
    tint, reflection_tint = np.asarray(tint, np.float64), np.asarray(reflection_tint, np.float64)
    t, _ = refract(-v, n, 1.0 / eta)
    weight = transmission(np.sum(n * v, axis=-1), eta, f0_tinted) * tint
    args = (eta, f0_tinted, tint, reflection_tint, steps, secant_steps)
    p, out, weight, left, back, w_back = _leave(self_map, np.array(x, np.float64), t, weight, *args)
    p2, out2, w2, _, _, _ = _leave(self_map, p, back, np.where(left[..., None], w_back, 0.0), *args)
    return (p, out, weight), (p2, out2, w2)


def self_map_from_arrays(distance: np.ndarray, normals: np.ndarray, origin, object_index: int) -> CubeCapture:
    """A self map from per-texel distances (S, 6S) and outward normals (S, 6S, 3), as the GPU
    packs one (gpu/captures.py self_capture)."""
    atlas = np.concatenate([normals, distance[..., None]], axis=-1).astype(np.float32)
    covered = distance < SKY_TEST
    return CubeCapture(atlas, np.asarray(origin, np.float64), object_index,
                       float(distance[covered].max()) if covered.any() else 0.0)


def transmission_color(refraction, cos_v, coat=None) -> np.ndarray:
    """(..., 3) Cycles' Transmission Color of a glass towards a viewer at cos θ_v: its weight
    (the coat's share taken) × the tint × (1 − F) at the first interface."""
    from .layering import coat_factor
    cos_v = np.asarray(cos_v, np.float64)
    weight = refraction.weight * (coat_factor(coat, cos_v) if refraction.coated and coat is not None else 1.0)
    return weight * refraction.tint * transmission(cos_v, refraction.ior, refraction.f0)
