"""Triangles of evaluated Blender meshes as numpy arrays, cached across frames.

`MeshCache` reads an evaluated object's mesh once into object-space triangle arrays (positions,
Blender's corner normals, the render UV map, material slot per triangle) with `foreach_get` only,
and keeps them until the geometry changes, so that an animation re-triangulates only what deforms;
a moved object is re-transformed by `to_world_many` without being read again. Geometry counts as
changed when `depsgraph.updates` reports it (`is_updated_geometry`) or when its fingerprint
(evaluated mesh pointer, element counts, vertex positions) differs, because a depsgraph obtained
outside an update handler (`evaluated_depsgraph_get()` after `frame_set`) reports no updates.
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

# A triangle whose doubled area is below this fraction of its longest edge squared has no
# usable normal or area: a sliver the renderer would only turn into NaNs. Float32 rounding alone
# leaves exactly collinear corners about 6e-8 of that, hence not a smaller bound.
ZERO_AREA_RELATIVE = 1e-7

# Object types whose geometry the depsgraph also hands out as a MESH instance (Blender 5 turns
# curves, text, surfaces and metaballs into a mesh component); `to_mesh()` is the fallback.
CURVE_LIKE_TYPES = {'CURVE', 'FONT', 'SURFACE', 'META'}


@dataclass
class ObjectMesh:
    """One evaluated mesh in object space, triangulated as Blender shades it."""
    positions_object: np.ndarray     # (T, 3, 3) float32
    normals_object: np.ndarray       # (T, 3, 3) float32, unit corner normals
    uvs: np.ndarray                  # (T, 3, 2) float32, zeros where the mesh has no UV map
    slot_index: np.ndarray           # (T,) int32 material slot per triangle
    zero_area_dropped: int           # degenerate triangles left out
    invalid_dropped: int = 0         # triangles with NaN, infinite or out-of-range corners
    fingerprint: tuple = ()
    vertex_positions: np.ndarray | None = None  # (V*3,) float32, to notice missed updates
    tangents_object: np.ndarray | None = None   # (T, 3, 4) float32: each corner's tangent of
                                     # the render UV map (object space) and bitangent sign,
                                     # read only for a tangent-space Normal Map's meshes

    @property
    def triangle_count(self) -> int:
        return int(self.positions_object.shape[0])


def _foreach(collection, attr: str, count: int, dtype) -> np.ndarray:
    values = np.empty(count, dtype=dtype)
    if count:
        collection.foreach_get(attr, values)
    return values


def mesh_fingerprint(mesh: bpy.types.Mesh) -> tuple:
    return (mesh.as_pointer(), len(mesh.vertices), len(mesh.loops), len(mesh.polygons))


def vertex_positions(mesh: bpy.types.Mesh) -> np.ndarray:
    return _foreach(mesh.vertices, "co", len(mesh.vertices) * 3, np.float32)


def corner_tangents(mesh: bpy.types.Mesh, uv_layer, tri_loops: np.ndarray, positions, uvs,
                    normals) -> tuple[np.ndarray, bool]:
    """(T, 3, 4) each triangle corner's tangent and bitangent sign, and whether they are
    Blender's own: MikkTSpace from `Mesh.calc_tangents` (what Cycles reads), or, where Blender
    cannot (faces of more than four corners, no UV map), each triangle's UV tangent made
    orthogonal to the corner normals."""
    count = len(tri_loops)
    if uv_layer is not None:
        try:
            mesh.calc_tangents(uvmap=uv_layer.name)
            tangent = _foreach(mesh.loops, "tangent", len(mesh.loops) * 3, np.float32).reshape(-1, 3)
            sign = _foreach(mesh.loops, "bitangent_sign", len(mesh.loops), np.float32)
            mesh.free_tangents()
            out = np.concatenate([tangent[tri_loops], sign[tri_loops][..., None]], axis=2)
            return np.ascontiguousarray(out, np.float32), True
        except RuntimeError:
            pass
    p = positions.astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = (uvs[:, 1] - uvs[:, 0]).astype(np.float64), (uvs[:, 2] - uvs[:, 0]).astype(np.float64)
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    r = np.where(det != 0.0, 1.0 / np.where(det != 0.0, det, 1.0), 0.0)[:, None]
    t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r
    b = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r
    n = normals.astype(np.float64)
    t3 = t[:, None] - n * np.sum(n * t[:, None], axis=2, keepdims=True)
    t3 = _normalized(t3)
    sign = np.where(np.sum(np.cross(n, t3) * b[:, None], axis=2) < 0.0, -1.0, 1.0)
    out = np.concatenate([t3, sign[..., None]], axis=2).reshape(count, 3, 4)
    return np.ascontiguousarray(out, np.float32), False


def read_mesh(mesh: bpy.types.Mesh, tangents: bool = False) -> ObjectMesh:
    """Triangulate an (evaluated) mesh into object-space arrays, without Python loops; with
    `tangents`, each corner's tangent frame too (corner_tangents)."""
    co = vertex_positions(mesh)
    triangles = mesh.loop_triangles
    tri_count = len(triangles)
    tri_vertices = _foreach(triangles, "vertices", tri_count * 3, np.int32)
    tri_loops = _foreach(triangles, "loops", tri_count * 3, np.int32)
    tri_polygon = _foreach(mesh.loop_triangle_polygons, "value", tri_count, np.int32)

    positions = co.reshape(-1, 3)[tri_vertices].reshape(-1, 3, 3)
    # corner_normals covers flat, smooth, auto-smooth and custom normals alike (Blender 4.1+).
    corner_normals = _foreach(mesh.corner_normals, "vector", len(mesh.loops) * 3, np.float32)
    normals = corner_normals.reshape(-1, 3)[tri_loops].reshape(-1, 3, 3)

    # Cycles maps image textures without a UV Map node with the render-active UV map.
    uv_layer = None
    for layer in mesh.uv_layers:
        if layer.active_render:
            uv_layer = layer
            break
    uv_layer = uv_layer or mesh.uv_layers.active
    if uv_layer is not None and tri_count:
        corner_uvs = _foreach(uv_layer.uv, "vector", len(mesh.loops) * 2, np.float32)
        uvs = corner_uvs.reshape(-1, 2)[tri_loops].reshape(-1, 3, 2)
    else:
        uvs = np.zeros((tri_count, 3, 2), np.float32)

    polygon_material = _foreach(mesh.polygons, "material_index", len(mesh.polygons), np.int32)
    slot_index = polygon_material[tri_polygon] if tri_count else np.zeros(0, np.int32)

    frames = corner_tangents(mesh, uv_layer, tri_loops.reshape(-1, 3), positions, uvs, normals)[0] \
        if tangents and tri_count else None
    valid = _valid_corners(positions)
    keep = valid & _nonzero_area(positions)
    invalid = int(tri_count - np.count_nonzero(valid))
    dropped = int(tri_count - np.count_nonzero(keep)) - invalid
    if dropped or invalid:
        positions, normals, uvs, slot_index = (
            positions[keep], normals[keep], uvs[keep], slot_index[keep])
        frames = frames[keep] if frames is not None else None
    return ObjectMesh(
        positions_object=np.ascontiguousarray(positions, np.float32),
        normals_object=np.ascontiguousarray(_normalized(normals), np.float32),
        uvs=np.ascontiguousarray(uvs, np.float32),
        slot_index=np.ascontiguousarray(slot_index, np.int32),
        zero_area_dropped=dropped,
        invalid_dropped=invalid,
        fingerprint=mesh_fingerprint(mesh),
        vertex_positions=co,
        tangents_object=frames,
    )


