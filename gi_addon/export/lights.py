"""Blender lights as `Light` records, in Blender's own units.

The colour is what Cycles calls the light's strength: colour (× blackbody colour when
`use_temperature`) × energy × 2^exposure, in W (point, spot, area) or W/m² (sun); turning that
into radiance is the renderer's business. The 4×4 matrix is the instance's, so instanced lights
(collection or geometry-nodes instances) each get their own record.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..scene import Light


def light_color(light: bpy.types.Light) -> np.ndarray:
    """Cycles' light strength: colour × temperature colour × energy × 2^exposure."""
    color = np.array(light.color[:3], np.float64)
    if getattr(light, "use_temperature", False):
        color = color * np.array(light.temperature_color[:3], np.float64)
    return color * float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))


def read_light(name: str, light: bpy.types.Light, world_from_light) -> Light:
    """One light record; `world_from_light` is the instance matrix (shines along its -Z)."""
    record = Light(
        name=name,
        type=light.type,
        color=light_color(light),
        world_from_light=np.array(world_from_light, np.float64).reshape(4, 4),
        cast_shadow=bool(light.use_shadow),
        normalize=bool(getattr(light, "normalize", True)),
    )
    if light.type in {'POINT', 'SPOT'}:
        record.radius = float(light.shadow_soft_size)
        record.soft_falloff = bool(getattr(light, "use_soft_falloff", True))
    if light.type == 'SPOT':
        record.spot_size = float(light.spot_size)
        record.spot_blend = float(light.spot_blend)
    elif light.type == 'SUN':
        record.angle = float(light.angle)
    elif light.type == 'AREA':
        record.shape = light.shape
        record.size_x = float(light.size)
        # Square and disk lights ignore size_y in Blender: store what Blender renders.
        record.size_y = float(light.size_y) if light.shape in {'RECTANGLE', 'ELLIPSE'} \
            else float(light.size)
        record.spread = float(light.spread)
    return record


def _linked(collection, state: str, included: set, excluded: set) -> None:
    """The objects of a light-linking collection into included or excluded by their link state;
    a child collection's state holds for everything in it."""
    # collection_objects and collection_children hold the link states, in the order of objects
    # and children (bpy 5.0.1: they name neither).
    for obj, entry in zip(collection.objects, collection.collection_objects):
        s = getattr(getattr(entry, "light_linking", None), "link_state", state)
        (included if s == 'INCLUDE' else excluded).add(obj.original.name)
    for child, entry in zip(collection.children, collection.collection_children):
        s = getattr(getattr(entry, "light_linking", None), "link_state", state)
        for obj in child.all_objects:
            (included if s == 'INCLUDE' else excluded).add(obj.original.name)


def light_receivers(obj, which: str = "receiver_collection") -> tuple | None:
    """Blender 4.0+ light linking of a light object: (included, excluded) object names of its
    receiver collection (or, with which='blocker_collection', of the objects that shadow it),
    None when it has none (it lights, or is shadowed by, everything)."""
    linking = getattr(obj, "light_linking", None)
    collection = getattr(linking, which, None) if linking is not None else None
    if collection is None:
        return None
    included, excluded = set(), set()
    _linked(collection, 'INCLUDE', included, excluded)
    return frozenset(included), frozenset(excluded)
