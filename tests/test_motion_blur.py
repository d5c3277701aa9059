"""Motion blur over the shutter (issue 21): the shutter's times as Cycles draws them, corners and
the camera where they are at each time (gbuffer.glsl held to its numpy twin), and frames against
Cycles for a moving object and a turning camera."""
from __future__ import annotations

import math
from dataclasses import replace

import bpy
import numpy as np
import pytest

from cycles_render import render_cycles
from helpers import load_build_module, prepare_scene, render_in_process, render_result_passes
from image_metrics import rel_mse

from gi_addon import engine
from gi_addon.core import blur as blurmath
from gi_addon.scene import Blur, Camera

build = load_build_module()
W, H = 96, 72


def _blur(times=(-0.5, 0.0, 0.5), curve=None, cameras=(None, None, None), positions=None):
    """A blur whose corners are at P − 1 at the first step that is not the frame and P + 2 at
    the other."""
    p = positions if positions is not None else np.zeros((1, 3, 3), np.float32)
    frame = times.index(0.0)
    moved = iter((p - np.float32(1.0), p + np.float32(2.0)))
    return Blur(tuple(times), tuple(p if i == frame else next(moved) for i in range(3)), cameras, curve)


def test_the_scene_is_seen_at_the_shutters_middle_as_cycles_syncs_it():
    assert blurmath.shutter_middle(0.5, 'CENTER') == 0.0
    assert blurmath.shutter_middle(0.5, 'START') == 0.25
    assert blurmath.shutter_middle(2.0, 'END') == -1.0


def test_shutter_times_are_stratified_and_follow_the_shutter_curve():
    flat = blurmath.shutter_fractions(16, None)
    assert np.all((0 <= flat) & (flat < 1))
    # One time in each sixteenth of the shutter.
    assert sorted(np.floor(flat * 16).astype(int)) == list(range(16))
    x = np.linspace(0.0, 1.0, blurmath.CURVE_POINTS)
    # A shutter open only over its second half draws no time from the first.
    late = blurmath.shutter_fractions(64, (x >= 0.5).astype(float))
    assert late.min() >= 0.5 - 1.0 / blurmath.CURVE_POINTS
    # A triangle: times gather at the middle as its distribution does (the mean of |u − ½| is
    # 1/6 under a triangle, 1/4 under a flat shutter).
    tent = blurmath.shutter_fractions(256, 1.0 - np.abs(2.0 * x - 1.0))
    assert np.mean(np.abs(tent - 0.5)) == pytest.approx(1.0 / 6.0, rel=0.03)
    assert np.mean(np.abs(flat - 0.5)) == pytest.approx(0.25, rel=0.05)
    blur = _blur((-0.5, 0.0, 0.5))
    t = blurmath.times(blur, 16)
    assert t.min() >= -0.5 and t.max() <= 0.5 and abs(t.mean()) < 0.02


def test_a_corner_moves_linearly_between_the_motion_steps():
    p = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]], np.float32)
    blur = _blur((-0.25, 0.0, 0.5), positions=p)        # at open: p − 1, at close: p + 2
    np.testing.assert_allclose(blurmath.corners_at(p, blur, -0.25), p - 1.0)
    np.testing.assert_allclose(blurmath.corners_at(p, blur, -0.125), p - 0.5)
    np.testing.assert_allclose(blurmath.corners_at(p, blur, 0.0), p)
    np.testing.assert_allclose(blurmath.corners_at(p, blur, 0.25), p + 1.0)
    # Motion Blur Position Start: the frame opens the shutter; the middle step (p − 1) bends the
    # path, which runs p → p − 1 → p + 2.
    start = _blur((0.0, 0.25, 0.5), positions=p)
    np.testing.assert_allclose(blurmath.corners_at(p, start, 0.125), p - 0.5)
    np.testing.assert_allclose(blurmath.corners_at(p, start, 0.375), p + 0.5)
    assert blurmath.weights(start, 0.375) == (0.5, 0.5)
    np.testing.assert_allclose(blurmath.corners_at(p, start, 0.9), p + 2.0)     # held at the close


