"""What a glossy lobe reflects of a light with extent (twin of direct.glsl's emitter_cap, area_cap,
light_shape and emitter_glossy, same names).

A lobe sees an area light (rectangle, disk, ellipse) as its own shape (`light_shape`) and
integrates itself over it (core/brdf.py ggx_polygon_integral); it sees a sized point or spot
light or a sun as the cap of the sky the light subtends from the shaded point (`emitter_cap`)
and integrates itself over that cap with the cap integral the clusters use (core/brdf.py
ggx_cap_integral). Against a dense sum over the light, the highlight is within 4 % from
roughness 0.3 to 0.7 for lights beside the viewer's mirror direction, and within 0.07 of the
brightest for a 6 × 3 m panel 0.6 m above the floor at views down to n·v 0.5 (0.41 at 0.1;
tests/test_light_shaders.py), where the round cap of an area light's area it replaced lost
80-99 % of it; the representative point before that (Karis 2013, the lobe widened by the
light's size at the point nearest the mirror direction) gave 2-48 % of it.
"""
from __future__ import annotations

import numpy as np

from . import lights as lightmath
from . import brdf
from .brdf import ggx_cap_integral, ggx_polygon_integral

POINT_CAP = 0.5   # a light's cap narrower than this share of the lobe's α is taken as its centre
TINY_CAP = 1e-3   # and one narrower than this (radians) always, an area light's too (float32's limit)


def is_point_cap(s2, alpha, area: bool):
    """Whether a light's cap (sin²σ) is narrow enough to be taken as the lobe at its centre times
    its irradiance: σ < POINT_CAP α for a cap, σ < TINY_CAP for an area light (integrated over
    itself, it needs no shortcut but where its polygon is too small for float32: taken as its
    centre, a 2 × 1 m light 4.5 m away at n·v 0.3 and roughness 0.5 was 1.65 × too bright, the
    lobe varying across it at grazing views)."""
    sigma = np.sqrt(np.asarray(s2, np.float64))
    if area:
        return sigma < TINY_CAP
    return (sigma < POINT_CAP * np.asarray(alpha, np.float64)) | (sigma < TINY_CAP)


def emitter_cap(emitter: lightmath.Emitter, x: np.ndarray):
    """An extended emitter as a cap of the sky seen from each receiver x (P, 3): its centre
    direction (P, 3), sin²σ (P,) and the radiance inside it (P, 3) (direct.glsl emitter_cap).
    A sun is its own cap (σ its angular radius, radiance E / (π sin²σ)); a disc of radius ρ at
    distance d is the cap sin²σ = ρ² / (d² + ρ²) it subtends; an area light (its polygon, the
    octagon of an ellipse, light_shape's) is the cap of its solid angle Ω, 1 − cos σ = Ω / 2π, about
    the mean direction of its solid angle, ∫ l dω = ½ Σ θ_i normalize(l̂_i × l̂_{i+1}) over
    its edges (Lambert's vector irradiance, `polygon_cap`): far away that is the disc of its
    foreshortened area about its centre. An area light's lobe is integrated over its shape
    (emitter_glossy); its cap stands for it only where it is tiny (is_point_cap). The spot cone
    is taken at the centre."""
    x = np.asarray(x, np.float64)
    if emitter.kind == lightmath.KIND_DISTANT:
        s2 = np.sin(min(max(emitter.radius, 1e-6), 0.5 * np.pi)) ** 2
        c = np.broadcast_to(-emitter.direction, x.shape).copy()
        return c, np.full(len(x), s2), np.broadcast_to(emitter.emission / (np.pi * s2), x.shape).copy()
    d = emitter.position - x
    dist2 = np.maximum(np.einsum('pc,pc->p', d, d), 1e-30)
    c = d / np.sqrt(dist2)[:, None]
    if emitter.kind == lightmath.KIND_POLYGON:
        c, s2 = area_cap(light_shape(emitter, x)[0], d)
    else:
        s2 = emitter.radius ** 2 / (dist2 + emitter.radius ** 2)
    radiance = lightmath.spot_attenuation(emitter, -c)[:, None] * emitter.emission
    return c, s2, radiance


def area_cap(rel: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An area light's cap from its polygon rel (P, k, 3) relative to the receivers: its
    direction (P, 3), towards the light's centre d (P, 3) (the centre's direction where the
    receiver lies in the light's plane), and sin²σ (P,) (direct.glsl area_cap)."""
    mean, s2 = polygon_cap(rel)
    c = np.where((np.einsum('pc,pc->p', mean, d) > 0.0)[:, None], mean, -mean)
    centre = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-15)
    return np.where((s2 > 0.0)[:, None], c, centre), s2


