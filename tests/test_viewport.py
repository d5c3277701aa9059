"""The viewport session (gi_addon/viewport.py), driven as Blender drives it but without a window:
exported scenes for view_update, view matrices and region sizes for view_draw.

The scene: three mirror spheres in three compartments whose walls keep them from seeing each
other, a point lamp over the first, a narrow spot over the third, a dim grey world; seen from
above and to the side (no symmetry: a mirrored lookup would show). An incremental update must
give the image a session started from nothing gives the changed scene, while redoing only what
the change touched.
"""
from __future__ import annotations

import math
import os
import time

import bpy
import numpy as np
import pytest

from helpers import ensure_engine_registered, load_build_module
from gpu_context import run_in_gpu_context
from gi_addon.core.quality import preset
from gi_addon.export.depsgraph import export_scene
from gi_addon.export.mesh import MeshCache
from gi_addon.frame import camera_view
from gi_addon.viewport import MAX_VIEWPORT_PIXELS, SceneUpdate, ViewportSession, ViewState

SIZE = (96, 64)
SAMPLES = 2
# Bands are sized by how long the last one took: a budget no band reaches makes them the same in
# every session (the first band an eighth of the view, then the rest), so a session's image can
# be held to a fresh one's exactly. test_a_band_by_band_sample... measures small bands.
WHOLE = 10.0


def _rel_mse(a, b) -> float:
    a, b = np.asarray(a)[..., :3], np.asarray(b)[..., :3]
    return float(np.mean((a - b) ** 2) / max(np.mean(b ** 2), 1e-30))


@pytest.fixture(scope="module")
def build():
    ensure_engine_registered()
    return load_build_module()


def _compartments(build):
    build.reset()
    scene = bpy.context.scene
    white, grey = build.diffuse_material("Floor", build.WHITE), build.diffuse_material("Wall", (0.5, 0.45, 0.4))
    build.add_box("Floor", (6.4, 2.4, 0.1), white, (0, 0, -0.05))
    for x in (-1.0, 1.0):
        build.add_box(f"Divider{x:+.0f}", (0.06, 2.4, 1.6), grey, (x, 0, 0.8))
    for i, x in enumerate((-2.0, 0.0, 2.0)):
        build.add_sphere(f"Mirror{'ABC'[i]}", 0.3, build.mirror_material(f"Chrome{'ABC'[i]}"), (x, 0.1 * i, 0.3))
    build.add_light("LampA", 'POINT', 150.0, (-2.2, -0.4, 1.4))
    build.add_light("SpotC", 'SPOT', 300.0, (2.0, 0.0, 2.5), target=(2.0, 0.0, 0.0),
                    spot_size=math.radians(20.0))
    build.set_world_color((0.05, 0.05, 0.06))
    build.add_camera((0.8, -5.5, 4.5), (0.1, 0.0, 0.2), lens=30.0)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    return scene


def _export(cache):
    bpy.context.view_layer.update()
    return export_scene(bpy.context.evaluated_depsgraph_get(), cache)


def _view(exported, size=SIZE):
    cam = exported.camera
    return ViewState.of(np.linalg.inv(cam.world_from_camera), cam.projection, *size, cam.ortho)


def _refine(session, view, limit_s=120.0):
    """Redraw until the session is done (the draws' seconds)."""
    seconds, start = [], time.perf_counter()
    while True:
        t = time.perf_counter()
        session.draw(view)
        seconds.append(time.perf_counter() - t)
        assert session.error is None, session.error
        if session.done:
            return seconds
        assert time.perf_counter() - start < limit_s, session.stats()
        time.sleep(0.001)


def _fresh_image(exported, view, quality=None):
    session = ViewportSession(quality or preset('draft'), SAMPLES, WHOLE)
    try:
        session.update(exported)
        _refine(session, view)
        return session.image.copy()
    finally:
        session.close()


@pytest.fixture(scope="module")
def scenes(build):
    """The compartments exported before and after each edit (bpy edits stay outside the GPU
    context the session runs in)."""
    _compartments(build)
    cache = MeshCache()
    out = {"start": _export(cache)}
    mirror = bpy.data.objects["MirrorB"]
    where = mirror.location.copy()
    mirror.location.y -= 0.25
    out["moved"] = _export(cache)
    mirror.location = where
    floor = bpy.data.materials["Floor"].node_tree.nodes["Diffuse BSDF"]   # build.diffuse_material's
    floor.inputs["Color"].default_value = (0.7, 0.5, 0.3, 1.0)
    out["material"] = _export(cache)
    floor.inputs["Color"].default_value = (*build.WHITE, 1.0)
    bpy.data.lights["SpotC"].energy = 600.0
    out["light"] = _export(cache)
    bpy.data.lights["SpotC"].energy = 300.0
    out["restored"] = _export(cache)
    return out


