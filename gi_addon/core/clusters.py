"""Distance cube maps clustered into small area lights, localized per shaded point (method III:
Szirmay-Kalos & Lazányi, SCCG 2006). The numpy twin of shaders/clusters.glsl.

A capture (core/reflections.CubeCapture) holds, per texel, the radiance its surroundings send
towards the reference point o and the distance to the surface seen. Its surface texels (the sky's
light comes from the world pass) are grouped into K clusters: uniformly, m × m blocks a face, or
adaptively by median cut (Debevec 2005, "A median cut algorithm for light probe sampling"),
splitting the region of most light (luminance × solid angle) along its longer side where half
its light lies on either side. Each cluster keeps
- its solid angle Δω seen from o (the texels' exact solid angles summed),
- its radiance L, the solid-angle-weighted mean,
- its direction, the solid-angle-weighted mean, normalised,
- its distance r: the root of the solid-angle-weighted mean of r², so Δω·r² is the area of
  surface the cluster stands for (what the disc form below needs; a mean or a minimum would
  shrink or grow it).
At a shaded point x the cluster is a disc at c = o + direction·r, of area Δω r², seen at distance
r* = |c − x|, with the localized solid angle
- point form:  Δω* = Δω r² / r*²           (unbounded as r* → 0; clamped to 2π),
- disc form:   Δω* = 2π [1 − 1 / sqrt(1 + Δω r² / (π r*²))]   (at most 2π).
The area is the thesis's Δω r² (the cluster's surface facing each point) or, `oriented` (the
default), the cluster's vector area projected towards x, so a wall seen edge-on from x shows
little of itself and a point behind the surface sees none of it. A solid angle Δω* is a cap of
the sky of angular radius σ, cos σ = 1 − Δω*/2π. Its light on a diffuse receiver is L times the
cap's irradiance (core/lights.cap_irradiance, exact where it straddles the horizon); on a glossy
lobe, L times the lobe integrated over the cap (brdf.ggx_cap_integral: the GGX mass the cap
holds, exact up to its polygon, times the lobe's mean bracket there) with the Fresnel at the
cap's point nearest the reflected direction; or, as the comparison, the lobe point-sampled at
the cap's centre times the cap's irradiance ('point' integration).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import brdf, lights
from .color import LUMINANCE_WEIGHTS as LUMINANCE
from .cubemap import face_direction
from ..scene import SpecularLobe
from .quality import CLUSTER_SOLID_ANGLES, CLUSTERINGS
from .reflections import SKY_TEST, CubeCapture

MIN_COS = 0.05          # texels seeing a surface more edge-on count it as this oblique


@dataclass
class Clusters:
    """K clusters of one capture's surface texels (all arrays over clusters)."""
    origin: np.ndarray        # (3,) the capture's reference point o
    direction: np.ndarray     # (K, 3) unit, from o
    distance: np.ndarray      # (K,) root-mean-square distance from o
    radiance: np.ndarray      # (K, 3) mean radiance
    solid_angle: np.ndarray   # (K,) Δω from o
    vector_area: np.ndarray   # (K, 3) Σ dA·N of the surface the cluster shows
    # The sky of the regions that show some (J of them): mean direction and solid angle from o.
    # Their light is the world pass's; they count only in normalizing (module docstring).
    sky_direction: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sky_solid_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def count(self) -> int:
        return int(len(self.solid_angle))

    def points(self) -> np.ndarray:
        """(K, 3) world positions c = o + direction·r."""
        return self.origin + self.direction * self.distance[:, None]


def _corner_angle(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))


def texel_solid_angles(size: int) -> np.ndarray:
    """(size, size) exact solid angles of a cube face's texels (rows by t, columns by s): the
    area of each texel's square on the unit cube projected onto the sphere, from the corner
    integral atan(xy / sqrt(x² + y² + 1)). They sum to 4π over six faces."""
    edges = np.linspace(-1.0, 1.0, size + 1)
    x, y = np.meshgrid(edges, edges)       # y along rows (t), x along columns (s)
    a = _corner_angle(x, y)
    return a[1:, 1:] - a[:-1, 1:] - a[1:, :-1] + a[:-1, :-1]


