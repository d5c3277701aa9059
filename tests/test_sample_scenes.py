"""The sample scenes hold what the tests and benchmarks rely on, built in memory and as committed."""
import importlib.util
import math
import os
import sys

import bpy
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

_spec = importlib.util.spec_from_file_location(
    "sample_scenes_build", os.path.join(ROOT, "sample_scenes", "build.py"))
build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build)

LIGHT_SCENE_OBJECTS = {"Floor", "BackWall", "Box", "Light", "Camera"}
CAMERA_SCENE_OBJECTS = {"NearBox", "MidSphere", "FarBox", "ThinPost", "Backdrop", "Sun",
                        "Camera"}
EXPECTED_OBJECTS = {
    "cornell_metals": {"Floor", "Ceiling", "BackWall", "LeftWall", "RightWall", "GoldSphere",
                       "SilverSphere", "CopperCube", "AreaLight", "Camera"},
    "metal_sun_sky": {"Floor", "GoldSuzanne", "SilverSphere", "RoughCopperSphere", "Sun",
                      "Camera"},
    "diffuse_room": {"Floor", "Ceiling", "FrontWall", "BackWall", "LeftWall", "RightWall",
                     "TallBox", "ShortBox", "Bench", "CeilingLight", "Camera"},
    "mirror_box": {"Floor", "Ceiling", "FrontWall", "BackWall", "LeftWall", "RightWall",
                   "MirrorSphere", "AreaLight", "Camera"},
    "mirror_box_open": {"Floor", "BackWall", "LeftWall", "RightWall", "MirrorSphere", "Sun",
                        "Camera"},
    "world_hdri": {"Floor", "SilverSphere", "GoldSphere", "PlasticBox", "Suzanne", "PointLight",
                   "Camera"},
    "rough_metals": {"Floor", "Ceiling", "BackWall", "LeftWall", "RightWall", "CopperSphere",
                     "SilverSuzanne", "GoldBox", "AreaLight", "Camera"},
    "rough_metals_hdri": {"Floor", "BackWall", "LeftWall", "RightWall", "CopperSphere",
                          "SilverSuzanne", "GoldBox", "Camera"},
    **{"lights_" + k: LIGHT_SCENE_OBJECTS for k in build.LIGHT_KINDS},
    **{"camera_" + k: CAMERA_SCENE_OBJECTS for k in build.CAMERA_KINDS},
}
METAL_COUNT = {"cornell_metals": 3, "metal_sun_sky": 3, "world_hdri": 2, "rough_metals": 3,
               "rough_metals_hdri": 3}
WORLD_LIT = {"rough_metals_hdri"}   # lit by the HDRI alone
METAL_SCENES = tuple(METAL_COUNT)
EXPECTED_LIGHT = {   # scene -> (light type, shape or None)
    "lights_point": ("POINT", None), "lights_point_sized": ("POINT", None),
    "lights_spot": ("SPOT", None), "lights_sun": ("SUN", None),
    "lights_area_square": ("AREA", "SQUARE"), "lights_area_rectangle": ("AREA", "RECTANGLE"),
    "lights_area_disk": ("AREA", "DISK"), "lights_area_ellipse": ("AREA", "ELLIPSE"),
}
PASS_SWITCHES = ("diffuse_direct", "diffuse_indirect", "diffuse_color", "glossy_direct",
                 "glossy_indirect", "glossy_color", "emit", "environment", "z", "normal",
                 "object_index")


def _metallic_node(obj):
    if obj.type != "MESH" or not obj.material_slots:
        return None
    mat = obj.material_slots[0].material
    for node in mat.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBsdfMetallic":
            return node
    return None


def _triangles(obj):
    mesh = obj.data
    mesh.calc_loop_triangles()
    return len(mesh.loop_triangles)


def test_every_scene_has_a_builder_and_expected_contents():
    assert set(build.SCENES) == set(EXPECTED_OBJECTS)
    assert len(build.SCENES) == 20