def _session_run(exported, view, steps, quality=None):
    """A session refined on `exported`, then each (scene, updates) of `steps` given to it and
    refined again: what each update redid, the images, and what a fresh session makes of each."""
    quality = quality or preset('draft')

    def go():
        session = ViewportSession(quality, SAMPLES, WHOLE)
        out = []
        try:
            session.update(exported)
            _refine(session, view)
            for scene, updates in steps:
                session.update(scene, updates)
                _refine(session, view)
                out.append({"redone": dict(session.redone), "image": session.image.copy(),
                            "stats": session.stats(), "fresh": _fresh_image(scene, view, quality)})
        finally:
            session.close()
        return out
    return run_in_gpu_context(go)


@pytest.mark.parametrize("indirect", [pytest.param(True, marks=pytest.mark.slow), False], ids=["vpls", "no_vpls"])
def test_moving_one_of_three_mirrors_recaptures_it_alone_and_redoes_the_lamps_that_can_shadow_it(scenes, indirect):
    """Without indirect light what was kept is exactly what a fresh session makes; with it, the
    kept captures hold the indirect light of the VPLs before the move (the light paths, traced
    again, all change when one object moves): a relMSE of 4e-6 in the other mirrors."""
    view = _view(scenes["start"])
    quality = preset('draft').with_(indirect_light=indirect)
    [moved] = _session_run(scenes["start"], view, [(scenes["moved"], [SceneUpdate("MirrorB", "Object", transform=True)])],
                           quality)
    r = moved["redone"]
    assert r["captures"] == ["MirrorB"], r
    # The lamp over A reaches everything; the spot's cone over C cannot hold B: its maps stay.
    assert sorted(r["shadow_maps"]) == ["LampA", "world"], r
    assert r["uploads"] == 1 and r["light_paths"] == int(indirect) and r["materials"] == 0
    paths = ", 1 light paths" if indirect else ""
    assert f"redid 1 upload, 2 shadow map set, 1 capture{paths} (MirrorB (moved))" in moved["stats"]
    # What was kept is what a session started on the moved scene makes.
    assert _rel_mse(moved["image"], moved["fresh"]) < (2e-5 if indirect else 1e-8)


def test_a_material_edit_uploads_that_material_and_recaptures_what_shows_it(scenes):
    view = _view(scenes["start"])
    [edited] = _session_run(scenes["start"], view, [(scenes["material"], [SceneUpdate("Floor", "Material", shading=True)])])
    r = edited["redone"]
    assert r["materials"] == 1 and r["uploads"] == 0 and r["shadow_maps"] == [], r
    assert sorted(r["captures"]) == ["MirrorA", "MirrorB", "MirrorC"], r     # each shows the floor
    assert r["light_paths"] == 1       # the bounces' colour
    assert _rel_mse(edited["image"], edited["fresh"]) < 1e-8


@pytest.mark.slow
def test_a_light_edit_redoes_its_shadow_maps_and_its_light_alone(scenes):
    view = _view(scenes["start"])
    edited, restored = _session_run(scenes["start"], view, [
        (scenes["light"], [SceneUpdate("SpotC", "Light", shading=True)]),
        (scenes["restored"], [SceneUpdate("SpotC", "Light", shading=True)])])
    assert edited["redone"]["shadow_maps"] == ["SpotC"], edited["redone"]
    assert sorted(edited["redone"]["captures"]) == ["MirrorA", "MirrorB", "MirrorC"]  # they hold its light
    assert _rel_mse(edited["image"], edited["fresh"]) < 1e-8
    assert _rel_mse(restored["image"], restored["fresh"]) < 1e-8
    assert _rel_mse(edited["image"], restored["image"]) > 1e-3      # the spot's light did change


def test_a_view_move_keeps_every_capture_and_shadow_map_and_the_first_image_comes_first(scenes):
    exported = scenes["start"]
    view = _view(exported)
    turned = np.array(view.view_from_world) @ _rotation_z(math.radians(6.0))
    moved_view = ViewState.of(turned, view.clip_from_view, view.width, view.height)

    def go():
        session = ViewportSession(preset('draft'), SAMPLES, WHOLE)
        try:
            session.update(exported)
            first = None
            while not session.done:
                session.draw(view)
                if first is None and session.image is not None:
                    first = (session.sample, session.image.shape)
                time.sleep(0.001)
            before = session.image.copy()
            timings = (session.first_image_at, session.full_quality_at)
            session.redone = session._nothing_redone()
            _refine(session, moved_view)
            return first, timings, before, dict(session.redone), session.image.copy(), \
                _fresh_image(exported, moved_view)
        finally:
            session.close()

    first, (first_at, full_at), before, redone, after, fresh = run_in_gpu_context(go)
    assert first == (0, (SIZE[1], SIZE[0], 4))         # an image before the first full sample
    assert first_at < full_at
    assert redone["captures"] == [] and redone["shadow_maps"] == [] and redone["uploads"] == 0, redone
    assert redone["samples"] == SAMPLES
    assert _rel_mse(after, before) > 1e-3                # the view did move
    assert _rel_mse(after, fresh) < 1e-8