def polygon_cap(rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cap (unit mean direction (P, 3), sin²σ (P,)) of the same solid angle as a convex
    polygon with vertices rel (P, V, 3) relative to the viewer: Ω from the fan of triangles
    (l̂_0, l̂_i, l̂_{i+1}), each tan(Ω_i / 2) = |l̂_0 · (l̂_i × l̂_{i+1})| / (1 + l̂_0·l̂_i +
    l̂_i·l̂_{i+1} + l̂_{i+1}·l̂_0) (Van Oosterom & Strackee 1983), sin²σ = 1 − (1 − Ω/2π)²; the
    direction ½ Σ θ_i normalize(l̂_i × l̂_{i+1}), up to its sign (the caller's). A viewer in
    the polygon's plane sees it as nothing (sin²σ 0)."""
    u = rel / np.maximum(np.linalg.norm(rel, axis=-1, keepdims=True), 1e-30)
    a, b = u[:, 1:-1], u[:, 2:]
    o = np.broadcast_to(u[:, :1], a.shape)
    triple = np.einsum('pvc,pvc->pv', o, np.cross(a, b))
    denom = 1.0 + np.einsum('pvc,pvc->pv', o, a) + np.einsum('pvc,pvc->pv', a, b) + np.einsum('pvc,pvc->pv', b, o)
    omega = np.minimum(np.abs((2.0 * np.arctan2(triple, denom)).sum(axis=1)), 2.0 * np.pi)
    f = brdf.lambert_edges(u, np.roll(u, -1, axis=1)).sum(axis=1)
    length = np.linalg.norm(f, axis=-1)
    mean = f / np.maximum(length, 1e-30)[:, None]
    t = omega / (2.0 * np.pi)
    s2 = np.where(length > 1e-12, np.clip(t * (2.0 - t), 0.0, 1.0), 0.0)
    return mean, s2


def light_shape(emitter: lightmath.Emitter, x: np.ndarray):
    """An area light as the lobe integrates over it, from receivers x (P, 3): its polygon (P, k,
    3) relative to them (a rectangle's corners; an ellipse's ELLIPSE_VERTICES-gon of its area),
    POLYGON_GRID² points of it relative to them that each stand for the same area (a rectangle's
    cell centres; an ellipse's on rings of equal area, each ring turned by half a step) and its
    plane's normal (3,) (direct.glsl light_shape)."""
    x = np.asarray(x, np.float64)
    u, v, centre = emitter.axis_u, emitter.axis_v, emitter.position - x
    m = brdf.POLYGON_GRID
    i, j = (a.ravel() for a in np.meshgrid(np.arange(m), np.arange(m), indexing="ij"))
    if emitter.ellipse:
        k = brdf.ELLIPSE_VERTICES
        phi = 2.0 * np.pi * np.arange(k) / k
        scale = np.sqrt(2.0 * np.pi / (k * np.sin(2.0 * np.pi / k)))
        ring = scale * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        radius = np.sqrt((i + 0.5) / m)
        theta = 2.0 * np.pi * (j + 0.5 * (i % 2) + 0.5) / m
        spots = radius[:, None] * (np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v)
    else:
        ring = np.array([-u - v, u - v, u + v, -u + v])
        s_, t_ = (2.0 * (i + 0.5) / m - 1.0), (2.0 * (j + 0.5) / m - 1.0)
        spots = s_[:, None] * u + t_[:, None] * v
    facing = np.cross(u, v)
    facing = facing / max(float(np.linalg.norm(facing)), 1e-30)
    return centre[:, None, :] + ring[None], centre[:, None, :] + spots[None], facing


def emitter_glossy(emitter: lightmath.Emitter, x: np.ndarray, n: np.ndarray, v: np.ndarray, alpha: np.ndarray):
    """The GGX lobe (α (P,)) integrated over an extended emitter, without Fresnel: L × ∫ D G2 /
    (4 n·v) dl over it, (P, 3), and the direction (P, 3) to take the Fresnel at (direct.glsl
    emitter_glossy). An area light (rectangle, ellipse) is integrated over its own shape
    (light_shape, brdf.ggx_polygon_integral); a sphere or a sun over its cap (emitter_cap;
    brdf.ggx_cap_integral, the lobe integration); a light whose cap is narrow (is_point_cap) is
    the lobe at the cap's centre times the cap's irradiance."""
    area = emitter.kind == lightmath.KIND_POLYGON
    if area:      # the polygon once, for its cap and its integral (as the shader makes it)
        rel, grid, facing = light_shape(emitter, x)
        c, s2 = area_cap(rel, emitter.position - np.asarray(x, np.float64))
        radiance = lightmath.spot_attenuation(emitter, -c)[:, None] * emitter.emission
    else:
        c, s2, radiance = emitter_cap(emitter, x)
    a = np.broadcast_to(np.asarray(alpha, np.float64), s2.shape)
    point = is_point_cap(s2, a, area)
    at_centre, _ = ggx_cap_integral(a, n, v, c, s2, integration="point")
    if area:
        lobe, rep = ggx_polygon_integral(a, n, v, rel, grid, facing)
    else:
        lobe, rep = ggx_cap_integral(a, n, v, c, s2, integration="lobe")
    value = np.where(point, at_centre, lobe)
    return value[:, None] * radiance, np.where(point[:, None], c, rep)
