"""The depsgraph exporter, held against scenes built with bpy in-process (a fresh empty file per
test): triangle counts, world-space geometry, Blender's normals, material slots, lights, the
camera's projection, material and world node trees, images, NaN and infinite inputs, warnings
and the mesh cache; and the bpy-free colour and closure arithmetic they rest on."""
from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from gi_addon.core.closures import (FLT_MAX, Closure, PrincipledInputs, finite,
                                    material_from_closure, merge_lobes, merge_terms,
                                    principled_closure, principled_specular_ior, saturate)
from gi_addon.core.color import decode_byte_rgb, srgb_to_linear, zero_nonfinite_pixels
from gi_addon.export.camera import UnsupportedCameraError
from gi_addon.export.depsgraph import export_scene
from gi_addon.export.mesh import MeshCache
from gi_addon.scene import (FRESNEL_CONDUCTOR, FRESNEL_DIELECTRIC, FRESNEL_F82, MAX_LOBES,
                                   FRESNEL_NONE, SpecularLobe)


@pytest.fixture(autouse=True)
def empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene


def export(cache=None):
    return export_scene(bpy.context.evaluated_depsgraph_get(), cache)


def add_cube(**kwargs):
    bpy.ops.mesh.primitive_cube_add(**kwargs)
    return bpy.context.object


def new_material(name):
    material = bpy.data.materials.new(name)
    return material, material.node_tree


def assign(obj, material):
    obj.data.materials.append(material)


def only_material(scene):
    """The scene's one non-default material."""
    assert len(scene.materials) == 2
    return scene.materials[1]


# --- geometry -----------------------------------------------------------------------------------

def test_cube_exports_twelve_triangles():
    add_cube()
    scene = export()
    assert scene.triangle_count == 12
    assert scene.positions.shape == (12, 3, 3) and scene.positions.dtype == np.float32
    assert len(scene.objects) == 1 and scene.objects[0].triangle_count == 12
    assert np.all(scene.object_index == 0)


def test_subdivision_modifier_is_applied():
    cube = add_cube()
    cube.modifiers.new("Subdivision", 'SUBSURF').levels = 1
    cube.modifiers["Subdivision"].render_levels = 1
    assert export().triangle_count == 6 * 4 * 2


def test_collection_instances_each_export_their_triangles():
    collection = bpy.data.collections.new("Props")  # not linked to the scene: only instanced
    collection.objects.link(bpy.data.objects.new("Box", bpy.data.meshes.new("Box")))
    box = bpy.data.objects["Box"]
    source = add_cube()
    box.data = source.data
    bpy.data.objects.remove(source)
    for x in (0.0, 5.0, 10.0):
        bpy.ops.object.collection_instance_add(collection=collection.name, location=(x, 0, 0))
    scene = export()
    assert scene.triangle_count == 36
    assert len(scene.objects) == 3
    centres = sorted(float((o.bbox_min[0] + o.bbox_max[0]) / 2) for o in scene.objects)
    np.testing.assert_allclose(centres, [0.0, 5.0, 10.0], atol=1e-6)


def test_geometry_nodes_instances_on_points_are_counted():
    bpy.ops.mesh.primitive_plane_add(size=2)
    plane = bpy.context.object
    group = bpy.data.node_groups.new("Scatter", 'GeometryNodeTree')
    group.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    group.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    group_in = group.nodes.new('NodeGroupInput')
    group_out = group.nodes.new('NodeGroupOutput')
    on_points = group.nodes.new('GeometryNodeInstanceOnPoints')
    cube = group.nodes.new('GeometryNodeMeshCube')
    cube.inputs['Size'].default_value = (0.2, 0.2, 0.2)
    group.links.new(group_in.outputs[0], on_points.inputs['Points'])
    group.links.new(cube.outputs[0], on_points.inputs['Instance'])
    group.links.new(on_points.outputs[0], group_out.inputs[0])
    plane.modifiers.new("Scatter", 'NODES').node_group = group
    cache = MeshCache()
    scene = export(cache)
    assert scene.triangle_count == 4 * 12
    assert len(scene.objects) == 4
    assert cache.evaluations <= 2  # the shared cube geometry is read once (plus the empty plane)
    corners = sorted((round(float(o.bbox_min[0] + 0.1), 4), round(float(o.bbox_min[1] + 0.1), 4))
                     for o in scene.objects)
    assert corners == [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]


def test_extruded_curve_exports_once_through_its_mesh():
    bpy.ops.curve.primitive_bezier_circle_add()
    curve = bpy.context.object
    curve.data.extrude = 0.1
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = curve.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    expected = len(mesh.loop_triangles)
    evaluated.to_mesh_clear()
    scene = export()
    assert expected > 0
    assert scene.triangle_count == expected  # not twice: the curve object and its mesh instance
    assert len(scene.objects) == 1


def test_world_positions_follow_the_object_transform():
    cube = add_cube(location=(1.0, 2.0, 3.0))
    cube.scale = (2.0, 1.0, 1.0)
    cube.rotation_euler = (0.0, 0.0, math.pi / 2)  # the 2-wide x axis turns into y
    scene = export()
    lo, hi = scene.bounds()
    np.testing.assert_allclose(lo, [0.0, 0.0, 2.0], atol=1e-5)
    np.testing.assert_allclose(hi, [2.0, 4.0, 4.0], atol=1e-5)
    np.testing.assert_allclose(scene.objects[0].bbox_min, lo, atol=1e-6)


def test_flat_cube_corner_normals_equal_the_face_normal():
    cube = add_cube()
    cube.scale = (3.0, 1.0, 0.5)  # non-uniform: normals need the inverse transpose
    scene = export()
    p = scene.positions.astype(np.float64)
    face_normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    face_normal /= np.linalg.norm(face_normal, axis=1, keepdims=True)
    for corner in range(3):
        np.testing.assert_allclose(scene.normals[:, corner], face_normal, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(scene.normals, axis=2), 1.0, atol=1e-5)


def test_smooth_sphere_normals_point_away_from_the_centre():
    bpy.ops.mesh.primitive_uv_sphere_add(location=(2.0, 0.0, 0.0), radius=1.5)
    bpy.ops.object.shade_smooth()
    scene = export()
    direction = scene.positions.reshape(-1, 3) - np.array([2.0, 0.0, 0.0])
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    cosines = np.sum(direction * scene.normals.reshape(-1, 3), axis=1)
    assert cosines.min() > 0.999
    # and they are not flat: corners of one triangle differ
    assert np.abs(scene.normals[:, 0] - scene.normals[:, 1]).max() > 0.05


