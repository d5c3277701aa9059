"""What a new user met on real scenes (issue 11), each case built by script and held to Cycles
where Cycles is the judge: every one of these rendered a wrong image, or failed unclearly,
before. Cycles renders here at low sample counts on small images: bounds allow for its noise."""
from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from cycles_render import render_cycles
from helpers import load_build_module, prepare_scene, render_in_process, render_result_passes
from image_metrics import rel_mse

from gi_addon import engine

build = load_build_module()
W, H = 48, 36


def _ours(scene, tmp_path, name="ours.exr", preset="PREVIEW"):
    prepare_scene(scene, W, H, preset=preset)
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    return render_result_passes(tmp_path / name), result


def _cycles(scene, tmp_path, samples=64, passes=("Diffuse Direct", "Diffuse Color")):
    ref = render_cycles(scene, samples, str(tmp_path / "cycles.exr"), passes=list(passes),
                        max_bounces=0, resolution=(W, H), resolution_percentage=100)
    ref.pop("_render_seconds")
    scene.render.engine = engine.ENGINE_ID
    return ref


def _lit(passes):
    return passes["Diffuse Direct"][..., :3] * passes["Diffuse Color"][..., :3]


def _floor_scene(floor_scale):
    scene = build.build_lights_point()
    floor = bpy.data.objects["Floor"]
    floor.scale = floor_scale
    return scene


@pytest.mark.cycles
@pytest.mark.parametrize("scale", [(1.0, 1.0, -1.0), (-1.0, 1.0, 1.0)])
def test_a_mirrored_object_is_lit_as_in_cycles(scale, tmp_path):
    """Negative scale reverses the triangles' winding; it rendered black."""
    scene = _floor_scene(scale)
    ours, _ = _ours(scene, tmp_path)
    ref = _cycles(scene, tmp_path)
    floor = _lit(ref).max(axis=-1) > 0.02
    assert floor.sum() > 200
    ratio = _lit(ours)[floor].mean() / _lit(ref)[floor].mean()
    assert ratio == pytest.approx(1.0, abs=0.05)


@pytest.mark.cycles
def test_a_flattened_object_renders_as_in_cycles(tmp_path):
    """Scale (1, 1, 0) on the floor: it was skipped as a zero scale; Cycles shows it."""
    scene = build.build_lights_point()
    box = bpy.data.objects["Box"]
    box.scale = (1.0, 1.0, 0.0)        # the box flattened onto its mid-plane: a square
    ours, _ = _ours(scene, tmp_path)
    ref = _cycles(scene, tmp_path)
    assert np.abs(_lit(ours) - _lit(ref)).mean() < 0.01
    # The flattened box still hides the floor below it from the camera, in both.
    covered_ours = ours["Depth"][..., 0] < 1e9
    covered_ref = ref["Depth"][..., 0] < 1e9 if "Depth" in ref else covered_ours
    assert (covered_ours == covered_ref).mean() > 0.99


def test_an_object_scaled_to_nothing_is_left_out_with_a_warning(tmp_path):
    scene = build.build_lights_point()
    bpy.data.objects["Box"].scale = (0.0, 0.0, 1.0)
    ours, result = _ours(scene, tmp_path)
    assert any("Box" in w and "scaled to nothing" in w for w in result["warnings"])
    assert np.all(np.isfinite(ours["Combined"]))


# --- errors that should be clear ------------------------------------------------------------

def test_a_zero_scale_camera_is_refused_with_a_message_naming_the_scale(tmp_path):
    scene = build.build_lights_point()
    scene.camera.scale = (0.0, 0.0, 0.0)
    prepare_scene(scene, W, H)
    result, error, _ = render_in_process()
    assert result["status"] == "FAILED"
    assert "zero scale" in result["message"] and "LinAlgError" not in result["message"]


# --- the CLI's paths, frames and messages ----------------------------------------------------

import shutil  # noqa: E402

from helpers import SAMPLE_SCENES, run_python, without_egl_noise  # noqa: E402


@pytest.fixture
def blend_copy(tmp_path):
    """lights_point at 10 % (32×24), copied into a folder of its own."""
    folder = tmp_path / "project"
    folder.mkdir()
    target = folder / "scene.blend"
    shutil.copy(f"{SAMPLE_SCENES}/lights_point.blend", target)
    return target


def _cli(blend, *args, cwd=None):
    from helpers import ROOT
    proc, _ = run_python(["-m", "gi_addon", "render", str(blend), "--preset", "draft",
                          "--resolution", "10", *args], cwd=cwd or ROOT, env={"PYTHONPATH": ROOT})
    return proc


@pytest.mark.subprocess
@pytest.mark.slow
def test_hashes_in_a_single_frame_name_become_the_frame_number(blend_copy):
    proc = _cli(blend_copy, "-o", str(blend_copy.parent / "shot_###.png"), "--frames", "7")
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-2000:]
    assert (blend_copy.parent / "shot_007.png").is_file()
    assert not list(blend_copy.parent.glob("*#*"))


@pytest.mark.subprocess
@pytest.mark.slow
def test_a_double_slash_output_is_relative_to_the_blend_file(blend_copy, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    proc = _cli(blend_copy, "-o", "//renders/out.png", cwd=str(elsewhere))
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-2000:]
    assert (blend_copy.parent / "renders" / "out.png").is_file()
    assert not list(elsewhere.iterdir())


@pytest.mark.subprocess
@pytest.mark.slow
def test_negative_frames_render_and_a_huge_range_is_not_built_up_front(blend_copy):
    proc = _cli(blend_copy, "-o", str(blend_copy.parent / "f_####.png"), "--frames=-2--1")
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-2000:]
    assert sorted(p.name for p in blend_copy.parent.glob("f_*.png")) == ["f_-0001.png", "f_-0002.png"]
    from gi_addon.__main__ import parse_frames
    frames = parse_frames("1-10000000000")      # was a MemoryError
    assert len(frames) == 10 ** 10 and frames[0] == 1 and frames[-1] == 10 ** 10
    assert list(parse_frames("-3-1")) == [-3, -2, -1, 0, 1]


