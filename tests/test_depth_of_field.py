"""Depth of field as Cycles' thin lens (issue 21): the lens points' views against Cycles' camera
rays, the aperture sampled as Cycles samples it, the camera's settings read as Cycles reads them,
and frames against Cycles where the blur is many pixels wide."""
from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from cycles_render import render_cycles
from helpers import load_build_module, prepare_scene, render_in_process, render_result_passes
from image_metrics import rel_mse

from gi_addon import engine
from gi_addon.core import lens as lensmath
from gi_addon.scene import Lens

build = load_build_module()
W, H = 96, 72


def test_a_lens_points_view_sees_along_cycles_thin_lens_rays():
    """Every point of the ray Cycles starts at a lens point (camera_sample_perspective /
    _orthographic) projects, through that lens point's view, onto the pixel the pinhole sees its
    focus point at."""
    rng = np.random.default_rng(3)
    lens = Lens(radius=0.4, focus_distance=3.7, blades=0, rotation=0.0, ratio=1.0)
    for ortho in (False, True):
        for point in lensmath.aperture_points(lens, 24):
            matrix = lensmath.lens_view_matrix(lens, point)
            for _ in range(20):
                pixel = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-0.5, 0.4), -1.0])
                start, direction = lensmath.lens_ray(lens, point, pixel, ortho)
                for t in (0.5, 2.0, 3.7, 9.0, 40.0):
                    p = matrix @ np.append(start + t * direction, 1.0)
                    seen = p[:2] if ortho else p[:2] / -p[2]
                    np.testing.assert_allclose(seen, pixel[:2], atol=1e-9)


def test_the_lens_points_view_of_the_plane_of_focus_is_the_pinholes():
    lens = Lens(radius=0.25, focus_distance=2.0)
    focus_point = np.array([0.3, -0.2, -2.0, 1.0])
    for point in ([0.25, 0.0], [-0.1, 0.2]):
        moved = lensmath.lens_view_matrix(lens, point) @ focus_point
        np.testing.assert_allclose(moved[:2] / -moved[2], focus_point[:2] / 2.0, atol=1e-12)
    # Off the plane, a lens point to the right sees a nearer point further left.
    near = lensmath.lens_view_matrix(lens, [0.25, 0.0]) @ np.array([0.0, 0.0, -1.0, 1.0])
    assert near[0] < -0.1


def test_the_aperture_is_sampled_evenly_as_cycles_samples_it():
    r = 0.3
    disc = lensmath.aperture_points(Lens(radius=r, focus_distance=1.0), 256)
    radius = np.linalg.norm(disc, axis=1)
    assert radius.max() <= r * (1 + 1e-12)
    assert np.abs(disc.mean(axis=0)).max() < 0.02 * r
    # A uniform disc: E[x²] = E[y²] = r²/4, and half the points inside r/√2.
    np.testing.assert_allclose((disc ** 2).mean(axis=0), r * r / 4, rtol=0.03)
    assert abs(np.mean(radius < r / math.sqrt(2)) - 0.5) < 0.02

    hexagon = lensmath.aperture_points(Lens(radius=r, focus_distance=1.0, blades=6, rotation=0.4), 384)
    # Inside the hexagon of corners on the circle of radius r whose sides face 0.4 + k·60°
    # (Cycles' regular_polygon_sample): every point within the apothem along each side's normal,
    # and some near each side.
    angle = math.pi / 6
    apothem = r * math.cos(angle)
    for k in range(6):
        normal_angle = 0.4 + 2 * angle * k
        normal = np.array([math.cos(normal_angle), math.sin(normal_angle)])
        assert apothem * 0.9 < (hexagon @ normal).max() <= apothem * (1 + 1e-9)
    # A uniform regular hexagon of circumradius r: E[|p|²] = 5r²/12.
    np.testing.assert_allclose((hexagon ** 2).sum(axis=1).mean(), 5 * r * r / 12, rtol=0.03)

    stretched = lensmath.aperture_points(Lens(radius=r, focus_distance=1.0, ratio=2.0), 256)
    np.testing.assert_allclose(stretched[:, 0], disc[:, 0] / 2.0)
    np.testing.assert_allclose(stretched[:, 1], disc[:, 1])
    # Fewer than 3 blades is the round aperture, as in Cycles.
    np.testing.assert_allclose(lensmath.aperture_points(Lens(radius=r, focus_distance=1.0, blades=2), 64),
                               lensmath.aperture_points(Lens(radius=r, focus_distance=1.0), 64))