def texel_directions(size: int) -> np.ndarray:
    """(size, 6·size, 3) unit directions of every atlas texel's centre (common.glsl's layout)."""
    c = (np.arange(size) + 0.5) / size
    s, t = np.meshgrid(c, c)               # s along columns, t along rows
    uv = np.stack([s, t], axis=-1)
    return np.concatenate([face_direction(f, uv) for f in range(6)], axis=1)


def _summarize(origin, dirs, dist, radiance, omega, normals, groups) -> Clusters:
    """Clusters from texel arrays (flattened) and a list of index arrays (one per cluster),
    leaving out sky texels and clusters of sky alone."""
    out_d, out_r, out_l, out_w, out_a = [], [], [], [], []
    sky_d, sky_w = [], []
    for idx in groups:
        sky = idx[dist[idx] >= SKY_TEST]
        if sky.size:
            d = (dirs[sky] * omega[sky, None]).sum(axis=0)
            sky_d.append(d / max(np.linalg.norm(d), 1e-30))
            sky_w.append(float(omega[sky].sum()))
        idx = idx[dist[idx] < SKY_TEST]
        if idx.size == 0:
            continue
        w = omega[idx]
        total = float(w.sum())
        direction = (dirs[idx] * w[:, None]).sum(axis=0)
        direction /= max(np.linalg.norm(direction), 1e-30)
        out_d.append(direction)
        out_r.append(np.sqrt(float((w * dist[idx] ** 2).sum()) / total))
        out_l.append((radiance[idx] * w[:, None]).sum(axis=0) / total)
        out_w.append(total)
        # The vector area, scaled so that seen from o it shows Δω r² again (a curved patch's
        # vector area is shorter than its area): the cap at o is the cluster's own solid angle.
        vector = texel_vector_areas(dirs[idx], dist[idx], w, None if normals is None else normals[idx]).sum(axis=0)
        towards_o = float(-vector @ direction)
        area = total * out_r[-1] ** 2
        out_a.append(vector * (area / towards_o) if towards_o > 1e-12 * area else -direction * area)
    k = len(out_w)
    return Clusters(np.asarray(origin, np.float64),
                    np.asarray(out_d, np.float64).reshape(k, 3),
                    np.asarray(out_r, np.float64).reshape(k),
                    np.asarray(out_l, np.float64).reshape(k, 3),
                    np.asarray(out_w, np.float64).reshape(k),
                    np.asarray(out_a, np.float64).reshape(k, 3),
                    np.asarray(sky_d, np.float64).reshape(-1, 3),
                    np.asarray(sky_w, np.float64).reshape(-1))


def texel_vector_areas(dirs, dist, omega, normals=None) -> np.ndarray:
    """(N, 3) dA·N of the surface texels show: a texel of solid angle Ω at distance r sees
    dA = Ω r² / cos θ of surface whose normal N makes θ with the way back to o (cos θ at least
    MIN_COS, so a surface seen edge-on stays finite). Without normals, surfaces face o."""
    if normals is None:
        return -dirs * (omega * dist ** 2)[:, None]
    n = np.asarray(normals, np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-30)
    cos = np.maximum(np.abs(np.sum(n * dirs, axis=-1)), MIN_COS)
    facing = np.where(np.sum(n * dirs, axis=-1)[:, None] <= 0.0, n, -n)
    return facing * (omega * dist ** 2 / cos)[:, None]


def _texels(capture: CubeCapture):
    size = capture.size
    atlas = np.asarray(capture.atlas, np.float64)
    omega = np.tile(texel_solid_angles(size), (1, 6))
    normals = getattr(capture, "normals", None)
    return (texel_directions(size).reshape(-1, 3), atlas[..., 3].ravel(),
            atlas[..., :3].reshape(-1, 3), omega.ravel(),
            None if normals is None else np.asarray(normals, np.float64).reshape(-1, 3))