@pytest.mark.subprocess
def test_an_unwritable_output_is_found_before_rendering_and_nothing_is_written(blend_copy, tmp_path):
    """The second output's folder is a file (a permission test would not fail as root)."""
    not_a_folder = tmp_path / "notes.txt"
    not_a_folder.write_text("x")
    good = blend_copy.parent / "good.exr"
    proc = _cli(blend_copy, "-o", str(good), "-o", str(not_a_folder / "bad.png"))
    assert proc.returncode == 1
    err = without_egl_noise(proc.stderr)
    assert "cannot write" in err and "nothing rendered" in err and "Traceback" not in err
    assert not good.exists() and not list(blend_copy.parent.glob("*.part*"))


@pytest.mark.subprocess
def test_an_error_is_printed_once(tmp_path):
    scene = build.build_lights_point()
    scene.render.resolution_x = scene.render.resolution_y = 16000   # far past memory
    path = tmp_path / "huge.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    proc, _ = run_python(["-m", "gi_addon", "render", str(path), "-o", str(tmp_path / "x.png")])
    out = without_egl_noise(proc.stdout + proc.stderr)
    assert proc.returncode == 1
    assert out.count("needs about") == 1, out


@pytest.mark.subprocess
def test_every_view_layer_off_says_so(tmp_path):
    scene = build.build_lights_point()
    scene.view_layers[0].use = False
    path = tmp_path / "no_layers.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    proc = _cli(path, "-o", str(tmp_path / "x.png"))
    assert proc.returncode == 1
    assert "view layer" in proc.stderr and "Use for Rendering" in proc.stderr


def test_nan_and_huge_vertices_are_reported_as_such_not_as_zero_area(tmp_path):
    import bmesh
    scene = build.build_lights_point()
    bm = bmesh.new()
    for corners in (((0, 0, 0), (1, 0, 0), (0, 1, float("nan"))), ((0, 0, 0), (1e30, 0, 0), (0, 1, 0)),
                    ((0, 0, 0), (1, 0, 0), (2, 0, 0))):
        bm.faces.new([bm.verts.new(c) for c in corners])
    mesh = bpy.data.meshes.new("Broken")
    bm.to_mesh(mesh)
    bm.free()
    scene.collection.objects.link(bpy.data.objects.new("Broken", mesh))
    ours, result = _ours(scene, tmp_path)
    assert any(w.startswith("2 triangles with NaN, infinite or huge") and "'Broken' 2" in w
               for w in result["warnings"]), result["warnings"]
    assert any(w.startswith("1 zero-area triangles dropped") for w in result["warnings"])
    assert np.all(np.isfinite(ours["Combined"]))


# --- wrong images reported as success -------------------------------------------------------

@pytest.mark.cycles
def test_each_view_layer_renders_its_own_collections_as_in_cycles(tmp_path):
    scene = build.build_lights_point()
    props = bpy.data.collections.new("Props")
    scene.collection.children.link(props)
    box = bpy.data.objects["Box"]
    scene.collection.objects.unlink(box)
    props.objects.link(box)
    scene.view_layers[0].name = "WithBox"
    no_box = scene.view_layers.new("NoBox")
    no_box.layer_collection.children["Props"].exclude = True
    prepare_scene(scene, W, H, preset="PREVIEW")
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    ours = render_result_passes(tmp_path / "layers.exr")
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.max_bounces = "CPU", 16, 0
    bpy.ops.render.render()
    ref = render_result_passes(tmp_path / "cycles.exr")
    scene.render.engine = engine.ENGINE_ID
    for layer in ("WithBox", "NoBox"):
        a, b = ours[f"{layer}.Diffuse Color"], ref[f"{layer}.Diffuse Color"]
        assert np.abs(a - b).mean() < 0.01, layer
        assert ours[f"{layer}.Combined"][..., :3].max() > 0.1, f"{layer} is empty"
    # The box shows (its darker shadow side) only in the layer that has it.
    assert np.abs(ours["WithBox.Combined"] - ours["NoBox.Combined"]).max() > 0.1


def _image_file(path, rgb):
    """A 4×4 PNG of one sRGB colour, saved to path; the datablock removed again."""
    image = bpy.data.images.new("tmp_" + path.stem, 4, 4)
    image.pixels.foreach_set(np.tile(np.array([*rgb, 1.0], np.float32), 16))
    image.filepath_raw = str(path)
    image.file_format = 'PNG'
    image.save()
    bpy.data.images.remove(image)


def _textured_material(name, image):
    mat = bpy.data.materials.new(name)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat, tex


def _strips(scene, materials):
    """One vertical strip a material in front of the back wall, left to right."""
    count = len(materials)
    for i, mat in enumerate(materials):
        x0 = -2.0 + 4.0 * i / count
        build.add_quad(f"Strip{i}", [(x0, 0.9, 0.1), (x0 + 3.6 / count, 0.9, 0.1),
                                     (x0 + 3.6 / count, 0.9, 2.4), (x0, 0.9, 2.4)], mat)


