"""A polished metal sphere under a uniform white world and one point light, one per measured
metal: the scene of the Fresnel render test (tests/test_metal_render.py) and its Cycles
references (tests/references/make_metal_references.py). Built in memory, never saved."""
from __future__ import annotations

import bpy


def build_metal_sphere(n_rgb, k_rgb, size=(64, 64), roughness=0.0):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=1.0)
    sphere = bpy.context.object
    sphere.name = "MetalSphere"
    sphere.pass_index = 1
    bpy.ops.object.shade_smooth()
    material = bpy.data.materials.new("Metal")
    tree = material.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    metal = tree.nodes.new("ShaderNodeBsdfMetallic")
    metal.fresnel_type = 'PHYSICAL_CONDUCTOR'
    metal.distribution = 'GGX'
    metal.inputs["IOR"].default_value = [float(v) for v in n_rgb]
    metal.inputs["Extinction"].default_value = [float(v) for v in k_rgb]
    metal.inputs["Roughness"].default_value = roughness
    tree.links.new(metal.outputs[0], out.inputs["Surface"])
    sphere.data.materials.append(material)
    world = bpy.data.worlds.new("White")
    world.color = (1.0, 1.0, 1.0)
    background = world.node_tree.nodes.get("Background")
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world
    light = bpy.data.objects.new("Light", bpy.data.lights.new("Light", 'POINT'))
    light.data.energy = 200.0
    light.data.shadow_soft_size = 0.0
    light.location = (3.0, -3.0, 4.0)
    scene.collection.objects.link(light)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.0, -4.2, 0.0)
    cam.rotation_euler = (1.5707963, 0.0, 0.0)
    cam.data.lens = 50
    scene.collection.objects.link(cam)
    scene.camera = cam
    return scene
