"""Node groups, reroutes and muted nodes in material and world node trees, read the way Cycles
reads them (a fresh empty file per test): colours and whole BSDFs from groups, nested groups,
group inputs left unlinked, muted groups, reroutes inside groups, worlds from groups. The last
tests render the world with Cycles and hold the exported colour to its pixels."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from gi_addon.export.depsgraph import export_scene
from gi_addon.scene import FRESNEL_DIELECTRIC, FRESNEL_F82

COLOR = 'NodeSocketColor'
FLOAT = 'NodeSocketFloat'
SHADER = 'NodeSocketShader'


@pytest.fixture(autouse=True)
def empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene


def export():
    return export_scene(bpy.context.evaluated_depsgraph_get())


def new_group(name, inputs=(), outputs=()):
    """A shader node group with interface sockets [(name, socket type)]: (tree, Group Input,
    Group Output)."""
    group = bpy.data.node_groups.new(name, 'ShaderNodeTree')
    for socket_name, socket_type in inputs:
        group.interface.new_socket(socket_name, in_out='INPUT', socket_type=socket_type)
    for socket_name, socket_type in outputs:
        group.interface.new_socket(socket_name, in_out='OUTPUT', socket_type=socket_type)
    return group, group.nodes.new('NodeGroupInput'), group.nodes.new('NodeGroupOutput')


def add_group_node(tree, group):
    node = tree.nodes.new('ShaderNodeGroup')
    node.node_tree = group
    return node


def rgb_node(tree, rgb):
    node = tree.nodes.new('ShaderNodeRGB')
    node.outputs[0].default_value = (*rgb, 1.0)
    return node


def material_on_cube(name="Grouped"):
    """A cube with a new material: (material tree, its Principled BSDF, its Material Output)."""
    bpy.ops.mesh.primitive_cube_add()
    material = bpy.data.materials.new(name)
    bpy.context.object.data.materials.append(material)
    tree = material.node_tree
    return tree, tree.nodes["Principled BSDF"], tree.nodes["Material Output"]


def only_material(scene):
    assert len(scene.materials) == 2  # the default surface and ours
    return scene.materials[1]


def constant_color_group(name, rgb):
    """A group whose 'Color' output is an RGB node inside it."""
    group, _, group_out = new_group(name, outputs=[("Color", COLOR)])
    group.links.new(rgb_node(group, rgb).outputs[0], group_out.inputs["Color"])
    return group


def passthrough_group(name):
    """A group whose 'Color' output is its 'Color' input."""
    group, group_in, group_out = new_group(name, inputs=[("Color", COLOR)],
                                           outputs=[("Color", COLOR)])
    group.links.new(group_in.outputs["Color"], group_out.inputs["Color"])
    return group


# --- materials ----------------------------------------------------------------------------------

def test_group_output_sets_the_principled_base_colour():
    tree, principled, _ = material_on_cube()
    node = add_group_node(tree, constant_color_group("Paint", (0.1, 0.6, 0.3)))
    tree.links.new(node.outputs["Color"], principled.inputs["Base Color"])
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.1, 0.6, 0.3], atol=1e-6)
    assert scene.warnings == []


def test_group_holding_the_whole_bsdf_gives_its_lobes():
    group, _, group_out = new_group("Plastic", outputs=[("Shader", SHADER)])
    principled = group.nodes.new('ShaderNodeBsdfPrincipled')
    for name, value in {"Base Color": (0.5, 0.5, 0.5, 1.0), "Metallic": 0.25, "IOR": 1.45,
                        "Roughness": 0.3, "Emission Color": (1.0, 0.5, 0.0, 1.0),
                        "Emission Strength": 3.0}.items():
        principled.inputs[name].default_value = value
    group.links.new(principled.outputs[0], group_out.inputs["Shader"])
    tree, own_principled, output = material_on_cube()
    tree.nodes.remove(own_principled)
    tree.links.new(add_group_node(tree, group).outputs["Shader"], output.inputs["Surface"])
    scene = export()
    material = only_material(scene)
    np.testing.assert_allclose(material.diffuse_color, 0.5 * 0.75)
    np.testing.assert_allclose(material.emission, [3.0, 1.5, 0.0])
    metal = next(l for l in material.lobes if l.fresnel_mode == FRESNEL_F82)
    dielectric = next(l for l in material.lobes if l.fresnel_mode == FRESNEL_DIELECTRIC)
    np.testing.assert_allclose(metal.weight, 0.25)
    np.testing.assert_allclose(metal.param_a, 0.5)
    np.testing.assert_allclose(dielectric.weight, 0.75)
    assert dielectric.param_a[0] == pytest.approx(1.45)
    assert metal.roughness == pytest.approx(0.3) and dielectric.roughness == pytest.approx(0.3)
    assert scene.warnings == []


def test_unlinked_group_input_uses_the_group_node_socket_value():
    group, group_in, group_out = new_group("Rough", inputs=[("Roughness", FLOAT)],
                                           outputs=[("Shader", SHADER)])
    group.interface.items_tree["Roughness"].default_value = 0.9  # the node's value wins
    glossy = group.nodes.new('ShaderNodeBsdfGlossy')
    group.links.new(group_in.outputs["Roughness"], glossy.inputs["Roughness"])
    group.links.new(glossy.outputs[0], group_out.inputs["Shader"])
    tree, principled, output = material_on_cube()
    tree.nodes.remove(principled)
    node = add_group_node(tree, group)
    node.inputs["Roughness"].default_value = 0.35
    tree.links.new(node.outputs["Shader"], output.inputs["Surface"])
    (lobe,) = only_material(export()).lobes
    assert lobe.roughness == pytest.approx(0.35)


def test_linked_group_input_follows_the_link_outside():
    tree, principled, _ = material_on_cube()
    node = add_group_node(tree, passthrough_group("Pass"))
    node.inputs["Color"].default_value = (0.9, 0.9, 0.9, 1.0)  # overridden by the link
    tree.links.new(rgb_node(tree, (0.2, 0.3, 0.4)).outputs[0], node.inputs["Color"])
    tree.links.new(node.outputs["Color"], principled.inputs["Base Color"])
    np.testing.assert_allclose(only_material(export()).diffuse_color, [0.2, 0.3, 0.4],
                               atol=1e-6)


def test_nested_groups_resolve_each_group_input_to_its_own_group_node():
    # Three levels: the Principled sits in the innermost group, its base colour comes from the
    # outermost group node's input, handed down through each level's Group Input.
    inner, inner_in, inner_out = new_group("Inner", inputs=[("Color", COLOR)],
                                           outputs=[("Shader", SHADER)])
    bsdf = inner.nodes.new('ShaderNodeBsdfDiffuse')
    inner.links.new(inner_in.outputs["Color"], bsdf.inputs["Color"])
    inner.links.new(bsdf.outputs[0], inner_out.inputs["Shader"])
    trees = [inner]
    for name in ("Middle", "Outer"):
        group, group_in, group_out = new_group(name, inputs=[("Color", COLOR)],
                                               outputs=[("Shader", SHADER)])
        child = add_group_node(group, trees[-1])
        child.inputs["Color"].default_value = (1.0, 0.0, 1.0, 1.0)  # unused: linked
        group.links.new(group_in.outputs["Color"], child.inputs["Color"])
        group.links.new(child.outputs["Shader"], group_out.inputs["Shader"])
        trees.append(group)
    tree, principled, output = material_on_cube()
    tree.nodes.remove(principled)
    outer = add_group_node(tree, trees[-1])
    outer.inputs["Color"].default_value = (0.7, 0.2, 0.1, 1.0)
    tree.links.new(outer.outputs["Shader"], output.inputs["Surface"])
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, [0.7, 0.2, 0.1], atol=1e-6)
    assert scene.warnings == []


def test_one_group_used_twice_reads_each_node_inputs():
    group = passthrough_group("Tint")
    tree, principled, output = material_on_cube()
    tree.nodes.remove(principled)
    mix = tree.nodes.new('ShaderNodeMixShader')
    mix.inputs[0].default_value = 0.25
    for slot, rgb in ((1, (1.0, 0.0, 0.0)), (2, (0.0, 0.0, 1.0))):
        node = add_group_node(tree, group)
        node.inputs["Color"].default_value = (*rgb, 1.0)
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        tree.links.new(node.outputs["Color"], diffuse.inputs["Color"])
        tree.links.new(diffuse.outputs[0], mix.inputs[slot])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    np.testing.assert_allclose(only_material(export()).diffuse_color, [0.75, 0.0, 0.25],
                               atol=1e-6)


def test_muted_group_node_passes_its_internal_links():
    tree, principled, _ = material_on_cube()
    principled.inputs["Base Color"].default_value = (0.3, 0.3, 0.3, 1.0)
    group, group_in, group_out = new_group("Recolour", inputs=[("Color", COLOR)],
                                           outputs=[("Color", COLOR)])
    group.links.new(rgb_node(group, (0.0, 0.0, 1.0)).outputs[0], group_out.inputs["Color"])
    node = add_group_node(tree, group)
    tree.links.new(node.outputs["Color"], principled.inputs["Base Color"])
    source = rgb_node(tree, (0.7, 0.1, 0.1))
    tree.links.new(source.outputs[0], node.inputs["Color"])
    np.testing.assert_allclose(only_material(export()).diffuse_color, [0.0, 0.0, 1.0])
    node.mute = True
    np.testing.assert_allclose(only_material(export()).diffuse_color, [0.7, 0.1, 0.1],
                               atol=1e-6)
    # Muted with nothing linked into the passthrough: Cycles reads the Base Color's own value.
    tree.links.remove(node.inputs["Color"].links[0])
    np.testing.assert_allclose(only_material(export()).diffuse_color, 0.3, atol=1e-6)


def test_reroutes_inside_groups_are_followed():
    group, _, group_out = new_group("Routed", outputs=[("Shader", SHADER)])
    principled = group.nodes.new('ShaderNodeBsdfPrincipled')
    first, second, third = (group.nodes.new('NodeReroute') for _ in range(3))
    group.links.new(rgb_node(group, (0.25, 0.5, 0.75)).outputs[0], first.inputs[0])
    group.links.new(first.outputs[0], second.inputs[0])
    group.links.new(second.outputs[0], principled.inputs["Base Color"])
    group.links.new(principled.outputs[0], third.inputs[0])
    group.links.new(third.outputs[0], group_out.inputs["Shader"])
    tree, own_principled, output = material_on_cube()
    tree.nodes.remove(own_principled)
    tree.links.new(add_group_node(tree, group).outputs["Shader"], output.inputs["Surface"])
    material = only_material(export())
    np.testing.assert_allclose(material.diffuse_color, [0.25, 0.5, 0.75], atol=1e-6)
    assert [l.fresnel_mode for l in material.lobes] == [FRESNEL_DIELECTRIC]


def test_image_texture_inside_a_group_textures_the_base_colour():
    image = bpy.data.images.new("albedo", 2, 1, float_buffer=True)
    image.pixels.foreach_set(np.array([0.2, 0.4, 0.6, 1.0, 0.6, 0.4, 0.2, 1.0], np.float32))
    group, _, group_out = new_group("Textured", outputs=[("Color", COLOR)])
    texture = group.nodes.new('ShaderNodeTexImage')
    texture.image = image
    group.links.new(texture.outputs["Color"], group_out.inputs["Color"])
    tree, principled, _ = material_on_cube()
    tree.links.new(add_group_node(tree, group).outputs["Color"], principled.inputs["Base Color"])
    scene = export()
    material = only_material(scene)
    assert material.diffuse_texture == 0 and scene.images[0].name == "albedo"
    np.testing.assert_allclose(material.diffuse_color, 1.0)
    assert scene.warnings == []


def test_group_output_unlinked_inside_gives_its_own_default():
    group, _, group_out = new_group("Empty", outputs=[("Color", COLOR)])
    group_out.inputs["Color"].default_value = (0.7, 0.8, 0.9, 1.0)
    tree, principled, _ = material_on_cube()
    tree.links.new(add_group_node(tree, group).outputs["Color"], principled.inputs["Base Color"])
    np.testing.assert_allclose(only_material(export()).diffuse_color, [0.7, 0.8, 0.9],
                               atol=1e-6)


def test_group_without_a_group_output_gives_black_with_a_warning():
    group = bpy.data.node_groups.new("Hollow", 'ShaderNodeTree')
    group.interface.new_socket("Color", in_out='OUTPUT', socket_type=COLOR)
    tree, principled, _ = material_on_cube()
    tree.links.new(add_group_node(tree, group).outputs["Color"], principled.inputs["Base Color"])
    scene = export()
    np.testing.assert_allclose(only_material(scene).diffuse_color, 0.0)
    assert len(scene.warnings) == 1 and "Hollow" in scene.warnings[0]


def test_group_shader_output_unlinked_inside_is_a_black_surface():
    group, _, _ = new_group("NoShader", outputs=[("Shader", SHADER)])
    tree, principled, output = material_on_cube()
    tree.nodes.remove(principled)
    tree.links.new(add_group_node(tree, group).outputs["Shader"], output.inputs["Surface"])
    material = only_material(export())
    np.testing.assert_allclose(material.diffuse_color, 0.0)
    np.testing.assert_allclose(material.emission, 0.0)
    assert material.lobes == []


# --- world --------------------------------------------------------------------------------------

def world_with_group(empty_scene, group, strength=1.0):
    world = bpy.data.worlds.new("Sky")
    tree = world.node_tree
    background = tree.nodes["Background"]
    background.inputs["Color"].default_value = (0.1, 0.1, 0.1, 1.0)
    background.inputs["Strength"].default_value = strength
    node = add_group_node(tree, group)
    tree.links.new(node.outputs["Color"], background.inputs["Color"])
    empty_scene.world = world
    return node


def test_world_background_colour_from_a_group(empty_scene):
    world_with_group(empty_scene, constant_color_group("SkyTint", (0.2, 0.4, 0.8)),
                     strength=2.5)
    scene = export()
    np.testing.assert_allclose(scene.world.color, [0.5, 1.0, 2.0], atol=1e-6)
    assert scene.world.texture == -1 and scene.warnings == []


def test_world_environment_texture_inside_a_group(empty_scene):
    image = bpy.data.images.new("env", 4, 2, float_buffer=True)
    image.pixels.foreach_set(np.full(4 * 2 * 4, 0.5, np.float32))
    group, _, group_out = new_group("Env", outputs=[("Color", COLOR)])
    env = group.nodes.new('ShaderNodeTexEnvironment')
    env.image = image
    group.links.new(env.outputs["Color"], group_out.inputs["Color"])
    world = bpy.data.worlds.new("HDRI")
    tree = world.node_tree
    background = tree.nodes["Background"]
    background.inputs["Strength"].default_value = 3.0
    via = tree.nodes.new('NodeReroute')
    tree.links.new(add_group_node(tree, group).outputs["Color"], via.inputs[0])
    tree.links.new(via.outputs[0], background.inputs["Color"])
    empty_scene.world = world
    scene = export()
    assert scene.world.texture == 0 and scene.world.strength == pytest.approx(3.0)
    np.testing.assert_allclose(scene.world.color, 1.5, atol=1e-6)


# --- against Cycles -----------------------------------------------------------------------------

def cycles_background(scene) -> np.ndarray:
    """The world colour Cycles renders, read from a 4×4 render seen straight into the sky."""
    import tempfile

    from cycles_render import render_cycles
    bpy.ops.object.camera_add(location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0))
    scene.camera = bpy.context.object
    with tempfile.TemporaryDirectory() as folder:
        passes = render_cycles(scene, 1, f"{folder}/sky.exr", passes=["Combined"],
                               max_bounces=0, resolution=(4, 4), resolution_percentage=100)
    return passes["Combined"][1:3, 1:3, :3].reshape(-1, 3).mean(axis=0)


def _unlinked_group_output(empty_scene):
    group, _, group_out = new_group("Unlinked", outputs=[("Color", COLOR)])
    group_out.inputs["Color"].default_value = (0.7, 0.8, 0.9, 1.0)
    world_with_group(empty_scene, group)


def _no_group_output(empty_scene):
    group = bpy.data.node_groups.new("Hollow", 'ShaderNodeTree')
    group.interface.new_socket("Color", in_out='OUTPUT', socket_type=COLOR)
    world_with_group(empty_scene, group)


def _group_input_default(empty_scene):
    node = world_with_group(empty_scene, passthrough_group("Pass"))
    node.inputs["Color"].default_value = (0.2, 0.4, 0.6, 1.0)


def _muted_group_with_unlinked_input(empty_scene):
    node = world_with_group(empty_scene, constant_color_group("Blue", (0.0, 0.0, 1.0)))
    node.mute = True


def _colour_through_a_float_group_socket(empty_scene):
    group, _, group_out = new_group("Narrow", outputs=[("Color", FLOAT)])
    group.links.new(rgb_node(group, (1.0, 0.0, 0.0)).outputs[0], group_out.inputs["Color"])
    world_with_group(empty_scene, group)


def _nan_channel_and_reroute_into_group_input(empty_scene):
    node = world_with_group(empty_scene, passthrough_group("Pass"))
    node.inputs["Color"].default_value = (float("nan"), 0.4, 0.3, 1.0)
    via = empty_scene.world.node_tree.nodes.new('NodeReroute')
    empty_scene.world.node_tree.links.new(via.outputs[0], node.inputs["Color"])


@pytest.mark.cycles
@pytest.mark.parametrize("build", [
    _unlinked_group_output, _no_group_output, _group_input_default,
    _muted_group_with_unlinked_input, _colour_through_a_float_group_socket,
    _nan_channel_and_reroute_into_group_input])
def test_world_colour_from_groups_matches_cycles(empty_scene, build):
    build(empty_scene)
    exported = export().world.color
    np.testing.assert_allclose(exported, cycles_background(empty_scene), atol=1e-5)