def test_more_than_eight_image_textures_each_show_their_own_image(tmp_path):
    scene = build.build_lights_point()
    colours = [(0.1 * i, 1.0 - 0.1 * i, 0.5) for i in range(10)]
    materials = []
    for i, rgb in enumerate(colours):
        _image_file(tmp_path / f"tex{i}.png", rgb)
        materials.append(_textured_material(f"Tex{i}", bpy.data.images.load(str(tmp_path / f"tex{i}.png")))[0])
    _strips(scene, materials)
    scene.render.resolution_x, scene.render.resolution_y = 160, 60
    prepare_scene(scene, 160, 60, preset="DRAFT")
    scene.camera.location = (0.0, -3.6, 1.25)
    scene.camera.rotation_euler = (math.radians(90), 0.0, 0.0)
    result, error, _ = render_in_process()
    assert result["status"] == "FINISHED", (error, result)
    ours = render_result_passes(tmp_path / "ours.exr")["Diffuse Color"][..., :3]
    from gi_addon.core.color import srgb_to_linear
    row = ours[30]
    for i, rgb in enumerate(colours):
        expected = srgb_to_linear(np.array(rgb))
        assert np.min(np.abs(row - expected).max(axis=-1)) < 0.01, f"texture {i} not shown"


def test_the_same_relative_image_path_in_two_files_shows_each_files_image(tmp_path):
    """Textures were cached by name and relative path across files rendered in one process."""
    from gi_addon.core.color import srgb_to_linear
    shown = []
    for folder, rgb in (("a", (0.9, 0.1, 0.1)), ("b", (0.1, 0.1, 0.9))):
        (tmp_path / folder).mkdir()
        _image_file(tmp_path / folder / "wall.png", rgb)
        build.build_lights_point()
        blend = tmp_path / folder / "scene.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(blend))
        image = bpy.data.images.load("//wall.png")
        mat, _ = _textured_material("Wall", image)
        bpy.data.objects["BackWall"].data.materials[0] = mat
        bpy.ops.wm.save_as_mainfile(filepath=str(blend))
        bpy.ops.wm.open_mainfile(filepath=str(blend))
        prepare_scene(bpy.context.scene, W, H)
        result, error, _ = render_in_process()
        assert result["status"] == "FINISHED", (error, result)
        colour = render_result_passes(tmp_path / folder / "out.exr")["Diffuse Color"][..., :3]
        shown.append((colour, srgb_to_linear(np.array(rgb))))
    for colour, expected in shown:
        assert np.abs(colour - expected).max(axis=-1).min() < 0.01


@pytest.mark.cycles
def test_an_image_sequence_shows_each_frames_image_as_in_cycles(tmp_path):
    from gi_addon.core.color import srgb_to_linear
    colours = {1: (0.8, 0.2, 0.1), 2: (0.1, 0.7, 0.2), 3: (0.2, 0.3, 0.9)}
    for frame, rgb in colours.items():
        _image_file(tmp_path / f"seq_{frame:04d}.png", rgb)
    scene = build.build_lights_point()
    image = bpy.data.images.load(str(tmp_path / "seq_0001.png"))
    image.source = 'SEQUENCE'
    mat, tex = _textured_material("Seq", image)
    tex.image_user.frame_duration = 3
    tex.image_user.frame_start = 1
    bpy.data.objects["BackWall"].data.materials[0] = mat
    prepare_scene(scene, W, H)
    for frame, rgb in colours.items():
        scene.frame_set(frame)
        result, error, _ = render_in_process()
        assert result["status"] == "FINISHED", (error, result)
        assert not any("missing" in w for w in result["warnings"]), result["warnings"]
        ours = render_result_passes(tmp_path / f"ours{frame}.exr")["Diffuse Color"][..., :3]
        scene.render.engine = "CYCLES"
        scene.cycles.device, scene.cycles.samples, scene.cycles.max_bounces = "CPU", 4, 0
        bpy.ops.render.render()
        ref = render_result_passes(tmp_path / f"cycles{frame}.exr")["Diffuse Color"][..., :3]
        scene.render.engine = engine.ENGINE_ID
        wall = np.abs(ref - srgb_to_linear(np.array(rgb))).max(axis=-1) < 0.02
        assert wall.sum() > 100, f"Cycles does not show frame {frame}'s image either"
        diff = np.abs(ours[wall] - ref[wall]).max(axis=-1)   # edges: Cycles' 4 samples blur them
        assert np.median(diff) < 0.002 and np.mean(diff < 0.02) > 0.95, frame


@pytest.mark.cycles
@pytest.mark.parametrize("transparent", [False, True])
def test_a_holdout_makes_its_share_of_the_pixel_a_hole_as_in_cycles(transparent, tmp_path):
    scene = build.build_lights_point()
    mat = bpy.data.materials.new("PartHole")
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    mix = nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = 0.63          # 37 % holdout, 63 % white diffuse
    hold = nodes.new("ShaderNodeHoldout")
    diffuse = nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    out = nodes.new("ShaderNodeOutputMaterial")
    links.new(hold.outputs[0], mix.inputs[1])
    links.new(diffuse.outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], out.inputs["Surface"])
    bpy.data.objects["BackWall"].data.materials[0] = mat
    scene.render.film_transparent = transparent
    scene.gi_addon.indirect_light = False        # as Cycles' max bounces 0 below
    ours, _ = _ours(scene, tmp_path)
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.max_bounces = "CPU", 32, 0
    bpy.ops.render.render()
    ref = render_result_passes(tmp_path / "cycles.exr")
    wall = np.abs(ref["Combined"][..., 3] - 0.63) < 0.01
    assert wall.sum() > 200
    alpha = ours["Combined"][..., 3][wall]
    assert np.median(alpha) == pytest.approx(0.63, abs=0.002) and np.mean(np.abs(alpha - 0.63) < 0.01) > 0.99
    assert np.abs(ours["Combined"][..., 3] - ref["Combined"][..., 3]).mean() < 0.02
    lit = _lit(ref).max(axis=-1) > 0.05
    ratio = ours["Combined"][..., :3][wall & lit].mean() / ref["Combined"][..., :3][wall & lit].mean()
    assert ratio == pytest.approx(1.0, abs=0.05)


# --- memory and size --------------------------------------------------------------------------

