"""Bad input through `bpy.ops.render.render()` in-process: every case ends with a clear message
(a warning in `engine.last_render['warnings']`, or a FAILED status naming the cause) and an image
that is still what Cycles would show where it can be: never a crash, never NaNs."""
from __future__ import annotations

import bpy  # first: bpy makes bmesh importable
import bmesh
import numpy as np
import pytest

from helpers import (ensure_engine_registered, load_build_module, prepare_scene,
                     render_in_process, render_result_passes)

from gi_addon import engine
from gi_addon.frame import RenderError, RenderSettings
from gi_addon.memory import check_renderable, memory_estimate
from gi_addon.render_passes import BACKGROUND_DEPTH
from gi_addon.export.depsgraph import export_scene

build = load_build_module()


@pytest.fixture(scope="module", autouse=True)
def registered():
    registered_here = ensure_engine_registered()
    yield
    if registered_here:
        import gi_addon
        gi_addon.unregister()


@pytest.fixture(autouse=True)
def empty_file():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield


def lights_point_scene(width=32, height=24, percentage=100, preset='DRAFT'):
    """The point-light sample scene (Floor, BackWall, Box: 16 triangles of white 0.8 diffuse)."""
    return prepare_scene(build.build_lights_point(), width, height, percentage, preset)


def assert_finished(result, error):
    assert error is None, error
    assert result["status"] == "FINISHED", result


def rgb_close_to(image, rgb, atol=1e-3) -> np.ndarray:
    return np.all(np.abs(image[..., :3] - np.asarray(rgb)) < atol, axis=-1)


@pytest.mark.slow
def test_no_camera_fails_naming_the_camera_and_next_render_works(tmp_path):
    scene = lights_point_scene()
    camera = scene.camera
    scene.camera = None
    result, error, _ = render_in_process()
    # Blender refuses before it calls the engine ("Cannot render, no camera"); should it ever
    # call render(), the engine's own fail-fast check must say the same.
    assert error is not None and "camera" in error.lower()
    assert result["status"] in ("NOT RUN", "FAILED")
    if result["status"] == "FAILED":
        assert "camera" in result["message"].lower()
    with pytest.raises(RenderError, match="no camera"):
        exported = export_scene(bpy.context.evaluated_depsgraph_get())
        assert exported.camera is None
        check_renderable(exported, RenderSettings(32, 24),
                         scene.gi_addon.quality(), engine.memory_limit())
    scene.camera = camera    # nothing was lost: the same scene renders once it has a camera
    result, error, _ = render_in_process()
    assert_finished(result, error)


def _emission_material(name, color, strength):
    material = bpy.data.materials.new(name)
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (*color, 1.0)
    emission.inputs["Strength"].default_value = strength
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def test_emission_alone_lights_the_scene_and_mesh_lights_0_says_it_does_not(tmp_path):
    """Emissive meshes are lights (issue 21): the white box behind and beside the glowing one is
    lit, with no warning. With Mesh Lights 0 it stays black, as before, and the warning says why
    (it once said 'no lights and a black world: only emission shows', which hid that)."""
    scene = prepare_scene(bpy.context.scene)
    build.add_camera((0.0, -4.0, 1.0), (0.0, 0.0, 0.5))
    build.add_box("Glow", (0.9, 0.9, 0.9), _emission_material("Glow", (1.0, 0.5, 0.25), 2.0),
                  (0.6, -1.2, 0.5))
    build.add_box("Dull", (0.9, 0.9, 0.9), build.diffuse_material("White", (0.8, 0.8, 0.8)),
                  (-0.6, 0.0, 0.5))
    build.set_world_color((0.0, 0.0, 0.0))
    for mesh_lights in (scene.gi_addon.mesh_lights, 0):
        scene.gi_addon.preset = 'CUSTOM'
        scene.gi_addon.mesh_lights = mesh_lights
        result, error, _ = render_in_process()
        assert_finished(result, error)
        passes = render_result_passes(tmp_path / "out.exr")
        combined, emission = passes["Combined"], passes["Emission"]
        assert rgb_close_to(emission, (2.0, 1.0, 0.5)).sum() > 10        # the glowing box
        dull = rgb_close_to(passes["Diffuse Color"], (0.8, 0.8, 0.8))     # the white box
        assert dull.sum() > 10
        warned = [w for w in result["warnings"] if "emissive material (Glow)" in w]
        if mesh_lights:
            assert not warned, result["warnings"]
            # Its front, which faces the glow, is lit in the emission's colour (1 : 0.5 : 0.25).
            lit = combined[dull][:, :3]
            brightest = lit[lit.sum(-1).argmax()]
            assert brightest[0] > 0.05
            np.testing.assert_allclose(brightest / brightest[0], [1.0, 0.5, 0.25], rtol=0.05)
        else:
            assert warned and "Mesh Lights 0" in warned[0], result["warnings"]
            assert np.abs(combined[..., :3] - emission).max() < 1e-5
            assert np.abs(passes["Diffuse Direct"]).max() == 0.0
            assert np.abs(combined[dull][:, :3]).max() == 0.0