# Coordinates beyond this overflow float32 once squared (edge lengths, areas): such a corner is
# as unusable as a NaN one.
MAX_COORDINATE = 1e18


def _valid_corners(positions: np.ndarray) -> np.ndarray:
    """(T,) triangles whose corners are finite and within ±MAX_COORDINATE (the largest magnitude
    of the nine: NaN propagates through np.maximum and compares False, as inf does)."""
    magnitude = np.abs(positions.reshape(len(positions), 9))
    largest = magnitude[:, 0].copy()
    for j in range(1, 9):
        np.maximum(largest, magnitude[:, j], out=largest)
    return largest < MAX_COORDINATE


def _lengths(vectors: np.ndarray) -> np.ndarray:
    """Lengths over the last axis (3), as np.linalg.norm sums them, without its reduction's
    per-row cost."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.sqrt(x * x + y * y + z * z)


def _nonzero_area(positions: np.ndarray) -> np.ndarray:
    e1 = positions[:, 1] - positions[:, 0]
    e2 = positions[:, 2] - positions[:, 0]
    e3 = e2 - e1
    twice_area = _lengths(np.cross(e1, e2))
    longest_sq = np.maximum(np.maximum(np.einsum('ij,ij->i', e1, e1),
                                       np.einsum('ij,ij->i', e2, e2)),
                            np.einsum('ij,ij->i', e3, e3))
    return twice_area > ZERO_AREA_RELATIVE * longest_sq + 1e-30


def _normalized(vectors: np.ndarray) -> np.ndarray:
    length = _lengths(vectors)[..., None]
    # A zero corner normal (possible with broken custom normals) stays zero instead of NaN.
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


def _corner_bounds(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3) float64 least and greatest corner of each of k placed meshes (k, n, 3): a running
    minimum over a small mesh's corners (numpy's reduction over a short axis costs per row),
    numpy's reduction over a large one's."""
    k, n = positions.shape[:2]
    if n > 64:
        return positions.min(axis=1).astype(np.float64), positions.max(axis=1).astype(np.float64)
    lo, hi = positions[:, 0].copy(), positions[:, 0].copy()
    for j in range(1, n):
        np.minimum(lo, positions[:, j], out=lo)
        np.maximum(hi, positions[:, j], out=hi)
    return lo.astype(np.float64), hi.astype(np.float64)