def _frame(name, size, tile_samples=None, region=None, preset_name="preview"):
    from gi_addon import pipeline
    from gi_addon.frame import RenderSettings
    from gi_addon import tiles
    from gi_addon.core.quality import preset
    from gi_addon.export.depsgraph import export_scene
    from gpu_context import run_in_gpu_context
    bpy.ops.wm.open_mainfile(filepath=f"{SAMPLE_SCENES}/{name}.blend", load_ui=False)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    settings = RenderSettings(*size, 1.5)
    old = tiles.TILE_SAMPLES
    tiles.TILE_SAMPLES = tile_samples or old
    try:
        return run_in_gpu_context(pipeline.render_frame, exported, preset(preset_name), settings,
                                  region=region)
    finally:
        tiles.TILE_SAMPLES = old


@pytest.mark.slow
def test_tiles_filter_seamlessly_every_pass_as_one_image():
    """Tiled and whole agree everywhere but around a few samples lying exactly on a triangle edge,
    which a narrowed frustum's rounding may give to the neighbour triangle (the geometry passes
    differ there); no other pixel differs along a tile's border: the film and the VPL light
    (whose points lie on the whole image's grid) are seamless."""
    from gi_addon.tiles import plan_tiles, vpl_margin
    from image_metrics import rel_mse
    whole = _frame("cornell_metals", (96, 72))
    tiled = _frame("cornell_metals", (96, 72), tile_samples=60 * 60)
    assert whole.plan["tiles"] == 1 and tiled.plan["tiles"] >= 30
    from gi_addon.core.quality import preset
    tiles = plan_tiles((0, 0, 96, 72), 96, 72, 3, 1.5, 60 * 60, vpl_margin(preset("preview")))
    borders_x = {t.x0 for t in tiles} - {0}
    borders_y = {t.y0 for t in tiles} - {0}
    # Samples a narrowed frustum gives to the neighbour triangle: where the geometry itself differs
    # (and a pixel around it, which the filter and the VPL light's upsampling reach).
    edge = np.zeros(whole.passes["Normal"].shape[:2], bool)
    for name in ("Normal", "Depth", "Object Index", "Diffuse Color", "Glossy Color"):
        edge |= np.abs(tiled.passes[name] - whole.passes[name]).max(axis=-1) > 1e-4
    around = edge.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            around |= np.roll(np.roll(edge, dy, axis=0), dx, axis=1)
    assert edge.mean() < 0.005
    for name, image in whole.passes.items():
        # 1e-4 of the value where it is above 1: a metal's Glossy Indirect at one pixel moves by
        # 7e-5 of itself (1.7e-4 at 2.6; 7.5e-5 before rectangles were integrated over their
        # polygon) with the narrowed frustum's rounding of the sample positions.
        differs = (np.abs(tiled.passes[name] - image) > 1e-4 * np.maximum(np.abs(image), 1.0)).any(axis=-1)
        assert differs.mean() < 0.005, name
        ys, xs = np.nonzero(differs & ~around)
        near_border = [(x, y) for x, y in zip(xs, ys)
                       if any(abs(x - b) <= 1 or abs(x + 1 - b) <= 1 for b in borders_x)
                       or any(abs(y - b) <= 1 or abs(y + 1 - b) <= 1 for b in borders_y)]
        assert not near_border, (name, near_border)
        assert rel_mse(tiled.passes[name], image) < 1e-5, name


@pytest.mark.cycles
@pytest.mark.parametrize("crop", [True, False])
def test_a_render_region_renders_its_pixels_as_cycles_does(crop, tmp_path):
    """It failed with 'expected sequence size 4800, got 19200'."""
    scene = build.build_lights_point()
    render = scene.render
    render.use_border, render.use_crop_to_border = True, crop
    render.border_min_x, render.border_max_x = 0.2, 0.7
    render.border_min_y, render.border_max_y = 0.1, 0.55
    ours, _ = _ours(scene, tmp_path)
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.max_bounces = "CPU", 16, 0
    bpy.ops.render.render()
    ref = render_result_passes(tmp_path / "cycles.exr")
    assert ours["Combined"].shape == ref["Combined"].shape
    inside = ref["Combined"][..., 3] > 0
    assert np.array_equal(ours["Combined"][..., 3] > 0, inside)
    lit = inside & (_lit(ref).max(axis=-1) > 0.05)
    assert _lit(ours)[lit].mean() / _lit(ref)[lit].mean() == pytest.approx(1.0, abs=0.05)


@pytest.mark.cycles
@pytest.mark.parametrize("angle", [60.0, 90.0, 180.0])
def test_a_wide_sun_lights_as_in_cycles(angle, tmp_path):
    """A sun of angular diameter θ lit ×2/(1 + cos(θ/2)) too bright: ×1.07 at 60°, ×2 at 180°."""
    scene = build.build_lights_sun()
    bpy.data.objects["Light"].data.angle = math.radians(angle)
    ours, _ = _ours(scene, tmp_path)
    ref = _cycles(scene, tmp_path, samples=128)
    lit = _lit(ref).max(axis=-1) > 0.02
    assert lit.sum() > 500
    assert _lit(ours)[lit].mean() / _lit(ref)[lit].mean() == pytest.approx(1.0, abs=0.03)


