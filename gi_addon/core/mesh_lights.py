"""Emissive surfaces as area lights: the scene's emissive triangles grouped into a few rectangles.

Cycles samples every emissive triangle as a light (its light tree). Here the triangles become at
most Quality.mesh_lights rectangle emitters (core/lights.py KIND_POLYGON), so they light the
scene with the area-light machinery: Lambert's exact polygon irradiance and shadow maps at
sample points on each rectangle. How they are grouped, top down like a light tree's build:
- each emissive object's triangles are one-sided if they close a surface (every edge shared by
  two of them), facing outwards (by the sign of the enclosed volume): the inside of a closed
  lamp lights only its own inside; otherwise two-sided, as Cycles' emission is;
- a group is fitted by a rectangle with the same area-weighted centroid and second moments in
  its plane (half extents √(3λ) along the eigenvectors, exact for a rectangle of any
  triangulation), radiance scaled so the rectangle emits the group's power;
- the group whose fit is worst (its normals' spread, its bend, the rectangle's area mismatch and
  its radiance's spread), weighted by its power, is split in two (by normals if it is bent, else
  by centroids), until the budget is spent or every group is a plane rectangle of one radiance
  (`FIT_TOLERANCE`).
A textured emission's triangles are cut into up to 64 pieces, each with the image's colour at its
centre, so a screen splits into rectangles where its colours change. Each light keeps its share of the
emitted power, which divides the light samples between them (`shadow_sample_count`). Their shadow
maps leave emissive surfaces out, so a lamp's own body does not shadow the light it stands for.
The emission's bounced light comes from the VPLs, which start on the triangles themselves
(cpu/vpl.py).
"""
from __future__ import annotations

import heapq

import numpy as np

from ..scene import Scene
from . import lights as lightmath, patterns

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
FIT_TOLERANCE = 0.02     # a group fitted this well (normal spread + bend + area mismatch) stays whole
MIN_ASPECT = 1e-3        # the rectangle's short half extent is at least this share of its long one


def emissive_triangles(scene: Scene) -> np.ndarray:
    """Indices of the triangles whose material emits, with finite corners and some area."""
    if not scene.materials or scene.triangle_count == 0:
        return np.zeros(0, np.int64)
    emission = np.array([np.asarray(m.emission, np.float64) for m in scene.materials])
    lum = emission[scene.material_index] @ LUMINANCE
    p = scene.positions
    ok = (lum > 0.0) & np.isfinite(p).all(axis=(1, 2))
    return np.flatnonzero(ok)


def closed_surface(corners: np.ndarray) -> bool:
    """Whether triangles (T, 3, 3) close a surface: every edge, by its corners' exact positions,
    is shared by exactly two of them."""
    if len(corners) % 2:
        return False          # a closed surface of triangles has 3T/2 edges
    bits = np.ascontiguousarray(corners.reshape(-1, 3), dtype=np.float32).view(np.uint32).astype(np.uint64)
    # Sorted by a hash of the exact bits: equal corners end up side by side (a collision can
    # only split one corner into two, which reads as open: the safe answer).
    key = (bits[:, 0] << np.uint64(32)) ^ (bits[:, 1] * np.uint64(0x9E3779B1)) ^ (bits[:, 2] << np.uint64(11))
    order = np.argsort(key, kind='stable')
    new = np.ones(len(order), bool)
    new[1:] = np.any(bits[order[1:]] != bits[order[:-1]], axis=1)
    vertex = np.empty(len(order), np.int64)
    vertex[order] = np.cumsum(new) - 1
    vertex = vertex.reshape(-1, 3)
    a = np.concatenate([vertex[:, 0], vertex[:, 1], vertex[:, 2]])
    b = np.concatenate([vertex[:, 1], vertex[:, 2], vertex[:, 0]])
    if np.any(a == b):
        return False
    _, counts = np.unique(np.minimum(a, b) * (vertex.max() + 1) + np.maximum(a, b), return_counts=True)
    return bool(np.all(counts == 2))


TEXTURED_TRIANGLES = 200_000   # at most this many pieces of textured emitters (SUBDIVISIONS each)
SUBDIVISIONS = 3                # a textured emissive triangle is cut into 4^this pieces at most


def subdivide(corners: np.ndarray, uvs: np.ndarray, levels: int):
    """Each triangle (T, 3, 3) with its UVs (T, 3, 2) cut `levels` times into four at its edges'
    midpoints: (T·4^levels, 3, 3) and (…, 3, 2), a triangle's pieces together."""
    for _ in range(levels):
        out_c, out_uv = [], []
        for a in (corners, uvs):
            m01, m12, m20 = 0.5 * (a[:, 0] + a[:, 1]), 0.5 * (a[:, 1] + a[:, 2]), 0.5 * (a[:, 2] + a[:, 0])
            pieces = np.stack([np.stack([a[:, 0], m01, m20], 1), np.stack([m01, a[:, 1], m12], 1),
                               np.stack([m20, m12, a[:, 2]], 1), np.stack([m01, m12, m20], 1)], 1)
            (out_c if a is corners else out_uv).append(pieces.reshape((-1,) + a.shape[1:]))
        corners, uvs = out_c[0], out_uv[0]
    return corners, uvs