def test_a_view_move_between_the_upload_and_the_shadow_maps_loses_nothing(scenes):
    """An edit, one redraw (the new upload, its shadow maps still to come), then a view move:
    the work starts again with the half-made renderer closed and the maps of the one before
    still lent. Without indirect light, exactly what a fresh session makes."""
    quality = preset('draft').with_(indirect_light=False)
    view = _view(scenes["start"])
    turned = ViewState.of(np.array(view.view_from_world) @ _rotation_z(math.radians(4.0)),
                          view.clip_from_view, view.width, view.height)

    def go():
        session = ViewportSession(quality, SAMPLES, WHOLE)
        try:
            session.update(scenes["start"])
            _refine(session, view)
            session.update(scenes["moved"], [SceneUpdate("MirrorB", "Object", transform=True)])
            session.draw(view)
            assert session.redone["uploads"] == 1 and session._old_renderer is not None
            _refine(session, turned)
            return dict(session.redone), session.image.copy(), _fresh_image(scenes["moved"], turned, quality)
        finally:
            session.close()

    redone, image, fresh = run_in_gpu_context(go)
    assert redone["uploads"] == 2 and sorted(redone["shadow_maps"]) == ["LampA", "world"], redone
    assert redone["captures"] == ["MirrorB"], redone
    assert _rel_mse(image, fresh) < 1e-8


def _rotation_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[:2, :2] = ((c, -s), (s, c))
    return m


@pytest.mark.slow
def test_a_band_by_band_sample_is_the_whole_view_and_refined_samples_keep_its_mean(scenes):
    """Sample 0 (no jitter) shaded in bands against the whole view at once (the frame pipeline's
    steps): in the smallest bands (a budget below one band's cost) and in bands of the whole
    budget; then 4 samples against the frame at 3 × 3 supersampling and a 1-pixel filter."""
    from gi_addon import pipeline
    from gi_addon.core.planner import plan_captures
    from gi_addon.frame import RenderSettings
    from gi_addon.gpu.renderer import FrameRenderer
    from gi_addon.plan import plan_frame
    exported = scenes["start"]
    view = _view(exported)
    q = preset('draft')

    def go():
        images = []
        for samples, budget in ((1, 1e-4), (1, WHOLE), (4, WHOLE)):
            session = ViewportSession(q, samples, budget)
            try:
                session.update(exported)
                _refine(session, view)
                images.append(session.image.copy())
            finally:
                session.close()
        renderer = FrameRenderer(exported, q)
        try:       # the frame's steps, with shadow maps spanning the scene as the viewport's do
            targets = plan_captures(exported, q)
            pipeline.prepare_vpls(renderer, exported, q, plan_frame(exported, q, targets))
            renderer.build_shadows(None, None, captures=True)
            renderer.set_captures(pipeline.capture_rounds(renderer, targets, q.reflection_bounces)[-1])
            whole = renderer.render_view(camera_view(exported, 1)).read("combined")
        finally:
            renderer.close()
        # Every supersample lit, as the viewport's jittered samples are (adaptive shading lights
        # a pixel seeing one surface once: tests/test_shading_rate.py).
        frame = pipeline.render_frame(exported, q.with_(supersampling=3, adaptive_shading=False),
                                      RenderSettings(*SIZE, 1.0))
        return images, whole, frame.passes["Combined"]

    (small, large, four), whole, frame = run_in_gpu_context(go)
    assert _rel_mse(small, whole) < 1e-6          # 16 bands of 4 rows, 5 more above and below: 8e-11
    assert _rel_mse(large, whole) < 1e-9          # 8 rows, then 56, with the tiles' margins: 0
    assert abs(four[..., :3].mean() / frame[..., :3].mean() - 1.0) < 0.01
    assert _rel_mse(four, frame) < 0.7 * _rel_mse(large, frame)   # the samples refine towards it