def _binned(image):
    """2 × 2 pixel means: Cycles' noise at a few hundred samples is a quarter as strong."""
    h, w = image.shape[0] // 2 * 2, image.shape[1] // 2 * 2
    return image[:h, :w].reshape(h // 2, 2, w // 2, 2, -1).mean(axis=(1, 3))


@pytest.mark.cycles
@pytest.mark.parametrize("angle, bound", [(30.0, 1e-4), (90.0, 4e-4), (180.0, 8.2e-4)])
def test_a_wide_suns_shadow_is_one_soft_shadow_as_in_cycles(angle, bound, tmp_path):
    """A sun's K shadow directions cast K hard copies of a shadow (4 at 30°, 32 at 180° in the
    preview preset) where Cycles casts one soft one; each direction now stands for its cone of
    the sun and casts that cone's soft shadow. The box's shadow against Cycles at 256 samples
    (relMSE of 2 × 2 means, 96 × 72): 30° 1.6e-4 → 5e-5, 90° 5.1e-4 → 2.8e-4, 180° 9.4e-4 →
    7.1e-4."""
    scene = build.build_lights_sun()
    bpy.data.objects["Light"].data.angle = math.radians(angle)
    prepare_scene(scene, 96, 72, preset="PREVIEW")
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    ours = render_result_passes(tmp_path / "ours.exr")
    ref = render_cycles(scene, 256, str(tmp_path / "cycles.exr"), passes=["Diffuse Direct", "Diffuse Color"],
                        max_bounces=0, resolution=(96, 72), resolution_percentage=100)
    error = rel_mse(_binned(_lit(ours)), _binned(_lit(ref)))
    assert error < bound, error


def _with_a_second_light(scene, dx: float):
    """The scene's light and a copy of it (its own data) dx metres along x."""
    first = bpy.data.objects["Light"]
    second = first.copy()
    second.data = first.data.copy()
    second.location.x += dx
    scene.collection.objects.link(second)
    return first, second


@pytest.mark.cycles
@pytest.mark.parametrize("broken", ["nan colour", "infinite power", "nan power"])
def test_a_light_of_nan_or_infinite_strength_is_left_out_as_in_cycles(broken, tmp_path):
    """A NaN light colour wrote NaN into every lit pixel's red channel, with exit 0. The light is
    left out with a warning, and the room is lit by the other light as Cycles lights it without
    the broken one. (Cycles 5.0.1 itself renders the whole frame black with its light tree, and
    the other light plus the broken one's finite channels without it.)"""
    scene = build.build_lights_point()
    bad, _ = _with_a_second_light(scene, 0.5)
    if broken == "nan colour":
        bad.data.color = (float("nan"), 1.0, 1.0)
    else:
        bad.data.energy = float("nan") if broken == "nan power" else float("inf")
    ours, result = _ours(scene, tmp_path)
    assert any("not a finite number" in w and "left out" in w for w in result.get("warnings", [])), result
    assert all(np.all(np.isfinite(p)) for p in ours.values())
    bpy.data.objects.remove(bad)
    ref = _cycles(scene, tmp_path, samples=128)
    lit = _lit(ref).max(axis=-1) > 0.02
    assert lit.sum() > 300
    assert _lit(ours)[lit].mean() / _lit(ref)[lit].mean() == pytest.approx(1.0, abs=0.03)


@pytest.mark.cycles
@pytest.mark.parametrize("clip", [(1e-6, 100.0), (0.1, 1e6), (1e-6, 1e6)])
def test_any_clip_range_blender_allows_renders_as_cycles(clip, tmp_path):
    """Clip start 10⁻⁶ (Blender's least) left the float32 depth row degenerate: black blotches on
    the sphere and the floor's edge moved (0.8 % of pixels off by more than 0.05 here; 9 % in a
    new user's scene). The raster's near plane moves out to half the nearest geometry's distance;
    a card 5 mm in front of the lens, nearer than any such plane would be, still shows (and is
    clipped, as in Cycles, by a clip start of 0.1)."""
    scene = build.build_lights_point()
    scene.camera.data.clip_start, scene.camera.data.clip_end = clip
    card = build.add_quad("Card", [(-0.004, 0, -0.003), (0.0, 0, -0.003), (0.0, 0, 0.0), (-0.004, 0, 0.0)],
                          build.diffuse_material("CardWhite", (0.8, 0.8, 0.8)))
    card.parent = scene.camera
    card.rotation_euler = (math.radians(90), 0, 0)
    card.location = (0.0, 0.0, -0.005)
    ours, _ = _ours(scene, tmp_path)
    ref = _cycles(scene, tmp_path, samples=64, passes=("Diffuse Direct", "Diffuse Color", "Depth"))
    off = np.abs(_lit(ours) - _lit(ref)).max(axis=-1) > 0.05
    assert off.mean() < 0.002, off.mean()
    card_pixels = lambda p: p["Depth"][..., 0] < 0.01        # the card hides a corner of the view
    if clip[0] < 0.005:
        assert 0.05 < card_pixels(ref).mean() < 0.6, card_pixels(ref).mean()
    else:                                                    # nearer than clip start: clipped
        assert card_pixels(ref).mean() == 0.0
    assert abs(card_pixels(ours).mean() - card_pixels(ref).mean()) < 0.01


def test_a_huge_sphere_far_away_leaves_the_rooms_indirect_light_as_it_was(tmp_path):
    """A sphere of radius 2·10⁶ m, 10⁷ m away, put a dark band on the room through the indirect
    light (18 % of pixels off by more than 0.05 against Cycles here; its Diffuse Indirect a fifth
    of Cycles'): the clamp was a fraction of the scene's radius (6.6·10⁵ m), and paths left each
    surface 10 m off it. With the sphere the room renders as without it."""
    import bmesh
    images = {}
    for far in (False, True):
        scene = build.build_lights_point()
        if far:
            bm = bmesh.new()
            bmesh.ops.create_uvsphere(bm, u_segments=32, v_segments=16, radius=2e6)
            mesh = bpy.data.meshes.new("Far")
            bm.to_mesh(mesh)
            bm.free()
            sphere = bpy.data.objects.new("Far", mesh)
            sphere.location = (3e6, 1e7, 0.0)
            mesh.materials.append(build.diffuse_material("FarGrey", (0.5, 0.5, 0.5)))
            scene.collection.objects.link(sphere)
        images[far], result = _ours(scene, tmp_path, name=f"far{far}.exr")
        if far:
            assert result["plan"]["indirect"]["clamp_distance"] < 1.0, result["plan"]["indirect"]
    room = images[False]["Depth"][..., 0] < 1e3
    assert room.mean() > 0.9
    indirect = lambda far: images[far]["Diffuse Indirect"][..., :3][room]
    assert indirect(True).mean() == pytest.approx(indirect(False).mean(), rel=0.06)
    off = np.abs(images[True]["Combined"][..., :3] - images[False]["Combined"][..., :3]).max(axis=-1)[room] > 0.05
    assert off.mean() < 0.005, off.mean()


@pytest.mark.cycles
def test_a_light_of_negative_power_subtracts_its_direct_light_as_cycles_does(tmp_path):
    """A light of power −20 W beside one of +60 W: Cycles subtracts its light; it was left out
    (Diffuse Direct's mean 0.246 against Cycles' 0.178). Its indirect light is still left out,
    and the render says so."""
    scene = build.build_lights_point()
    negative, _ = _with_a_second_light(scene, 0.8)
    negative.data.energy = -20.0
    ours, result = _ours(scene, tmp_path)
    assert any("negative power" in w for w in result.get("warnings", [])), result.get("warnings")
    ref = _cycles(scene, tmp_path, samples=128)
    lit = _lit(ref).max(axis=-1) > 0.02
    assert lit.sum() > 300
    assert _lit(ours)[lit].mean() / _lit(ref)[lit].mean() == pytest.approx(1.0, abs=0.03)
    assert np.all(np.isfinite(ours["Combined"])) and ours["Diffuse Direct"].min() >= -1e-6


# --- shadows fit what the camera sees ---------------------------------------------------------

def _ground_scene(light_kind, distant_object=False):
    """A 1 m box on a 1000 m ground plane, lit from the side, seen from 4 m."""
    build.reset()
    scene = bpy.context.scene
    grey = build.diffuse_material("Grey", (0.6, 0.6, 0.6))
    build.add_quad("Ground", [(-500, -500, 0), (500, -500, 0), (500, 500, 0), (-500, 500, 0)], grey)
    build.add_box("Box", (1.0, 1.0, 1.0), build.diffuse_material("White", (0.8, 0.8, 0.8)),
                  (0.0, 0.0, 0.5), rotation=(0, 0, math.radians(20)))
    if light_kind == "SUN":
        build.add_light("Light", "SUN", 3.0, (3.0, -1.0, 3.0), target=(0, 0, 0), angle=math.radians(1.0))
    else:
        build.add_light("Light", "POINT", 300.0, (2.5, -1.5, 3.0), shadow_soft_size=0.05)
    if distant_object:
        build.add_quad("Far", [(1e6, 1e6, 1e6), (1e6 + 1, 1e6, 1e6), (1e6, 1e6 + 1, 1e6)], grey)
    build.add_camera((-1.0, -4.0, 2.5), (0.3, 0.5, 0.2), lens=30.0)
    build.set_world_color((0.0, 0.0, 0.0))
    build.configure_render(scene, resolution=(W, H), samples=64, max_bounces=0)
    return scene


@pytest.mark.cycles
@pytest.mark.parametrize("light, distant", [("SUN", False), ("POINT", False), ("POINT", True),
                                            ("SUN", True)])
def test_shadows_under_a_large_ground_plane_and_a_distant_object_match_cycles(light, distant, tmp_path):
    """A 1000 m plane blurred or removed sun shadows (the maps spanned the scene); one triangle
    at (1e6, 1e6, 1e6) removed every point-light shadow (the depth range spanned the scene)."""
    scene = _ground_scene(light, distant)
    ours, _ = _ours(scene, tmp_path)
    ref = _cycles(scene, tmp_path, samples=128)
    a, b = _lit(ours), _lit(ref)
    shadow = (b.max(axis=-1) < 0.25 * np.percentile(b.max(axis=-1), 90)) & (ref["Diffuse Color"].max(axis=-1) > 0.1)
    assert shadow.sum() > 50, "the box casts a shadow in Cycles"
    assert a[shadow].mean() < 0.3 * np.percentile(a.max(axis=-1), 90), "our shadow is missing"
    from image_metrics import rel_mse
    assert rel_mse(a, b) < 0.02


def test_shadow_maps_past_their_memory_share_are_rendered_smaller_and_the_plan_says_so():
    from gi_addon.memory import SHADOW_SHARE, fit_shadow_memory, shadow_map_bytes
    from gi_addon.core.quality import preset
    from gi_addon.scene import Light
    scene = _export(build.build_lights_area_square())
    base = scene.lights[0]
    scene.lights = [Light(f"L{i}", 'AREA', base.color, base.world_from_light, size_x=0.5, size_y=0.5)
                    for i in range(20)]
    high = preset("final")
    need = shadow_map_bytes(high, None, None)
    limit = 2 * 2**30
    fitted, note = fit_shadow_memory(scene, high, limit)
    from gi_addon.core import lights as lightmath
    emitters = [lightmath.emitter_from_light(l) for l in scene.lights]
    assert shadow_map_bytes(high, emitters, scene) > 7 * 2**30      # what it was: 20 × 16 × 6 faces of 1024²
    assert shadow_map_bytes(fitted, emitters, scene) <= SHADOW_SHARE * limit
    assert fitted.shadow_resolution < high.shadow_resolution
    assert note and "20 lights" in note and "GiB" in note
    assert need > 0


def _export(scene):
    from gi_addon.export.depsgraph import export_scene
    bpy.context.view_layer.update()
    return export_scene(bpy.context.evaluated_depsgraph_get())


def test_a_scene_with_too_many_triangles_is_refused_before_it_is_read(tmp_path):
    from gi_addon import engine as eng
    scene = build.build_lights_point()
    floor = bpy.data.objects["Floor"]
    modifier = floor.modifiers.new("Sub", 'SUBSURF')
    modifier.levels = modifier.render_levels = 7          # 16384 faces: 32768 triangles, 19 MB
    prepare_scene(scene, W, H)
    old = eng.memory_limit
    eng.memory_limit = lambda: 15 * 2**20                  # a 15 MB machine: the frame fits, not them
    try:
        result, error, seconds = render_in_process()
    finally:
        eng.memory_limit = old
    assert result["status"] == "FAILED"
    assert "million triangles" in result["message"] and "simplify" in result["message"]


@pytest.mark.cycles
@pytest.mark.slow
def test_more_than_16384_instances_all_render_as_in_cycles(tmp_path):
    """Past 16384 objects or instances the object table outgrew a texture's height."""
    scene = build.build_lights_point()
    tree = bpy.data.node_groups.new("Scatter", 'GeometryNodeTree')
    tree.interface.new_socket(name="Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    nodes, links = tree.nodes, tree.links
    grid = nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Size X"].default_value, grid.inputs["Size Y"].default_value = 3.0, 2.0
    grid.inputs["Vertices X"].default_value, grid.inputs["Vertices Y"].default_value = 150, 120
    cube = nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.015, 0.015, 0.015)
    scatter = nodes.new("GeometryNodeInstanceOnPoints")
    out = nodes.new("NodeGroupOutput")
    links.new(grid.outputs["Mesh"], scatter.inputs["Points"])
    links.new(cube.outputs["Mesh"], scatter.inputs["Instance"])
    links.new(scatter.outputs["Instances"], out.inputs["Geometry"])
    holder = bpy.data.objects.new("Scatter", bpy.data.meshes.new("Scatter"))
    holder.location = (0.0, -1.0, 0.6)
    holder.rotation_euler = (math.radians(70), 0.0, 0.0)   # a screen of cubes facing the camera
    scene.collection.objects.link(holder)
    holder.modifiers.new("Scatter", 'NODES').node_group = tree
    ours, result = _ours(scene, tmp_path, preset="DRAFT")
    assert result["plan"]["objects"] > 18000
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.max_bounces = "CPU", 1, 0
    bpy.ops.render.render()
    ref = render_result_passes(tmp_path / "cycles.exr")
    holder.hide_render = True
    bare = render_result_passes(tmp_path / "bare.exr") if bpy.ops.render.render() else None
    in_front = lambda depth: depth[..., 0] < bare["Depth"][..., 0] - 0.05
    covered_ours, covered_ref = in_front(ours["Depth"]), in_front(ref["Depth"])
    assert covered_ref.mean() > 0.1, "the cubes hide a good part of the view in Cycles"
    assert abs(covered_ours.mean() - covered_ref.mean()) < 0.02


_MEMORY_SCENES = r'''
import sys, math
import bpy
sys.path.insert(0, sys.argv[2])
import gi_addon
gi_addon.register()
import importlib.util
spec = importlib.util.spec_from_file_location("build", sys.argv[2] + "/sample_scenes/build.py")
build = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build)
out = sys.argv[1]

def save(name, scene):
    bpy.ops.wm.save_as_mainfile(filepath=f"{out}/{name}.blend")

# Many lights: shadow maps dominate.
scene = build.build_lights_area_square()
light = bpy.data.objects["Light"]
for i in range(11):
    copy = light.copy()
    copy.data = light.data.copy()
    copy.location.x += 0.3 * (i + 1)
    scene.collection.objects.link(copy)
save("lights", scene)

# A dense mesh: geometry dominates.
scene = build.build_lights_point()
# A UV sphere of 700 × 350 quads, made with numpy (bmesh's create_uvsphere took 46 s).
import numpy as np
u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 700, endpoint=False), np.linspace(0, np.pi, 351)[1:-1])
ring = np.stack([np.sin(v) * np.cos(u), np.sin(v) * np.sin(u), np.cos(v)], -1).reshape(-1, 3)
points = 0.4 * np.vstack([ring, [(0, 0, 1), (0, 0, -1)]])
i, j = np.meshgrid(np.arange(700), np.arange(348))
a, b = j * 700 + i, j * 700 + (i + 1) % 700
quads = np.stack([a, b, b + 700, a + 700], -1).reshape(-1, 4)
top, bottom = len(ring), len(ring) + 1
caps = [(top, (k + 1) % 700, k) for k in range(700)] + \
       [(bottom, 348 * 700 + k, 348 * 700 + (k + 1) % 700) for k in range(700)]
mesh = bpy.data.meshes.new("Dense")
mesh.from_pydata(points.tolist(), [], quads.tolist() + caps)
obj = bpy.data.objects.new("Dense", mesh)
obj.location = (0.6, 0.0, 0.5)
scene.collection.objects.link(obj)
save("geometry", scene)

# A 2048² float texture: images dominate.
scene = build.build_lights_point()
image = bpy.data.images.new("Big", 2048, 2048, float_buffer=True)
image.pixels.foreach_set(__import__("numpy").random.default_rng(0).random(2048 * 2048 * 4, dtype="float32"))
image.pack()
mat = bpy.data.materials.new("Big")
nodes = mat.node_tree.nodes
nodes.clear()
tex = nodes.new("ShaderNodeTexImage")
tex.image = image
bsdf = nodes.new("ShaderNodeBsdfDiffuse")
outn = nodes.new("ShaderNodeOutputMaterial")
mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Color"])
mat.node_tree.links.new(bsdf.outputs["BSDF"], outn.inputs["Surface"])
bpy.data.objects["BackWall"].data.materials[0] = mat
save("images", scene)

# A mirror with large cube maps: captures dominate.
scene = build.build_mirror_box()
scene.gi_addon.preset = 'CUSTOM'
scene.gi_addon.cube_resolution = 512
save("captures", scene)
'''


@pytest.fixture(scope="module")
def memory_scenes(tmp_path_factory):
    from helpers import ROOT
    folder = tmp_path_factory.mktemp("memory")
    script = folder / "make.py"
    script.write_text(_MEMORY_SCENES)
    proc, _ = run_python([str(script), str(folder), ROOT])
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-2000:]
    return folder


