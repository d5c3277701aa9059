"""Blender's lights as the shaders see them: emitted quantities, emitter shapes, shadow samples.

Each Blender light becomes an *emitter* (`Emitter`) in SI units that Cycles uses internally
(read from Cycles' `scene/light.cpp` and `kernel/light/*.h`, Blender 4.x/5.0):
- point/spot, radius 0: radiant intensity I = P / (4π) W/sr;
- point/spot, radius r > 0: a Lambertian emitter of radiance L = P / (4π² r²): with Blender's
  default *soft falloff* a disc of radius r facing the shaded point, without it a sphere (whose
  silhouette, a disc, gives the same irradiance);
- spot cone: attenuation smoothstep((cos γ − cos(size/2)) / ((1 − cos(size/2)) · blend));
- area: one-sided Lambertian radiance L = P / (π A), A = size_x · size_y (× π/4 for disk and
  ellipse), the object's scale included;
- sun of angular diameter θ: a cap of the sky of angular radius σ = θ/2 and radiance
  S / (π sin²σ), so the irradiance at normal incidence is S whatever the angle (as Cycles
  renders it); on a tilted receiver, the cap's exact irradiance (`cap_irradiance`), which
  differs from S·cos once the cap dips below the horizon.
Emissive surfaces become area lights too (core/mesh_lights.py): rectangles that may be two-sided
(an open surface emits from both faces, as Cycles' emission does) and that light nothing in their
own plane. The unoccluded irradiance of every extended emitter is computed exactly as that of a polygon
(Lambert's formula, clipped at the receiver's horizon); discs and ellipses become equal-area
polygons. Shadows come from shadow maps rendered at a few fixed sample points on the emitter;
the fraction of the emitter that is visible is estimated as the weighted mean of their tests
(Heitz et al. 2018, "Combining analytic direct illumination and stochastic shadows"), so a fully
lit or fully shadowed point is exact and only penumbrae are approximate. A glossy lobe sees an
extended light as the cap of the sky it subtends, the lobe integrated over it with the clusters'
cap integral (core/glossy_lights.py), an elongated rectangle as a row of caps: within 4 % of the exact integral over the light for roughness 0.3
to 0.7 (tests/test_light_shaders.py), where the representative point it replaced (Karis 2013)
gave 2-48 % of it.

`shaders/lights.glsl` holds the same formulas under the same names; `emitter_radiance_along` (the
mirror view of a light) is that of `shaders/direct.glsl`, `shadow_compare` (one shadow-map test) that of `shaders/shadow_compare.glsl`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..scene import Light

# Emitter kinds, shared with shaders/lights.glsl.
KIND_POINT = 0      # intensity, radius 0
KIND_DISC = 1       # disc of radius r facing the receiver (point/spot with radius)
KIND_POLYGON = 2    # area light: rectangle or equal-area polygon for discs and ellipses
KIND_DISTANT = 3    # sun

POLYGON_VERTICES = 16  # vertices of the equal-area polygon standing in for a disc or ellipse
IN_PLANE = 1e-4        # a receiver this close to an area light's plane (× its half extents) is in it


@dataclass
class Emitter:
    """One light in the units and frame the shaders use (world space, float64)."""
    name: str
    kind: int
    emission: np.ndarray          # (3,) I in W/sr (POINT), L in W/(m² sr) (DISC, POLYGON),
                                  # E at normal incidence in W/m² (DISTANT)
    position: np.ndarray          # (3,) centre
    direction: np.ndarray         # (3,) unit, the way the light shines (its -Z)
    axis_u: np.ndarray = field(default_factory=lambda: np.zeros(3))  # half extents (POLYGON)
    axis_v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0           # DISC radius; DISTANT: angular radius (radians)
    ellipse: bool = False
    spot_cos_half: float = -2.0   # spot cone; -2 = no cone
    spot_smooth_inv: float = 0.0  # 1 / ((1 − cos_half) · blend), 0 = hard edge
    cast_shadow: bool = True
    two_sided: bool = False       # POLYGON: emits from both faces (an open emissive surface)
    mesh: bool = False            # stands for emissive triangles (core/mesh_lights.py)
    sample_share: float = 1.0     # share of the light samples its shadow maps get
    receivers: tuple | None = None  # light linking: (included, excluded) object names (scene.Light)
    blockers: tuple | None = None   # shadow linking: the same for the objects that cast its shadows


def lit_objects(emitter: Emitter, objects, links: str = "receivers") -> np.ndarray | None:
    """Which objects (scene.ObjectInfo) an emitter lights under Blender's light linking (with
    links='blockers', which cast its shadows, under shadow linking): with included objects only
    those (less any excluded), with excluded ones only all the others; None when it is all."""
    if getattr(emitter, links) is None:
        return None
    included, excluded = getattr(emitter, links)
    names = [o.source or o.name for o in objects]
    lit = np.array([n in included for n in names] if included else [True] * len(names), bool)
    return lit & ~np.array([n in excluded for n in names], bool)


def can_shadow(emitter: Emitter, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether geometry inside the box [lo, hi] can cast a shadow of this emitter on anything it
    lights: a sun's, a point's or a two-sided area light's always; a one-sided area light's only
    in front of its plane; a spot's only inside its cone (widened by its radius). What the
    viewport asks of an object that moved, before and after, to keep the other lights' maps."""
    if emitter.kind == KIND_DISTANT:
        return True
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    centre, half = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo)
    to_box = centre - emitter.position
    if emitter.kind == KIND_POLYGON and not emitter.two_sided:
        return bool(to_box @ emitter.direction + half * 1.0001 > 0.0)   # the box's reach along the normal
    if emitter.spot_cos_half > -1.0:
        reach = half + emitter.radius
        distance = float(np.linalg.norm(to_box))
        if distance <= reach:
            return True
        away = math.acos(max(-1.0, min(1.0, float(to_box @ emitter.direction) / distance)))
        return away - math.asin(min(1.0, reach / distance)) < math.acos(max(-1.0, emitter.spot_cos_half))
    return True