@pytest.mark.cycles
@pytest.mark.parametrize("name", build.SCENES)
def test_built_scene_has_expected_objects_camera_and_render_settings(name):
    scene = build.builder(name)()
    assert {o.name for o in scene.objects} == EXPECTED_OBJECTS[name]
    assert scene.camera is not None and scene.camera.name == "Camera"
    assert scene.render.engine == "CYCLES" and scene.cycles.device == "CPU"
    assert scene.view_settings.view_transform == "Standard"
    assert scene.view_settings.exposure == 0.0 and scene.cycles.film_exposure == 1.0
    assert scene.cycles.samples >= 16 and not scene.cycles.use_denoising
    layer = scene.view_layers[0]
    assert all(getattr(layer, "use_pass_" + p) for p in PASS_SWITCHES)
    expected_size = (160, 90) if name == "camera_nonsquare" else (320, 240)
    assert (scene.render.resolution_x, scene.render.resolution_y) == expected_size
    assert sum(_triangles(o) for o in scene.objects if o.type == "MESH") <= 5000
    lights = [o for o in scene.objects if o.type == "LIGHT"]
    if name in WORLD_LIT:
        assert not lights and scene.world.node_tree.nodes.get("Environment Texture") is not None
    else:
        assert len(lights) == 1 and lights[0].data.energy > 0


@pytest.mark.parametrize("name", METAL_SCENES)
def test_metals_are_physical_conductors_with_distinct_pass_indices(name):
    scene = build.builder(name)()
    metals = {o.name: _metallic_node(o) for o in scene.objects if _metallic_node(o)}
    assert len(metals) == METAL_COUNT[name]
    indices = [scene.objects[n].pass_index for n in metals]
    assert min(indices) > 0 and len(set(indices)) == len(indices)
    for obj in scene.objects:
        if obj.name not in metals:
            assert obj.pass_index == 0, obj.name
    known_nk = {tuple(round(v, 3) for v in n + k) for n, k in build.METALS.values()}
    roughness = []
    for node in metals.values():
        assert node.fresnel_type == "PHYSICAL_CONDUCTOR"
        nk = tuple(node.inputs["IOR"].default_value) + tuple(node.inputs["Extinction"].default_value)
        assert tuple(round(v, 3) for v in nk) in known_nk
        roughness.append(node.inputs["Roughness"].default_value)
    if name.startswith("rough_metals"):
        # The glossy scenes: the roughnesses 0.2, 0.4 and 0.7.
        assert sorted(round(r, 3) for r in roughness) == [0.2, 0.4, 0.7]
    else:
        assert min(roughness) <= 0.05
        assert any(0.3 <= r <= 0.5 for r in roughness)


def test_cornell_box_is_open_towards_the_camera_with_red_left_and_green_right():
    scene = build.build_cornell_metals()
    assert "FrontWall" not in scene.objects
    def colour(name):
        node = scene.objects[name].material_slots[0].material.node_tree.nodes["Diffuse BSDF"]
        return np.array(node.inputs["Color"].default_value[:3])
    left, right = colour("LeftWall"), colour("RightWall")
    assert left[0] > 3 * left[1] and right[1] > 2 * right[0]
    light = scene.objects["AreaLight"]
    assert light.data.shape == "SQUARE" and light.location.z > 1.9
    bpy.context.view_layer.update()
    facing = light.matrix_world.to_3x3().col[2]     # a light shines along its −Z
    assert facing.z > 0.99


def test_metal_sun_sky_has_a_sun_and_a_light_blue_sky():
    scene = build.build_metal_sun_sky()
    sun = scene.objects["Sun"].data
    assert sun.type == "SUN" and 3.0 <= sun.energy <= 5.0
    assert math.radians(1) <= sun.angle <= math.radians(3)
    background = scene.world.node_tree.nodes["Background"]
    r, g, b, _ = background.inputs["Color"].default_value
    assert b > g > r and background.inputs["Strength"].default_value == pytest.approx(1.0)