def uniform_regions(size: int, per_side: int) -> list[tuple[int, int, int, int, int]]:
    """m × m square regions a face (m = per_side, dividing the face size), as (face, row0, row1,
    col0, col1) within the face, in atlas order (row blocks, then columns across the faces)."""
    if per_side < 1 or size % per_side:
        raise ValueError(f"{per_side} clusters a side do not divide a {size}² face")
    b = size // per_side
    return [(f, i * b, (i + 1) * b, j * b, (j + 1) * b)
            for i in range(per_side) for f in range(6) for j in range(per_side)]


def median_cut_regions(capture: CubeCapture, count: int) -> list[tuple[int, int, int, int, int]]:
    """About `count` regions by median cut of the surface texels' light (luminance × solid
    angle) over the six faces: the region of most light is split across its longer side where
    half its light lies on either side, until there are `count` regions (at least the six
    faces; a region of one texel is not split). Same layout as uniform_regions."""
    size = capture.size
    _, dist, radiance, omega, _ = _texels(capture)
    energy = np.where(dist < SKY_TEST, (radiance @ LUMINANCE) * omega, 0.0).reshape(size, 6 * size)
    regions = [(f, 0, size, 0, size) for f in range(6)]

    def light(region):
        f, r0, r1, c0, c1 = region
        return float(energy[r0:r1, f * size + c0:f * size + c1].sum())

    lights_of = [light(r) for r in regions]
    while len(regions) < count:
        order = np.argsort(lights_of, kind="stable")[::-1]
        for i in order:
            f, r0, r1, c0, c1 = regions[i]
            if (r1 - r0) * (c1 - c0) > 1:
                break
        else:
            break
        f, r0, r1, c0, c1 = regions.pop(i)
        lights_of.pop(i)
        block = energy[r0:r1, f * size + c0:f * size + c1]
        along_rows = (r1 - r0) >= (c1 - c0)
        profile = block.sum(axis=1) if along_rows else block.sum(axis=0)
        cum = np.cumsum(profile)
        cut = int(np.searchsorted(cum, 0.5 * cum[-1])) + 1 if cum[-1] > 0 else len(profile) // 2
        cut = min(max(cut, 1), len(profile) - 1)
        halves = ([(f, r0, r0 + cut, c0, c1), (f, r0 + cut, r1, c0, c1)] if along_rows else
                  [(f, r0, r1, c0, c0 + cut), (f, r0, r1, c0 + cut, c1)])
        regions += halves
        lights_of += [light(h) for h in halves]
    return regions


def clusters_of_regions(capture: CubeCapture, regions) -> Clusters:
    """The clusters of a capture's regions (regions of sky alone are left out)."""
    size = capture.size
    index = np.arange(size * 6 * size).reshape(size, 6 * size)
    groups = [index[r0:r1, f * size + c0:f * size + c1].ravel() for f, r0, r1, c0, c1 in regions]
    return _summarize(capture.origin, *_texels(capture), groups)


def uniform_clusters(capture: CubeCapture, per_side: int) -> Clusters:
    """m × m clusters a face: K = 6 m² before sky ones are left out."""
    return clusters_of_regions(capture, uniform_regions(capture.size, per_side))


def adaptive_clusters(capture: CubeCapture, count: int) -> Clusters:
    """About `count` clusters by median cut (median_cut_regions)."""
    return clusters_of_regions(capture, median_cut_regions(capture, count))


def regions(capture: CubeCapture, clustering: str, count: int):
    """A capture's cluster regions for `count` clusters: 'uniform' takes m = sqrt(count / 6)
    a side (count one of 6 m²), 'adaptive' median cut."""
    if clustering == "uniform":
        return uniform_regions(capture.size, uniform_side(count))
    if clustering == "adaptive":
        return median_cut_regions(capture, count)
    raise ValueError(f"unknown clustering {clustering!r}; choose one of {', '.join(CLUSTERINGS)}")


def uniform_side(count: int) -> int:
    """m of a uniform clustering of `count` = 6 m² clusters."""
    m = int(round(np.sqrt(count / 6.0)))
    if m < 1 or 6 * m * m != count:
        raise ValueError(f"a uniform clustering has 6·m² clusters (6, 24, 96, 384, 1536, …), not {count}")
    return m