def test_the_cameras_depth_of_field_is_read_as_cycles_reads_it():
    from gi_addon.export.camera import read_camera
    scene = build.builder("camera_perspective")()
    cam = scene.camera
    cam.data.dof.use_dof = False
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert read_camera(depsgraph).lens is None
    cam.data.dof.use_dof = True
    cam.data.lens = 50.0
    cam.data.dof.aperture_fstop = 2.0
    cam.data.dof.focus_distance = 4.25
    cam.data.dof.aperture_blades = 5
    cam.data.dof.aperture_rotation = 0.3
    cam.data.dof.aperture_ratio = 1.5
    lens = read_camera(bpy.context.evaluated_depsgraph_get()).lens
    assert lens.radius == pytest.approx(0.05 / 4.0)
    assert (lens.focus_distance, lens.blades, lens.ratio) == (pytest.approx(4.25), 5, pytest.approx(1.5))
    assert lens.rotation == pytest.approx(0.3)
    # A focus object: its distance along the view axis, not its distance.
    sphere = bpy.data.objects["NearBox"]             # off the view axis
    cam.data.dof.focus_object = sphere
    lens = read_camera(bpy.context.evaluated_depsgraph_get()).lens
    m = np.array(cam.matrix_world.normalized())
    axis = -m[:3, 2]
    along = float(axis @ (np.array(sphere.matrix_world.translation) - m[:3, 3]))
    assert lens.focus_distance == pytest.approx(along)
    assert along < np.linalg.norm(np.array(sphere.matrix_world.translation) - m[:3, 3]) - 0.05
    cam.data.type = 'ORTHO'
    lens = read_camera(bpy.context.evaluated_depsgraph_get()).lens
    assert lens.radius == pytest.approx(1.0 / 4.0)


def _dof_scene(kind, fstop, blades=0, rotation=0.0, ratio=1.0, focus_object=True):
    scene = build._build_camera(kind)
    dof = scene.camera.data.dof
    dof.use_dof = True
    if focus_object:
        dof.focus_object = bpy.data.objects["MidSphere"]
    else:
        dof.focus_distance = 5.6
    dof.aperture_fstop, dof.aperture_blades = fstop, blades
    dof.aperture_rotation, dof.aperture_ratio = rotation, ratio
    return scene


def _lit(passes):
    return passes["Diffuse Direct"][..., :3] * passes["Diffuse Color"][..., :3]


def _ours_and_cycles(scene, tmp_path, samples=512):
    prepare_scene(scene, W, H, preset="PREVIEW")
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    ours = render_result_passes(tmp_path / "ours.exr")
    ref = render_cycles(scene, samples, str(tmp_path / "cycles.exr"),
                        passes=["Diffuse Direct", "Diffuse Color"], max_bounces=0,
                        resolution=(W, H), resolution_percentage=100)
    scene.render.engine = engine.ENGINE_ID
    return ours, ref, result


def _pinhole(scene, tmp_path):
    scene.camera.data.dof.use_dof = False
    prepare_scene(scene, W, H, preset="PREVIEW")
    result, error, _ = render_in_process()
    assert error is None, error
    scene.camera.data.dof.use_dof = True
    return render_result_passes(tmp_path / "pinhole.exr")


# (camera, f-stop, blades, rotation, ratio, focus object, bound): a perspective f/0.03 on a 35 mm
# lens blurs the near box over about 8 pixels; an orthographic f/1 (radius 0.5) with a hexagonal,
# turned, anamorphic aperture focused by distance. Measured at the default's 32 lens points, each
# seen at one jittered sample a pixel: 4.5e-4 and 4.6e-4 (the pinhole's own error on these
# scenes: 4.2e-4 and 2.8e-4).
CASES = [("perspective", 0.03, 0, 0.0, 1.0, True, 6e-4),
         ("orthographic", 1.0, 6, 0.4, 1.3, False, 1.2e-3)]


@pytest.mark.cycles
@pytest.mark.parametrize("kind, fstop, blades, rotation, ratio, focus_object, bound", CASES,
                         ids=[c[0] for c in CASES])
def test_depth_of_field_blurs_as_cycles_does(kind, fstop, blades, rotation, ratio, focus_object,
                                             bound, tmp_path):
    scene = _dof_scene(kind, fstop, blades, rotation, ratio, focus_object)
    ours, ref, result = _ours_and_cycles(scene, tmp_path)
    assert result["plan"]["lens_samples"] == 32          # the preview preset's Lens Samples
    error = rel_mse(_lit(ours), _lit(ref))
    assert error < bound
    # The blur is real: the pinhole's image is far from Cycles' blurred one.
    assert rel_mse(_lit(_pinhole(scene, tmp_path)), _lit(ref)) > 8 * error


@pytest.mark.parametrize("focus, fstop", [(0.0, 0.5), (1e6, 0.5), (2.0, 1e-5)],
                         ids=["focus-0", "focus-1e6", "fstop-1e-5"])
def test_depth_of_field_at_its_extremes_renders_a_finite_image(focus, fstop, tmp_path):
    """Focus Distance 0 (Cycles: 10⁻⁵) and 10⁶ m, and an f-stop of 10⁻⁵ (an aperture of
    1.75 km): no NaN or Inf in any pass, and the lit scene still shows."""
    scene = _dof_scene("perspective", fstop, focus_object=False)
    scene.camera.data.dof.focus_distance = focus
    prepare_scene(scene, 32, 24, preset="DRAFT")
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    assert result["plan"]["lens_samples"] == 8              # the draft preset's
    passes = render_result_passes(tmp_path / "extreme.exr")
    for name, image in passes.items():
        assert np.all(np.isfinite(image)), name
    assert passes["Combined"][..., :3].max() > 0.01