def shadow_sample_count(emitter: Emitter, samples: int) -> int:
    """Shadow sample points for a point, disc or area emitter given the quality's `samples` for
    an area light: one for a point; the emitter's share of them, at least one, for a mesh light."""
    if emitter.kind == KIND_POINT:
        return 1
    return max(1, int(round(samples * emitter.sample_share)))


def emitter_from_light(light: Light) -> Emitter | None:
    """Convert a Blender light (Blender's units) to an Emitter, or None if it emits nothing."""
    m = np.asarray(light.world_from_light, dtype=np.float64)
    position = m[:3, 3].copy()
    direction = _unit(-m[:3, 2])
    color = np.asarray(light.color, dtype=np.float64)
    if not np.any(color != 0.0):      # negative power: Cycles subtracts the light
        return None
    # Cycles divides by the emitter's area only when the light is normalized (the default).
    normalize = getattr(light, "normalize", True)
    if light.type in ('POINT', 'SPOT'):
        r = float(max(light.radius, 0.0))
        if r > 0.0:
            kind, emission = KIND_DISC, color / (np.pi * (4.0 * np.pi * r * r if normalize else 1.0))
        else:
            kind, emission = KIND_POINT, color / (np.pi * (4.0 if normalize else 1.0))
        e = Emitter(light.name, kind, emission, position, direction, radius=r,
                    cast_shadow=light.cast_shadow, receivers=light.receivers,
                    blockers=light.blockers)
        if light.type == 'SPOT':
            cos_half = float(np.cos(0.5 * light.spot_size))
            e.spot_cos_half = cos_half
            blend = float(light.spot_blend)
            e.spot_smooth_inv = 1.0 / ((1.0 - cos_half) * blend) if blend > 0.0 else 0.0
        return e
    if light.type == 'SUN':
        half = 0.5 * float(max(light.angle, 0.0))
        irradiance = color                  # at normal incidence
        if not normalize and half > 0.0:  # radiance = strength instead of strength / disc area
            irradiance = irradiance * np.pi * np.sin(half) ** 2
        return Emitter(light.name, KIND_DISTANT, irradiance, position, direction, radius=half,
                       cast_shadow=light.cast_shadow, receivers=light.receivers,
                    blockers=light.blockers)
    if light.type == 'AREA':
        sx = float(light.size_x)
        sy = float(light.size_x if light.shape in ('SQUARE', 'DISK') else light.size_y)
        axis_u = m[:3, 0] * (0.5 * sx)
        axis_v = m[:3, 1] * (0.5 * sy)
        ellipse = light.shape in ('DISK', 'ELLIPSE')
        area = 4.0 * np.linalg.norm(axis_u) * np.linalg.norm(axis_v) * (np.pi / 4 if ellipse else 1)
        if area <= 0.0:
            return None
        direction = _unit(np.cross(axis_u, axis_v))  # -Z of the light in its own frame
        direction = -direction if np.dot(direction, -m[:3, 2]) < 0 else direction
        return Emitter(light.name, KIND_POLYGON, color / (np.pi * (area if normalize else 1.0)), position, direction,
                       axis_u=axis_u, axis_v=axis_v, ellipse=ellipse, cast_shadow=light.cast_shadow,
                       receivers=light.receivers, blockers=light.blockers)
    raise ValueError(f"unknown light type {light.type!r} of light {light.name!r}")