def test_no_lights_no_emission_and_a_black_world_render_black_and_say_why(tmp_path):
    prepare_scene(bpy.context.scene)
    build.add_camera((0.0, -4.0, 1.0), (0.0, 0.0, 0.5))
    build.add_box("Dull", (0.9, 0.9, 0.9), build.diffuse_material("White", (0.8, 0.8, 0.8)),
                  (0.0, 0.0, 0.5))
    build.set_world_color((0.0, 0.0, 0.0))
    result, error, _ = render_in_process()
    assert_finished(result, error)
    assert any("no lights, no emissive surfaces and a black world" in w for w in result["warnings"]), \
        result["warnings"]
    assert np.abs(render_result_passes(tmp_path / "out.exr")["Combined"][..., :3]).max() == 0.0


def test_empty_mesh_object_is_skipped_and_render_finishes(tmp_path):
    lights_point_scene()
    empty = bpy.data.objects.new("EmptyMesh", bpy.data.meshes.new("NoGeometry"))
    bpy.context.scene.collection.objects.link(empty)
    result, error, _ = render_in_process()
    assert_finished(result, error)
    assert result["plan"]["objects"] == 3 and result["plan"]["triangles"] == 16
    passes = render_result_passes(tmp_path / "out.exr")
    assert np.all(np.isfinite(passes["Combined"])) and passes["Combined"][..., :3].max() > 0.3


def _render_box_with(material, tmp_path, naming: str):
    """Render lights_point with `material` on its box: the warnings naming `naming`, the passes."""
    bpy.data.objects["Box"].data.materials[0] = material
    result, error, _ = render_in_process()
    assert_finished(result, error)
    warnings = [w for w in result["warnings"] if naming in w]
    return warnings, result["warnings"], render_result_passes(tmp_path / "out.exr")


def test_material_without_output_node_warns_by_name_and_renders_viewport_colour(tmp_path):
    lights_point_scene()
    material = bpy.data.materials.new("NoOutput")
    material.node_tree.nodes.clear()
    material.diffuse_color = (0.2, 0.9, 0.2, 1.0)
    warnings, every, passes = _render_box_with(material, tmp_path, "'NoOutput'")
    assert len(warnings) == 1 and "no Material Output" in warnings[0], every
    assert rgb_close_to(passes["Diffuse Color"], (0.2, 0.9, 0.2)).sum() > 4


