"""Light linking (Blender 4.0+): a light whose receiver collection includes or excludes objects
lights only the objects it links, in the direct light, against Cycles."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from gi_addon.core import lights
from gi_addon.scene import ObjectInfo
from helpers import ensure_engine_registered, load_build_module
from image_metrics import interior, rel_mse

build = load_build_module()


def test_lit_objects_follows_include_then_exclude():
    objects = [ObjectInfo(n, 0, 1, np.zeros(3), np.zeros(3), source=n) for n in ("Floor", "Ball", "Box")]
    e = lights.Emitter("L", lights.KIND_POINT, np.ones(3), np.zeros(3), np.array([0, 0, -1.0]))
    assert lights.lit_objects(e, objects) is None
    e.receivers = (frozenset({"Ball"}), frozenset())
    assert lights.lit_objects(e, objects).tolist() == [False, True, False]
    e.receivers = (frozenset(), frozenset({"Ball"}))
    assert lights.lit_objects(e, objects).tolist() == [True, False, True]
    e.receivers = (frozenset({"Ball", "Box"}), frozenset({"Box"}))
    assert lights.lit_objects(e, objects).tolist() == [False, True, False]


def linked_scene(state: str):
    """A floor and a red ball lit by a linked lamp from the left (its receivers: the ball, as
    `state`) and an unlinked dimmer one from the right."""
    scene = build.reset()
    build.set_world_color((0.0, 0.0, 0.0))
    build.add_quad("Floor", [(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)],
                   build.diffuse_material("Floor", (0.7, 0.7, 0.7)), pass_index=1)
    ball = build.add_sphere("Ball", 0.6, build.diffuse_material("Red", (0.8, 0.2, 0.1)), (0.2, 0.3, 0.6), pass_index=2)
    lamp = build.add_light("Linked", "POINT", 400.0, (-2.0, -0.5, 2.0), shadow_soft_size=0.1)
    build.add_light("Free", "POINT", 150.0, (2.0, 1.0, 2.5), shadow_soft_size=0.1)
    receivers = bpy.data.collections.new("Receivers")
    receivers.objects.link(ball)
    receivers.collection_objects[0].light_linking.link_state = state
    lamp.light_linking.receiver_collection = receivers
    build.add_camera((0.5, -5.0, 3.0), (0.0, 0.3, 0.4))
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    scene.render.resolution_percentage = 100
    return scene


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    from engine_render import direct_light_pair
    ensure_engine_registered()
    return {state: direct_light_pair(linked_scene(state), tmp_path_factory.mktemp(state) / "cycles.exr",
                                     ["Combined", "Diffuse Direct", "Object Index"])
            for state in ("INCLUDE", "EXCLUDE")}


@pytest.mark.cycles
@pytest.mark.parametrize("state", ["INCLUDE", "EXCLUDE"])
def test_a_linked_light_lights_only_its_receivers_as_in_cycles(renders, state):
    """INCLUDE: the left lamp lights the ball only, the floor gets the right lamp alone; EXCLUDE:
    the other way round. Diffuse Direct on each object against Cycles: measured relMSE 4e-5 to
    4.3e-4; with the link ignored (as before) the unlinked object was at 48-78."""
    ours, ref = renders[state]
    index = np.rint(ref["Object Index"][..., 0])
    for obj in (1, 2):
        keep = interior(index, 2) & (index == obj)
        assert keep.sum() > 50
        assert rel_mse(ours["Diffuse Direct"][..., :3], ref["Diffuse Direct"][..., :3], keep) < 2e-3, obj
        assert ours["Diffuse Direct"][keep][:, 0].mean() == pytest.approx(ref["Diffuse Direct"][keep][:, 0].mean(), rel=0.03)


def shadow_linked_scene(state: str):
    """The same floor and ball, the left lamp linked to light everything but shadowed only as
    its blocker collection says: the ball as `state` (EXCLUDE: the ball casts no shadow of it)."""
    scene = linked_scene("INCLUDE")
    lamp = bpy.data.objects["Linked"]
    lamp.light_linking.receiver_collection = None
    blockers = bpy.data.collections.new("Blockers")
    blockers.objects.link(bpy.data.objects["Ball"])
    blockers.collection_objects[0].light_linking.link_state = state
    lamp.light_linking.blocker_collection = blockers
    return scene


def test_shadow_linking_reads_the_blockers():
    from gi_addon.export.depsgraph import export_scene
    shadow_linked_scene("EXCLUDE")
    scene = export_scene(bpy.context.evaluated_depsgraph_get())
    linked = next(l for l in scene.lights if l.name == "Linked")
    assert linked.receivers is None and linked.blockers == (frozenset(), frozenset({"Ball"}))


@pytest.mark.cycles
def test_a_shadow_linked_light_is_shadowed_by_its_blockers_alone_as_in_cycles(tmp_path):
    """EXCLUDE: the ball casts no shadow of the left lamp on the floor (the right lamp's shadow
    stays); INCLUDE: only the ball shadows it, as without linking here. The floor's Diffuse
    Direct against Cycles in both, and the left lamp's shadow there in one only. Measured: relMSE
    4e-5 and 6e-6; with the blockers ignored (as before) EXCLUDE was at 1.1e-2."""
    from engine_render import direct_light_pair
    ensure_engine_registered()
    means = {}
    for state in ("INCLUDE", "EXCLUDE"):
        ours, ref = direct_light_pair(shadow_linked_scene(state), tmp_path / f"{state}.exr",
                                      ["Combined", "Diffuse Direct", "Object Index"])
        index = np.rint(ref["Object Index"][..., 0])
        floor = interior(index, 2) & (index == 1)
        assert rel_mse(ours["Diffuse Direct"][..., :3], ref["Diffuse Direct"][..., :3], floor) < 2e-3, state
        means[state] = (ours["Diffuse Direct"][floor].mean(), ref["Diffuse Direct"][floor].mean())
    ours_gain = means["EXCLUDE"][0] / means["INCLUDE"][0]
    cycles_gain = means["EXCLUDE"][1] / means["INCLUDE"][1]
    assert cycles_gain > 1.02 and ours_gain == pytest.approx(cycles_gain, rel=0.01)


def test_a_linked_lights_paths_start_only_on_its_receivers():
    """The light paths of a lamp that lights only the ball leave their first VPLs on the ball
    alone (the floor never gets its light, so nothing of it bounces off the floor); the unlinked
    lamp's paths meet both."""
    from gi_addon.core.quality import Quality
    from gi_addon.cpu import vpl as cpuvpl
    from gi_addon.cpu.raytrace import RayTracer
    from gi_addon.export.depsgraph import export_scene
    linked_scene("INCLUDE")
    scene = export_scene(bpy.context.evaluated_depsgraph_get())
    quality = Quality(vpl_count=3000, vpl_seed=3)
    with RayTracer(scene, workers=0) as tracer:
        v = cpuvpl.generate(scene, tracer, quality, 2)
    first = np.flatnonzero(v.bounce == 0)
    p, w = v.position[first], v.towards[first]
    lamp = np.array([-2.0, -0.5, 2.0])           # the linked one; its paths' first VPLs face it
    to_lamp = (lamp - p) / np.linalg.norm(lamp - p, axis=1, keepdims=True)
    linked = np.abs(np.sum(w * to_lamp, axis=1) - 1.0) < 1e-6
    on_floor = np.abs(p[:, 2]) < 1e-4
    assert linked.sum() > 100 and (~linked).sum() > 100
    assert not np.any(on_floor[linked])
    assert np.any(on_floor[~linked]) and np.any(~on_floor[~linked])
