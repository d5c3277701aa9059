"""An animation's frames in one process (issue 22): each keeps what the frame before made where
nothing it depends on changed (pipeline.FrameCache), and renders the same as if it were alone."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from gi_addon import engine
from engine_render import open_sample, render_passes
from gi_addon.core.quality import preset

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


# --- the Vector pass ------------------------------------------------------------------------------
def test_the_motion_pass_matches_its_twin():
    """motion.glsl's vectors of each sample against core/motion.surface_vectors at the G-buffer's
    points: cornell_metals at 48 × 36 with the gold sphere 0.1 m to the left and 0.05 m up in the
    frame before and the silver one 0.08 m forward in the frame after, the camera 0.1 m to the
    right and turned 2° in the frame after. Every covered sample within 2e-3 px (float32), the
    world's samples 0, and where nothing moved, 0 exactly."""
    import dataclasses
    from gi_addon.core import motion
    from gi_addon.frame import camera_view
    from gi_addon.gpu.renderer import FrameRenderer
    from gi_addon.scene import Motion
    from gpu_context import run_in_gpu_context
    from mirror_measure import export_sample
    scene = export_sample("cornell_metals", 48, 36)
    offsets = {"pre": {"GoldSphere": (-0.1, 0.0, 0.05)}, "post": {"SilverSphere": (0.0, -0.08, 0.0)}}
    corners, by_object = {}, {}
    for when, moved in offsets.items():
        shift = np.zeros((len(scene.objects), 3))
        for i, o in enumerate(scene.objects):
            shift[i] = moved.get(o.name, (0.0, 0.0, 0.0))
        corners[when] = (scene.positions + shift[scene.object_index][:, None, :]).astype(np.float32)
        by_object[when] = shift
    turn = np.eye(4)
    c, s = np.cos(np.radians(2.0)), np.sin(np.radians(2.0))
    turn[:2, :2] = [[c, -s], [s, c]]
    camera_post = dataclasses.replace(scene.camera, world_from_camera=turn @ scene.camera.world_from_camera)
    camera_post.world_from_camera[0, 3] += 0.1
    scene.motion = Motion(corners["pre"], corners["post"], scene.camera, camera_post)

    def run():
        renderer = FrameRenderer(scene, preset("draft"))
        try:
            view = camera_view(scene, 1)
            gbuffer = renderer.rasterize([view])
            from gi_addon.gpu.gbuffer import rasterize_motion
            from gi_addon.gpu.resources import read_texture
            vectors, weight = rasterize_motion(renderer.resources, renderer.programs, view)
            return (gbuffer.read("g_position"), gbuffer.read("g_geometric"),
                    read_texture(vectors, view.width, view.height), read_texture(weight, view.width, view.height))
        finally:
            renderer.close()

    position, geometric, vectors, weight = run_in_gpu_context(run)
    covered = geometric[..., 3] > 0.5
    assert covered.sum() > 1000 and (~covered).sum() > 20
    obj = np.rint(geometric[..., 3]).astype(int)[covered] - 1
    p = position[..., :3][covered].astype(np.float64)
    twin = motion.surface_vectors(scene, p, p + by_object["pre"][obj], p + by_object["post"][obj])
    assert np.abs(vectors[covered] - twin).max() < 2e-3, np.abs(vectors[covered] - twin).max()
    assert np.all(vectors[~covered] == 0) and np.all(weight[~covered] == 0) and np.all(weight[covered] == 1)
    still = ~np.isin(obj, [i for i, o in enumerate(scene.objects) if o.name in ("GoldSphere", "SilverSphere")])
    assert np.all(vectors[covered][still][:, :2] == 0)        # no object motion, no camera motion before
    gold = obj == [o.name for o in scene.objects].index("GoldSphere")
    assert np.all(vectors[covered][gold, 0] < -1.0)            # it was to the left: pre − now < 0


@pytest.mark.cycles
def test_the_vector_pass_matches_cycles():
    """metal_sun_sky with the gold Suzanne moving and turning and the camera moving and turning
    over frames 1-3, frame 2 at 64 × 48: our Vector pass against Cycles' (16 samples; the pass
    is the same at any sample count but at silhouettes). Measured (2026-12-23): the median
    difference 0.001 px, 96 % of pixels within 0.1 px and 99 % within 0.55 px (the rest at the
    Suzanne's silhouette, where Cycles' 16 samples and our 3 × 3 split the pixel differently);
    on the Suzanne the mean vector (−3.04, −0.90, −2.58, 1.22) px against (−2.99, −0.88, −2.54,
    1.22); the sky 0 in both."""
    from cycles_render import PASS_SWITCHES, render_cycles
    scene = open_sample("metal_sun_sky")
    suzanne, camera = bpy.data.objects["GoldSuzanne"], scene.camera

    def keys(obj, path, values):
        for frame, value in values.items():
            setattr(obj, path, value)
            obj.keyframe_insert(path, frame=frame)

    keys(suzanne, "location", {1: (0.0, 0.0, 0.55), 2: (0.15, 0.05, 0.6), 3: (0.25, 0.15, 0.6)})
    r = tuple(suzanne.rotation_euler)
    keys(suzanne, "rotation_euler", {1: r, 2: (r[0], r[1], r[2] + 0.2), 3: (r[0], r[1], r[2] + 0.5)})
    c, cr = tuple(camera.location), tuple(camera.rotation_euler)
    keys(camera, "location", {1: c, 2: (c[0] + 0.1, c[1], c[2]), 3: (c[0] + 0.25, c[1], c[2] + 0.05)})
    keys(camera, "rotation_euler", {1: cr, 2: (cr[0], cr[1], cr[2] + 0.02), 3: (cr[0] + 0.01, cr[1], cr[2] + 0.05)})
    scene.frame_set(2)
    scene.view_layers[0].use_pass_vector = True
    ours = render_passes(scene, 64, 48, preset="DRAFT")["Vector"]
    assert scene.frame_current == 2                            # the frame is set back
    switches = dict(PASS_SWITCHES, Vector="use_pass_vector")
    import cycles_render
    saved, cycles_render.PASS_SWITCHES = cycles_render.PASS_SWITCHES, switches
    try:
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            ref = render_cycles(scene, 16, f"{tmp}/vector.exr", ["Vector", "Object Index"],
                                resolution=(64, 48), max_bounces=0)
    finally:
        cycles_render.PASS_SWITCHES = saved
    theirs, index = ref["Vector"], ref["Object Index"][..., 0]
    d = np.abs(ours - theirs).max(-1)
    assert np.median(d) < 0.005 and np.mean(d < 0.1) > 0.93 and np.percentile(d, 99) < 1.0, \
        (np.median(d), np.mean(d < 0.1), np.percentile(d, 99))
    on = index == 1
    assert on.sum() > 150 and np.all(np.abs(ours[on].mean(0) - theirs[on].mean(0)) < 0.1), (ours[on].mean(0), theirs[on].mean(0))
    assert np.all(ours[0] == 0) and np.all(theirs[0] == 0)     # the sky