class _Triangles:
    """Per-triangle quantities of the emissive triangles, relative to `origin` (float64). A
    textured emission's triangles are cut into pieces (subdivide), each with its texture's
    colour at its centre, so the grouping sees where the colour changes."""

    def __init__(self, scene: Scene, index: np.ndarray, origin: np.ndarray):
        c = scene.positions[index].astype(np.float64) - origin
        cross = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        keep = np.linalg.norm(cross, axis=1) > 0.0
        index, c = index[keep], c[keep]
        obj = scene.object_index[index]
        one_sided, flip = np.zeros(len(index), bool), np.zeros(len(index), bool)
        for o in np.unique(obj):
            mine = np.flatnonzero(obj == o)
            if not closed_surface(c[mine].astype(np.float32)):
                continue
            one_sided[mine] = True
            volume = np.einsum('ij,ij->i', c[mine, 0], np.cross(c[mine, 1], c[mine, 2])).sum()
            flip[mine] = volume < 0.0      # wound inwards: light leaves by the other side
        materials = scene.materials
        mat = scene.material_index[index]
        emission = np.array([np.asarray(m.emission, np.float64) for m in materials])[mat]
        image = np.array([m.emission_texture for m in materials])[mat]
        textured = np.flatnonzero(image >= 0)
        if len(textured):
            levels = int(min(SUBDIVISIONS, max(0, np.floor(np.log(TEXTURED_TRIANGLES / len(textured)) / np.log(4)))))
            pieces = 4 ** levels
            sub_c, sub_uv = subdivide(c[textured], scene.uvs[index[textured]].astype(np.float64), levels)
            parent = np.repeat(textured, pieces)
            factor = np.array([np.asarray(m.emission_factor, np.float64) for m in materials])[mat[parent]]
            centre = sub_c.mean(axis=1)
            normal = np.cross(sub_c[:, 1] - sub_c[:, 0], sub_c[:, 2] - sub_c[:, 0])
            normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
            where = patterns.Where(sub_uv.mean(axis=1), centre + origin, normal, normal, obj[parent])
            sub_emission = factor * patterns.texture_rgb(scene.images, scene.patterns, image[parent],
                                                         where, scene.objects)
            plain = np.flatnonzero(image < 0)
            c = np.concatenate([c[plain], sub_c])
            emission = np.concatenate([emission[plain], sub_emission])
            source = np.concatenate([plain, parent])
            obj, one_sided, flip = obj[source], one_sided[source], flip[source]
        cross = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        twice = np.linalg.norm(cross, axis=1)
        self.area = 0.5 * twice
        self.normal = cross / np.maximum(twice, 1e-300)[:, None] * np.where(flip, -1.0, 1.0)[:, None]
        self.centroid = c.mean(axis=1)
        self.emission = emission
        self.power = self.emission * self.area[:, None]          # per side, over π
        self.object = obj
        self.one_sided = one_sided
        # ∫ x xᵀ dA over each triangle: A/12 (Σ v vᵀ + 9 g gᵀ).
        self.moment = (self.area / 12.0)[:, None, None] * (
            np.einsum('tvi,tvj->tij', c, c) + 9.0 * np.einsum('ti,tj->tij', self.centroid, self.centroid))


def _fit(tri: _Triangles, members: np.ndarray):
    """A rectangle (centre, normal, axis_u, axis_v, radiance) for the triangles `members`, how
    badly it fits (0 for a plane rectangle of one radiance), and whether the group is bent (not
    one plane)."""
    area = tri.area[members]
    total = area.sum()
    centre = (tri.centroid[members] * area[:, None]).sum(axis=0) / total
    normals = tri.normal[members]
    summed = (normals * area[:, None]).sum(axis=0)
    if not tri.one_sided[members[0]]:
        # Two-sided: normals count alike whichever way they point.
        reference = normals[np.argmax(area)]
        signs = np.where(normals @ reference < 0.0, -1.0, 1.0)
        summed = (normals * (area * signs)[:, None]).sum(axis=0)
    cov = tri.moment[members].sum(axis=0) / total - np.outer(centre, centre)
    length = np.linalg.norm(summed)
    spread = 1.0 - length / total
    evals, evecs = np.linalg.eigh(cov)
    normal = summed / length if length > 1e-12 * total else evecs[:, 0]
    plane = np.eye(3) - np.outer(normal, normal)
    evals2, evecs2 = np.linalg.eigh(plane @ cov @ plane)
    u, v = evecs2[:, 2], np.cross(normal, evecs2[:, 2])
    a = np.sqrt(3.0 * max(evals2[2], 0.0))
    b = np.sqrt(3.0 * max(float(v @ cov @ v), 0.0))
    a = max(a, 1e-12)
    b = max(b, MIN_ASPECT * a)
    rect_area = 4.0 * a * b
    bend = np.sqrt(max(float(normal @ cov @ normal), 0.0)) / a
    # How far the radiance strays from its mean over the group (a textured emission's colours).
    radiance_mean = tri.power[members].sum(axis=0) / total
    stray = tri.emission[members] - radiance_mean
    variation = np.sqrt(np.sum(area[:, None] * stray * stray) / total) / max(np.linalg.norm(radiance_mean), 1e-30)
    error = spread + bend + abs(1.0 - total / rect_area) + variation
    radiance = tri.power[members].sum(axis=0) / rect_area
    return (centre, normal, u * a, v * b, radiance), error, spread + bend > FIT_TOLERANCE