@dataclass
class WorldTriangles:
    """A cached mesh placed in the world by one instance matrix."""
    positions: np.ndarray        # (T, 3, 3) float32
    normals: np.ndarray          # (T, 3, 3) float32, unit
    uvs: np.ndarray              # (T, 3, 2) float32
    slot_index: np.ndarray       # (T,) int32
    flattened_dropped: int       # triangles the matrix flattened to no area
    bbox: tuple | None = None    # (min, max) of the positions (3,) float64, where already known
    tangents: np.ndarray | None = None   # (T, 3, 4) float32, object space (ObjectMesh's)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        if self.bbox is None:
            flat = self.positions.reshape(-1, 3)
            self.bbox = (flat.min(axis=0).astype(np.float64), flat.max(axis=0).astype(np.float64))
        return self.bbox


def normal_matrices(linear: np.ndarray) -> np.ndarray:
    """The matrices (k, 3, 3) that carry normals (as columns) under each of `linear` (k, 3, 3),
    up to length: the cofactor matrix det(M)·M⁻ᵀ, whose columns are cross products of M's
    columns, made to keep outward normals outward when M mirrors (det < 0). Unlike M⁻ᵀ it exists
    for a singular M: an object scaled flat keeps the normals of the faces that keep an area."""
    c0, c1, c2 = linear[:, :, 0], linear[:, :, 1], linear[:, :, 2]
    cofactor = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=2)
    return np.where((np.linalg.det(linear) < 0.0)[:, None, None], -cofactor, cofactor)


def to_world_many(mesh: ObjectMesh, world_from_objects: np.ndarray) -> list[WorldTriangles]:
    """World-space triangles of one cached mesh under each of k object matrices (k, 4, 4), all
    at once: the instances of a mesh (10⁵ geometry-node instances took 53 s one call each,
    nearly all of it numpy's per-call overhead on small arrays). The placed triangles are views
    into one array (float32 products: the arrays are float32 anyway). A mirroring matrix
    (negative scale) reverses each triangle's winding, so the corners are swapped back to keep
    the geometric normal on the side the shading normals point to, as Cycles does. Triangles a
    flattening matrix (a zero scale) leaves without area are dropped."""
    m = np.asarray(world_from_objects, np.float64).reshape(-1, 4, 4)
    k = len(m)
    linear = m[:, :3, :3]
    positions = np.matmul(mesh.positions_object.reshape(1, -1, 3),
                          np.swapaxes(linear, 1, 2).astype(np.float32))
    positions += m[:, None, :3, 3].astype(np.float32)
    normals = np.matmul(mesh.normals_object.reshape(1, -1, 3),
                        np.swapaxes(normal_matrices(linear), 1, 2).astype(np.float32))
    positions = positions.reshape(k, -1, 3, 3)
    normals = _normalized(normals).reshape(k, -1, 3, 3)
    mirrored = np.linalg.det(linear) < 0.0
    order = [0, 2, 1]
    if mirrored.any():
        positions[mirrored] = positions[mirrored][:, :, order]
        normals[mirrored] = normals[mirrored][:, :, order]
    flat = positions.reshape(-1, 3, 3)
    keep = (_valid_corners(flat) & _nonzero_area(flat)).reshape(k, -1)
    mirrored_uvs = np.ascontiguousarray(mesh.uvs[:, order]) if mirrored.any() else None
    frames = mesh.tangents_object
    mirrored_frames = np.ascontiguousarray(frames[:, order]) if frames is not None and mirrored.any() else frames
    lo, hi = _corner_bounds(positions.reshape(k, -1, 3))
    whole = keep.all(axis=1).tolist()
    mirrored = mirrored.tolist()
    placed = []
    for i in range(k):
        uvs = mirrored_uvs if mirrored[i] else mesh.uvs
        tangents = mirrored_frames if mirrored[i] else frames
        if whole[i]:
            placed.append(WorldTriangles(positions[i], normals[i], uvs, mesh.slot_index, 0, (lo[i], hi[i]),
                                         tangents))
        else:
            kept = keep[i]
            placed.append(WorldTriangles(np.ascontiguousarray(positions[i][kept]),
                                         np.ascontiguousarray(normals[i][kept]),
                                         np.ascontiguousarray(uvs[kept]), mesh.slot_index[kept],
                                         int(len(kept) - np.count_nonzero(kept)),
                                         tangents=None if tangents is None else tangents[kept]))
    return placed


