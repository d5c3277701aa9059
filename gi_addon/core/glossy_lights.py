"""What a glossy lobe reflects of a light with extent (twin of direct.glsl's emitter_cap and
emitter_glossy, same names).

A lobe sees an area light, a sized point or spot light, or a sun as the cap of the sky the light
subtends from the shaded point (`emitter_cap`), and the lobe is integrated over that cap with the
cap integral the clusters use (core/brdf.py ggx_cap_integral); a rectangle longer than it is
wide is a row of such caps (`cap_pieces`). Against a dense sum over the light, the highlight is
within 4 % from roughness 0.3 to 0.7 (tests/test_light_shaders.py); the representative point it
replaced (Karis 2013, the lobe widened by the light's size at the point nearest the mirror
direction) gave 2-48 % of it.
"""
from __future__ import annotations

import numpy as np

from . import lights as lightmath
from .brdf import ggx_cap_integral

POINT_CAP = 0.5   # a light's cap narrower than this share of the lobe's α is taken as its centre
MAX_CAP_PIECES = 4  # an elongated area light is seen as up to this many caps along its length


def cap_pieces(emitter: lightmath.Emitter) -> list[lightmath.Emitter]:
    """A rectangle cut along its long axis into pieces about as long as they are wide (at most
    MAX_CAP_PIECES), so each looks like the round cap that stands for it; other lights whole (an
    ellipse of aspect 3 is nearer Cycles whole, 2 % against 6 % off, as the round cap of its area)."""
    if emitter.kind != lightmath.KIND_POLYGON or emitter.ellipse:
        return [emitter]
    lu, lv = np.linalg.norm(emitter.axis_u), np.linalg.norm(emitter.axis_v)
    count = int(np.clip(np.rint(max(lu, lv) / max(min(lu, lv), 1e-30)), 1, MAX_CAP_PIECES))
    if count == 1:
        return [emitter]
    long_axis, other = ("axis_u", "axis_v") if lu >= lv else ("axis_v", "axis_u")
    half = getattr(emitter, long_axis) / count
    pieces = []
    for i in range(count):
        centre = emitter.position + (2 * i + 1 - count) * half
        piece = lightmath.Emitter(emitter.name, lightmath.KIND_POLYGON, emitter.emission, centre, emitter.direction,
                        ellipse=False, two_sided=emitter.two_sided, mesh=emitter.mesh)
        setattr(piece, long_axis, half)
        setattr(piece, other, getattr(emitter, other))
        pieces.append(piece)
    return pieces


def emitter_cap(emitter: lightmath.Emitter, x: np.ndarray):
    """An extended emitter as a cap of the sky seen from each receiver x (P, 3): its centre
    direction (P, 3), sin²σ (P,) and the radiance inside it (P, 3) (direct.glsl emitter_cap).
    A sun is its own cap (σ its angular radius, radiance E / (π sin²σ)); a disc of radius ρ at
    distance d is the cap sin²σ = ρ² / (d² + ρ²) it subtends; an area light is the disc of its
    area foreshortened by the angle it is seen at, ρ² = A |cos θ| / π. The spot cone is taken at
    the centre."""
    x = np.asarray(x, np.float64)
    if emitter.kind == lightmath.KIND_DISTANT:
        s2 = np.sin(min(max(emitter.radius, 1e-6), 0.5 * np.pi)) ** 2
        c = np.broadcast_to(-emitter.direction, x.shape).copy()
        return c, np.full(len(x), s2), np.broadcast_to(emitter.emission / (np.pi * s2), x.shape).copy()
    d = emitter.position - x
    dist2 = np.maximum(np.einsum('pc,pc->p', d, d), 1e-30)
    c = d / np.sqrt(dist2)[:, None]
    if emitter.kind == lightmath.KIND_POLYGON:
        area = 4.0 * np.linalg.norm(emitter.axis_u) * np.linalg.norm(emitter.axis_v) * (0.25 * np.pi if emitter.ellipse else 1.0)
        rho2 = area / np.pi * np.abs(c @ emitter.direction)
    else:
        rho2 = np.full(len(x), emitter.radius ** 2)
    radiance = lightmath.spot_attenuation(emitter, -c)[:, None] * emitter.emission
    return c, rho2 / (dist2 + rho2), radiance


def emitter_glossy(emitter: lightmath.Emitter, x: np.ndarray, n: np.ndarray, v: np.ndarray, alpha: np.ndarray):
    """The GGX lobe (α (P,)) integrated over an extended emitter, without Fresnel: L × ∫ D G2 /
    (4 n·v) dl over its cap (emitter_cap; brdf.ggx_cap_integral, the lobe integration, or the
    lobe at the centre times the cap's irradiance where the cap is narrower than POINT_CAP·α),
    summed over its pieces (cap_pieces), (P, 3), and the direction (P, 3) to take the Fresnel
    at: direct.glsl emitter_glossy."""
    total, direction, best = 0.0, None, None
    for piece in cap_pieces(emitter):
        c, s2, radiance = emitter_cap(piece, x)
        a = np.broadcast_to(np.asarray(alpha, np.float64), s2.shape)
        point = np.sqrt(s2) < POINT_CAP * a
        lobe, rep = ggx_cap_integral(a, n, v, c, s2, integration="lobe")
        at_centre, _ = ggx_cap_integral(a, n, v, c, s2, integration="point")
        value = np.where(point, at_centre, lobe)
        rep = np.where(point[:, None], c, rep)
        # The Fresnel is taken at the direction of the piece that holds the most of the lobe.
        direction = rep if direction is None else np.where((value > best)[:, None], rep, direction)
        best = value if best is None else np.maximum(best, value)
        total = total + value[:, None] * radiance
    return total, direction