def cluster(capture: CubeCapture, clustering: str, count: int) -> Clusters:
    """The capture's `count` clusters by `clustering` (see regions)."""
    return clusters_of_regions(capture, regions(capture, clustering, count))


SOLID_ANGLE_MIN_R2 = 1e-30     # squared distance floor (float32's range, as the shader has it)
SOLID_ANGLE_MAX_X = 1e12       # area / (π r²) beyond which a disc's solid angle is 2π to 1e-6


def localized_solid_angle(area, distance_from_x, form: str = "disc") -> np.ndarray:
    """Δω* (...) in [0, 2π] of clusters showing a projected `area` seen from points at r*
    (module docstring): 'point' area / r*² (clamped to 2π), 'disc' that of a disc of the same
    area facing the point, bounded however close it is."""
    a = np.maximum(np.asarray(area, np.float64), 0.0)
    r2 = np.maximum(np.asarray(distance_from_x, np.float64) ** 2, SOLID_ANGLE_MIN_R2)
    if form == "point":
        return np.minimum(a / r2, 2.0 * np.pi)
    if form == "disc":
        # 1 − 1/s = x / (s (1 + s)), s = sqrt(1 + x): no cancellation for small x (a far
        # cluster's 1 − 1/sqrt(1 + x) is 0 in float32 below x ≈ 1e-7); x capped where the cap
        # is the hemisphere to 1e-6 (and never inf / inf).
        x = np.minimum(a / (np.pi * r2), SOLID_ANGLE_MAX_X)
        s = np.sqrt(1.0 + x)
        return 2.0 * np.pi * x / (s * (1.0 + s))
    raise ValueError(f"unknown solid-angle form {form!r}; choose one of {', '.join(CLUSTER_SOLID_ANGLES)}")


def caps(clusters: Clusters, x: np.ndarray, form: str = "disc", localized: bool = True,
         oriented: bool = True):
    """Each cluster as a cap of the sky seen from points x (P, 3): unit directions to the
    clusters (P, K, 3) and the caps' sin²σ (P, K) for their (localized) solid angles. Not
    localized, the classic view: the clusters infinitely far, as o sees them. Localized, the
    cluster's area is Δω r² (the thesis: its surface facing each point), or, `oriented`, its
    vector area projected towards the point (0 for a point behind it)."""
    x = np.asarray(x, np.float64)
    if localized:
        to_c = clusters.points()[None, :, :] - x[:, None, :]
        dist = np.linalg.norm(to_c, axis=-1)
        l = to_c / np.maximum(dist, 1e-300)[..., None]
        if oriented:
            area = -np.einsum("pkc,kc->pk", l, clusters.vector_area)
        else:
            area = np.broadcast_to(clusters.solid_angle * clusters.distance ** 2, dist.shape)
        omega = localized_solid_angle(area, dist, form)
    else:
        l = np.broadcast_to(clusters.direction[None], (len(x),) + clusters.direction.shape)
        omega = np.broadcast_to(np.minimum(clusters.solid_angle, 2.0 * np.pi)[None, :], l.shape[:2])
    cos_sigma = np.clip(1.0 - omega / (2.0 * np.pi), 0.0, 1.0)
    return l, 1.0 - cos_sigma ** 2


def sky_caps(clusters: Clusters, count: int):
    """The regions' sky as caps seen from any point (the sky is infinitely far): directions
    (P, J, 3) and sin²σ (P, J)."""
    l = np.broadcast_to(clusters.sky_direction[None], (count,) + clusters.sky_direction.shape)
    omega = np.minimum(clusters.sky_solid_angle, 2.0 * np.pi)
    cos_sigma = np.clip(1.0 - omega / (2.0 * np.pi), 0.0, 1.0)
    return l, np.broadcast_to(1.0 - cos_sigma ** 2, l.shape[:2])