def mesh_key(obj: bpy.types.Object) -> tuple[str, str]:
    """Cache key: the original object's name and the evaluated data's name.

    Collection instances of one object share its key; geometry-nodes instances of generated
    geometry are keyed under the object that generated them.
    """
    data_name = obj.data.name if obj.data is not None else ""
    return (obj.original.name, data_name)


class MeshCache:
    """Object-space meshes kept across frames; `evaluations` counts the meshes actually read."""

    def __init__(self):
        self.clear()
        self.evaluations = 0

    def clear(self) -> None:
        """Forget every mesh and image kept."""
        self._entries: dict[tuple[str, str], ObjectMesh] = {}
        self._touched: set[tuple[str, str]] = set()
        self._frame_memo: dict[int, ObjectMesh] = {}
        self.images: dict = {}  # pixel arrays kept across frames by the image table

    def begin_export(self, depsgraph: bpy.types.Depsgraph) -> None:
        """Forget what `depsgraph.updates` says has new geometry; start a new export pass."""
        self._touched = set()
        self._frame_memo = {}
        changed_names = set()
        changed_images = set()
        for update in depsgraph.updates:
            original = update.id.original if update.id is not None else None
            if original is None:
                continue
            if isinstance(original, bpy.types.Image):
                changed_images.add(original.name)
            if update.is_updated_geometry:
                changed_names.add(original.name)
        if changed_names:
            self._entries = {key: entry for key, entry in self._entries.items()
                             if key[0] not in changed_names and key[1] not in changed_names}
        if changed_images:
            self.images.clear()   # an image edited in Blender: read them all again

    def end_export(self) -> None:
        """Drop meshes of objects that were not exported this time (deleted or hidden)."""
        self._entries = {k: v for k, v in self._entries.items() if k in self._touched}
        self._frame_memo = {}

    def get(self, obj: bpy.types.Object, tangents: bool = False) -> ObjectMesh | None:
        """The object-space mesh of an evaluated object whose data is a Mesh, read if needed
        (again where `tangents` are asked for and the mesh was read without)."""
        mesh = obj.data
        if not isinstance(mesh, bpy.types.Mesh):
            return None
        # Thousands of instances of one geometry share one evaluated mesh: read it once.
        pointer = mesh.as_pointer()
        memo = self._frame_memo.get(pointer)
        if memo is not None and (memo.tangents_object is not None or not tangents):
            return memo
        key = mesh_key(obj)
        self._touched.add(key)
        entry = self._entries.get(key)
        if entry is not None and entry.fingerprint == mesh_fingerprint(mesh) \
                and (entry.tangents_object is not None or not tangents) \
                and np.array_equal(entry.vertex_positions, vertex_positions(mesh)):
            self._frame_memo[pointer] = entry
            return entry
        entry = read_mesh(mesh, tangents)
        self.evaluations += 1
        self._entries[key] = entry
        self._frame_memo[pointer] = entry
        return entry

    def get_via_to_mesh(self, obj: bpy.types.Object) -> ObjectMesh | None:
        """Curves, text, surfaces, metaballs without a mesh instance: `to_mesh()`, never cached
        (the temporary mesh is freed again right away)."""
        try:
            mesh = obj.to_mesh()
        except RuntimeError:
            return None
        try:
            if mesh is None:
                return None
            self.evaluations += 1
            return read_mesh(mesh)
        finally:
            obj.to_mesh_clear()
