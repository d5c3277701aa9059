"""Export an evaluated depsgraph into the renderer's numpy `Scene`.

Walks `depsgraph.object_instances` once (real objects, collection, geometry-nodes and particle
instances alike), takes object-space triangles from a `MeshCache` and puts them in world space
with each instance's matrix, maps material slots to one scene-wide material list, and gathers
lights, the camera and the world. Everything the exporter approximates or drops ends up, once, in
`Scene.warnings`.
"""
from __future__ import annotations

import bpy
import numpy as np

from .camera import read_camera, with_raster_near
from .lights import light_receivers, read_light
from .images import ImageTable
from .materials import MaterialTable
from .mesh import CURVE_LIKE_TYPES, MeshCache, ObjectMesh, mesh_key, to_world_many
from ..bulk import collector_paused
from ..core.patterns import constant_tables, hash_uint2
from ..scene import ObjectInfo, Scene
from .world import read_world

# Custom property holding a cube-map reference point override (world space, metres).
REFERENCE_POINT_PROPERTY = "gi_reference_point"
# persistent_id entries past the instancing depth hold this filler.
_UNUSED_PERSISTENT_ID = 2147483647


def _instance_name(instance, obj) -> str:
    if not instance.is_instance:
        return obj.name
    path = "-".join(str(i) for i in instance.persistent_id if i != _UNUSED_PERSISTENT_ID)
    parent = instance.parent.name if instance.parent is not None else "?"
    return f"{parent}/{obj.name}[{path}]"


def _cycles_string_hash(text: str) -> int:
    """Cycles hash_string: i = i · 37 + each byte, in 32 bits."""
    h = 0
    for byte in text.encode("utf-8"):
        h = (h * 37 + byte) & 0xFFFFFFFF
    return h


def random_key(instance, obj) -> int:
    """The 32-bit key of Object Info's Random as Cycles 5.0.1 makes it: an instance's random_id
    from the depsgraph, a real object's hash_uint2(hash_string(name), 0) (measured: three named
    planes render Cycles' values to the bit). random_numbers turns keys into the numbers."""
    if instance.is_instance:
        return int(instance.random_id) & 0xFFFFFFFF
    return int(hash_uint2(np.uint32(_cycles_string_hash(obj.name)), np.uint32(0)))


def random_numbers(keys) -> list[float]:
    """Cycles' object random numbers of keys: float32(key) / (2³² − 1), in float32."""
    return (np.asarray(keys, np.uint32).astype(np.float32) * np.float32(1.0 / 4294967295.0)).tolist()


def _slot_materials(obj, materials: MaterialTable) -> np.ndarray:
    """Scene material index per material slot of the object (empty slot → default)."""
    # material_slots already resolves each slot's link (OBJECT or DATA).
    slots = [slot.material for slot in obj.material_slots]
    if not slots and isinstance(obj.data, bpy.types.Mesh):
        slots = list(obj.data.materials)  # generated instance geometry carries its own
    if not slots:
        return np.zeros(1, np.int32)
    return np.array([materials.index_of(m) for m in slots], np.int32)


def _triangle_materials(slot_materials: np.ndarray, slot_index: np.ndarray) -> np.ndarray:
    """Each triangle's scene material (int32): Blender clamps a face's index to the last slot."""
    return slot_materials[np.clip(slot_index, 0, len(slot_materials) - 1)].astype(np.int32)


def _has_reference_point(obj) -> bool:
    """Whether the object sets its own cube-map reference point (see _reference_point)."""
    original = obj.original if obj.original is not None else obj
    settings = getattr(original, "gi_addon", None)
    return bool(settings is not None and settings.use_reference_point) or \
        original.get(REFERENCE_POINT_PROPERTY) is not None


def _reference_point(obj, world_from_instance: np.ndarray) -> np.ndarray | None:
    """The object's cube-map reference point (world), or None for its bounding-box centre.

    The object panel's Custom Reference Point (object space) comes first; a custom property
    `gi_reference_point` (world space, for scripts) second. Both are read from the original:
    setting them does not tag the depsgraph, so the evaluated copy can lag behind."""
    original = obj.original if obj.original is not None else obj
    settings = getattr(original, "gi_addon", None)
    if settings is not None and settings.use_reference_point:
        local = np.append(np.array(settings.reference_point, np.float64), 1.0)
        return (world_from_instance @ local)[:3]
    value = original.get(REFERENCE_POINT_PROPERTY)
    if value is None:
        return None
    try:
        point = np.array([float(v) for v in value], np.float64)
    except (TypeError, ValueError):
        return None
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        return None
    # The property is a world position of the object itself; an instance carries it along.
    world_from_object = np.array(obj.matrix_world, np.float64)
    try:
        instance_from_object = world_from_instance @ np.linalg.inv(world_from_object)
    except np.linalg.LinAlgError:
        return point
    return (instance_from_object @ np.append(point, 1.0))[:3]