def _world_hdri_nodes(world):
    nodes = {n.bl_idname: n for n in world.node_tree.nodes}
    return nodes["ShaderNodeTexEnvironment"], nodes["ShaderNodeMapping"], nodes["ShaderNodeBackground"]


def test_world_hdri_is_an_image_rotated_about_z_with_a_side_point_light_and_a_plastic():
    scene = build.build_world_hdri()
    texture, mapping, background = _world_hdri_nodes(scene.world)
    assert texture.projection == "EQUIRECTANGULAR" and tuple(texture.image.size) == (1024, 512)
    assert texture.inputs["Vector"].links[0].from_node == mapping
    assert mapping.inputs["Vector"].links[0].from_socket.name == "Generated"
    rotation = tuple(mapping.inputs["Rotation"].default_value)
    assert rotation == pytest.approx((0.0, 0.0, math.radians(40.0)))
    assert background.inputs["Color"].links[0].from_node == texture
    assert background.inputs["Strength"].default_value == pytest.approx(1.0)
    light = scene.objects["PointLight"].data
    assert light.type == "POINT" and light.shadow_soft_size == pytest.approx(0.1)
    plastic = scene.objects["PlasticBox"].material_slots[0].material.node_tree.nodes["Principled BSDF"]
    assert plastic.inputs["Metallic"].default_value == 0.0
    assert plastic.inputs["Roughness"].default_value == pytest.approx(0.25)
    silver = _metallic_node(scene.objects["SilverSphere"])
    gold = _metallic_node(scene.objects["GoldSphere"])
    assert silver.inputs["Roughness"].default_value == 0.0
    assert gold.inputs["Roughness"].default_value == pytest.approx(0.3)


def test_committed_world_hdri_finds_its_image_by_a_path_relative_to_the_blend(tmp_path,
                                                                               monkeypatch):
    monkeypatch.chdir(tmp_path)     # a relative path must not depend on the working directory
    bpy.ops.wm.open_mainfile(filepath=build.blend_path("world_hdri"))
    texture, _, _ = _world_hdri_nodes(bpy.context.scene.world)
    assert texture.image.filepath == "//hdri/city.exr"
    resolved = bpy.path.abspath(texture.image.filepath)
    assert os.path.samefile(resolved, os.path.join(ROOT, "sample_scenes", "hdri", "city.exr"))
    assert tuple(texture.image.size) == (1024, 512)


@pytest.mark.parametrize("name", sorted(EXPECTED_LIGHT))
def test_light_scene_has_its_light_kind_and_a_black_world(name):
    scene = build.builder(name)()
    light = scene.objects["Light"].data
    kind, shape = EXPECTED_LIGHT[name]
    assert light.type == kind
    if shape:
        assert light.shape == shape
    if name == "lights_point":
        assert light.shadow_soft_size == 0.0
    if name == "lights_point_sized":
        assert light.shadow_soft_size == pytest.approx(0.25)
    if name == "lights_spot":
        assert light.spot_size == pytest.approx(math.radians(45))
        assert light.spot_blend == pytest.approx(0.3) and light.shadow_soft_size == 0.0
    if name == "lights_sun":
        assert light.angle == pytest.approx(math.radians(5))
    assert tuple(scene.world.node_tree.nodes["Background"].inputs["Color"].default_value[:3]) \
        == (0.0, 0.0, 0.0)
    floor = scene.objects["Floor"].material_slots[0].material.node_tree.nodes["Diffuse BSDF"]
    assert tuple(floor.inputs["Color"].default_value[:3]) == pytest.approx((0.8, 0.8, 0.8))


def test_camera_scenes_set_their_projection():
    # Each builder resets the file: read the values right after building.
    scene = build.build_camera_orthographic()
    assert scene.camera.data.type == "ORTHO"
    scene = build.build_camera_shifted()
    assert (scene.camera.data.shift_x, scene.camera.data.shift_y) == pytest.approx((0.2, -0.1))
    scene = build.build_camera_nonsquare()
    assert scene.camera.data.sensor_fit == "VERTICAL"
    scene = build.build_camera_perspective()
    cam = scene.camera.data
    assert cam.type == "PERSP" and (cam.shift_x, cam.shift_y) == (0.0, 0.0)
    indices = sorted(o.pass_index for o in scene.objects if o.type == "MESH")
    assert indices == [1, 2, 3, 4, 5]