def test_material_index_per_triangle_follows_two_slots():
    cube = add_cube()
    red, _ = new_material("Red")
    blue, _ = new_material("Blue")
    assign(cube, red)
    assign(cube, blue)
    cube.data.polygons[0].material_index = 1
    scene = export()
    names = [scene.materials[i].name for i in scene.material_index]
    assert names.count("Blue") == 2 and names.count("Red") == 10
    assert scene.materials[0].name == "Default"


def test_object_linked_slot_overrides_the_mesh_material():
    cube = add_cube()
    data_material, _ = new_material("OnData")
    object_material, _ = new_material("OnObject")
    assign(cube, data_material)
    cube.material_slots[0].link = 'OBJECT'
    cube.material_slots[0].material = object_material
    scene = export()
    assert {scene.materials[i].name for i in scene.material_index} == {"OnObject"}


def test_empty_slot_uses_the_default_material():
    cube = add_cube()
    cube.data.materials.append(None)
    scene = export()
    assert np.all(scene.material_index == 0)
    np.testing.assert_allclose(scene.materials[0].diffuse_color, 0.8)


def test_uvs_come_from_the_uv_map_and_are_zero_without_one():
    add_cube()
    mesh = bpy.data.meshes.new("NoUV")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    bpy.context.collection.objects.link(bpy.data.objects.new("Tri", mesh))
    scene = export()
    cube_info, tri_info = sorted(scene.objects, key=lambda o: o.triangle_count, reverse=True)
    cube_uvs = scene.uvs[cube_info.first_triangle:cube_info.first_triangle + 12]
    assert cube_uvs.min() >= 0.0 and cube_uvs.max() <= 1.0 and np.ptp(cube_uvs) > 0.5
    np.testing.assert_array_equal(scene.uvs[tri_info.first_triangle], 0.0)


def test_empty_mesh_is_skipped():
    add_cube()
    bpy.context.collection.objects.link(bpy.data.objects.new("Empty", bpy.data.meshes.new("E")))
    scene = export()
    assert [o.name for o in scene.objects] == ["Cube"]


def test_zero_area_triangles_are_dropped_and_counted():
    mesh = bpy.data.meshes.new("Sliver")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0)], [], [(0, 1, 2), (0, 1, 3)])
    bpy.context.collection.objects.link(bpy.data.objects.new("Sliver", mesh))
    scene = export()
    assert scene.triangle_count == 1
    assert any("1 zero-area triangles dropped" in w and "Sliver" in w for w in scene.warnings)


def test_reference_point_property_overrides_the_centre():
    cube = add_cube()
    cube["gi_reference_point"] = (0.5, 0.25, 0.0)
    scene = export()
    np.testing.assert_allclose(scene.objects[0].reference_point, [0.5, 0.25, 0.0])
    del cube["gi_reference_point"]
    assert export().objects[0].reference_point is None


def test_object_panel_reference_point_is_in_object_space():
    cube = add_cube()
    cube.location = (1.0, 2.0, 3.0)
    cube.scale = (2.0, 2.0, 2.0)
    cube.gi_addon.use_reference_point = True
    cube.gi_addon.reference_point = (0.5, 0.0, -0.25)
    bpy.context.view_layer.update()
    np.testing.assert_allclose(export().objects[0].reference_point, [2.0, 2.0, 2.5], atol=1e-6)
    cube.gi_addon.use_reference_point = False
    assert export().objects[0].reference_point is None


def test_pass_index_is_exported():
    add_cube().pass_index = 7
    assert export().objects[0].pass_index == 7


# --- mesh cache ---------------------------------------------------------------------------------

def animated_scene():
    static = add_cube(location=(0, 5, 0))
    static.name = "Static"
    moving = add_cube(location=(0, 0, 0))
    moving.name = "Moving"
    moving.keyframe_insert("location", frame=1)
    moving.location.x = 3.0
    moving.keyframe_insert("location", frame=2)
    moving.location.x = 6.0
    moving.keyframe_insert("location", frame=3)
    deforming = add_cube(location=(0, -5, 0))
    deforming.name = "Deforming"
    deforming.shape_key_add(name="Basis")
    key = deforming.shape_key_add(name="Grow")
    for point in key.data:
        point.co *= 2.0
    key.value = 0.0
    key.keyframe_insert("value", frame=1)
    key.value = 1.0
    key.keyframe_insert("value", frame=3)
    return static, moving, deforming


def test_mesh_cache_reads_only_the_deforming_mesh_on_later_frames(empty_scene):
    animated_scene()
    cache = MeshCache()
    empty_scene.frame_set(1)
    first = export(cache)
    assert cache.evaluations == 3
    empty_scene.frame_set(2)
    second = export(cache)
    assert cache.evaluations == 4  # only Deforming was read again
    empty_scene.frame_set(3)
    third = export(cache)
    assert cache.evaluations == 5

    def bounds(scene, name):
        info = next(o for o in scene.objects if o.name == name)
        return info.bbox_min, info.bbox_max
    # The moving cube re-used its mesh but was re-transformed.
    assert bounds(first, "Moving")[0][0] == pytest.approx(-1.0, abs=1e-5)
    assert bounds(third, "Moving")[0][0] == pytest.approx(5.0, abs=1e-5)
    assert bounds(second, "Deforming")[1][0] == pytest.approx(1.5, abs=1e-5)
    assert bounds(third, "Deforming")[1][0] == pytest.approx(2.0, abs=1e-5)
    np.testing.assert_allclose(bounds(first, "Static")[0], bounds(third, "Static")[0])


def test_mesh_cache_rereads_geometry_reported_in_depsgraph_updates(empty_scene):
    """A UV edit leaves positions alone: only the depsgraph's update report reveals it."""
    cube = add_cube()
    cache = MeshCache()
    exported = []

    def on_frame(scene, depsgraph):
        exported.append(export_scene(depsgraph, cache))
    export(cache)
    assert cache.evaluations == 1
    bpy.app.handlers.frame_change_post.append(on_frame)
    try:
        empty_scene.frame_set(2)
        reads_after_idle_frame = cache.evaluations
        cube.data.uv_layers.active.uv[0].vector = (0.9, 0.9)
        cube.data.update()
        empty_scene.frame_set(3)
    finally:
        bpy.app.handlers.frame_change_post.remove(on_frame)
    assert reads_after_idle_frame == 1
    assert cache.evaluations == 2
    assert np.any(np.isclose(exported[-1].uvs, 0.9).all(axis=-1))


# --- lights -------------------------------------------------------------------------------------

