"""What differs between two exported scenes of the same Blender scene, and what of a frame it
invalidates (no bpy here): the viewport's session (viewport.py) and an animation's frames
(pipeline.FrameCache) keep the rest.

Found by comparing the exported scenes themselves, whatever Blender's depsgraph said: objects by
their triangles, materials, emitters, the world and images by value. The camera is not compared:
what depends on it is the callers' to say.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .core import lights as lightmath, mesh_lights
from .scene import Scene


@dataclass
class SceneChange:
    """What differs between two exported scenes (found by comparing them, whatever the
    depsgraph said), in the new scene's numbering."""
    objects: set = field(default_factory=set)       # names moved, edited, added or removed
    moved_boxes: list = field(default_factory=list)  # their bounds (lo, hi), before and after
    materials: list = field(default_factory=list)   # indices of edited materials
    emitters: set = field(default_factory=set)      # indices of changed emitters
    world: bool = False
    images: bool = False
    layout: bool = False     # objects or materials added, removed or renumbered: nothing is kept

    @property
    def nothing(self) -> bool:
        return not (self.objects or self.materials or self.emitters or self.world
                    or self.images or self.layout)


def _object_arrays(scene: Scene, info):
    part = slice(info.first_triangle, info.first_triangle + info.triangle_count)
    return (scene.positions[part], scene.normals[part], scene.uvs[part], scene.material_index[part])


def scene_change(old: Scene, new: Scene, mesh_light_count: int) -> SceneChange:
    """What changed from `old` to `new` (exported scenes of the same Blender scene)."""
    change = SceneChange()
    old_objects = {o.name: o for o in old.objects}
    new_objects = {o.name: o for o in new.objects}
    if [o.name for o in old.objects] != [o.name for o in new.objects] or \
            [m.name for m in old.materials] != [m.name for m in new.materials]:
        change.layout = True
    for name in old_objects.keys() | new_objects.keys():
        a, b = old_objects.get(name), new_objects.get(name)
        if a is not None and b is not None and a.triangle_count == b.triangle_count and \
                a.pass_index == b.pass_index and all(
                    np.array_equal(x, y) for x, y in zip(_object_arrays(old, a), _object_arrays(new, b))):
            continue
        change.objects.add(name)
        change.moved_boxes += [(o.bbox_min, o.bbox_max) for o in (a, b) if o is not None]
    if not change.layout:
        change.materials = [i for i, (a, b) in enumerate(zip(old.materials, new.materials)) if repr(a) != repr(b)]
    before = mesh_lights.scene_emitters(old, mesh_light_count)
    after = mesh_lights.scene_emitters(new, mesh_light_count)
    if len(before) != len(after):
        change.emitters = set(range(len(after)))
    else:
        change.emitters = {i for i, (a, b) in enumerate(zip(before, after)) if repr(a) != repr(b)}
    change.world = repr(old.world) != repr(new.world)
    # The node programs' constants tables (the last images) change with a number in a node:
    # the materials using programs are made again, with the atlas, but nothing else.
    old_images, new_images = old.images[:len(old.images) - len(old.patterns)], \
        new.images[:len(new.images) - len(new.patterns)]
    change.images = _images_differ(old_images, new_images)
    tables = _images_differ(old.images[len(old_images):], new.images[len(new_images):])
    if tables and not change.layout:
        change.materials = sorted(set(change.materials) | set(range(len(new.materials))))
    if old.diffuse_bounces != new.diffuse_bounces:
        change.world = True        # the light paths' length: redo everything lit
    return change


def _images_differ(old, new) -> bool:
    return len(old) != len(new) or any(
        a.pixels.shape != b.pixels.shape or not np.array_equal(a.pixels, b.pixels)
        for a, b in zip(old, new))


def shadow_redo(change: SceneChange, emitters) -> set:
    """The shadow-map sets a change invalidates (emitter indices, "world"): the changed emitters',
    those of the emitters a moved object can shadow (core/lights.can_shadow, before or after the
    move), and the world's when geometry moved or the world changed."""
    redo = set(change.emitters)
    for i, e in enumerate(emitters):
        if any(lightmath.can_shadow(e, lo, hi) for lo, hi in change.moved_boxes):
            redo.add(i)
    if change.objects or change.world:
        redo.add("world")
    return redo