def test_missing_image_file_warns_naming_the_file_and_renders_magenta(tmp_path):
    lights_point_scene()
    missing = tmp_path / "missing_wood_texture.png"
    image = bpy.data.images.new("WoodTexture", 4, 4)
    image.source = 'FILE'
    image.filepath = str(missing)
    material = bpy.data.materials.new("Textured")
    tree = material.node_tree
    texture = tree.nodes.new("ShaderNodeTexImage")
    texture.image = image
    tree.links.new(texture.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    warnings, every, passes = _render_box_with(material, tmp_path, "missing_wood_texture.png")
    assert len(warnings) == 1 and "magenta" in warnings[0], every
    # Magenta, less what the Principled BSDF's specular layer takes towards the camera.
    colour = passes["Diffuse Color"][..., :3]
    red = np.maximum(colour[..., :1], 1e-6)
    magenta = rgb_close_to(colour / red, (1.0, 0.0, 1.0)) & (red[..., 0] > 0.75) & (red[..., 0] <= 1.0)
    assert magenta.sum() > 4


def test_zero_area_and_non_manifold_mesh_drops_degenerate_triangles_with_warning(tmp_path):
    lights_point_scene()
    bm = bmesh.new()
    collinear = [bm.verts.new(c) for c in ((-0.5, -1.0, 1.0), (0.0, -1.0, 1.0), (0.5, -1.0, 1.0))]
    bm.faces.new(collinear)                                              # zero area
    good = [bm.verts.new(c) for c in ((-0.5, -1.0, 1.2), (0.5, -1.0, 1.2), (0.0, -1.0, 1.6))]
    bm.faces.new(good)                                                   # open, non-manifold
    bm.faces.new([good[0], good[1], bm.verts.new((0.0, -0.5, 1.2))])     # edge with 2 faces...
    bm.faces.new([good[0], good[1], bm.verts.new((0.0, -1.5, 1.2))])     # ...and a third
    bm.edges.new((collinear[0], good[2]))                               # a loose edge
    bm.verts.new((2.0, 2.0, 2.0))                                        # a loose vertex
    mesh = bpy.data.meshes.new("Broken")
    bm.to_mesh(mesh)
    bm.free()
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Broken", mesh))
    result, error, _ = render_in_process()
    assert_finished(result, error)
    assert "1 zero-area triangles dropped ('Broken' 1)" in result["warnings"], result["warnings"]
    assert result["plan"]["triangles"] == 16 + 3
    passes = render_result_passes(tmp_path / "out.exr")
    for name, image in passes.items():
        assert np.all(np.isfinite(image)), name


def test_one_pixel_render_finishes_with_one_finite_pixel(tmp_path):
    # Blender's resolution_x/y stop at 4: 4×4 at 25 % is a 1×1 frame.
    lights_point_scene(4, 4, percentage=25)
    result, error, _ = render_in_process()
    assert_finished(result, error)
    passes = render_result_passes(tmp_path / "out.exr")
    for name, image in passes.items():
        assert image.shape[:2] == (1, 1), name
        assert np.all(np.isfinite(image)), name
    assert passes["Combined"][0, 0, 3] == 1.0
    assert 0.0 < passes["Combined"][0, 0, 0] < 1.0


def test_16000_square_render_fails_fast_on_memory_and_next_render_works(tmp_path):
    scene = lights_point_scene(16000, 16000, preset='PREVIEW')
    need = memory_estimate(RenderSettings(16000, 16000), scene.gi_addon.quality())
    if need <= engine.memory_limit():
        pytest.skip("this machine has memory enough for a 16000×16000 frame")
    result, error, seconds = render_in_process()
    assert result["status"] == "FAILED"
    assert "GiB" in result["message"] and "16000×16000" in result["message"]
    assert error is not None and "GiB" in error
    assert seconds < 3.0, f"took {seconds:.1f} s: something was allocated or exported"
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    result, error, _ = render_in_process()
    assert_finished(result, error)


def test_scene_with_only_a_camera_finishes_with_world_colour(tmp_path):
    prepare_scene(bpy.context.scene)
    build.add_camera((0.0, -4.0, 1.0), (0.0, 0.0, 0.5))
    build.set_world_color((0.2, 0.3, 0.4))
    result, error, _ = render_in_process()
    assert_finished(result, error)
    assert result["plan"]["triangles"] == 0 and result["plan"]["lights"] == 0
    passes = render_result_passes(tmp_path / "out.exr")
    assert np.abs(passes["Combined"] - np.array([0.2, 0.3, 0.4, 1.0])).max() < 1e-5
    assert np.abs(passes["Environment"] - np.array([0.2, 0.3, 0.4])).max() < 1e-5
    assert np.all(passes["Depth"] == BACKGROUND_DEPTH)


def test_the_viewport_reports_an_error_once_until_the_scene_changes():
    """view_draw reported the same error on every redraw. Driven through the engine's own methods
    on a stand-in for Blender's engine instance (no window here): a scene whose export fails is
    reported once however often it is said; after an update, once more. (The session's workers
    and redraws: tests/test_viewport.py.)"""
    from types import SimpleNamespace
    from gi_addon.engine import LocalizedGIEngine
    reports = []
    stand_in = SimpleNamespace(report=lambda kind, message: reports.append(message))
    stand_in._view_report = LocalizedGIEngine._view_report.__get__(stand_in)

    class Broken:      # a depsgraph the exporter cannot read
        def __getattr__(self, name):
            raise RuntimeError("the depsgraph is gone")

    LocalizedGIEngine.view_update(stand_in, None, Broken())
    for _ in range(3):
        stand_in._view_report("Localized GI viewport: the depsgraph is gone")
    assert len(reports) == 1 and "the depsgraph is gone" in reports[0]
    LocalizedGIEngine.view_update(stand_in, None, Broken())
    assert len(reports) == 2