def add_light(kind, **settings):
    bpy.ops.object.light_add(type=kind, location=(1.0, 2.0, 3.0))
    light = bpy.context.object
    for name, value in settings.items():
        setattr(light.data, name, value)
    return light


def test_point_light_keeps_blender_units():
    add_light('POINT', energy=250.0, color=(1.0, 0.5, 0.25), shadow_soft_size=0.3,
              use_shadow=False, use_soft_falloff=False)
    (light,) = export().lights
    assert light.type == 'POINT'
    np.testing.assert_allclose(light.color, [250.0, 125.0, 62.5])
    assert light.radius == pytest.approx(0.3)
    assert light.cast_shadow is False and light.soft_falloff is False
    np.testing.assert_allclose(light.world_from_light[:3, 3], [1.0, 2.0, 3.0])
    assert light.world_from_light.shape == (4, 4) and light.world_from_light.dtype == np.float64


def test_spot_light_parameters():
    spot = add_light('SPOT', energy=1000.0, spot_size=0.8, spot_blend=0.4, shadow_soft_size=0.1)
    spot.rotation_euler = (0.5, 0.0, 0.0)
    (light,) = export().lights
    assert (light.type, light.spot_size, light.spot_blend) == ('SPOT', pytest.approx(0.8),
                                                              pytest.approx(0.4))
    assert light.radius == pytest.approx(0.1)
    np.testing.assert_allclose(light.world_from_light, np.array(spot.matrix_world), atol=1e-6)


def test_sun_light_parameters():
    add_light('SUN', energy=3.0, angle=0.05)
    (light,) = export().lights
    assert light.type == 'SUN' and light.angle == pytest.approx(0.05)
    np.testing.assert_allclose(light.color, 3.0)


def test_area_light_parameters():
    add_light('AREA', energy=40.0, shape='RECTANGLE', size=2.0, size_y=0.5, spread=1.0)
    (light,) = export().lights
    assert (light.type, light.shape) == ('AREA', 'RECTANGLE')
    assert (light.size_x, light.size_y) == (pytest.approx(2.0), pytest.approx(0.5))
    assert light.spread == pytest.approx(1.0)
    np.testing.assert_allclose(light.color, 40.0)


def test_light_exposure_and_temperature_scale_the_colour_like_cycles():
    light = add_light('POINT', energy=10.0, exposure=1.0, use_temperature=True,
                      temperature=3000.0)
    (exported,) = export().lights
    expected = 10.0 * 2.0 * np.array(light.data.temperature_color[:3])
    np.testing.assert_allclose(exported.color, expected, rtol=1e-6)


def test_instanced_light_gets_the_instance_matrix():
    collection = bpy.data.collections.new("Lamps")
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", 'POINT'))
    collection.objects.link(lamp)
    for x in (1.0, -1.0):
        bpy.ops.object.collection_instance_add(collection=collection.name, location=(x, 0, 0))
    positions = sorted(float(l.world_from_light[0, 3]) for l in export().lights)
    assert positions == [-1.0, 1.0]


# --- camera -------------------------------------------------------------------------------------

def add_camera(empty_scene, **settings):
    bpy.ops.object.camera_add(location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0))
    camera = bpy.context.object
    empty_scene.camera = camera
    empty_scene.render.resolution_x = 200
    empty_scene.render.resolution_y = 100
    empty_scene.render.resolution_percentage = 100
    for name, value in settings.items():
        setattr(camera.data, name, value)
    return camera


def to_pixels(camera, point_world):
    clip = camera.projection @ np.linalg.inv(camera.world_from_camera) @ np.append(point_world, 1)
    ndc = clip[:3] / clip[3]
    return (ndc[0] + 1) / 2 * camera.width, (ndc[1] + 1) / 2 * camera.height


def test_no_camera_exports_none():
    add_cube()
    assert export().camera is None


def test_camera_projection_matches_calc_matrix_camera(empty_scene):
    camera_obj = add_camera(empty_scene, lens=35.0)
    camera_obj.location = (1.0, -4.0, 2.0)
    camera_obj.scale = (2.0, 2.0, 2.0)  # must not leak into the view matrix
    empty_scene.render.resolution_percentage = 50
    depsgraph = bpy.context.evaluated_depsgraph_get()
    expected = camera_obj.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=100, y=50)
    camera = export().camera
    assert (camera.width, camera.height) == (100, 50)
    np.testing.assert_allclose(camera.projection, np.array(expected), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(camera.world_from_camera[:3, :3], axis=0), 1.0)
    assert camera.clip_start == pytest.approx(0.1) and not camera.ortho


def test_perspective_camera_puts_the_frustum_edge_on_the_image_edge(empty_scene):
    add_camera(empty_scene, lens=50.0, sensor_width=36.0, sensor_fit='AUTO')
    camera = export().camera
    half_width = 18.0 / 50.0 * 10.0  # sensor half-width / focal length, at distance 10
    half_height = half_width * 100 / 200
    assert to_pixels(camera, [0.0, 0.0, -10.0]) == pytest.approx((100.0, 50.0))
    assert to_pixels(camera, [half_width, half_height, -10.0]) == pytest.approx((200.0, 100.0))


def test_orthographic_camera_spans_its_ortho_scale(empty_scene):
    add_camera(empty_scene, type='ORTHO', ortho_scale=4.0)
    camera = export().camera
    assert camera.ortho
    assert to_pixels(camera, [2.0, 1.0, -5.0]) == pytest.approx((200.0, 100.0))
    assert to_pixels(camera, [-2.0, -1.0, -50.0]) == pytest.approx((0.0, 0.0))


def test_camera_shift_moves_the_image(empty_scene):
    add_camera(empty_scene, shift_x=0.1, shift_y=0.05)
    camera = export().camera
    # Shift is a fraction of the larger image side: 0.1·200 px and 0.05·200 px.
    assert to_pixels(camera, [0.0, 0.0, -10.0]) == pytest.approx((100.0 - 20.0, 50.0 - 10.0))


def test_panoramic_camera_is_refused(empty_scene):
    add_camera(empty_scene, type='PANO')
    with pytest.raises(UnsupportedCameraError, match="panoramic"):
        export()


# --- materials ----------------------------------------------------------------------------------

def principled_cube(**inputs):
    cube = add_cube()
    material, tree = new_material("Principled")
    node = tree.nodes["Principled BSDF"]
    for name, value in inputs.items():
        node.inputs[name].default_value = value
    assign(cube, material)
    return material, tree, node


