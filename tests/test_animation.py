"""An animation's frames in one process (issue 22): each keeps what the frame before made where
nothing it depends on changed (pipeline.FrameCache), and renders the same as if it were alone."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from gi_addon import engine
from engine_render import open_sample, render_passes

SIZE = (40, 30)


def animate(scene):
    """cornell_metals over 5 frames: 1 → 2 the camera moves, 2 → 3 the gold sphere, 3 → 4 the
    area light, 4 → 5 nothing."""
    camera, gold, light = scene.camera, bpy.data.objects["GoldSphere"], bpy.data.objects["AreaLight"]
    for obj, frames, axis, step in ((camera, (1, 2), 0, 0.1), (gold, (2, 3), 0, 0.15), (light, (3, 4), 0, 0.2)):
        start = obj.location[axis]
        for frame, at in zip(frames, (start, start + step)):
            obj.location[axis] = at
            obj.keyframe_insert("location", index=axis, frame=frame)
        for curve in obj.animation_data.action.fcurves if hasattr(obj.animation_data.action, "fcurves") else ():
            for key in curve.keyframe_points:
                key.interpolation = 'CONSTANT'
    scene.frame_start, scene.frame_end = 1, 5


def render_frames(scene, frames, alone: bool):
    out = []
    for frame in frames:
        if alone:
            engine._FRAME_CACHE.clear()
        scene.frame_set(frame)
        passes = render_passes(scene, *SIZE)
        out.append((passes, engine.last_render["plan"]))
    return out


def test_frames_keep_what_did_not_change_and_render_as_if_alone():
    """Five frames rendered in turn, then each alone (the cache emptied first): every pass is
    bit-identical, and each frame's plan says it kept
    - the camera's move: the upload, the light paths, the shadow maps and the cube maps;
    - the sphere's: nothing of the geometry (upload, light paths, every light's shadow maps: a
      point light's cube maps hold it; the cube maps: they show it);
    - the area light's: the lamp's shadow maps;
    - a frame like the one before: everything."""
    scene = open_sample("cornell_metals")
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", 'POINT'))
    lamp.data.energy = 20.0
    lamp.location = (0.6, -0.6, 1.5)
    scene.collection.objects.link(lamp)
    animate(scene)
    engine._FRAME_CACHE.clear()
    together = render_frames(scene, range(1, 6), alone=False)
    alone = together[:1] + render_frames(scene, range(2, 6), alone=True)
    engine._FRAME_CACHE.clear()
    for (a, _), (b, _) in zip(together, alone):
        assert a.keys() == b.keys()
        for name in a:
            assert np.array_equal(a[name], b[name]), name
    said = [(p["reuse"]["why"], p["reuse"]["upload"], p["reuse"]["light_paths"], p["reuse"]["shadow_maps"],
             p["captures_reused"]) for _, p in together]
    assert said == [
        ("a first frame", True, True, ["AreaLight", "Lamp"], False),
        ("the camera changed", False, False, [], True),
        ("GoldSphere changed", True, True, ["AreaLight", "Lamp"], False),
        ("AreaLight changed", True, True, ["AreaLight"], False),
        ("nothing changed", False, False, [], True)], said