def diffuse_light(clusters: Clusters, x: np.ndarray, n: np.ndarray, form: str = "disc",
                  localized: bool = True, oriented: bool = True, normalized: bool = True) -> np.ndarray:
    """Diffuse light (P, 3) the clusters give receivers at x (P, 3) with normals n: irradiance
    / π, the light of Cycles' Diffuse Indirect before its colour. Each cluster is a cap of its
    localized solid angle, clipped at the horizon (lights.cap_irradiance). `normalized`: the
    caps' irradiance rescaled so that with the sky's caps it fills the hemisphere (π)."""
    if clusters.count == 0:
        return np.zeros((len(x), 3))
    n = np.asarray(n, np.float64)
    l, s2 = caps(clusters, x, form, localized, oriented)
    e = lights.cap_irradiance(np.einsum("pkc,pc->pk", l, n), s2)
    light = e @ clusters.radiance
    if not normalized:
        return light / np.pi
    ls, s2s = sky_caps(clusters, len(x))
    total = e.sum(axis=1) + lights.cap_irradiance(np.einsum("pjc,pc->pj", ls, n), s2s).sum(axis=1)
    return np.where(total[:, None] > 0.0, light / np.maximum(total, 1e-30)[:, None], 0.0)


def lobe_over_caps(lobe: SpecularLobe, n, v, l, sin2, integration: str = "lobe",
                   model: str = "exact", samples=None) -> tuple[np.ndarray, np.ndarray]:
    """A lobe over caps of unit radiance (centres l (..., 3), sin²σ (...)): the lobe's integral
    over each without Fresnel (...) (brdf.ggx_cap_integral; `samples`, its lobe samples, if made),
    and its weight × Fresnel at the cap's point nearest the reflected direction (..., 3). Lobe
    textures are not read here."""
    alpha = max(float(lobe.roughness) ** 2, brdf.MIN_ALPHA)
    value, rep = brdf.ggx_cap_integral(alpha, n, v, l, sin2, integration, samples)
    h = v + rep
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-30)
    cos_vh = np.clip(np.sum(np.broadcast_to(v, h.shape) * h, axis=-1), 0.0, 1.0)
    f = brdf.lobe_fresnel(lobe.fresnel_mode, lobe.param_a, lobe.param_b, cos_vh, model)
    return value, np.asarray(lobe.weight, np.float64) * f


def glossy_light(clusters: Clusters, x: np.ndarray, n: np.ndarray, v: np.ndarray, lobe: SpecularLobe,
                 form: str = "disc", localized: bool = True, integration: str = "lobe",
                 model: str = "exact", oriented: bool = True, normalized: bool = True) -> np.ndarray:
    """Glossy radiance (P, 3) one lobe reflects of the clusters towards v (P, 3): Cycles' Glossy
    Indirect of this lobe, colour included. `normalized`: the caps' lobe integrals rescaled so
    that with the sky's caps they hold the lobe's directional albedo (brdf.ggx_albedo), so caps
    that overlap or leave gaps between them neither add nor lose light."""
    if clusters.count == 0:
        return np.zeros((len(x), 3))
    x, n, v = (np.asarray(a, np.float64) for a in (x, n, v))
    l, s2 = caps(clusters, x, form, localized, oriented)
    alpha = max(float(lobe.roughness) ** 2, brdf.MIN_ALPHA)
    # The lobe's samples, once a point for all its caps (as the shader makes them).
    ls_, bs_ = brdf.lobe_samples(alpha, n, v)
    samples = (ls_[:, None], bs_[:, None])
    value, f = lobe_over_caps(lobe, n[:, None, :], v[:, None, :], l, s2, integration, model, samples)
    light = np.einsum("pk,pkc,kc->pc", value, f, clusters.radiance)
    if not normalized:
        return light
    ls, s2s = sky_caps(clusters, len(x))
    sky, _ = brdf.ggx_cap_integral(alpha, n[:, None, :], v[:, None, :], ls, s2s, integration, samples) \
        if clusters.sky_solid_angle.size else (np.zeros((len(x), 0)), None)
    total = value.sum(axis=1) + sky.sum(axis=1)
    albedo = brdf.ggx_albedo(alpha, np.clip(np.sum(n * v, axis=-1), 0.0, 1.0))
    return np.where(total[:, None] > 0.0, light * (albedo / np.maximum(total, 1e-30))[:, None], 0.0)