def test_principled_metal_is_an_f82_lobe():
    principled_cube(**{"Base Color": (0.9, 0.6, 0.2, 1.0), "Metallic": 1.0, "Roughness": 0.3,
                       "Specular Tint": (0.8, 0.9, 1.0, 1.0)})
    material = only_material(export())
    assert material.is_metal
    (lobe,) = material.lobes
    assert lobe.fresnel_mode == FRESNEL_F82
    np.testing.assert_allclose(lobe.param_a, [0.9, 0.6, 0.2], atol=1e-6)
    np.testing.assert_allclose(lobe.param_b, [0.8, 0.9, 1.0], atol=1e-6)
    np.testing.assert_allclose(lobe.weight, 1.0)
    assert lobe.roughness == pytest.approx(0.3)
    np.testing.assert_allclose(material.diffuse_color, 0.0)


def test_principled_dielectric_splits_diffuse_and_specular_by_metallic():
    principled_cube(**{"Base Color": (0.5, 0.5, 0.5, 1.0), "Metallic": 0.25, "IOR": 1.45,
                       "Specular IOR Level": 0.5, "Emission Color": (1.0, 0.5, 0.0, 1.0),
                       "Emission Strength": 3.0})
    material = only_material(export())
    np.testing.assert_allclose(material.diffuse_color, 0.5 * 0.75)
    modes = sorted(l.fresnel_mode for l in material.lobes)
    assert modes == [FRESNEL_DIELECTRIC, FRESNEL_F82]
    dielectric = next(l for l in material.lobes if l.fresnel_mode == FRESNEL_DIELECTRIC)
    assert dielectric.param_a[0] == pytest.approx(1.45)
    np.testing.assert_allclose(dielectric.weight, 0.75)
    np.testing.assert_allclose(material.emission, [3.0, 1.5, 0.0])


def test_specular_ior_level_rescales_f0_as_cycles_does():
    f0 = ((1.5 - 1) / (1.5 + 1)) ** 2
    doubled = principled_specular_ior(1.5, 1.0)
    assert ((doubled - 1) / (doubled + 1)) ** 2 == pytest.approx(2 * f0)
    assert principled_specular_ior(1.5, 0.5) == 1.5
    assert principled_specular_ior(1.5, 0.0) == pytest.approx(1.0)
    assert principled_specular_ior(0.8, 1.0) < 1.0  # an IOR below 1 stays below 1
    principled_cube(**{"Specular IOR Level": 0.0})
    assert only_material(export()).lobes == []  # level 0 turns the specular layer off


def test_transmission_is_glass_and_taken_from_the_diffuse():
    principled_cube(**{"Base Color": (1.0, 1.0, 1.0, 1.0), "Transmission Weight": 0.5})
    scene = export()
    material = only_material(scene)
    np.testing.assert_allclose(material.diffuse_color, 0.5)
    np.testing.assert_allclose(material.refraction.weight, 0.5)
    assert not any("Transmission" in w for w in scene.warnings)