def _generated_space(obj) -> tuple[np.ndarray, np.ndarray]:
    """Generated texture coordinates as Cycles makes them from the mesh's texture space
    (blender/mesh.cpp mesh_texture_space): generated = p_object · 0.5 / size + (0.5 − loc · 0.5 /
    size), an axis of zero size at 0.5."""
    data = obj.data
    location = np.array(getattr(data, "texspace_location", (0.0, 0.0, 0.0)), np.float64)
    size = np.array(getattr(data, "texspace_size", (1.0, 1.0, 1.0)), np.float64)
    scale = np.where(size != 0.0, 0.5 / np.where(size != 0.0, size, 1.0), 0.0)
    return scale, 0.5 - location * scale


def _inverses(world_from_objects: np.ndarray) -> np.ndarray:
    """object_from_world of each matrix (k, 4, 4) at once; a singular one (a zero scale) by its
    pseudo-inverse."""
    try:
        return np.linalg.inv(world_from_objects)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(world_from_objects)


class _Builder:
    """The scene's triangles and objects, in the depsgraph's order. Instances are placed in the
    world per mesh, all of a mesh's at once (`to_world_many`), when the arrays are asked for."""

    def __init__(self, cache: MeshCache, materials: MaterialTable):
        self.cache = cache
        self.materials = materials
        self._pending: list[tuple] = []             # (mesh, world_from_object, name, obj facts)
        self._facts: dict[tuple, tuple] = {}        # by (object, mesh): slot materials, whether
                                                    # they need tangents, Generated's space,
                                                    # pass index, a reference point set
        self.positions: list[np.ndarray] = []
        self.normals: list[np.ndarray] = []
        self.uvs: list[np.ndarray] = []
        self.tangents: list = []                    # per object: (T, 3, 4) or None
        self.material_index: list[np.ndarray] = []
        self.objects: list[ObjectInfo] = []
        self.triangle_total = 0
        self.warnings: list[str] = []
        self.zero_area: dict[str, int] = {}
        self.invalid: dict[str, int] = {}

    def add(self, instance, obj, mesh: ObjectMesh | None) -> None:
        if mesh is None:
            return
        if mesh.zero_area_dropped:
            self.zero_area[obj.name] = mesh.zero_area_dropped
        if mesh.invalid_dropped:
            self.invalid[obj.name] = mesh.invalid_dropped
        if mesh.triangle_count == 0:
            return  # an empty mesh (or only degenerate faces): nothing to draw or to capture
        name = _instance_name(instance, obj)
        world_from_object = np.array(instance.matrix_world, np.float64)
        # What every instance of one object and mesh shares, read once (10⁵ instances of a
        # geometry-nodes scatter are one object).
        key = (obj.original.name if obj.original is not None else obj.name, mesh_key(obj))
        facts = self._facts.get(key)
        if facts is None:
            slot_materials = _slot_materials(obj, self.materials)
            facts = self._facts[key] = (
                slot_materials,
                any(self.materials.materials[int(i)].needs_tangents for i in slot_materials),
                _generated_space(obj), int(obj.pass_index), _has_reference_point(obj),
                tuple(obj.color), None if instance.is_instance else random_key(instance, obj))
        slot_materials, needs_tangents, generated, pass_index, has_reference, color, named = facts
        if needs_tangents and mesh.tangents_object is None:
            mesh = self.cache.get(obj, tangents=True) or mesh   # a tangent-space Normal Map
        reference = _reference_point(obj, world_from_object) if has_reference else None
        info = (named if named is not None and not instance.is_instance else random_key(instance, obj), color)
        self._pending.append((mesh, world_from_object, name, slot_materials, pass_index,
                              reference, key[0], generated, info))

    def _place(self) -> None:
        """Every pending instance into the world, a mesh's instances at once, kept in order."""
        if not self._pending:
            return
        by_mesh: dict[int, list[int]] = {}
        for i, entry in enumerate(self._pending):
            by_mesh.setdefault(id(entry[0]), []).append(i)
        placed = [None] * len(self._pending)
        inverses = [None] * len(self._pending)
        for indices in by_mesh.values():
            mesh = self._pending[indices[0]][0]
            matrices = np.stack([self._pending[i][1] for i in indices])
            for i, world in zip(indices, to_world_many(mesh, matrices)):
                placed[i] = world
            for i, inverse in zip(indices, _inverses(matrices)):
                inverses[i] = inverse
        materials: dict[tuple, np.ndarray] = {}      # per (mesh, slots): each triangle's material
        randoms = random_numbers([entry[8][0] for entry in self._pending])
        for (mesh, world_from_object, name, slot_materials, pass_index, reference_point, source,
             generated, (_, color)), world, object_from_world, random in zip(
                self._pending, placed, inverses, randoms):
            info = (random, color)
            if world.flattened_dropped:
                tri_material = None
            else:
                key = (id(mesh), id(slot_materials))
                tri_material = materials.get(key)
                if tri_material is None:
                    tri_material = materials[key] = _triangle_materials(slot_materials, world.slot_index)
            self._append(name, world, slot_materials, pass_index, reference_point, tri_material, source,
                         object_from_world, generated, info, world_from_object[:3, 3])
        self._pending = []

    def _append(self, name, placed, slot_materials, pass_index, reference_point, tri_material=None,
                source: str = "", object_from_world=None, generated=None, info=(0.0, (1.0, 1.0, 1.0, 1.0)),
                location=None) -> None:
        if len(placed.positions) == 0:
            self.warnings.append(f"Object '{name}' is scaled to nothing (a zero scale on two or "
                                 "more axes): it has no area to render")
            return
        positions, normals = placed.positions, placed.normals
        if tri_material is None:
            tri_material = _triangle_materials(slot_materials, placed.slot_index)
        bbox_min, bbox_max = placed.bounds()
        self.objects.append(ObjectInfo(
            name=name,
            first_triangle=self.triangle_total,
            triangle_count=len(positions),
            bbox_min=bbox_min,
            bbox_max=bbox_max,
            pass_index=pass_index,
            reference_point=reference_point,
            source=source,
            object_from_world=object_from_world,
            generated=generated if generated is not None else (np.ones(3), np.zeros(3)),
            random=info[0], color=info[1], location=location,
        ))
        self.positions.append(positions)
        self.normals.append(normals)
        self.uvs.append(placed.uvs)
        self.tangents.append(placed.tangents)
        self.material_index.append(tri_material)
        self.triangle_total += len(positions)

    def arrays(self):
        self._place()
        if not self.positions:
            return (np.zeros((0, 3, 3), np.float32), np.zeros((0, 3, 3), np.float32),
                    np.zeros((0, 3, 2), np.float32), np.zeros(0, np.int32), np.zeros(0, np.int32))
        object_index = np.repeat(np.arange(len(self.objects), dtype=np.int32),
                                 [info.triangle_count for info in self.objects])
        return (np.concatenate(self.positions), np.concatenate(self.normals),
                np.concatenate(self.uvs), np.concatenate(self.material_index), object_index)