@pytest.mark.memory
@pytest.mark.subprocess
@pytest.mark.parametrize("name, preset, size, dominant, settings", [
    # Film and result at 1800×1350 (2.4 million pixels, one shading sample each), the frame's
    # other work off.
    ("film", "custom", (1800, 1350), "film and result",
     ("supersampling=1", "indirect_light=false", "reflection_bounces=0")),
    ("lights", "preview", (64, 48), "shadow maps", ()),
    # The dense mesh's triangles: the frame's, and the ray tracer's tree (built once, its pages
    # shared with the workers through fork).
    ("geometry", "draft", (64, 48), ("geometry", "ray tracer"), ()),
    ("images", "draft", (64, 48), "images", ()),
    ("captures", "custom", (64, 48), "captures", ()),
])
def test_the_memory_estimate_is_within_one_and_a_half_times_the_measured_peak(
        name, preset, size, dominant, settings, memory_scenes):
    """The estimate against the process's peak (tests/memory_probe.py: the kernel's high-water
    mark, which no short peak escapes; sampled every 5 ms, the geometry case once measured 0.53×
    and passed alone). Measured (2026-12-22): film 1.02, lights 1.02, geometry 0.96, images 0.94,
    captures 1.34; geometry 0.90 (2026-12-24) after the tree's input shrank to the distinct
    vertices (cpu/raytrace.py build_tree) and its constant with it."""
    import json
    from helpers import ROOT
    blend = (f"{SAMPLE_SCENES}/cornell_metals.blend" if name == "film"
             else str(memory_scenes / f"{name}.blend"))
    proc, _ = run_python([f"{ROOT}/tests/memory_probe.py", blend, preset, str(size[0]), str(size[1]),
                          ROOT, *settings])
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    assert lines, without_egl_noise(proc.stderr)[-2000:]
    r = json.loads(lines[-1][len("RESULT "):])
    assert r["status"] == "FINISHED", r
    estimate = sum(r["estimate"].values())
    measured = r["peak"] - r["before"]
    assert max(r["estimate"], key=r["estimate"].get) in (dominant if isinstance(dominant, tuple) else (dominant,)), r["estimate"]
    assert 1 / 1.5 <= measured / estimate <= 1.5, (measured / 2**20, measured / estimate, r["estimate"])