def metallic_cube(fresnel_type, **inputs):
    cube = add_cube()
    material, tree = new_material("Metal")
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    node = tree.nodes.new('ShaderNodeBsdfMetallic')
    node.fresnel_type = fresnel_type
    for name, value in inputs.items():
        node.inputs[name].default_value = value
    tree.links.new(node.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    assign(cube, material)


def test_metallic_physical_conductor_keeps_n_and_k():
    metallic_cube('PHYSICAL_CONDUCTOR', IOR=(0.18, 0.42, 1.37), Extinction=(3.42, 2.35, 1.77),
                  Roughness=0.1)
    (lobe,) = only_material(export()).lobes
    assert lobe.fresnel_mode == FRESNEL_CONDUCTOR
    np.testing.assert_allclose(lobe.param_a, [0.18, 0.42, 1.37], atol=1e-6)
    np.testing.assert_allclose(lobe.param_b, [3.42, 2.35, 1.77], atol=1e-6)
    assert lobe.roughness == pytest.approx(0.1)


def test_metallic_f82_keeps_base_colour_and_edge_tint():
    metallic_cube('F82', **{"Base Color": (0.95, 0.64, 0.54, 1.0),
                            "Edge Tint": (0.99, 0.98, 0.9, 1.0)})
    (lobe,) = only_material(export()).lobes
    assert lobe.fresnel_mode == FRESNEL_F82
    np.testing.assert_allclose(lobe.param_a, [0.95, 0.64, 0.54], atol=1e-6)
    np.testing.assert_allclose(lobe.param_b, [0.99, 0.98, 0.9], atol=1e-6)


def test_mix_shader_splits_the_weights_by_its_factor():
    cube = add_cube()
    material, tree = new_material("Mixed")
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
    diffuse.inputs["Color"].default_value = (1.0, 0.0, 0.0, 1.0)
    glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
    glossy.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    glossy.inputs["Roughness"].default_value = 0.2
    emission = tree.nodes.new('ShaderNodeEmission')
    emission.inputs["Strength"].default_value = 4.0
    inner = tree.nodes.new('ShaderNodeMixShader')
    inner.inputs[0].default_value = 0.25
    tree.links.new(diffuse.outputs[0], inner.inputs[1])
    tree.links.new(glossy.outputs[0], inner.inputs[2])
    outer = tree.nodes.new('ShaderNodeAddShader')
    tree.links.new(inner.outputs[0], outer.inputs[0])
    tree.links.new(emission.outputs[0], outer.inputs[1])
    tree.links.new(outer.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    assign(cube, material)
    scene = export()
    material = only_material(scene)
    np.testing.assert_allclose(material.diffuse_color, [0.75, 0.0, 0.0])
    (lobe,) = material.lobes
    assert lobe.fresnel_mode == FRESNEL_NONE and lobe.roughness == pytest.approx(0.2)
    np.testing.assert_allclose(lobe.weight, 0.25)
    np.testing.assert_allclose(material.emission, 4.0)  # white × strength 4 = radiance 4
    assert scene.warnings == []


def test_more_than_max_lobes_are_merged_with_a_warning():
    cube = add_cube()
    material, tree = new_material("FourLobes")
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    glossies = []
    for roughness in (0.1, 0.4, 0.6, 0.8):
        glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
        glossy.inputs["Roughness"].default_value = roughness
        glossies.append(glossy)
    total = glossies[0].outputs[0]
    for glossy in glossies[1:]:
        add = tree.nodes.new('ShaderNodeAddShader')
        tree.links.new(total, add.inputs[0])
        tree.links.new(glossy.outputs[0], add.inputs[1])
        total = add.outputs[0]
    tree.links.new(total, tree.nodes["Material Output"].inputs["Surface"])
    assign(cube, material)
    scene = export()
    material = only_material(scene)
    assert len(material.lobes) == MAX_LOBES == 3
    np.testing.assert_allclose(sum(l.weight for l in material.lobes), 4 * 0.8, atol=1e-6)
    assert len(scene.warnings) == 1 and "merged" in scene.warnings[0]


def save_png(path, rgba_rows, colorspace='sRGB'):
    height, width = len(rgba_rows), len(rgba_rows[0])
    image = bpy.data.images.new("tmp_src", width, height, alpha=True)
    image.pixels.foreach_set(np.asarray(rgba_rows, np.float32).ravel())
    image.filepath_raw = str(path)
    image.file_format = 'PNG'
    image.save()
    bpy.data.images.remove(image)
    loaded = bpy.data.images.load(str(path))
    loaded.colorspace_settings.name = colorspace
    return loaded


def textured_cube(image, reroute=False):
    cube = add_cube()
    material, tree = new_material("Textured")
    texture = tree.nodes.new('ShaderNodeTexImage')
    texture.image = image
    target = tree.nodes["Principled BSDF"].inputs["Base Color"]
    if reroute:
        via = tree.nodes.new('NodeReroute')
        tree.links.new(texture.outputs["Color"], via.inputs[0])
        tree.links.new(via.outputs[0], target)
    else:
        tree.links.new(texture.outputs["Color"], target)
    assign(cube, material)
    return material


def test_srgb_png_pixels_become_scene_linear(tmp_path):
    encoded = [[[0.5, 0.2, 1.0, 1.0], [0.0, 0.04, 0.8, 1.0]]]  # one row, two pixels
    image = save_png(tmp_path / "albedo.png", encoded)
    textured_cube(image, reroute=True)
    scene = export()
    material = only_material(scene)
    assert material.diffuse_texture == 0
    np.testing.assert_allclose(material.diffuse_color, 1.0)
    pixels = scene.images[0].pixels
    assert pixels.shape == (1, 2, 4) and pixels.dtype == np.float32
    stored = np.round(np.asarray(encoded, np.float32) * 255) / 255  # 8-bit PNG quantisation
    np.testing.assert_allclose(pixels[..., :3], srgb_to_linear(stored[..., :3]), atol=1e-5)
    assert pixels[0, 0, 0] == pytest.approx(0.2158605, abs=1e-4)  # sRGB 128/255
    np.testing.assert_allclose(pixels[..., 3], 1.0)


def test_non_color_png_pixels_stay_as_stored(tmp_path):
    image = save_png(tmp_path / "data.png", [[[0.5, 0.5, 0.5, 1.0]]], colorspace='Non-Color')
    textured_cube(image)
    assert export().images[0].pixels[0, 0, 0] == pytest.approx(128 / 255, abs=1e-6)


def test_float_image_pixels_are_already_linear():
    image = bpy.data.images.new("hdr", 1, 1, float_buffer=True)
    image.pixels.foreach_set(np.array([2.5, 0.25, 0.0, 1.0], np.float32))
    textured_cube(image)
    np.testing.assert_allclose(export().images[0].pixels[0, 0], [2.5, 0.25, 0.0, 1.0])


def test_missing_image_warns_and_shows_magenta(tmp_path):
    image = save_png(tmp_path / "gone.png", [[[0.5, 0.5, 0.5, 1.0]]])
    image.filepath = str(tmp_path / "does_not_exist.png")
    image.reload()
    textured_cube(image)
    scene = export()
    material = only_material(scene)
    assert material.diffuse_texture == -1
    np.testing.assert_allclose(material.diffuse_color, [1.0, 0.0, 1.0])
    assert len(scene.warnings) == 1 and "does_not_exist.png" in scene.warnings[0]
    assert scene.images == []


def test_unknown_node_gives_one_warning_naming_material_and_node():
    _, tree, node = principled_cube(**{"Base Color": (0.2, 0.3, 0.4, 1.0)})
    gabor = tree.nodes.new('ShaderNodeTexGabor')
    tree.links.new(gabor.outputs["Value"], node.inputs["Base Color"])
    tree.links.new(gabor.outputs["Intensity"], node.inputs["Roughness"])
    scene = export()
    assert len(scene.warnings) == 1
    assert "Principled" in scene.warnings[0] and "Gabor Texture" in scene.warnings[0]
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.2, 0.3, 0.4], atol=1e-6)


def test_unknown_shader_node_is_approximated_not_fatal():
    cube = add_cube()
    material, tree = new_material("Toon")
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    toon = tree.nodes.new('ShaderNodeBsdfToon')
    toon.inputs["Color"].default_value = (0.1, 0.9, 0.1, 1.0)
    tree.links.new(toon.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    assign(cube, material)
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.1, 0.9, 0.1], atol=1e-6)
    assert len(scene.warnings) == 1 and "Toon" in scene.warnings[0]


def test_material_without_output_uses_its_viewport_colour():
    cube = add_cube()
    material, tree = new_material("NoOutput")
    tree.nodes.remove(tree.nodes["Material Output"])
    material.diffuse_color = (0.1, 0.2, 0.3, 1.0)
    assign(cube, material)
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.1, 0.2, 0.3], atol=1e-6)
    assert len(scene.warnings) == 1 and "NoOutput" in scene.warnings[0]
    assert "Material Output" in scene.warnings[0]


def test_active_cycles_output_is_chosen_over_an_eevee_one():
    cube = add_cube()
    material, tree = new_material("TwoOutputs")
    tree.nodes["Material Output"].target = 'EEVEE'
    cycles_output = tree.nodes.new('ShaderNodeOutputMaterial')
    cycles_output.target = 'CYCLES'
    emission = tree.nodes.new('ShaderNodeEmission')
    tree.links.new(emission.outputs[0], cycles_output.inputs["Surface"])
    assign(cube, material)
    material = only_material(export())
    np.testing.assert_allclose(material.emission, 1.0)
    np.testing.assert_allclose(material.diffuse_color, 0.0)


# --- NaN and infinite inputs --------------------------------------------------------------------

NAN = float("nan")


def test_nan_principled_inputs_read_as_cycles_renders_them_with_one_warning():
    principled_cube(**{"Base Color": (NAN, 0.5, 0.25, 1.0), "Roughness": NAN,
                       "Emission Color": (1.0, 1.0, 1.0, 1.0), "Emission Strength": NAN})
    scene = export()
    material = only_material(scene)
    # Cycles: the NaN channel renders 0, the others stay; NaN roughness is roughness 0; a NaN
    # strength emits nothing.
    np.testing.assert_allclose(material.diffuse_color, [0.0, 0.5, 0.25])
    (lobe,) = material.lobes
    assert lobe.fresnel_mode == FRESNEL_DIELECTRIC and lobe.roughness == 0.0
    np.testing.assert_allclose(material.emission, 0.0)
    assert len(scene.warnings) == 1
    for name in ("Material 'Principled'", "'Base Color'", "'Roughness'", "'Emission Strength'"):
        assert name in scene.warnings[0]