def test_a_camera_without_depth_of_field_renders_once_from_its_pinhole(tmp_path):
    scene = _dof_scene("perspective", 0.5)
    scene.camera.data.dof.use_dof = False
    prepare_scene(scene, 32, 24, preset="DRAFT")
    result, error, _ = render_in_process()
    assert error is None and result["plan"]["lens_samples"] == 0


@pytest.mark.cycles
def test_the_viewport_through_the_camera_refines_its_depth_of_field_sample_by_sample(tmp_path):
    """Looking through the scene camera (as Cycles, only there), each viewport sample sees from
    another lens point: 16 samples blur as Cycles does, the pinhole's do not."""
    from dataclasses import replace as with_
    from gpu_context import run_in_gpu_context
    from gi_addon.core.quality import preset
    from gi_addon.export.depsgraph import export_scene
    from gi_addon.viewport import ViewportSession, ViewState
    scene = _dof_scene("perspective", 0.03)
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = 100
    ref = render_cycles(scene, 512, str(tmp_path / "cycles.exr"), passes=[], max_bounces=0,
                        resolution=(W, H), resolution_percentage=100)
    scene.render.engine = engine.ENGINE_ID
    bpy.context.view_layer.update()
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    cam = exported.camera
    assert cam.lens is not None
    quality = with_(preset('draft'), indirect_light=False)

    def refine(lens):
        view = ViewState.of(np.linalg.inv(cam.world_from_camera), cam.projection, W, H, cam.ortho, lens)
        session = ViewportSession(quality, 16, 10.0)
        try:
            session.update(exported)
            while not session.done:
                session.draw(view)
                assert session.error is None, session.error
            return np.flipud(session.image[..., :3].copy())
        finally:
            session.close()
    blurred, pinhole = run_in_gpu_context(lambda: (refine(cam.lens), refine(None)))
    truth = ref["Combined"][..., :3]
    error = rel_mse(blurred, truth)
    assert error < 2e-3                          # measured 9.1e-4 (the pinhole: 2.3e-2)
    assert rel_mse(pinhole, truth) > 8 * error


def test_the_engine_gives_the_viewport_the_cameras_lens_only_through_the_camera():
    from types import SimpleNamespace
    from gi_addon.engine import _camera_view_lens
    scene = _dof_scene("perspective", 0.5)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    context = SimpleNamespace(scene=scene)
    through = _camera_view_lens(context, SimpleNamespace(view_perspective='CAMERA'), depsgraph)
    assert through is not None and through.radius == pytest.approx(0.035 / 1.0)
    assert _camera_view_lens(context, SimpleNamespace(view_perspective='PERSP'), depsgraph) is None
    scene.camera.data.dof.use_dof = False
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert _camera_view_lens(context, SimpleNamespace(view_perspective='CAMERA'), depsgraph) is None


def test_depth_and_object_index_are_seen_from_near_the_lenss_centre(tmp_path):
    """Depth and Object Index are not averaged: they are the samples of the lens point nearest the
    aperture's centre, so they stay the pinhole's away from the silhouettes."""
    scene = _dof_scene("perspective", 0.1)
    prepare_scene(scene, W, H, preset="PREVIEW")
    assert render_in_process()[1] is None
    blurred = render_result_passes(tmp_path / "dof.exr")
    pinhole = _pinhole(scene, tmp_path)
    same = np.abs(blurred["Depth"] - pinhole["Depth"]) <= 0.01 * np.minimum(pinhole["Depth"], 1e3)
    index_same = blurred["Object Index"] == pinhole["Object Index"]
    # Measured: 98.6 % and 99.4 % (with 16 lens points and no jitter, seen from the first lens
    # point, at the aperture's edge: 93.5 % and 97.5 %).
    assert same.mean() > 0.98 and index_same.mean() > 0.98
    assert set(np.unique(blurred["Object Index"])) <= set(np.unique(pinhole["Object Index"]))


def test_the_views_of_one_frame_share_its_samples_and_its_vpl_points():
    """pipeline.view_quality: each of K views at the smallest supersampling s with K·s² ≥ ss², its
    VPL points about √(K / ss²) pixels apart, within the Indirect Stride's range."""
    from gi_addon.core.quality import preset
    from gi_addon.pipeline import view_quality
    default, high = preset('preview'), preset('final')            # supersampling 3 and 4
    assert view_quality(default, 1) is default
    for quality, views, ss, stride in ((default, 32, 1, 2), (default, 16, 1, 1), (default, 8, 2, 2),
                                       (default, 4, 2, 2), (high, 64, 1, 2), (high, 4, 2, 2)):
        seen = view_quality(quality, views)
        assert (seen.supersampling, seen.vpl_stride) == (ss, stride), (views, seen.supersampling, seen.vpl_stride)
        assert views * seen.supersampling ** 2 >= quality.supersampling ** 2
    assert view_quality(preset('draft'), 1024).vpl_stride == 16   # the knob's limit