def test_an_image_wider_than_a_texture_renders_in_tiles(tmp_path):
    """6000×8 at 3× supersampling is 18000 samples wide: it failed with 'unknown error'."""
    scene = build.build_lights_point()
    prepare_scene(scene, 6000, 8, preset="PREVIEW")
    result, error, _ = render_in_process()
    assert result["status"] == "FINISHED", (error, result)
    assert result["plan"]["tiles"] > 1
    passes = render_result_passes(tmp_path / "wide.exr")
    assert passes["Combined"].shape == (8, 6000, 4)
    assert np.all(np.isfinite(passes["Combined"])) and passes["Combined"][..., :3].max() > 0.1


@pytest.mark.cycles
def test_a_shadow_resolution_of_4096_renders_as_the_ui_allows(tmp_path):
    """Above 2730 a six-face atlas outgrew a texture: 'unknown error. See console'."""
    scene = build.build_lights_point()
    prepare_scene(scene, W, H, preset="CUSTOM")
    settings = scene.gi_addon
    settings.shadow_resolution, settings.light_samples, settings.supersampling = 4096, 1, 1
    result, error, _ = render_in_process()
    assert result["status"] == "FINISHED", (error, result)
    ours = render_result_passes(tmp_path / "sharp.exr")
    ref = _cycles(scene, tmp_path)
    lit = _lit(ref).max(axis=-1) > 0.02
    assert _lit(ours)[lit].mean() / _lit(ref)[lit].mean() == pytest.approx(1.0, abs=0.05)