def spot_attenuation(emitter: Emitter, to_receiver: np.ndarray) -> np.ndarray:
    """Cycles' spot cone factor for unit directions from the light to the receiver (..., 3)."""
    if emitter.spot_cos_half < -1.0:
        return np.ones(to_receiver.shape[:-1])
    cos_g = to_receiver @ emitter.direction
    if emitter.spot_smooth_inv == 0.0:
        return (cos_g > emitter.spot_cos_half).astype(np.float64)
    t = np.clip((cos_g - emitter.spot_cos_half) * emitter.spot_smooth_inv, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def polygon_irradiance(x: np.ndarray, n: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Irradiance at x (normal n) from a unit-radiance polygon, clipped at the horizon.

    Lambert (1760): E = ½ Σ_i acos(v̂_i · v̂_{i+1}) · n · normalize(v̂_i × v̂_{i+1}) with v̂_i
    the unit directions from x to the vertices, for a polygon wound so that it is seen from
    its front; the part below the receiver's tangent plane is clipped away first.
    x, n: (P, 3); vertices: (P, V, 3) world positions. Returns (P,), in units of the radiance.
    """
    rel = vertices - x[:, None, :]
    h = np.einsum('pvc,pc->pv', rel, n)
    out = np.zeros(x.shape[0])
    for p in range(x.shape[0]):  # twin of the shader's loop; tests use a handful of points
        poly = _clip_polygon(rel[p], h[p])
        if len(poly) < 3:
            continue
        d = poly / np.maximum(np.linalg.norm(poly, axis=1, keepdims=True), 1e-30)
        e = 0.0
        for i in range(len(d)):
            a, b = d[i], d[(i + 1) % len(d)]
            c = np.cross(a, b)
            s = np.linalg.norm(c)
            if s < 1e-12:
                continue
            theta = np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))
            e += theta * np.dot(c / s, n[p])
        out[p] = abs(0.5 * e)
    return out


def _clip_polygon(rel: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman clip of a polygon (V, 3) to the half space h >= 0."""
    out = []
    v = len(rel)
    for i in range(v):
        a, b, ha, hb = rel[i], rel[(i + 1) % v], h[i], h[(i + 1) % v]
        if ha >= 0.0:
            out.append(a)
        if (ha >= 0.0) != (hb >= 0.0):
            out.append(a + (b - a) * (ha / (ha - hb)))
    return np.array(out) if out else np.zeros((0, 3))


def emitter_polygon(emitter: Emitter, x: np.ndarray, segments: int = POLYGON_VERTICES) -> np.ndarray:
    """World-space vertices (P, V, 3) of the emitter's shape as seen from each receiver x (P, 3).

    Rectangles are exact. Discs and ellipses become regular polygons with the same area
    (vertex radius r·sqrt(2π / (V sin(2π/V)))), so the far-field irradiance stays exact.
    A DISC faces each receiver, as Cycles' soft-falloff point light does.
    """
    p = x.shape[0]
    if emitter.kind == KIND_POLYGON and not emitter.ellipse:
        u, v = emitter.axis_u, emitter.axis_v
        corners = np.array([-u - v, u - v, u + v, -u + v]) + emitter.position
        return np.broadcast_to(corners, (p, 4, 3)).copy()
    angles = 2.0 * np.pi * np.arange(segments) / segments
    scale = np.sqrt(2.0 * np.pi / (segments * np.sin(2.0 * np.pi / segments)))
    cs, sn = np.cos(angles) * scale, np.sin(angles) * scale
    if emitter.kind == KIND_POLYGON:
        ring = cs[:, None] * emitter.axis_u + sn[:, None] * emitter.axis_v
        return np.broadcast_to(ring + emitter.position, (p, segments, 3)).copy()
    w = _unit_rows(x - emitter.position)
    t, b = light_basis(w)
    r = emitter.radius
    return (emitter.position + r * (cs[None, :, None] * t[:, None, :] + sn[None, :, None] * b[:, None, :]))


SMALL_CAP = 1e-2   # sin²σ below which cap_irradiance treats the cap as a flat disc


def cap_irradiance(cos_theta, sin2_sigma):
    """Irradiance on a plane from a spherical cap of the sky of unit radiance and angular radius
    σ (sin²σ given) whose centre is θ from the plane's normal: π sin²σ cos θ while the cap is
    wholly above the horizon (cos²θ > sin²σ, cos θ > 0), 0 wholly below, and where it straddles
    the horizon Snyder's closed form (J. Snyder, "Area light sources for real-time graphics",
    Microsoft Research 1996; as written in Lagarde & de Rousiers, "Moving Frostbite to PBR",
    2014, eq. 21): with x = sqrt(1/sin²σ − 1) and y = −x cos θ / sin θ,
        E = (cos θ · acos y − x sin θ sqrt(1 − y²)) sin²σ + atan(sin θ sqrt(1 − y²) / x).
    A hemisphere (σ = 90°) gives π (1 + cos θ) / 2. Below SMALL_CAP (sin²σ, σ < 5.7°) that form
    cancels catastrophically in float32 near the horizon, so the cap is taken as a flat disc of
    radius s = sin σ across the horizon instead: with u₀ = max(−cos θ, −s),
        E = cos θ (s² acos(u₀/s) − u₀ sqrt(s² − u₀²)) + (2/3)(s² − u₀²)^{3/2},
    exact for the disc and within σ² of the cap."""
    c = np.clip(np.asarray(cos_theta, np.float64), -1.0, 1.0)
    s2 = np.clip(np.asarray(sin2_sigma, np.float64), 1e-12, 1.0)
    s = np.sqrt(s2)
    u0 = np.clip(-c, -s, s)
    rest = np.sqrt(np.maximum(s2 - u0 * u0, 0.0))
    disc = c * (s2 * np.arccos(np.clip(u0 / s, -1.0, 1.0)) - u0 * rest) + (2.0 / 3.0) * rest ** 3
    small = np.where(c <= -s, 0.0, np.maximum(disc, 0.0))
    sin_t = np.sqrt(np.maximum(1.0 - c * c, 0.0))
    x = np.sqrt(np.maximum(1.0 / s2 - 1.0, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.clip(-x * c / np.maximum(sin_t, 1e-12), -1.0, 1.0)
    root = sin_t * np.sqrt(1.0 - y * y)
    straddling = c * c < s2
    partial = (c * np.arccos(y) - x * root) * s2 + np.arctan2(root, x)
    whole = np.pi * s2 * np.maximum(c, 0.0)
    snyder = np.maximum(np.where(straddling, partial, whole), 0.0)
    return np.where(s2 < SMALL_CAP, small, snyder)


def sun_irradiance(emitter: Emitter, n: np.ndarray) -> np.ndarray:
    """Irradiance (P, 3) of a sun emitter on receivers with unit normals n (P, 3): its emission
    (the irradiance at normal incidence) times cap_irradiance / (π sin²σ), σ its angular radius;
    cos θ for a point-like sun."""
    cos_r = n @ (-emitter.direction)
    if emitter.radius <= 1e-6:
        return np.clip(cos_r, 0.0, None)[:, None] * emitter.emission
    s2 = np.sin(min(emitter.radius, 0.5 * np.pi)) ** 2
    return (cap_irradiance(cos_r, s2) / (np.pi * s2))[:, None] * emitter.emission


def unoccluded_irradiance(emitter: Emitter, x: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Irradiance (P, 3) in W/m² at receivers x (P, 3) with unit normals n (P, 3), no shadows."""
    to_light = emitter.position - x
    dist = np.linalg.norm(to_light, axis=1)
    w = to_light / np.maximum(dist, 1e-30)[:, None]
    if emitter.kind == KIND_DISTANT:
        return sun_irradiance(emitter, n)
    if emitter.kind == KIND_POINT:
        cos_r = np.clip(np.einsum('pc,pc->p', n, w), 0.0, None)
        e = cos_r / np.maximum(dist * dist, 1e-30)
    else:
        e = polygon_irradiance(x, n, emitter_polygon(emitter, x))
        if emitter.kind == KIND_POLYGON:
            height = np.einsum('pc,c->p', -to_light, emitter.direction)
            if not emitter.two_sided:      # nothing behind its plane
                e = e * (height > 0.0)
            # Nothing in its plane either, where it is its receiver's horizon: an emissive
            # surface does not light itself (for it the clip above is all rounding).
            e = e * (np.abs(height) > IN_PLANE * (np.linalg.norm(emitter.axis_u) + np.linalg.norm(emitter.axis_v)))
    e = e * spot_attenuation(emitter, -w)
    return e[:, None] * emitter.emission


def emitter_radiance_along(emitter: Emitter, x: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Radiance (P, 3) arriving at x (P, 3) along unit directions r (P, 3) if the ray x + t·r,
    t > 0, hits the emitter, else 0: what a perfect mirror reflects of it (direct.glsl).

    Points: 0 (no extent). Sun of angular radius h (at least 1e-6): its radiance E / (π sin² h)
    inside the cone r·(−direction) ≥ cos h, E the emission (the irradiance at normal incidence). Disc of radius ρ facing the receiver: L where the
    ray passes within ρ of the centre in front of x. Area lights: L where the ray meets the
    light's front (r·n < −1e-8; either face, |r·n| > 1e-8, for a two-sided one) at t > 0 inside the rectangle |a|, |b| ≤ 1 or the ellipse
    a² + b² ≤ 1, (a, b) the plane coordinates along the half axes.
    """
    x = np.asarray(x, np.float64)
    r = np.asarray(r, np.float64)
    zero = np.zeros((x.shape[0], 3))
    if emitter.kind == KIND_POINT:
        return zero
    if emitter.kind == KIND_DISTANT:
        h = max(float(emitter.radius), 1e-6)
        radiance = emitter.emission / (np.pi * np.sin(min(h, 0.5 * np.pi)) ** 2)
        return np.where((r @ -emitter.direction >= np.cos(h))[:, None], radiance, zero)
    c = emitter.position - x
    if emitter.kind == KIND_DISC:
        t = np.sum(c * r, axis=1)
        miss = np.linalg.norm(c - r * t[:, None], axis=1)
        return np.where(((t > 0.0) & (miss <= emitter.radius))[:, None], emitter.emission, zero)
    u, v, nl = emitter.axis_u, emitter.axis_v, emitter.direction
    lu, lv = np.linalg.norm(u), np.linalg.norm(v)
    denom = r @ nl
    front = (np.abs(denom) if emitter.two_sided else -denom) > 1e-8
    t = np.where(front, (c @ nl) / np.where(front, denom, -1.0), 0.0)
    hit = x + r * t[:, None] - emitter.position
    a, b = hit @ u / (lu * lu), hit @ v / (lv * lv)
    inside = (a * a + b * b <= 1.0) if emitter.ellipse else ((np.abs(a) <= 1.0) & (np.abs(b) <= 1.0))
    return np.where((front & (t > 0.0) & inside)[:, None], emitter.emission, zero)


def shadow_compare(maps: np.ndarray, uv: np.ndarray, layer: np.ndarray, size: int,
                   receiver: np.ndarray, bias: np.ndarray,
                   tile_origin: np.ndarray | None = None) -> np.ndarray:
    """Lit fraction (P,) of a bilinear percentage-closer test (Reeves et al. 1987, with the
    bilinear weights of the four nearest texels) in one size × size shadow map.

    maps: (layers, H, W) stored distances, row 0 at the bottom as the GPU texture; receiver p reads
    layer `layer[p]` at map coordinates uv (P, 2) in [0, 1]², in the map whose first texel is
    tile_origin[p] (x, y; default (0, 0), the whole layer). With q = uv·size − ½, i0 = ⌊q⌋ and
    f = q − i0, texel i0 + (i, j) (clamped into the map) is lit where receiver ≤ stored + bias and
    weighs (i ? f_x : 1 − f_x)(j ? f_y : 1 − f_y): shadow_compare.glsl, which puts
    shadow edges between texels instead of on them.
    """
    q = np.asarray(uv, np.float64) * size - 0.5
    i0 = np.floor(q)
    f = q - i0
    i0 = i0.astype(np.int64)
    origin = np.zeros_like(i0) if tile_origin is None else np.asarray(tile_origin, np.int64)
    layer = np.asarray(layer, np.int64)
    receiver, bias = np.asarray(receiver, np.float64), np.asarray(bias, np.float64)
    lit = np.zeros(q.shape[0])
    for j in (0, 1):
        for i in (0, 1):
            tx = np.clip(i0[:, 0] + i, 0, size - 1) + origin[:, 0]
            ty = np.clip(i0[:, 1] + j, 0, size - 1) + origin[:, 1]
            stored = maps[layer, ty, tx]
            w = (f[:, 0] if i else 1.0 - f[:, 0]) * (f[:, 1] if j else 1.0 - f[:, 1])
            lit += np.where(receiver <= stored + bias, w, 0.0)
    return lit


# A directional shadow sample stands for a cone of directions (a wide sun's share of its cap):
# its test is a percentage-closer soft shadow (Fernando 2005) of that cone, so K directions give
# one soft shadow instead of K hard copies. The blocker search reads CONE_SEARCH_TAPS texels and
# the filter CONE_FILTER_TAPS bilinear tests, both on a Vogel disc turned by a per-pixel angle;
# neither reaches past CONE_MAX_TEXELS, and a penumbra under CONE_MIN_TEXELS is the plain test.
CONE_SEARCH_TAPS = 12
CONE_FILTER_TAPS = 16
CONE_MAX_TEXELS = 32.0
CONE_MIN_TEXELS = 0.5


def vogel_disc(count: int, rotation: np.ndarray) -> np.ndarray:
    """Offsets (P, count, 2) in the unit disc: tap i at radius √((i + ½) / count), angle
    i · golden angle + rotation[p]."""
    i = np.arange(count)
    r = np.sqrt((i + 0.5) / count)
    a = i * (np.pi * (3.0 - np.sqrt(5.0))) + np.asarray(rotation, np.float64)[:, None]
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)


def cone_shadow_compare(maps: np.ndarray, uv: np.ndarray, layer: np.ndarray, size: int,
                        receiver: np.ndarray, bias: np.ndarray, texel_world: np.ndarray,
                        spread: np.ndarray, depth_min: np.ndarray, rotation: np.ndarray,
                        slope: np.ndarray | None = None) -> np.ndarray:
    """Lit fraction (P,) of a receiver at depth `receiver` for a cone of directions of half-angle
    atan(spread) around an orthographic map's direction (texel_world: a texel's width in the
    world; depth_min: the depth no blocker is nearer than). Blockers are searched within
    spread × (receiver − depth_min) (at the map's texel under uv and CONE_SEARCH_TAPS more);
    the penumbra is spread × (receiver − their mean depth) wide, and the lit fraction the mean
    of CONE_FILTER_TAPS bilinear tests (shadow_compare) over it. No blocker: lit; a penumbra
    under CONE_MIN_TEXELS: the one bilinear test. slope (P, 2): the receiver's plane's depth
    change per texel along the map's x and y (receiver_slope), so a tap away from the centre
    compares the plane's depth there and a tilted receiver does not shadow itself. Twin of
    shadow_compare.glsl shadow_compare_cone."""
    uv = np.asarray(uv, np.float64)
    layer = np.asarray(layer, np.int64)
    receiver, bias = np.asarray(receiver, np.float64), np.asarray(bias, np.float64)
    texel_world = np.maximum(np.asarray(texel_world, np.float64), 1e-30)
    spread = np.asarray(spread, np.float64)
    search = np.minimum(spread * np.maximum(receiver - depth_min, 0.0) / texel_world, CONE_MAX_TEXELS)
    slope = np.zeros_like(uv) if slope is None else np.asarray(slope, np.float64)
    taps = np.concatenate([np.zeros((uv.shape[0], 1, 2)), vogel_disc(CONE_SEARCH_TAPS, rotation)], axis=1)
    total, found = np.zeros(uv.shape[0]), np.zeros(uv.shape[0])
    for k in range(taps.shape[1]):
        offset = taps[:, k] * search[:, None]
        t = np.clip(np.floor(uv * size + offset), 0, size - 1).astype(np.int64)
        stored = maps[layer, t[:, 1], t[:, 0]]
        blocks = stored + bias < receiver + (offset * slope).sum(axis=1)
        total += np.where(blocks, stored, 0.0)
        found += blocks
    blocker = total / np.maximum(found, 1.0)
    width = np.minimum(spread * np.maximum(receiver - blocker, 0.0) / texel_world, CONE_MAX_TEXELS)
    hard = shadow_compare(maps, uv, layer, size, receiver, bias)
    disc = vogel_disc(CONE_FILTER_TAPS, rotation)
    soft = np.zeros(uv.shape[0])
    for k in range(CONE_FILTER_TAPS):
        offset = disc[:, k] * width[:, None]
        soft += shadow_compare(maps, uv + offset / size, layer, size,
                               receiver + (offset * slope).sum(axis=1), bias)
    soft /= CONE_FILTER_TAPS
    return np.where(found == 0, 1.0, np.where(width < CONE_MIN_TEXELS, hard, soft))


# The steepest receiver plane a cone's taps follow: depth change per unit across the map.
CONE_MAX_SLOPE = 8.0


def receiver_slope(n: np.ndarray, axis_x: np.ndarray, axis_y: np.ndarray, travel: np.ndarray,
                   texel_world) -> np.ndarray:
    """(P, 2): how the depth along `travel` of the plane through a receiver with normal n (P, 3)
    changes per texel along an orthographic map's unit axes axis_x, axis_y (P, 3), each at most
    CONE_MAX_SLOPE per unit across. Twin of shadow_compare.glsl receiver_slope."""
    n = np.asarray(n, np.float64)
    nt = (n * travel).sum(axis=1)
    nt = np.where(np.abs(nt) < 1e-6, np.where(nt < 0, -1e-6, 1e-6), nt)
    g = -np.stack([(n * axis_x).sum(axis=1), (n * axis_y).sum(axis=1)], axis=1) / nt[:, None]
    return np.clip(g, -CONE_MAX_SLOPE, CONE_MAX_SLOPE) * np.asarray(texel_world, np.float64)[..., None]


def cone_spread(emitter: Emitter, count: int) -> float:
    """tan of the half-angle of the cone each of a sun's `count` shadow directions stands for:
    the cap's solid angle 2π(1 − cos σ) shared equally, as a cone of the same solid angle."""
    if emitter.radius <= 0.0:
        return 0.0
    cap = 2.0 * np.pi * (1.0 - np.cos(min(emitter.radius, 0.5 * np.pi)))
    half = np.arccos(np.clip(1.0 - cap / (2.0 * np.pi * max(count, 1)), -1.0, 1.0))
    return float(np.tan(min(half, 0.5 * np.pi - 1e-3)))


def pixel_rotation(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The per-pixel angle the cone taps turn by: interleaved gradient noise (Jimenez 2014) of the
    pixel's centre, times 2π. Twin of shadow_compare.glsl pixel_rotation."""
    x, y = np.asarray(x, np.float32), np.asarray(y, np.float32)
    inner = np.float32(0.06711056) * x + np.float32(0.00583715) * y
    inner = inner - np.floor(inner)
    v = np.float32(52.9829189) * inner
    return (2.0 * np.pi * (v - np.floor(v))).astype(np.float64)


def shadow_sample_points(emitter: Emitter, count: int) -> np.ndarray:
    """Fixed points (K, 3) on the emitter from which shadow maps are rendered.

    Rectangles: the centres of a √K × √K grid; ellipses: the same grid through Shirley's
    concentric map; discs of point lights: a Fibonacci sphere of the light's radius (the disc turns
    with the receiver, the sphere's points spread over every such disc); points: the centre.
    """
    if emitter.kind == KIND_POINT or (emitter.kind == KIND_DISC and emitter.radius == 0.0) or count <= 1:
        return emitter.position[None, :].copy()
    if emitter.kind == KIND_DISC:
        return emitter.position + emitter.radius * fibonacci_sphere(count)
    side = max(int(round(np.sqrt(count))), 1)
    g = (np.arange(side) + 0.5) / side * 2.0 - 1.0
    a, b = np.meshgrid(g, g, indexing='ij')
    a, b = a.ravel(), b.ravel()
    if emitter.ellipse:
        a, b = _concentric(a, b)
    return emitter.position + a[:, None] * emitter.axis_u + b[:, None] * emitter.axis_v


def sun_shadow_samples(emitter: Emitter, sun_samples: int, world_samples: int) -> int:
    """Shadow directions for a sun: the quality's sun samples, or, for a wide sun, as many as the
    world's directions would put on its cap (world_samples × its share of the sphere,
    (1 − cos σ) / 2), whichever is more: a 180° sun is half the sky and needs the sky's care."""
    if emitter.radius <= 0.0:
        return 1
    share = 0.5 * (1.0 - np.cos(min(emitter.radius, 0.5 * np.pi)))
    return int(max(sun_samples, np.ceil(world_samples * share)))


def sun_sample_directions(emitter: Emitter, count: int) -> np.ndarray:
    """Unit directions (K, 3) the sun's light travels along, spread over its cap of the sky: a
    √K × √K grid through Shirley's concentric map onto the unit disc, then onto the cap by area
    (a point at radius ρ is cos θ = 1 − ρ²(1 − cos σ) from the centre), so even a sun of 180°
    (a hemisphere) is sampled evenly."""
    if emitter.radius <= 0.0 or count <= 1:
        return emitter.direction[None, :].copy()
    side = max(int(round(np.sqrt(count))), 1)
    g = (np.arange(side) + 0.5) / side * 2.0 - 1.0
    a, b = np.meshgrid(g, g, indexing='ij')
    a, b = _concentric(a.ravel(), b.ravel())
    rho = np.hypot(a, b)
    cos_t = 1.0 - rho * rho * (1.0 - np.cos(min(emitter.radius, 0.5 * np.pi)))
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    ca, cb = np.divide(a, rho, out=np.zeros_like(a), where=rho > 0), np.divide(b, rho, out=np.zeros_like(b), where=rho > 0)
    t, bt = light_basis(emitter.direction[None, :])
    d = cos_t[:, None] * emitter.direction + sin_t[:, None] * (ca[:, None] * t[0] + cb[:, None] * bt[0])
    return _unit_rows(d)


def fibonacci_sphere(count: int) -> np.ndarray:
    """Nearly uniform unit vectors (count, 3) on the sphere (spherical Fibonacci lattice)."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _concentric(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shirley–Chiu concentric map of the square [-1, 1]² onto the unit disc."""
    r = np.where(np.abs(a) > np.abs(b), a, b)
    phi = np.where(np.abs(a) > np.abs(b), (np.pi / 4) * b / np.where(a == 0, 1, a),
                   np.pi / 2 - (np.pi / 4) * a / np.where(b == 0, 1, b))
    phi = np.where((a == 0) & (b == 0), 0.0, phi)
    return r * np.cos(phi), r * np.sin(phi)


def light_basis(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (P, 3) orthogonal to each unit row of w (Frisvad / Duff et al. 2017)."""
    sign = np.where(w[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + w[:, 2])
    b = w[:, 0] * w[:, 1] * a
    t = np.stack([1.0 + sign * w[:, 0] ** 2 * a, sign * b, -sign * w[:, 0]], axis=1)
    bt = np.stack([b, sign + w[:, 1] ** 2 * a, -w[:, 1]], axis=1)
    return t, bt


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else np.array([0.0, 0.0, -1.0])


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-30)