def test_the_camera_turns_and_moves_between_the_frame_and_the_shutters_ends():
    def camera(angle, x):
        m = np.eye(4)
        c, s = math.cos(angle), math.sin(angle)
        m[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        m[0, 3] = x
        return Camera(m, np.eye(4), 8, 8, 0.1, 100.0)
    blur = _blur((-0.5, 0.0, 0.5), cameras=(camera(-0.4, -1.0), None, camera(0.6, 3.0)))
    now = camera(0.0, 0.0)
    half_close = blurmath.camera_at(now, blur, 0.25).world_from_camera
    np.testing.assert_allclose(half_close, camera(0.3, 1.5).world_from_camera, atol=1e-12)
    quarter_open = blurmath.camera_at(now, blur, -0.125).world_from_camera
    np.testing.assert_allclose(quarter_open, camera(-0.1, -0.25).world_from_camera, atol=1e-12)
    assert blurmath.camera_at(now, blur, 0.0) is now


def test_the_gbuffer_rasterizes_each_corner_where_its_numpy_twin_puts_it():
    """gbuffer.glsl under MOTION_BLUR against core/blur.py corners_at: the samples the moved
    triangles cover are those numpy's moved triangles cover (but for samples on an edge)."""
    from gpu_context import run_in_gpu_context
    from gi_addon.core.quality import preset
    from gi_addon.export.depsgraph import export_scene
    from gi_addon.frame import camera_view
    from gi_addon.gpu.renderer import FrameRenderer
    scene = build._build_camera("perspective")
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = 100
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    rng = np.random.default_rng(5)
    # Every object moved and turned its own way at the open and at the close (rigidly, so none
    # tears).
    open_, close = exported.positions.copy(), exported.positions.copy()

    def turned(p, angle, shift):
        c, s = math.cos(angle), math.sin(angle)
        r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], np.float32)
        centre = p.reshape(-1, 3).mean(axis=0)
        return ((p - centre) @ r.T + centre + shift).astype(np.float32)
    for o in exported.objects:
        rows = slice(o.first_triangle, o.first_triangle + o.triangle_count)
        open_[rows] = turned(open_[rows], rng.uniform(-0.8, 0.8), rng.uniform(-0.6, 0.6, 3))
        close[rows] = turned(close[rows], rng.uniform(-0.8, 0.8), rng.uniform(-0.6, 0.6, 3))
    # A shutter starting at the frame: the corners' two moves both weigh at t = 0.3.
    exported.blur = Blur((0.0, 0.2, 0.5), (exported.positions, open_, close), (None, None, None))
    t = 0.3
    assert all(w > 0.2 for w in blurmath.weights(exported.blur, t))
    view = replace(camera_view(exported, 1), shutter=blurmath.weights(exported.blur, t))

    def covered():
        renderer = FrameRenderer(exported, preset('draft'))
        try:
            return renderer.rasterize([view]).read("g_geometric"), \
                renderer.rasterize([replace(view, shutter=(0.0, 0.0))]).read("g_geometric")[..., 3]
        finally:
            renderer.close()
    geometric, still = run_in_gpu_context(covered)
    moved = geometric[..., 3]
    # numpy: the object nearest each sample's centre among the moved triangles.
    corners = blurmath.corners_at(exported.positions, exported.blur, t)
    clip = np.concatenate([corners.reshape(-1, 3), np.ones((corners.size // 3, 1))], axis=1) @ view.clip_from_world.T
    ndc = (clip[:, :3] / clip[:, 3:4]).reshape(-1, 3, 3)
    xs = (np.arange(W) + 0.5) / W * 2 - 1
    ys = (np.arange(H) + 0.5) / H * 2 - 1
    px, py = np.meshgrid(xs, ys)
    best = np.full((H, W), np.inf)
    expected = np.zeros((H, W))
    which = np.full((H, W), -1)
    for index, (tri, obj) in enumerate(zip(ndc, exported.object_index)):
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = tri
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12:
            continue
        a = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / area
        b = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / area
        c = 1.0 - a - b
        inside = (a >= 0) & (b >= 0) & (c >= 0)
        z = a * z0 + b * z1 + c * z2
        nearer = inside & (z < best) & (z > -1) & (z < 1)
        best[nearer] = z[nearer]
        expected[nearer] = obj + 1.0
        which[nearer] = index
    agree = np.isclose(moved, expected)
    assert agree.mean() > 0.99
    assert np.mean(~np.isclose(still, expected)) > 0.1      # the moves are many samples wide
    # The faces' normals turn with them (normals_at), up to the side the G-buffer turns to the
    # viewer.
    steps = tuple(blurmath.face_normals(p) for p in exported.blur.positions)
    twin = blurmath.normals_at(steps[0], exported.blur, t, steps)
    seen = agree & (which >= 0)
    dots = np.abs(np.einsum("ij,ij->i", geometric[..., :3][seen], twin[which[seen]]))
    assert np.mean(dots > 0.9999) > 0.99
    frame_faces = np.abs(np.einsum("ij,ij->i", geometric[..., :3][seen], steps[0][which[seen]]))
    assert np.mean(frame_faces < 0.999) > 0.2                # the turns are visible


def _moving_scene(case, blurred=True, position='CENTER', object_blur=True):
    scene = build.animate_camera_scene(build._build_camera("perspective"), case)
    if case == "object":
        bpy.data.objects["MidSphere"].cycles.use_motion_blur = object_blur
    scene.render.use_motion_blur = blurred
    scene.render.motion_blur_shutter = 1.0
    scene.render.motion_blur_position = position
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = 100
    return scene


def _ours(scene, tmp_path, name="ours.exr"):
    prepare_scene(scene, W, H, preset="PREVIEW")
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.indirect_light = False        # Cycles with no bounces
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    return render_result_passes(tmp_path / name), result


def _cycles(scene, tmp_path, samples=256):
    ref = render_cycles(scene, samples, str(tmp_path / "cycles.exr"), passes=[], max_bounces=0,
                        resolution=(W, H), resolution_percentage=100)
    scene.render.engine = engine.ENGINE_ID
    return ref["Combined"][..., :3]


# A sphere crossing a third of the frame and a box turning 0.8 rad over the shutter (1 frame),
# or the camera turning 0.15 rad; Combined of direct light at the preview preset (16 shutter
# times, each seen at one jittered sample a pixel) against Cycles at 256 samples. Measured:
# 5.0e-4, 2.7e-4, and 2.5e-4 with the shutter starting at the frame (with the normals kept at
# the middle's: 9.5e-4, 3.0e-4, 4.7e-4; our still frames against Cycles' blurred ones: 8.3e-3,
# 3.5e-2, 3.5e-2).
CASES = [("object", 'CENTER', 1e-3), ("camera", 'CENTER', 6e-4), ("object", 'START', 6e-4)]


@pytest.mark.cycles
@pytest.mark.parametrize("case, position, bound", CASES, ids=[f"{c}-{p.lower()}" for c, p, _ in CASES])
def test_motion_blur_smears_as_cycles_does(case, position, bound, tmp_path):
    scene = _moving_scene(case, position=position)
    ours, result = _ours(scene, tmp_path)
    assert result["plan"]["shutter_samples"] == 16
    truth = _cycles(scene, tmp_path)
    error = rel_mse(ours["Combined"][..., :3], truth)
    assert error < bound
    scene.render.use_motion_blur = False
    still, result = _ours(scene, tmp_path, "still.exr")
    assert result["plan"]["shutter_samples"] == 0
    assert rel_mse(still["Combined"][..., :3], truth) > 4 * error


def test_the_vector_pass_under_motion_blur_is_zero_as_in_cycles(tmp_path):
    """Cycles writes no motion vectors when it blurs (its Vector pass is 0 throughout)."""
    scene = _moving_scene("object")
    scene.view_layers[0].use_pass_vector = True
    ours, _ = _ours(scene, tmp_path)
    assert np.all(ours["Vector"] == 0.0)
    assert scene.frame_current == 2 and scene.frame_subframe == 0.0       # the frame set back


def test_an_object_with_motion_blur_off_stays_sharp(tmp_path):
    blurred, _ = _ours(_moving_scene("object", object_blur=True), tmp_path, "a.exr")
    kept, _ = _ours(_moving_scene("object", object_blur=False), tmp_path, "b.exr")
    still, _ = _ours(_moving_scene("object", blurred=False), tmp_path, "c.exr")
    index = still["Object Index"][..., 0]
    sphere = index == 2                                   # MidSphere's pass index
    a, b, c = (p["Combined"][..., :3] for p in (blurred, kept, still))
    assert rel_mse(b[sphere], c[sphere]) < 0.1 * rel_mse(a[sphere], c[sphere])


@pytest.mark.parametrize("shutter", [0.0, 100.0])
def test_a_shutter_of_0_and_of_100_frames_renders_a_finite_image(shutter, tmp_path):
    scene = _moving_scene("object")
    scene.render.motion_blur_shutter = shutter
    ours, result = _ours(scene, tmp_path)
    assert result["plan"]["shutter_samples"] == (0 if shutter == 0.0 else 16)
    for name, image in ours.items():
        assert np.all(np.isfinite(image)), name
    assert ours["Combined"][..., :3].max() > 0.01


@pytest.mark.cycles
def test_motion_blur_and_depth_of_field_together_as_cycles(tmp_path):
    """Both at once: each pass another lens point and another time (the larger count of the
    two), against Cycles, which draws both per sample."""
    scene = _moving_scene("object")
    dof = scene.camera.data.dof
    dof.use_dof, dof.focus_object, dof.aperture_fstop = True, bpy.data.objects["NearBox"], 0.05
    ours, result = _ours(scene, tmp_path)
    assert result["plan"]["shutter_samples"] == 32 and result["plan"]["lens_samples"] == 32
    truth = _cycles(scene, tmp_path)
    error = rel_mse(ours["Combined"][..., :3], truth)
    assert error < 1.2e-3                    # measured 5.2e-4


def test_the_memory_estimate_counts_the_shutters_geometry_and_the_averaged_views():
    from gi_addon.core.quality import preset
    from gi_addon.frame import RenderSettings
    from gi_addon.memory import BYTES_PER_BLURRED_TRIANGLE, memory_parts
    from gi_addon.export.depsgraph import export_scene
    build._build_camera("perspective")
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    settings = RenderSettings(96, 72)
    plain = memory_parts(settings, preset('preview'), exported)
    assert "motion blur" not in plain and "views averaged" not in plain
    exported.blur = Blur((-0.5, 0.0, 0.5), (exported.positions,) * 3, (None, None, None))
    blurred = memory_parts(settings, preset('preview'), exported)
    assert blurred["motion blur"] == exported.triangle_count * BYTES_PER_BLURRED_TRIANGLE
    assert blurred["views averaged"] > 0


def test_rolling_shutter_and_curved_motion_steps_are_said_to_be_left_out(tmp_path):
    scene = _moving_scene("object")
    scene.cycles.rolling_shutter_type = 'TOP'
    bpy.data.objects["MidSphere"].cycles.motion_steps = 3
    _, result = _ours(scene, tmp_path)
    said = " | ".join(result["warnings"])
    assert "Rolling Shutter is left out" in said and "Motion Steps above 1 on 1 object (MidSphere)" in said, said


@pytest.mark.cycles
def test_an_object_with_its_deformation_box_off_moves_rigidly_as_in_cycles(tmp_path):
    """A waving grid that also slides: with Deformation off, Cycles blurs only its slide (the
    middle's mesh moved by its matrices); so does ours, where following the wave differs."""
    scene = _moving_scene("camera", blurred=True)
    scene.camera.animation_data_clear()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=24, y_subdivisions=24, size=1.6, location=(0.3, 0.0, 0.9),
                                    rotation=(1.2, 0.0, 0.2))
    grid = bpy.context.active_object
    grid.data.materials.append(bpy.data.materials["Orange"])
    wave = grid.modifiers.new("Wave", "WAVE")
    wave.height, wave.width, wave.speed, wave.narrowness = 0.3, 0.5, 1.5, 1.0
    grid.keyframe_insert("location", frame=1)
    grid.location.x += 0.8
    grid.keyframe_insert("location", frame=3)
    scene.frame_set(2)
    grid.cycles.use_deform_motion = False
    rigid, _ = _ours(scene, tmp_path, "rigid.exr")
    truth = _cycles(scene, tmp_path)
    grid.cycles.use_deform_motion = True
    followed, _ = _ours(scene, tmp_path, "followed.exr")
    a, b = rigid["Combined"][..., :3], followed["Combined"][..., :3]
    error = rel_mse(a, truth)
    assert error < 1e-3
    # Where following the wave changes the image, the rigid move is Cycles'.
    changed = np.abs(a - b).max(axis=-1) > 0.01
    # Measured: 3.9e-4 overall; on the 742 pixels the wave changes, 8.2e-4 against 2.8e-3.
    assert changed.sum() > 50
    assert rel_mse(a[changed], truth[changed]) < 0.5 * rel_mse(b[changed], truth[changed])