def _scene_tangents(builder: _Builder) -> np.ndarray | None:
    """(T, 3, 4) every corner's object-space tangent frame where some mesh has one (zeros for the
    others), None where none does."""
    if all(t is None for t in builder.tangents):
        return None
    return np.concatenate([t if t is not None else np.zeros((len(p), 3, 4), np.float32)
                           for t, p in zip(builder.tangents, builder.positions)]).astype(np.float32)


def counted(names: list[str], noun: str) -> str:
    """'1 light', '3 lights'."""
    return f"{len(names)} {noun}{'s' if len(names) != 1 else ''}"


def listed(names: list[str], most: int = 5) -> str:
    """The names sorted, the first `most` of them, '…' for the rest: for a warning."""
    names = sorted(names)
    return ", ".join(names[:most]) + (" …" if len(names) > most else "")


def _dedupe(messages: list[str]) -> list[str]:
    return list(dict.fromkeys(messages))


def export_scene(depsgraph: bpy.types.Depsgraph, mesh_cache: MeshCache | None = None,
                 camera: bool = True) -> Scene:
    """The renderer's `Scene` for an evaluated depsgraph.

    Pass the same `mesh_cache` for every frame of an animation (or every viewport update) so
    that meshes whose geometry did not change are not read again. camera=False: the scene's
    camera is not read (the viewport looks through its own view; a panoramic scene camera,
    which a frame refuses, does not stop it).

    A hundred thousand instances make a few objects each: the walk runs with the cyclic garbage
    collector paused (bulk.py).
    """
    with collector_paused():
        return _export(depsgraph, mesh_cache, camera)