def test_nan_mix_factor_renders_the_first_shader():
    cube = add_cube()
    material, tree = new_material("NanMix")
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    mix = tree.nodes.new('ShaderNodeMixShader')
    mix.inputs[0].default_value = NAN
    for slot, rgb in ((1, (0.3, 0.5, 0.25)), (2, (0.0, 0.0, 1.0))):
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        diffuse.inputs["Color"].default_value = (*rgb, 1.0)
        tree.links.new(diffuse.outputs[0], mix.inputs[slot])
    tree.links.new(mix.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    assign(cube, material)
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.3, 0.5, 0.25], atol=1e-6)
    assert len(scene.warnings) == 1 and "Mix Shader node: 'Factor'" in scene.warnings[0]


def test_infinite_emission_strength_is_stored_as_flt_max_and_emits_nothing():
    cube = add_cube()
    material, tree = new_material("Blinding")
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    emission = tree.nodes.new('ShaderNodeEmission')
    emission.inputs["Strength"].default_value = float("inf")
    assert emission.inputs["Strength"].default_value == pytest.approx(FLT_MAX)
    tree.links.new(emission.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    assign(cube, material)
    scene = export()
    np.testing.assert_allclose(only_material(scene).emission, 0.0)  # Cycles renders it black
    assert len(scene.warnings) == 1 and "'Strength'" in scene.warnings[0]


def test_nan_in_an_rgb_node_inside_a_group_zeroes_that_channel():
    group = bpy.data.node_groups.new("Paint", 'ShaderNodeTree')
    group.interface.new_socket("Color", in_out='OUTPUT', socket_type='NodeSocketColor')
    rgb = group.nodes.new('ShaderNodeRGB')
    rgb.outputs[0].default_value = (0.2, NAN, 0.4, 1.0)
    group.links.new(rgb.outputs[0], group.nodes.new('NodeGroupOutput').inputs[0])
    _, tree, node = principled_cube()
    group_node = tree.nodes.new('ShaderNodeGroup')
    group_node.node_tree = group
    tree.links.new(group_node.outputs[0], node.inputs["Base Color"])
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.2, 0.0, 0.4], atol=1e-6)
    assert len(scene.warnings) == 1 and "Color node: 'Color'" in scene.warnings[0]  # RGB node


def test_nan_world_colour_and_strength_give_a_finite_world(empty_scene):
    world = bpy.data.worlds.new("Broken")
    background = world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (NAN, 0.4, 0.8, 1.0)
    background.inputs["Strength"].default_value = 2.0
    empty_scene.world = world
    scene = export()
    np.testing.assert_allclose(scene.world.color, [0.0, 0.8, 1.6], atol=1e-6)
    assert len(scene.warnings) == 1 and "Broken" in scene.warnings[0]
    background.inputs["Strength"].default_value = NAN
    np.testing.assert_allclose(export().world.color, 0.0)


def test_nan_image_pixels_are_black_in_all_channels():
    image = bpy.data.images.new("holes", 2, 1, float_buffer=True)
    image.pixels.foreach_set(np.array([0.5, NAN, 0.5, 1.0, 0.25, 0.5, 0.75, 1.0], np.float32))
    textured_cube(image)
    scene = export()
    np.testing.assert_allclose(scene.images[0].pixels[0], [[0, 0, 0, 0], [0.25, 0.5, 0.75, 1]])
    assert len(scene.warnings) == 1 and "holes" in scene.warnings[0]


# --- bpy-free colour and closure arithmetic -----------------------------------------------------

def test_finite_zeroes_nan_infinity_and_flt_max_only():
    values, bad = finite([NAN, np.inf, -np.inf, FLT_MAX, -FLT_MAX, 1.5, -2.0, 1e30])
    np.testing.assert_array_equal(values, [0, 0, 0, 0, 0, 1.5, -2.0, 1e30])
    assert bad
    values, bad = finite([0.25, 3.0])
    np.testing.assert_array_equal(values, [0.25, 3.0])
    assert not bad


def test_saturate_clamps_factors_as_cycles_does():
    assert saturate(NAN) == (0.0, True)
    assert saturate(np.inf) == (1.0, True)
    assert saturate(-np.inf) == (0.0, True)
    assert saturate(2.0) == (1.0, False)
    assert saturate(0.4) == (0.4, False)


def test_byte_pixels_decode_by_colour_space():
    encoded = np.array([[0.5, 0.04, 1.0]], np.float32)
    linear, assumed = decode_byte_rgb(encoded, 'sRGB')
    np.testing.assert_allclose(linear, [[0.21404114, 0.04 / 12.92, 1.0]], rtol=1e-5)
    assert not assumed
    kept, assumed = decode_byte_rgb(encoded, 'Non-Color')
    np.testing.assert_array_equal(kept, encoded)
    assert not assumed
    guessed, assumed = decode_byte_rgb(encoded, 'AgX Log')
    np.testing.assert_allclose(guessed, linear)
    assert assumed


def test_nonfinite_pixels_become_black_in_all_four_channels():
    pixels = np.array([[[0.5, 0.5, 0.5, NAN], [0.1, 0.2, 0.3, 1.0]]], np.float32)
    cleaned, count = zero_nonfinite_pixels(pixels)
    assert count == 1
    np.testing.assert_allclose(cleaned, [[[0, 0, 0, 0], [0.1, 0.2, 0.3, 1.0]]], rtol=1e-6)
    assert np.isnan(pixels[0, 0, 3])  # the input is left as it was