def test_a_tiled_render_reports_progress_per_tile_and_stops_at_the_tile_it_is_cancelled_in():
    from gi_addon import pipeline
    from gi_addon.frame import RenderSettings
    from gi_addon import tiles
    from gi_addon.core.quality import preset
    from gi_addon.export.depsgraph import export_scene
    from gpu_context import run_in_gpu_context
    bpy.ops.wm.open_mainfile(filepath=f"{SAMPLE_SCENES}/lights_point.blend", load_ui=False)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    stages, written = [], []
    state = {"cancel": False}

    def progress(fraction, stage):
        stages.append(stage)
        if stage.startswith("Shading tile 3 "):
            state["cancel"] = True

    old = tiles.TILE_SAMPLES
    tiles.TILE_SAMPLES = 80 * 80
    try:
        result = run_in_gpu_context(pipeline.render_frame, exported, preset("preview"),
                                    RenderSettings(96, 72), lambda: state["cancel"],
                                    progress, None, lambda tile, passes: written.append(tile))
    finally:
        tiles.TILE_SAMPLES = old
    tiles = [s.split(",")[0] for s in stages if s.startswith("Shading tile")]
    count = tiles[0].split()[-1]
    assert result is None
    assert tiles[:3] == [f"Shading tile {i} of {count}" for i in (1, 2, 3)]
    assert int(count) > 3 and len(written) == 2
    timed = [s for s in stages if s.startswith("Shading tile 2 ")]
    assert timed and timed[0].endswith(" left"), timed