def _export(depsgraph, mesh_cache: MeshCache | None, camera: bool) -> Scene:
    cache = mesh_cache if mesh_cache is not None else MeshCache()
    cache.begin_export(depsgraph)
    images = ImageTable(cache.images, depsgraph.scene.frame_current)
    materials = MaterialTable(images)
    builder = _Builder(cache, materials)
    lights, unlit = [], []     # unlit: lights whose colour or power is not a finite number
    negative: list[str] = []   # lights of negative power
    curve_like: set[str] = set()
    meshed_parents: set[str] = set()

    # Instance objects are only valid while the iterator is on them: use them right away.
    for instance in depsgraph.object_instances:
        obj = instance.object
        if not instance.show_self:
            continue  # an emitter or instancer hidden behind what it instances
        if obj.type == 'LIGHT':
            light = read_light(_instance_name(instance, obj), obj.data, instance.matrix_world)
            light.receivers = light_receivers(obj)
            light.blockers = light_receivers(obj, "blocker_collection")
            if np.all(np.isfinite(light.color)):
                lights.append(light)
                if np.any(light.color < 0.0):
                    negative.append(light.name)
            else:
                unlit.append(light.name)
        elif isinstance(obj.data, bpy.types.Mesh):
            if instance.is_instance and instance.parent is not None:
                meshed_parents.add(instance.parent.original.name)
            builder.add(instance, obj, cache.get(obj))
        elif obj.type in CURVE_LIKE_TYPES and not instance.is_instance:
            curve_like.add(obj.original.name)

    # Blender 5 hands out the mesh of curves, text, surfaces and metaballs as a MESH instance;
    # only objects that got none are converted with to_mesh().
    missing = curve_like - meshed_parents
    if missing:
        for instance in depsgraph.object_instances:
            obj = instance.object
            if not instance.is_instance and obj.original.name in missing:
                builder.add(instance, obj, cache.get_via_to_mesh(obj))
    cache.end_export()

    positions, normals, uvs, material_index, object_index = builder.arrays()
    world = read_world(depsgraph.scene.world, images)
    images.prune()
    camera = read_camera(depsgraph) if camera else None
    if camera is not None:
        camera = with_raster_near(camera, positions)

    warnings = list(builder.warnings)
    if builder.invalid:
        total = sum(builder.invalid.values())
        where = ", ".join(f"'{n}' {c}" for n, c in sorted(builder.invalid.items()))
        warnings.append(f"{total} triangles with NaN, infinite or huge (beyond ±1e18) vertex "
                        f"coordinates dropped ({where})")
    if builder.zero_area:
        total = sum(builder.zero_area.values())
        where = ", ".join(f"'{n}' {c}" for n, c in sorted(builder.zero_area.items()))
        warnings.append(f"{total} zero-area triangles dropped ({where})")
    if unlit:
        warnings.append(f"{counted(unlit, 'light')} with a colour or power that is not a finite number "
                        f"(NaN or infinite) left out (Cycles renders the whole frame black): {listed(unlit)}")
    if negative:
        its = "their" if len(negative) > 1 else "its"
        warnings.append(f"{counted(negative, 'light')} of negative power: {its} direct light is subtracted, "
                        f"as Cycles does, {its} indirect light is left out: {listed(negative)}")
    warnings += materials.warnings()
    warnings += world.warnings
    return Scene(
        positions=positions, normals=normals, uvs=uvs,
        material_index=material_index, object_index=object_index,
        materials=materials.materials, objects=builder.objects, lights=lights,
        world=world, camera=camera, patterns=images.patterns.programs,
        # The node programs' constants tables go last (core/patterns.py constant_tables).
        images=images.images + constant_tables(images.patterns.programs),
        warnings=_dedupe(warnings),
        diffuse_bounces=read_diffuse_bounces(depsgraph.scene),
        tangents=_scene_tangents(builder),
    )


def read_diffuse_bounces(scene) -> int:
    """The diffuse bounces the scene's Light Paths allow (Cycles' settings, which the scene keeps
    whatever engine renders it): min(Max Bounces, Diffuse Bounces); Cycles' defaults (12, 4)
    where the scene has none."""
    cycles = getattr(scene, "cycles", None)
    total = int(getattr(cycles, "max_bounces", 12))
    diffuse = int(getattr(cycles, "diffuse_bounces", 4))
    return max(0, min(total, diffuse))