def test_principled_closure_shares_metallic_then_transmission():
    closure = principled_closure(PrincipledInputs(
        base_color=np.array([0.8, 0.4, 0.2]), metallic=0.5, roughness=0.2, ior=1.5,
        transmission=0.5, specular_tint=np.array([1.0, 0.5, 0.5])))
    ((diffuse, texture),) = closure.diffuse
    np.testing.assert_allclose(diffuse, [0.2, 0.1, 0.05])  # (1 - 0.5)(1 - 0.5) of the base
    assert texture == -1
    metal, glass, dielectric = closure.lobes
    assert (metal.fresnel_mode, glass.fresnel_mode, dielectric.fresnel_mode) == (
        FRESNEL_F82, FRESNEL_DIELECTRIC, FRESNEL_DIELECTRIC)
    # The glass takes 0.5 of what the metal leaves, reflecting as the specular layer does.
    np.testing.assert_allclose(glass.weight, 0.25)
    np.testing.assert_allclose(glass.param_b, [0.04, 0.02, 0.02])
    (refracted,) = closure.refractions
    np.testing.assert_allclose(refracted.weight, 0.25)
    np.testing.assert_allclose(refracted.tint, np.sqrt([0.8, 0.4, 0.2]))
    np.testing.assert_allclose(metal.weight, 0.5)
    np.testing.assert_allclose(metal.param_a, [0.8, 0.4, 0.2])
    np.testing.assert_allclose(metal.param_b, [1.0, 0.5, 0.5])
    # The tint on F0 only (Cycles): F0 = 0.04 × tint, blended to 1 at grazing.
    np.testing.assert_allclose(dielectric.weight, 0.25)
    np.testing.assert_allclose(dielectric.param_b, [0.04, 0.02, 0.02])
    assert dielectric.param_a[0] == pytest.approx(1.5) and dielectric.roughness == 0.2
    assert closure.emission == []


def test_closure_scaling_and_sums_keep_every_term():
    lobe = SpecularLobe(weight=np.ones(3), roughness=0.1)
    mixed = Closure(diffuse=[(np.full(3, 0.8), 2)], lobes=[lobe]).scaled(0.25).plus(
        Closure(emission=[(np.full(3, 4.0), -1)]))
    np.testing.assert_allclose(mixed.diffuse[0][0], 0.2)
    assert mixed.diffuse[0][1] == 2
    np.testing.assert_allclose(mixed.lobes[0].weight, 0.25)
    np.testing.assert_allclose(lobe.weight, 1.0)  # scaling copies
    np.testing.assert_allclose(mixed.emission[0][0], 4.0)


class _ImageMeans:
    """Stand-in for the exporter's image table: mean colours and names by index."""

    def __init__(self, means):
        self.means = [np.asarray(m, np.float64) for m in means]

    def mean_color(self, index):
        return self.means[index]

    def name(self, index):
        return f"image{index}"


def test_merge_terms_keeps_the_average_colour_when_constant_and_texture_mix():
    images = _ImageMeans([[0.5, 0.5, 0.5]])
    terms = [(np.full(3, 0.4), 0), (np.array([0.1, 0.0, 0.0]), -1)]
    rgb, texture, note = merge_terms(terms, images, "diffuse")
    assert texture == 0 and "image0" in note
    # rgb × mean(image) equals the terms' average colour 0.4·0.5 + (0.1, 0, 0).
    np.testing.assert_allclose(rgb * 0.5, [0.3, 0.2, 0.2])
    assert merge_terms([(np.full(3, 0.2), 0), (np.full(3, 0.3), 0)], images, "diffuse")[1:] \
        == (0, None)


def test_merge_lobes_folds_the_weakest_into_the_same_fresnel():
    lobes = [SpecularLobe(weight=np.full(3, w), roughness=r) for w, r in
             ((0.5, 0.1), (0.3, 0.5), (0.1, 0.3), (0.1, 0.9))]
    merged, note = merge_lobes(lobes)
    assert len(merged) == 3 and "4 specular lobes merged into 3" in note
    np.testing.assert_allclose(sum(l.weight for l in merged), 1.0)
    # The 0.1-weight lobe joins the strongest kept lobe of its Fresnel mode, roughness averaged
    # by weight; the other kept lobe is untouched.
    assert merged[0].roughness == pytest.approx((0.1 * 0.5 + 0.9 * 0.1) / 0.6)
    assert merged[1].roughness == pytest.approx(0.5) and merged[2].roughness == pytest.approx(0.3)


def test_material_from_closure_drops_what_overflows_the_float_range():
    closure = Closure(diffuse=[(np.full(3, 0.5), -1)], emission=[(np.full(3, 1e30 * 1e30), -1)])
    material, notes = material_from_closure("Sun", closure, _ImageMeans([]))
    np.testing.assert_allclose(material.emission, 0.0)
    np.testing.assert_allclose(material.diffuse_color, 0.5)
    assert len(notes) == 1 and "emission" in notes[0]



# --- world --------------------------------------------------------------------------------------

def test_no_world_is_black():
    assert export().world.color.tolist() == [0.0, 0.0, 0.0]


def test_background_colour_times_strength(empty_scene):
    world = bpy.data.worlds.new("Sky")
    background = world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (0.2, 0.4, 0.8, 1.0)
    background.inputs["Strength"].default_value = 2.5
    empty_scene.world = world
    scene = export()
    np.testing.assert_allclose(scene.world.color, [0.5, 1.0, 2.0], atol=1e-6)
    assert scene.world.texture == -1


def test_environment_texture_with_mapping_rotation(empty_scene):
    world = bpy.data.worlds.new("HDRI")
    tree = world.node_tree
    image = bpy.data.images.new("env", 4, 2, float_buffer=True)
    image.pixels.foreach_set(np.full(4 * 2 * 4, 0.5, np.float32))
    env = tree.nodes.new('ShaderNodeTexEnvironment')
    env.image = image
    mapping = tree.nodes.new('ShaderNodeMapping')
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.pi / 2)
    coords = tree.nodes.new('ShaderNodeTexCoord')
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    background = tree.nodes["Background"]
    tree.links.new(env.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = 3.0
    empty_scene.world = world
    scene = export()
    assert scene.world.texture == 0 and scene.world.strength == pytest.approx(3.0)
    np.testing.assert_allclose(scene.world.color, 1.5, atol=1e-6)
    # The lookup is d_texture = Rz(90°)·d_world, so the texture's +X axis is world -Y.
    np.testing.assert_allclose(scene.world.world_from_texture @ [1.0, 0.0, 0.0], [0, -1, 0],
                               atol=1e-6)
    assert scene.warnings == []


def test_unsupported_world_node_warns(empty_scene):
    world = bpy.data.worlds.new("Odd")
    tree = world.node_tree
    sky = tree.nodes.new('ShaderNodeTexSky')
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    empty_scene.world = world
    scene = export()
    assert len(scene.warnings) == 1 and "Sky Texture" in scene.warnings[0]
    assert "Odd" in scene.warnings[0]


def _placed_one_at_a_time(mesh, world_from_object):
    """One instance placed as the exporter placed each before to_world_many (its to_world): the
    reference the batch is held to."""
    from gi_addon.export import mesh as meshmod
    m = np.asarray(world_from_object, np.float64)
    linear = m[:3, :3]
    positions = mesh.positions_object.reshape(-1, 3) @ linear.T.astype(np.float32)
    positions += m[:3, 3].astype(np.float32)
    c0, c1, c2 = linear[:, 0], linear[:, 1], linear[:, 2]
    cofactor = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=1)
    cofactor = -cofactor if np.linalg.det(linear) < 0.0 else cofactor
    normals = mesh.normals_object.reshape(-1, 3) @ cofactor.T.astype(np.float32)
    positions, normals = positions.reshape(-1, 3, 3), meshmod._normalized(normals).reshape(-1, 3, 3)
    uvs, slots = mesh.uvs, mesh.slot_index
    if np.linalg.det(linear) < 0.0:
        order = [0, 2, 1]
        positions, normals, uvs = positions[:, order], normals[:, order], uvs[:, order]
    keep = meshmod._valid_corners(positions) & meshmod._nonzero_area(positions)
    dropped = int(len(keep) - np.count_nonzero(keep))
    if dropped:
        positions, normals, uvs, slots = positions[keep], normals[keep], uvs[keep], slots[keep]
    return meshmod.WorldTriangles(positions, normals, uvs, slots, dropped)