def test_closing_stops_the_ray_tracers_workers_and_an_edit_during_the_light_paths_is_safe(scenes):
    view = _view(scenes["start"])

    def go():
        session = ViewportSession(preset('draft'), 1)
        session.update(scenes["start"])
        session.draw(view)                 # the light paths are on their thread now
        session.update(scenes["moved"], [SceneUpdate("MirrorB", "Object", transform=True)])
        _refine(session, view)
        pids = session.renderer._tracer.worker_pids
        image = session.image.copy()
        session.close()
        return pids, image

    pids, image = run_in_gpu_context(go)
    assert pids, "the light paths ran in-process: nothing to stop"
    for pid in pids:
        assert not os.path.exists(f"/proc/{pid}"), f"worker {pid} still running"
    assert np.isfinite(image).all() and image[..., :3].mean() > 0.0


def test_the_engine_draws_the_session_until_it_is_done_and_frees_it(build):
    """view_update and view_draw as Blender calls them (on a stand-in for the engine instance and
    the viewport's region: no window here), with the scene's own Viewport settings and a
    panoramic scene camera: redraws are asked for until the samples are done, the stats line says
    where it is and how long is left, and freeing the engine stops the ray tracer's workers."""
    from types import SimpleNamespace
    from gi_addon.engine import LocalizedGIEngine
    scene = _compartments(build)
    scene.gi_addon.viewport_samples = 2
    depsgraph = bpy.context.evaluated_depsgraph_get()
    calls = {"redraws": 0, "stats": [], "reports": []}
    engine = SimpleNamespace(
        report=lambda kind, message: calls["reports"].append(message),
        update_stats=lambda a, b: calls["stats"].append(b),
        tag_redraw=lambda: calls.__setitem__("redraws", calls["redraws"] + 1),
        bind_display_space_shader=lambda scene: None, unbind_display_space_shader=lambda: None)
    for name in ("_view_report", "_drop_view_session"):
        setattr(engine, name, getattr(LocalizedGIEngine, name).__get__(engine))
    cam = scene.camera
    region = SimpleNamespace(width=SIZE[0], height=SIZE[1])
    aspect = np.array(cam.calc_matrix_camera(depsgraph, x=SIZE[0], y=SIZE[1]))
    context = SimpleNamespace(region=region, region_data=SimpleNamespace(
        view_matrix=np.linalg.inv(np.array(cam.matrix_world)), window_matrix=aspect, is_perspective=True,
        view_perspective='PERSP'), scene=scene)
    cam.data.type = 'PANO'      # which F12 refuses: the viewport looks through its own view
    depsgraph = bpy.context.evaluated_depsgraph_get()
    LocalizedGIEngine.view_update(engine, context, depsgraph)

    def go():
        draws = 0
        while True:
            before = calls["redraws"]
            LocalizedGIEngine.view_draw(engine, context, depsgraph)
            draws += 1
            if calls["redraws"] == before or draws > 5000:
                break
            time.sleep(0.001)
        session = engine._view_session
        pids = session.renderer._tracer.worker_pids
        LocalizedGIEngine.__del__(engine)
        return draws, pids, session

    draws, pids, session = run_in_gpu_context(go)
    assert not calls["reports"], calls["reports"]
    assert any(line.startswith("Sample 1/2 · refining · about ") and " s left" in line for line in calls["stats"])
    assert calls["stats"][-1].startswith("Sample 2/2 · done"), calls["stats"][-1]
    assert 1 < draws < 5000 and session.samples == 2
    assert engine._view_session is None and session.renderer is None
    assert pids and not any(os.path.exists(f"/proc/{pid}") for pid in pids)


def test_an_empty_scene_a_one_pixel_region_and_a_huge_one(build):
    build.reset()
    build.set_world_color((0.2, 0.3, 0.4))
    build.add_camera((0, -4, 1), (0, 0, 0))
    empty = _export(MeshCache())
    assert empty.triangle_count == 0

    def go():
        out = []
        for size in ((48, 32), (1, 1)):
            session = ViewportSession(preset('draft'), 2)
            try:
                session.update(empty)
                _refine(session, _view(empty, size))
                out.append(session.image.copy())
            finally:
                session.close()
        huge = ViewState.of(np.array(_view(empty).view_from_world), _view(empty).clip_from_view, 8000, 8000)
        session = ViewportSession(preset('draft'), 1)
        try:
            session.update(empty)
            while session.image is None:      # upload, shadow maps, then the first image
                session.draw(huge)
            out.append(session.image.shape)
        finally:
            session.close()
        return out

    image, pixel, huge_shape = run_in_gpu_context(go)
    assert np.allclose(image[..., :3], (0.2, 0.3, 0.4), atol=1e-4)     # the world alone
    assert pixel.shape == (1, 1, 4) and np.allclose(pixel[..., :3], (0.2, 0.3, 0.4), atol=1e-4)
    assert huge_shape[0] * huge_shape[1] <= MAX_VIEWPORT_PIXELS < 8000 * 8000   # stretched over the region