@pytest.mark.parametrize("name", build.SCENES)
def test_committed_blend_opens_with_the_same_objects(name):
    path = build.blend_path(name)
    assert os.path.exists(path), f"run sample_scenes/build.py to make {path}"
    assert os.path.getsize(path) < 2 * 1024 * 1024
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    assert {o.name for o in scene.objects} == EXPECTED_OBJECTS[name]
    metal_indices = sorted(o.pass_index for o in scene.objects if _metallic_node(o))
    if name in METAL_SCENES:
        assert metal_indices == list(range(1, METAL_COUNT[name] + 1))
    assert scene.camera.name == "Camera"


@pytest.mark.cycles
def test_cycles_render_reads_back_depth_and_object_index_of_a_sample_scene(tmp_path):
    from cycles_render import render_cycles
    scene = build.build_camera_perspective()
    passes = render_cycles(scene, 1, str(tmp_path / "cam.exr"), passes=["Depth", "Object Index"],
                           resolution=(32, 24), filter_width=0.01)
    depth, index = passes["Depth"][:, :, 0], passes["Object Index"][:, :, 0]
    assert depth.shape == (24, 32)
    assert set(np.unique(index)) <= {0, 1, 2, 3, 4, 5} and len(np.unique(index)) >= 4
    background = index == 0
    assert np.all(depth[background] == pytest.approx(1e10))
    assert np.all((depth[~background] > 1.0) & (depth[~background] < 20.0))
    # Row 0 is the top: the backdrop is lifted off the floor, so the top row sees it or the
    # world, and the near box sits in the bottom half.
    rows_with_near_box = np.nonzero((index == 1).any(axis=1))[0]
    assert rows_with_near_box.min() > 12


REFERENCES = os.path.join(ROOT, "tests", "references")


@pytest.mark.parametrize("kind", sorted(build.LIGHT_KINDS))
def test_committed_light_reference_has_direct_light_passes(kind):
    from image_metrics import rel_mse
    from exr_io import read_multilayer_exr
    passes = read_multilayer_exr(os.path.join(REFERENCES, f"lights_{kind}.exr"))
    assert set(passes) == {"Combined", "Diffuse Direct", "Diffuse Color", "Depth"}
    assert all(p.shape[:2] == (72, 96) for p in passes.values())
    # Rendered with max_bounces 0: Combined is Diffuse Direct × Diffuse Color.
    assert rel_mse(passes["Combined"], passes["Diffuse Direct"] * passes["Diffuse Color"]) < 1e-5
    lit = passes["Combined"][:, :, :3]
    assert 0.3 < lit.max() < 1.0 and np.isfinite(lit).all()


@pytest.mark.cycles
@pytest.mark.parametrize("kind", build.CAMERA_KINDS)
def test_committed_camera_reference_matches_a_fresh_render(kind, tmp_path):
    """The reference still belongs to the scene build.py makes (Depth and Object Index are
    deterministic first-sample values, so a 1-sample render reproduces them)."""
    from cycles_render import render_cycles
    from image_metrics import edge_mismatch
    from exr_io import read_multilayer_exr
    ref = read_multilayer_exr(os.path.join(REFERENCES, f"camera_{kind}.exr"))
    scene = build.builder("camera_" + kind)()
    fresh = render_cycles(scene, 1, str(tmp_path / "cam.exr"), passes=["Depth", "Object Index"],
                          filter_width=0.01,
                          resolution_percentage=100 if kind == "nonsquare" else 30)
    assert fresh["Depth"].shape == ref["Depth"].shape
    assert edge_mismatch(fresh["Depth"], ref["Depth"], rel_tol=1e-4).count == 0
    np.testing.assert_array_equal(fresh["Object Index"], ref["Object Index"])