def _split(tri: _Triangles, members: np.ndarray, bent: bool):
    """Two halves of a group, or None where it cannot be split: a bent group (its normals spread)
    by its triangles' normals, a flat one by their centroids, along the principal axis of those,
    at the area-weighted mean (which parts two clumps between them, where a median may cut one)."""
    if len(members) < 2:
        return None
    features = tri.normal[members] if bent else tri.centroid[members]
    w = tri.area[members]
    d = features - (features * w[:, None]).sum(axis=0) / w.sum()
    axis = np.linalg.eigh((d * w[:, None]).T @ d)[1][:, -1]
    t = d @ axis
    for left in (t < 0.0, t < np.median(t), t <= np.median(t)):
        if left.any() and not left.all():
            return members[left], members[~left]
    return None


def scene_emitters(scene: Scene, mesh_lights: int) -> list[lightmath.Emitter]:
    """Every emitter of a frame: the scene's lights (those that emit), then at most `mesh_lights`
    rectangles for its emissive surfaces (Quality.mesh_lights). Grouped once per scene and count."""
    key = ("emitters", int(mesh_lights))
    if key not in scene.derived:
        lamps = [e for e in (lightmath.emitter_from_light(l) for l in scene.lights) if e]
        scene.derived[key] = lamps + mesh_emitters(scene, mesh_lights)
    return scene.derived[key]


def mesh_emitters(scene: Scene, limit: int) -> list[lightmath.Emitter]:
    """At most `limit` rectangle emitters standing for the scene's emissive triangles (none for 0)."""
    index = emissive_triangles(scene)
    if limit <= 0 or not len(index):
        return []
    corners = scene.positions[index]
    origin = 0.5 * (corners.min(axis=(0, 1)) + corners.max(axis=(0, 1))).astype(np.float64)
    tri = _Triangles(scene, index, origin)
    if not len(tri.area):
        return []
    groups = [np.flatnonzero(tri.one_sided), np.flatnonzero(~tri.one_sided)]
    heap, order = [], 0

    def push(members):
        nonlocal order
        fit, error, bent = _fit(tri, members)
        heapq.heappush(heap, (-_priority(tri, members, error), order, members, fit, bent))
        order += 1

    for members in (g for g in groups if len(g)):
        push(members)
    leaves = []
    while heap and len(heap) + len(leaves) < limit:
        priority, _, members, fit, bent = heapq.heappop(heap)
        halves = _split(tri, members, bent) if -priority > 0.0 else None
        if halves is None:
            leaves.append((members, fit))
            continue
        for half in halves:
            push(half)
    leaves += [(members, fit) for _, _, members, fit, _ in heap]
    total = sum(float(tri.power[m].sum(axis=0) @ LUMINANCE) for m, _ in leaves)
    emitters = []
    for members, (centre, normal, axis_u, axis_v, radiance) in sorted(leaves, key=lambda l: l[0][0]):
        names = [scene.objects[int(o)].name for o in np.unique(tri.object[members])
                 if int(o) < len(scene.objects)]
        share = float(tri.power[members].sum(axis=0) @ LUMINANCE) / total if total > 0 else 1.0
        emitters.append(lightmath.Emitter(
            f"{', '.join(names[:2])}{f' +{len(names) - 2}' if len(names) > 2 else ''} (emission)",
            lightmath.KIND_POLYGON, radiance, centre + origin, normal, axis_u=axis_u, axis_v=axis_v,
            two_sided=not bool(tri.one_sided[members[0]]), mesh=True, sample_share=share))
    return emitters


def _priority(tri: _Triangles, members: np.ndarray, error: float) -> float:
    """How much splitting a group can gain: its fit's error, weighted by its power."""
    if error <= FIT_TOLERANCE:
        return 0.0
    return error * float(tri.power[members].sum(axis=0) @ LUMINANCE)