def test_a_meshs_instances_placed_at_once_are_placed_as_one_at_a_time():
    """to_world_many (all of a mesh's instances in one call: 10⁵ geometry-node instances took
    53 s one call each) gives each instance what placing it alone gave it, bit for bit: a rotation and
    scale, a mirror (winding swapped back), a flattening scale (triangles without area dropped),
    a zero scale (nothing left) and a huge translation."""
    from gi_addon.export.mesh import ObjectMesh, to_world_many
    rng = np.random.default_rng(7)
    t = 40
    positions = rng.normal(size=(t, 3, 3)).astype(np.float32)
    normals = rng.normal(size=(t, 3, 3)).astype(np.float32)
    mesh = ObjectMesh(positions_object=positions, normals_object=normals,
                      uvs=rng.random((t, 3, 2)).astype(np.float32),
                      slot_index=rng.integers(0, 3, t).astype(np.int32),
                      zero_area_dropped=0, invalid_dropped=0, fingerprint="", vertex_positions=None)

    def matrix(linear, move):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = linear, move
        return m

    turn = np.linalg.qr(rng.normal(size=(3, 3)))[0] * np.array([1.0, 2.0, 0.5])
    matrices = np.stack([matrix(turn, (1, 2, 3)), matrix(np.diag([-1.0, 1.0, 1.0]) @ turn, (0, 0, 0)),
                         matrix(np.diag([1.0, 1.0, 0.0]), (0, 0, 1)), matrix(np.zeros((3, 3)), (5, 5, 5)),
                         matrix(np.eye(3), (1e7, -3e6, 2.5))])
    many = to_world_many(mesh, matrices)
    dropped = []
    for m, placed in zip(matrices, many):
        one = _placed_one_at_a_time(mesh, m)
        for field in ("positions", "normals", "uvs", "slot_index"):
            np.testing.assert_array_equal(getattr(placed, field), getattr(one, field))
        assert placed.flattened_dropped == one.flattened_dropped
        if len(one.positions):
            flat = one.positions.reshape(-1, 3)
            np.testing.assert_array_equal(placed.bounds()[0], flat.min(axis=0))
            np.testing.assert_array_equal(placed.bounds()[1], flat.max(axis=0))
        dropped.append(len(one.positions))
    assert dropped[:2] == [t, t] and 0 < dropped[2] <= t and dropped[3] == 0


def _volume_material(name, surface: bool):
    material = bpy.data.materials.new(name)
    tree = material.node_tree
    output = tree.nodes["Material Output"]
    if not surface:
        tree.links.remove(output.inputs["Surface"].links[0])
    scatter = tree.nodes.new('ShaderNodeVolumeScatter')
    tree.links.new(scatter.outputs["Volume"], output.inputs["Volume"])
    return material


def test_a_volume_is_left_out_and_said_to_be():
    """A volume on an object was reported as 'nothing linked to Surface' (or not at all)."""
    for name, surface in (("Smoke", False), ("Juice", True)):
        cube = add_cube()
        cube.data.materials.append(_volume_material(name, surface))
    world = bpy.data.worlds.new("Fog")
    fog = world.node_tree.nodes.new('ShaderNodeVolumePrincipled')
    world.node_tree.links.new(fog.outputs["Volume"], world.node_tree.nodes["World Output"].inputs["Volume"])
    bpy.context.scene.world = world
    warnings = export().warnings
    said = lambda who: [w for w in warnings if f"'{who}'" in w]
    assert len(said("Smoke")) == 1 and "only a Volume shader" in said("Smoke")[0], warnings
    assert "nothing linked" not in said("Smoke")[0]
    assert len(said("Juice")) == 1 and "Volume shader is left out" in said("Juice")[0], warnings
    assert len(said("Fog")) == 1 and "Volume shader is left out" in said("Fog")[0], warnings


@pytest.mark.parametrize("method, words", [('BUMP', "bumps its normals"),
                                           ('DISPLACEMENT', "moves its surface with it"),
                                           ('BOTH', "moves its surface and bumps")])
def test_a_displacement_is_left_out_and_said_to_be(method, words):
    """Displacement was dropped without a word (issue 21)."""
    material = bpy.data.materials.new("Bumpy")
    tree = material.node_tree
    noise = tree.nodes.new('ShaderNodeTexNoise')
    displace = tree.nodes.new('ShaderNodeDisplacement')
    tree.links.new(noise.outputs["Fac"], displace.inputs["Height"])
    tree.links.new(displace.outputs["Displacement"], tree.nodes["Material Output"].inputs["Displacement"])
    material.displacement_method = method
    add_cube().data.materials.append(material)
    said = [w for w in export().warnings if "'Bumpy'" in w]
    assert len(said) == 1 and "Displacement is left out" in said[0] and words in said[0], said



def test_byte_pixels_decode_by_table_bit_for_bit_as_the_srgb_curve():
    """A byte image's channels are k/255: the 256-entry table gives the curve's values exactly,
    and anything else (a float image's values, say) still takes the curve."""
    from gi_addon.core.color import srgb_bytes_to_linear, srgb_to_linear
    levels = np.random.default_rng(2).integers(0, 256, (200, 300, 3)).astype(np.float32) / np.float32(255.0)
    np.testing.assert_array_equal(srgb_bytes_to_linear(levels), srgb_to_linear(levels))
    floats = np.random.default_rng(3).random((50, 70, 3)).astype(np.float32)
    np.testing.assert_array_equal(srgb_bytes_to_linear(floats), srgb_to_linear(floats))
    assert srgb_bytes_to_linear(np.zeros((0, 3), np.float32)).shape == (0, 3)
