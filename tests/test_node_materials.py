"""Materials driven by node graphs, rendered by us and by Cycles: a turned, scaled plane (and a
sphere for the view-dependent nodes) under a sun from the side, each material's Diffuse Color
pass (the albedo the node graph computes, per pixel) against Cycles' at 32 samples, with a
stated relMSE bound per case, and what an unsupported node leaves behind."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from cycles_render import render_cycles
from engine_render import render_passes
from gi_addon import engine
from gi_addon.core.patterns import PATTERN_BASE
from gi_addon.export.depsgraph import export_scene
from image_metrics import rel_mse

SIZE = (96, 72)


def _scene(shape: str = "plane"):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if shape == "plane":
        bpy.ops.mesh.primitive_plane_add(size=4, location=(0.3, -0.2, 0.0))
        obj = bpy.context.object
        obj.rotation_euler, obj.scale = (0.0, 0.0, 0.4), (1.3, 0.8, 1.0)
        cam_location, cam_rotation = (0.5, -4.0, 5.0), (0.7, 0.0, 0.1)
    else:
        bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, segments=64, ring_count=32, location=(0.1, 0.0, 0.0))
        obj = bpy.context.object
        bpy.ops.object.shade_smooth()
        cam_location, cam_rotation = (0.4, -4.5, 1.2), (1.35, 0.0, 0.08)
    material = bpy.data.materials.new("nodes")
    obj.data.materials.append(material)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = cam_location, cam_rotation
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.6, 0.3, 0.5)
    scene.collection.objects.link(sun)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    return scene, material.node_tree


def _link(tree, a, b):
    tree.links.new(a, b)


def _bsdf(tree):
    return tree.nodes["Principled BSDF"]


def checker_ramp(tree):
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.3)
    mapping.inputs["Scale"].default_value = (1.5, 2.0, 1.0)
    checker, gradient = tree.nodes.new("ShaderNodeTexChecker"), tree.nodes.new("ShaderNodeTexGradient")
    checker.inputs["Scale"].default_value = 4.0
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.8, 0.1, 0.05, 1.0)
    ramp.color_ramp.elements[1].color = (0.1, 0.3, 0.9, 1.0)
    ramp.color_ramp.elements[1].position = 0.7
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = 'RGBA', 'OVERLAY'
    mix.inputs["Factor"].default_value = 0.7
    _link(tree, coords.outputs["Generated"], mapping.inputs["Vector"])
    _link(tree, mapping.outputs["Vector"], checker.inputs["Vector"])
    _link(tree, mapping.outputs["Vector"], gradient.inputs["Vector"])
    _link(tree, gradient.outputs["Fac"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], mix.inputs["A"])
    _link(tree, checker.outputs["Color"], mix.inputs["B"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


def bricks(tree):
    coords, brick = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexBrick")
    brick.offset, brick.offset_frequency, brick.squash, brick.squash_frequency = 0.4, 2, 0.7, 3
    brick.inputs["Scale"].default_value = 1.2
    brick.inputs["Color1"].default_value = (0.7, 0.25, 0.1, 1.0)
    brick.inputs["Color2"].default_value = (0.35, 0.12, 0.05, 1.0)
    brick.inputs["Mortar"].default_value = (0.8, 0.8, 0.75, 1.0)
    brick.inputs["Mortar Size"].default_value = 0.03
    brick.inputs["Mortar Smooth"].default_value = 0.3
    _link(tree, coords.outputs["Object"], brick.inputs["Vector"])
    _link(tree, brick.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def math_chain(tree):
    coords, split = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeSeparateXYZ")
    sine, scale = tree.nodes.new("ShaderNodeMath"), tree.nodes.new("ShaderNodeMath")
    scale.operation, scale.inputs[1].default_value = 'MULTIPLY', 2.5
    sine.operation = 'SINE'
    remap = tree.nodes.new("ShaderNodeMapRange")
    remap.interpolation_type = 'SMOOTHSTEP'
    remap.inputs["From Min"].default_value, remap.inputs["From Max"].default_value = -0.8, 0.9
    wrap = tree.nodes.new("ShaderNodeMath")
    wrap.operation, wrap.inputs[1].default_value, wrap.inputs[2].default_value = 'PINGPONG', 0.6, 0.0
    combine = tree.nodes.new("ShaderNodeCombineColor")
    combine.mode = 'HSV'
    combine.inputs[1].default_value, combine.inputs[2].default_value = 0.7, 0.8
    _link(tree, coords.outputs["Object"], split.inputs["Vector"])
    _link(tree, split.outputs["X"], scale.inputs[0])
    _link(tree, scale.outputs[0], sine.inputs[0])
    _link(tree, sine.outputs[0], remap.inputs["Value"])
    _link(tree, split.outputs["Y"], wrap.inputs[0])
    _link(tree, remap.outputs["Result"], combine.inputs[0])
    _link(tree, wrap.outputs[0], combine.inputs[1])
    _link(tree, combine.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def _image():
    image = bpy.data.images.new("stripes", 8, 6, alpha=True, float_buffer=True)
    rng = np.random.default_rng(5)
    pixels = np.concatenate([rng.uniform(0.05, 1.0, (6, 8, 3)), rng.uniform(0.3, 1.0, (6, 8, 1))], axis=2)
    image.pixels.foreach_set(pixels.astype(np.float32).ravel())
    image.pack()
    return image


def image_graded(tree):
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    mapping.vector_type = 'TEXTURE'
    mapping.inputs["Location"].default_value = (0.3, 0.1, 0.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.5)
    mapping.inputs["Scale"].default_value = (0.7, 1.1, 1.0)
    image = tree.nodes.new("ShaderNodeTexImage")
    image.image = _image()
    hsv, gamma = tree.nodes.new("ShaderNodeHueSaturation"), tree.nodes.new("ShaderNodeGamma")
    hsv.inputs["Hue"].default_value, hsv.inputs["Saturation"].default_value = 0.2, 1.4
    gamma.inputs["Gamma"].default_value = 1.6
    invert, mix = tree.nodes.new("ShaderNodeInvert"), tree.nodes.new("ShaderNodeMix")
    invert.inputs["Fac"].default_value = 0.3
    mix.data_type, mix.blend_type = 'RGBA', 'MULTIPLY'
    mix.inputs["B"].default_value = (0.9, 0.6, 0.3, 1.0)
    _link(tree, coords.outputs["UV"], mapping.inputs["Vector"])
    _link(tree, mapping.outputs["Vector"], image.inputs["Vector"])
    _link(tree, image.outputs["Color"], hsv.inputs["Color"])
    _link(tree, hsv.outputs["Color"], gamma.inputs["Color"])
    _link(tree, gamma.outputs["Color"], invert.inputs["Color"])
    _link(tree, invert.outputs["Color"], mix.inputs["A"])
    _link(tree, image.outputs["Alpha"], mix.inputs["Factor"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


def facing(tree):
    weight, fresnel = tree.nodes.new("ShaderNodeLayerWeight"), tree.nodes.new("ShaderNodeFresnel")
    weight.inputs["Blend"].default_value = 0.35
    fresnel.inputs["IOR"].default_value = 2.2
    ramp, mix = tree.nodes.new("ShaderNodeValToRGB"), tree.nodes.new("ShaderNodeMixRGB")
    ramp.color_ramp.interpolation = 'EASE'
    ramp.color_ramp.elements[0].color = (0.9, 0.4, 0.1, 1.0)
    ramp.color_ramp.elements[1].color = (0.1, 0.2, 0.8, 1.0)
    mix.blend_type = 'SCREEN'
    mix.inputs["Color2"].default_value = (0.2, 0.8, 0.3, 1.0)
    _link(tree, weight.outputs["Facing"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], mix.inputs["Color1"])
    _link(tree, fresnel.outputs["Fac"], mix.inputs["Fac"])
    _link(tree, mix.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def mixed_shaders(tree):
    """A Mix Shader whose factor is a checker: two diffuse shaders, one of them bricks."""
    out, mix = tree.nodes["Material Output"], tree.nodes.new("ShaderNodeMixShader")
    plain, bricked = tree.nodes.new("ShaderNodeBsdfDiffuse"), tree.nodes.new("ShaderNodeBsdfDiffuse")
    plain.inputs["Color"].default_value = (0.1, 0.5, 0.2, 1.0)
    brick, checker = tree.nodes.new("ShaderNodeTexBrick"), tree.nodes.new("ShaderNodeTexChecker")
    brick.inputs["Scale"].default_value, checker.inputs["Scale"].default_value = 1.5, 2.0
    _link(tree, brick.outputs["Color"], bricked.inputs["Color"])
    _link(tree, checker.outputs["Fac"], mix.inputs["Fac"])
    _link(tree, plain.outputs[0], mix.inputs[1])
    _link(tree, bricked.outputs[0], mix.inputs[2])
    _link(tree, mix.outputs[0], out.inputs["Surface"])


def fresnel_mix(tree):
    """Diffuse under a glossy coat by Layer Weight's Fresnel, as artists layered before the
    Principled BSDF: the Diffuse and Glossy Color passes both follow the factor."""
    out, mix = tree.nodes["Material Output"], tree.nodes.new("ShaderNodeMixShader")
    diffuse, glossy = tree.nodes.new("ShaderNodeBsdfDiffuse"), tree.nodes.new("ShaderNodeBsdfAnisotropic")
    diffuse.inputs["Color"].default_value = (0.7, 0.15, 0.1, 1.0)
    glossy.inputs["Roughness"].default_value = 0.3
    weight = tree.nodes.new("ShaderNodeLayerWeight")
    weight.inputs["Blend"].default_value = 0.4
    _link(tree, weight.outputs["Fresnel"], mix.inputs["Fac"])
    _link(tree, diffuse.outputs[0], mix.inputs[1])
    _link(tree, glossy.outputs[0], mix.inputs[2])
    _link(tree, mix.outputs[0], out.inputs["Surface"])


def pbr_maps(tree):
    """A metallic map (checker) and a roughness map (a gradient mapped to 0.15..0.8)."""
    bsdf = _bsdf(tree)
    bsdf.inputs["Base Color"].default_value = (0.9, 0.45, 0.2, 1.0)
    checker, gradient = tree.nodes.new("ShaderNodeTexChecker"), tree.nodes.new("ShaderNodeTexGradient")
    checker.inputs["Scale"].default_value = 2.0
    remap = tree.nodes.new("ShaderNodeMapRange")
    remap.inputs["To Min"].default_value, remap.inputs["To Max"].default_value = 0.15, 0.8
    _link(tree, checker.outputs["Fac"], bsdf.inputs["Metallic"])
    _link(tree, gradient.outputs["Fac"], remap.inputs["Value"])
    _link(tree, remap.outputs["Result"], bsdf.inputs["Roughness"])


def ridges(tree):
    """Bump from a procedural height: sine ridges across the object's x, tilted by a Mapping,
    the sun raking across them."""
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.6)
    split, scale, sine = (tree.nodes.new(k) for k in ("ShaderNodeSeparateXYZ", "ShaderNodeMath", "ShaderNodeMath"))
    scale.operation, scale.inputs[1].default_value, sine.operation = 'MULTIPLY', 6.0, 'SINE'
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value, bump.inputs["Strength"].default_value = 0.12, 0.9
    _link(tree, coords.outputs["Object"], mapping.inputs["Vector"])
    _link(tree, mapping.outputs["Vector"], split.inputs["Vector"])
    _link(tree, split.outputs["X"], scale.inputs[0])
    _link(tree, scale.outputs[0], sine.inputs[0])
    _link(tree, sine.outputs[0], bump.inputs["Height"])
    _link(tree, bump.outputs["Normal"], _bsdf(tree).inputs["Normal"])
    _bsdf(tree).inputs["Roughness"].default_value = 0.6


def _normal_image():
    """A tangent-space normal map of crossed waves along u and v (Non-Color)."""
    size = 64
    u, v = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size)
    n = np.stack([-0.6 * np.cos(2 * np.pi * 3 * u), -0.35 * np.sin(2 * np.pi * 2 * v), np.ones_like(u)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    pixels = np.concatenate([0.5 + 0.5 * n, np.ones((size, size, 1))], axis=-1).astype(np.float32)
    image = bpy.data.images.new("waves", size, size, alpha=False, float_buffer=True)
    image.colorspace_settings.name = 'Non-Color'
    image.pixels.foreach_set(pixels.ravel())
    image.pack()
    return image


def normal_mapped(tree):
    """A tangent-space Normal Map from an image, on the turned, scaled plane or the sphere."""
    image, normal_map = tree.nodes.new("ShaderNodeTexImage"), tree.nodes.new("ShaderNodeNormalMap")
    image.image = _normal_image()
    _link(tree, image.outputs["Color"], normal_map.inputs["Color"])
    _link(tree, normal_map.outputs["Normal"], _bsdf(tree).inputs["Normal"])
    _bsdf(tree).inputs["Roughness"].default_value = 0.6


def emissive_checker(tree):
    """A checker of two colours as an Emission shader: seen as its pattern, lighting by it."""
    emission, checker = tree.nodes.new("ShaderNodeEmission"), tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Color1"].default_value = (2.0, 0.5, 0.2, 1.0)
    checker.inputs["Color2"].default_value = (0.1, 0.3, 1.5, 1.0)
    checker.inputs["Scale"].default_value = 3.0
    _link(tree, checker.outputs["Color"], emission.inputs["Color"])
    _link(tree, emission.outputs[0], tree.nodes["Material Output"].inputs["Surface"])


def noise(tree):
    """Noise (3D fBm, fractional detail, distortion) on Object coordinates: its Color mixed
    with a ramp of its Factor."""
    coords, texture = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexNoise")
    texture.inputs["Scale"].default_value, texture.inputs["Detail"].default_value = 1.5, 3.5
    texture.inputs["Roughness"].default_value, texture.inputs["Distortion"].default_value = 0.6, 0.4
    ramp, mix = tree.nodes.new("ShaderNodeValToRGB"), tree.nodes.new("ShaderNodeMix")
    ramp.color_ramp.elements[0].position, ramp.color_ramp.elements[1].position = 0.35, 0.65
    ramp.color_ramp.elements[0].color = (0.05, 0.1, 0.4, 1.0)
    mix.data_type, mix.inputs["Factor"].default_value = 'RGBA', 0.4
    _link(tree, coords.outputs["Object"], texture.inputs["Vector"])
    _link(tree, texture.outputs["Fac"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], mix.inputs["A"])
    _link(tree, texture.outputs["Color"], mix.inputs["B"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


def waves(tree):
    """Wave bands (diagonal, sine) distorted by its fBm, and rings (saw) mixed by Multiply."""
    coords, bands, rings = (tree.nodes.new(k) for k in ("ShaderNodeTexCoord", "ShaderNodeTexWave", "ShaderNodeTexWave"))
    bands.bands_direction, bands.wave_profile = 'DIAGONAL', 'SIN'
    bands.inputs["Scale"].default_value, bands.inputs["Distortion"].default_value = 0.4, 3.0
    rings.wave_type, rings.rings_direction, rings.wave_profile = 'RINGS', 'Z', 'SAW'
    rings.inputs["Scale"].default_value = 0.15
    ramp, mix = tree.nodes.new("ShaderNodeValToRGB"), tree.nodes.new("ShaderNodeMix")
    ramp.color_ramp.elements[0].color = (0.6, 0.3, 0.1, 1.0)
    mix.data_type, mix.blend_type, mix.inputs["Factor"].default_value = 'RGBA', 'MULTIPLY', 0.6
    _link(tree, coords.outputs["Object"], bands.inputs["Vector"])
    _link(tree, coords.outputs["Object"], rings.inputs["Vector"])
    _link(tree, bands.outputs["Fac"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], mix.inputs["A"])
    _link(tree, rings.outputs["Color"], mix.inputs["B"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


def white_noise_tiles(tree):
    """A colour per tile, as artists make it: Object coordinates scaled and snapped to whole
    numbers, hashed by a 4D White Noise (W a constant) into the base colour."""
    coords = tree.nodes.new("ShaderNodeTexCoord")
    scale, snap = tree.nodes.new("ShaderNodeVectorMath"), tree.nodes.new("ShaderNodeVectorMath")
    scale.operation, snap.operation = 'SCALE', 'FLOOR'
    scale.inputs["Scale"].default_value = 3.0
    noise = tree.nodes.new("ShaderNodeTexWhiteNoise")
    noise.noise_dimensions = '4D'
    noise.inputs["W"].default_value = 2.0
    _link(tree, coords.outputs["Object"], scale.inputs[0])
    _link(tree, scale.outputs["Vector"], snap.inputs[0])
    _link(tree, snap.outputs["Vector"], noise.inputs["Vector"])
    _link(tree, noise.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def magic(tree):
    """The Magic texture on Object coordinates, depth 3, into the base colour."""
    coords, texture = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexMagic")
    texture.turbulence_depth = 3
    texture.inputs["Scale"].default_value = 1.3
    texture.inputs["Distortion"].default_value = 1.6
    _link(tree, coords.outputs["Object"], texture.inputs["Vector"])
    _link(tree, texture.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def _curve(curve, points):
    """Set a CurveMap's points to `points` [(x, y), ...] (it keeps at least two)."""
    while len(curve.points) > 2:
        curve.points.remove(curve.points[-1])
    curve.points[0].location, curve.points[1].location = points[0], points[-1]
    for x, y in points[1:-1]:
        curve.points.new(x, y)


def rgb_curves(tree):
    """Object coordinates scaled into [-0.1, 1.1] through RGB Curves: an S on the combined curve
    (C), red lifted, blue inverted, extrapolated past the ends, at Factor 0.85."""
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (0.3, 0.22, 0.3)
    mapping.inputs["Location"].default_value = (0.5, 0.45, 0.6)
    curves = tree.nodes.new("ShaderNodeRGBCurve")
    curves.inputs["Fac"].default_value = 0.85
    m = curves.mapping
    _curve(m.curves[3], [(0.0, 0.0), (0.3, 0.12), (0.7, 0.86), (1.0, 1.0)])
    _curve(m.curves[0], [(0.0, 0.2), (0.5, 0.7), (1.0, 0.9)])
    _curve(m.curves[2], [(0.0, 0.95), (1.0, 0.05)])
    m.update()
    _link(tree, coords.outputs["Object"], mapping.inputs["Vector"])
    _link(tree, mapping.outputs["Vector"], curves.inputs["Color"])
    _link(tree, curves.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def float_curve(tree):
    """The object's y scaled into [-0.2, 1.2] through a Float Curve held flat past its ends
    (Extend: Horizontal), into the red and blue of the base colour."""
    coords, separate = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeSeparateXYZ")
    scale = tree.nodes.new("ShaderNodeMath")
    scale.operation = 'MULTIPLY_ADD'
    scale.inputs[1].default_value, scale.inputs[2].default_value = 0.35, 0.5
    curve = tree.nodes.new("ShaderNodeFloatCurve")
    _curve(curve.mapping.curves[0], [(0.0, 0.85), (0.35, 0.15), (1.0, 0.6)])
    curve.mapping.extend = 'HORIZONTAL'
    curve.mapping.update()
    combine = tree.nodes.new("ShaderNodeCombineColor")
    combine.inputs["Green"].default_value = 0.35
    _link(tree, coords.outputs["Object"], separate.inputs["Vector"])
    _link(tree, separate.outputs["Y"], scale.inputs[0])
    _link(tree, scale.outputs["Value"], curve.inputs["Value"])
    _link(tree, curve.outputs["Value"], combine.inputs["Red"])
    _link(tree, curve.outputs["Value"], combine.inputs["Blue"])
    _link(tree, combine.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def vector_curves(tree):
    """Object coordinates through Vector Curves (x bent up, y bent down, z as it is)."""
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (0.2, 0.2, 0.2)
    mapping.inputs["Location"].default_value = (0.4, 0.5, 0.3)
    curves = tree.nodes.new("ShaderNodeVectorCurve")
    _curve(curves.mapping.curves[0], [(-1.0, -1.0), (0.5, 0.9), (1.0, 1.0)])
    _curve(curves.mapping.curves[1], [(-1.0, -1.0), (0.3, 0.05), (1.0, 1.0)])
    curves.mapping.update()
    _link(tree, coords.outputs["Object"], mapping.inputs["Vector"])
    _link(tree, mapping.outputs["Vector"], curves.inputs["Vector"])
    _link(tree, curves.outputs["Vector"], _bsdf(tree).inputs["Base Color"])


def noise_ridged_2d(tree):
    """2D ridged multifractal Noise on UV (4 octaves, offset 1, gain 2) through a ramp."""
    coords, texture = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexNoise")
    texture.noise_dimensions, texture.noise_type = '2D', 'RIDGED_MULTIFRACTAL'
    texture.inputs["Scale"].default_value, texture.inputs["Detail"].default_value = 3.0, 4.0
    texture.inputs["Offset"].default_value, texture.inputs["Gain"].default_value = 1.0, 2.0
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[1].position = 0.9
    ramp.color_ramp.elements[0].color = (0.05, 0.2, 0.1, 1.0)
    _link(tree, coords.outputs["UV"], texture.inputs["Vector"])
    _link(tree, texture.outputs["Fac"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def noise_terrain(tree):
    """3D hetero terrain Noise on Object coordinates, distorted, 2.5 octaves, its Fac scaled down
    into the base colour's green and blue."""
    coords, texture = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexNoise")
    texture.noise_type = 'HETERO_TERRAIN'
    texture.inputs["Scale"].default_value, texture.inputs["Detail"].default_value = 1.2, 2.5
    texture.inputs["Offset"].default_value, texture.inputs["Distortion"].default_value = 0.4, 0.3
    scale, combine = tree.nodes.new("ShaderNodeMath"), tree.nodes.new("ShaderNodeCombineColor")
    scale.operation, scale.inputs[1].default_value = 'MULTIPLY', 0.35
    combine.inputs["Red"].default_value = 0.3
    _link(tree, coords.outputs["Object"], texture.inputs["Vector"])
    _link(tree, texture.outputs["Fac"], scale.inputs[0])
    _link(tree, scale.outputs["Value"], combine.inputs["Green"])
    _link(tree, scale.outputs["Value"], combine.inputs["Blue"])
    _link(tree, combine.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def noise_hybrid(tree):
    """3D hybrid multifractal Noise's Color (seeded channels) on Generated coordinates."""
    texture = tree.nodes.new("ShaderNodeTexNoise")
    texture.noise_type = 'HYBRID_MULTIFRACTAL'
    texture.inputs["Scale"].default_value, texture.inputs["Detail"].default_value = 2.0, 3.3
    texture.inputs["Offset"].default_value, texture.inputs["Gain"].default_value = 0.3, 1.5
    scale = tree.nodes.new("ShaderNodeVectorMath")
    scale.operation = 'SCALE'
    scale.inputs["Scale"].default_value = 0.5
    _link(tree, texture.outputs["Color"], scale.inputs[0])
    _link(tree, scale.outputs["Vector"], _bsdf(tree).inputs["Base Color"])


def _half_plus_half(tree, vector):
    """0.5 · vector + 0.5, the Vector Math node's output."""
    math = tree.nodes.new("ShaderNodeVectorMath")
    math.operation = 'MULTIPLY_ADD'
    math.inputs[1].default_value, math.inputs[2].default_value = (0.5,) * 3, (0.5,) * 3
    _link(tree, vector, math.inputs[0])
    return math.outputs["Vector"]


def geometry_normal(tree):
    """Geometry's Normal (smooth, world space) as a colour on the sphere."""
    geometry = tree.nodes.new("ShaderNodeNewGeometry")
    _link(tree, _half_plus_half(tree, geometry.outputs["Normal"]), _bsdf(tree).inputs["Base Color"])


def geometry_incoming(tree):
    """Geometry's Incoming (towards the viewer) and True Normal, multiplied, as a colour."""
    geometry, mix = tree.nodes.new("ShaderNodeNewGeometry"), tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type, mix.inputs["Factor"].default_value = 'RGBA', 'MULTIPLY', 1.0
    _link(tree, _half_plus_half(tree, geometry.outputs["Incoming"]), mix.inputs["A"])
    _link(tree, _half_plus_half(tree, geometry.outputs["True Normal"]), mix.inputs["B"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


def geometry_position(tree):
    """Geometry's Position (world) through sines: bands that do not turn with the plane."""
    geometry, scale = tree.nodes.new("ShaderNodeNewGeometry"), tree.nodes.new("ShaderNodeVectorMath")
    scale.operation, scale.inputs[1].default_value = 'MULTIPLY', (1.5, 2.2, 1.0)
    sine = tree.nodes.new("ShaderNodeVectorMath")
    sine.operation = 'SINE'
    _link(tree, geometry.outputs["Position"], scale.inputs[0])
    _link(tree, scale.outputs["Vector"], sine.inputs[0])
    _link(tree, _half_plus_half(tree, sine.outputs["Vector"]), _bsdf(tree).inputs["Base Color"])


def rotated_checker(tree):
    """A checker on Object coordinates turned by Vector Rotate (an axis and angle about a
    centre), inverted, then by an XYZ Euler."""
    coords, first, second = (tree.nodes.new(k) for k in ("ShaderNodeTexCoord", "ShaderNodeVectorRotate",
                                                         "ShaderNodeVectorRotate"))
    first.invert = True
    first.inputs["Axis"].default_value = (0.3, 0.5, 1.0)
    first.inputs["Angle"].default_value = 0.7
    first.inputs["Center"].default_value = (0.4, -0.2, 0.0)
    second.rotation_type = 'EULER_XYZ'
    second.inputs["Rotation"].default_value = (0.2, -0.3, 0.5)
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 1.6
    _link(tree, coords.outputs["Object"], first.inputs["Vector"])
    _link(tree, first.outputs["Vector"], second.inputs["Vector"])
    _link(tree, second.outputs["Vector"], checker.inputs["Vector"])
    _link(tree, checker.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def vector_map_range(tree):
    """Map Range on vectors, Smoother Step, Object coordinates into a colour range."""
    coords, remap = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapRange")
    remap.data_type, remap.interpolation_type = 'FLOAT_VECTOR', 'SMOOTHERSTEP'
    sockets = {s.identifier: s for s in remap.inputs}
    sockets["From_Min_FLOAT3"].default_value = (-1.5, -1.0, -1.0)
    sockets["From_Max_FLOAT3"].default_value = (1.5, 1.2, 1.0)
    sockets["To_Min_FLOAT3"].default_value = (0.9, 0.1, 0.3)
    sockets["To_Max_FLOAT3"].default_value = (0.1, 0.8, 0.3)
    _link(tree, coords.outputs["Object"], sockets["Vector"])
    _link(tree, remap.outputs["Vector"], _bsdf(tree).inputs["Base Color"])


def noise_4d(tree):
    """4D fBm Noise (W 1.7) on Object coordinates, its Color, and a 1D ridged Noise of the UV's u
    (through W) multiplying it."""
    coords, texture = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexNoise")
    texture.noise_dimensions = '4D'
    texture.inputs["W"].default_value, texture.inputs["Scale"].default_value = 1.7, 1.4
    texture.inputs["Detail"].default_value = 2.5
    line, separate = tree.nodes.new("ShaderNodeTexNoise"), tree.nodes.new("ShaderNodeSeparateXYZ")
    line.noise_dimensions, line.noise_type = '1D', 'RIDGED_MULTIFRACTAL'
    line.inputs["Scale"].default_value, line.inputs["Detail"].default_value = 4.0, 3.0
    line.inputs["Offset"].default_value = 1.0
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type, mix.inputs["Factor"].default_value = 'RGBA', 'MULTIPLY', 0.6
    _link(tree, coords.outputs["Object"], texture.inputs["Vector"])
    _link(tree, coords.outputs["UV"], separate.inputs["Vector"])
    _link(tree, separate.outputs["X"], line.inputs["W"])
    _link(tree, texture.outputs["Color"], mix.inputs["A"])
    _link(tree, line.outputs["Color"], mix.inputs["B"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


def voronoi_cells(tree):
    """3D Voronoi F1 on Object coordinates: each cell's colour."""
    coords, texture = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeTexVoronoi")
    texture.inputs["Scale"].default_value = 2.5
    texture.inputs["Randomness"].default_value = 0.85
    _link(tree, coords.outputs["Object"], texture.inputs["Vector"])
    _link(tree, texture.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def voronoi_smooth(tree):
    """3D Smooth F1 over 1.5 octaves, normalized, its Distance through a ramp, on Generated
    coordinates (the texture's default)."""
    texture, ramp = tree.nodes.new("ShaderNodeTexVoronoi"), tree.nodes.new("ShaderNodeValToRGB")
    texture.feature, texture.normalize = 'SMOOTH_F1', True
    texture.inputs["Scale"].default_value, texture.inputs["Detail"].default_value = 3.0, 1.5
    texture.inputs["Smoothness"].default_value = 0.7
    ramp.color_ramp.elements[0].color = (0.6, 0.15, 0.05, 1.0)
    ramp.color_ramp.elements[1].color = (0.1, 0.5, 0.8, 1.0)
    _link(tree, texture.outputs["Distance"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], _bsdf(tree).inputs["Base Color"])


def voronoi_edges(tree):
    """2D Voronoi Distance to Edge under a Manhattan F2's colour: cracks between tiles."""
    coords = tree.nodes.new("ShaderNodeTexCoord")
    edges, tiles = tree.nodes.new("ShaderNodeTexVoronoi"), tree.nodes.new("ShaderNodeTexVoronoi")
    edges.voronoi_dimensions, edges.feature = '2D', 'DISTANCE_TO_EDGE'
    tiles.voronoi_dimensions, tiles.feature, tiles.distance = '2D', 'F2', 'MANHATTAN'
    for t in (edges, tiles):
        t.inputs["Scale"].default_value = 1.8
    ramp, mix = tree.nodes.new("ShaderNodeValToRGB"), tree.nodes.new("ShaderNodeMix")
    ramp.color_ramp.elements[0].position, ramp.color_ramp.elements[1].position = 0.0, 0.12
    mix.data_type, mix.blend_type = 'RGBA', 'MULTIPLY'
    mix.inputs["Factor"].default_value = 1.0
    for t in (edges, tiles):
        _link(tree, coords.outputs["UV"], t.inputs["Vector"])
    _link(tree, edges.outputs["Distance"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], mix.inputs["A"])
    _link(tree, tiles.outputs["Color"], mix.inputs["B"])
    _link(tree, mix.outputs["Result"], _bsdf(tree).inputs["Base Color"])


# (graph, shape, relMSE bound of Diffuse Color at the DEFAULT preset), about twice what was
# measured (3.1e-4, 2.1e-3, 3.1e-4, 2.5e-4, 4.6e-4): what is left is the edges' antialiasing
# (bricks: the mortar lines, a pixel wide) and Cycles' 32 samples.
CASES = {
    "checker_ramp": (checker_ramp, "plane", 6e-4),
    "bricks": (bricks, "plane", 4e-3),
    "math_chain": (math_chain, "plane", 6e-4),
    "image_graded": (image_graded, "plane", 5e-4),
    "facing": (facing, "sphere", 9e-4),
    "mixed_shaders": (mixed_shaders, "plane", 4e-3),
    # Measured 4.3e-5 and (Glossy Color, most of it at the silhouette) 8.3e-4 (1.0e-3 and 1.5e-3
    # before Glossy Color was Cycles' albedo estimate).
    "fresnel_mix": (fresnel_mix, "sphere", 3e-3, ("Diffuse Color", "Glossy Color")),
    # Measured 5.0e-4 and 2.2e-3 (Combined: the lobes' multiscatter compensation is taken at the
    # roughness map's average). Glossy Color is left out: 5.6e-3, its albedo estimate's tables
    # also read at the map's average roughness.
    "pbr_maps": (pbr_maps, "plane", 5e-3, ("Diffuse Color", "Combined")),
    # Measured 3.2e-4; the flat plane would be 30 times as far (test below).
    "ridges": (ridges, "plane", 1e-3, ("Combined",)),
    # Measured 3.0e-4. On the UV sphere 2.1e-2 (1.1e-4 without the map): most pixels agree
    # within 1 %, but a band along the terminator is lit where Cycles' is dark (issue 20's note).
    "normal_mapped": (normal_mapped, "plane", 1e-3, ("Combined",)),
    "noise": (noise, "plane", 1e-3, ("Diffuse Color",)),
    "waves": (waves, "plane", 1e-3, ("Diffuse Color",)),   # measured 2.5e-4
    # Measured 7.6e-4: the tiles' colours are Cycles' to the bit, what is left is their edges
    # (72 % of the pixels within 0.01; mirrored, 3.0).
    "white_noise_tiles": (white_noise_tiles, "plane", 3e-3, ("Diffuse Color",)),
    "magic": (magic, "plane", 2e-3, ("Diffuse Color",)),   # measured 7.5e-4 (mirrored: 5.0)
    "emissive_checker": (emissive_checker, "plane", 2.5e-3, ("Emission",)),   # measured 1.1e-3
    # Measured 3.1e-4, 2.6e-4, 3.1e-4 (the last 1.96e-2 before the base colour was clamped at 0
    # as Cycles clamps it: its curve dips below 0).
    # Measured 5.0e-4, 1.0e-4, 6.0e-5.
    # Measured 8.7e-4 (the checker's edges), 2.2e-4, 3.0e-4, 1.0e-4, 2.5e-4.
    "rotated_checker": (rotated_checker, "plane", 4e-3, ("Diffuse Color",)),
    "vector_map_range": (vector_map_range, "plane", 1e-3, ("Diffuse Color",)),
    "geometry_normal": (geometry_normal, "sphere", 1e-3, ("Diffuse Color",)),
    "geometry_incoming": (geometry_incoming, "sphere", 1e-3, ("Diffuse Color",)),
    "geometry_position": (geometry_position, "plane", 1e-3, ("Diffuse Color",)),
    # Measured 4D fBm alone 5.7e-4, 1D fBm of the UV's u alone 5.8e-4.
    "noise_4d": (noise_4d, "plane", 1e-3, ("Diffuse Color",)),
    "noise_ridged_2d": (noise_ridged_2d, "plane", 1e-3, ("Diffuse Color",)),
    "noise_terrain": (noise_terrain, "plane", 1e-3, ("Diffuse Color",)),
    "noise_hybrid": (noise_hybrid, "plane", 1e-3, ("Diffuse Color",)),
    # Measured 1.1e-3 (the cells' colours Cycles' to the bit; their edges antialiased), 1.4e-4, 5.4e-4.
    "voronoi_cells": (voronoi_cells, "plane", 3e-3, ("Diffuse Color",)),
    "voronoi_smooth": (voronoi_smooth, "plane", 1e-3, ("Diffuse Color",)),
    "voronoi_edges": (voronoi_edges, "plane", 3e-3, ("Diffuse Color",)),
    "rgb_curves": (rgb_curves, "plane", 1e-3, ("Diffuse Color",)),
    "float_curve": (float_curve, "plane", 1e-3, ("Diffuse Color",)),
    "vector_curves": (vector_curves, "plane", 1e-3, ("Diffuse Color",)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_node_graph_albedo_matches_cycles(name, tmp_path):
    build, shape, bound, *compared = CASES[name]
    compared = compared[0] if compared else ("Diffuse Color",)
    scene, tree = _scene(shape)
    build(tree)
    ref = render_cycles(scene, 32, str(tmp_path / "ref.exr"), passes=list(compared), max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='PREVIEW')
    assert not any("read as a constant" in w or "not supported" in w or "average " in w and "used" in w
                   for w in engine.last_render.get("warnings", [])), engine.last_render.get("warnings")
    for pass_name in compared:
        a, b = ours[pass_name][..., :3], ref[pass_name][..., :3]
        covered = b.max(axis=-1) > 0.0
        assert covered.mean() > 0.3
        error = rel_mse(a, b)
        assert error < bound, (name, pass_name, error)
        # The pattern is there: the albedo varies across the surface as much in ours as in Cycles'.
        assert np.std(a[covered], axis=0).mean() == pytest.approx(np.std(b[covered], axis=0).mean(), rel=0.12)


def test_a_mirrored_pattern_would_fail_the_bound(tmp_path):
    """The comparison sees orientation: Cycles' checker-ramp image against ours flipped left to
    right is far outside the bound the case holds."""
    scene, tree = _scene()
    checker_ramp(tree)
    ref = render_cycles(scene, 32, str(tmp_path / "ref.exr"), passes=["Diffuse Color"], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='PREVIEW')
    assert rel_mse(ours["Diffuse Color"][:, ::-1, :3], ref["Diffuse Color"][..., :3]) > 20 * CASES["checker_ramp"][2]


def test_bump_is_what_brings_the_ridges(tmp_path):
    """Without its Bump (strength 0) our plane is far outside the bound the ridges case holds
    against Cycles' bumped one: the comparison sees the normals."""
    scene, tree = _scene()
    ridges(tree)
    ref = render_cycles(scene, 32, str(tmp_path / "ref.exr"), passes=[], max_bounces=0)
    tree.nodes["Bump"].inputs["Strength"].default_value = 0.0
    scene.gi_addon.indirect_light = False
    flat = render_passes(scene, preset='PREVIEW')
    assert rel_mse(flat["Combined"][..., :3], ref["Combined"][..., :3]) > 10 * CASES["ridges"][2]


def test_the_normal_map_is_what_brings_the_waves(tmp_path):
    scene, tree = _scene()
    normal_mapped(tree)
    ref = render_cycles(scene, 32, str(tmp_path / "ref.exr"), passes=[], max_bounces=0)
    tree.nodes["Normal Map"].inputs["Strength"].default_value = 0.0
    scene.gi_addon.indirect_light = False
    flat = render_passes(scene, preset='PREVIEW')
    assert rel_mse(flat["Combined"][..., :3], ref["Combined"][..., :3]) > 10 * CASES["normal_mapped"][2]


def test_tangents_are_exported_only_for_tangent_space_normal_maps():
    scene, tree = _scene()
    assert _export().tangents is None
    normal_mapped(tree)
    exported = _export()
    assert exported.tangents is not None and exported.tangents.shape == (exported.triangle_count, 3, 4)
    assert exported.materials[1].needs_tangents
    # The plane's MikkTSpace tangent is its UV's u direction in object space, sign +1.
    np.testing.assert_allclose(exported.tangents[0, :, :3], [[1.0, 0.0, 0.0]] * 3, atol=1e-5)
    np.testing.assert_allclose(exported.tangents[0, :, 3], 1.0)


def _export():
    return export_scene(bpy.context.evaluated_depsgraph_get())


def test_unsupported_node_keeps_the_constant_and_names_the_node():
    scene, tree = _scene()
    gabor = tree.nodes.new("ShaderNodeTexGabor")
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    _link(tree, gabor.outputs["Value"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], _bsdf(tree).inputs["Base Color"])
    exported = _export()
    material = exported.materials[1]
    assert material.diffuse_texture == -1
    np.testing.assert_allclose(material.diffuse_color, [0.8, 0.8, 0.8], atol=1e-6)
    assert any("Gabor Texture" in w and "not supported" in w and "'Base Color'" in w
               for w in exported.warnings), exported.warnings


def test_a_roughness_map_is_kept_per_sample_with_its_average_for_the_tables():
    scene, tree = _scene()
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Color1"].default_value = (0.9, 0.9, 0.9, 1.0)
    checker.inputs["Color2"].default_value = (0.1, 0.1, 0.1, 1.0)
    _link(tree, checker.outputs["Fac"], _bsdf(tree).inputs["Roughness"])
    exported = _export()
    lobe = exported.materials[1].lobes[0]
    assert lobe.roughness == pytest.approx(0.5, abs=0.03)     # half the cells are 1
    assert lobe.roughness_texture >= PATTERN_BASE
    assert not any("'Roughness'" in w for w in exported.warnings), exported.warnings


def test_a_constant_ramps_step_falls_on_the_pixel_cycles_puts_it(tmp_path):
    """Cycles bakes a Color Ramp into 257 entries at i/256: a Constant ramp stepping at 0.3, read
    across a gradient of 0.29…0.31 over 96 pixels, steps at f = 77/256, 5 pixels before where a
    256-entry table at i/255 would put it (77/255)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=2)
    material = bpy.data.materials.new("ramp")
    bpy.context.object.data.materials.append(material)
    tree = material.node_tree
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.data.type, cam.data.ortho_scale = (0.0, 0.0, 3.0), 'ORTHO', 2.0
    scene.camera = cam
    scene.collection.objects.link(bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN')))
    scene.render.resolution_x, scene.render.resolution_y = 96, 8
    coords, separate = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeSeparateXYZ")
    math, ramp = tree.nodes.new("ShaderNodeMath"), tree.nodes.new("ShaderNodeValToRGB")
    math.operation = 'MULTIPLY_ADD'
    math.inputs[1].default_value, math.inputs[2].default_value = 0.01, 0.3
    ramp.color_ramp.interpolation = 'CONSTANT'
    ramp.color_ramp.elements[0].color, ramp.color_ramp.elements[1].color = (0.1, 0.1, 0.1, 1.0), (0.9, 0.9, 0.9, 1.0)
    ramp.color_ramp.elements[1].position = 0.3
    _link(tree, coords.outputs["Object"], separate.inputs["Vector"])
    _link(tree, separate.outputs["X"], math.inputs[0])
    _link(tree, math.outputs["Value"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], _bsdf(tree).inputs["Base Color"])
    ref = render_cycles(scene, 16, str(tmp_path / "ref.exr"), passes=["Diffuse Color"], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='PREVIEW')
    step = lambda passes: int(np.argmax(passes["Diffuse Color"][4, :, 0] > 0.5))
    assert step(ours) == step(ref) == 52


def test_a_4d_voronoi_is_named_as_not_supported_and_keeps_the_constant():
    scene, tree = _scene()
    voronoi = tree.nodes.new("ShaderNodeTexVoronoi")
    voronoi.voronoi_dimensions = '4D'
    _link(tree, voronoi.outputs["Color"], _bsdf(tree).inputs["Base Color"])
    exported = _export()
    assert exported.materials[1].diffuse_texture == -1
    assert any("Voronoi Texture" in w and "4D is not supported" in w for w in exported.warnings), exported.warnings


def _object_info_scene(output: str):
    """Three named planes (pass indices 3–5, colours and alphas of their own) and a row of five
    geometry-node instances of a small plane, each lit by Emission = Object Info's `output`
    (a float output in red, Random also scaled into green), seen from above."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    material = bpy.data.materials.new("info")
    material.pass_index = 7
    tree = material.node_tree
    for node in list(tree.nodes):
        tree.nodes.remove(node)
    info, emission = tree.nodes.new("ShaderNodeObjectInfo"), tree.nodes.new("ShaderNodeEmission")
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    if info.outputs[output].type == 'VALUE':
        combine = tree.nodes.new("ShaderNodeCombineColor")
        _link(tree, info.outputs[output], combine.inputs["Red"])
        _link(tree, info.outputs["Material Index"], combine.inputs["Blue"])
        _link(tree, combine.outputs["Color"], emission.inputs["Color"])
    else:
        _link(tree, info.outputs[output], emission.inputs["Color"])
    _link(tree, emission.outputs["Emission"], out.inputs["Surface"])
    quad = [(-0.3, -0.3, 0.0), (0.3, -0.3, 0.0), (0.3, 0.3, 0.0), (-0.3, 0.3, 0.0)]
    for i, name in enumerate(("Alpha", "Beta", "Gamma")):
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(quad, [], [(0, 1, 2, 3)])
        mesh.materials.append(material)
        obj = bpy.data.objects.new(name, mesh)
        scene.collection.objects.link(obj)
        obj.location, obj.pass_index = (i - 1.0, 0.5, 0.2 * i), i + 3
        obj.color = (0.2 + 0.3 * i, 0.9 - 0.25 * i, 0.4, 0.25 * (i + 1))
    tile = bpy.data.meshes.new("tile")
    tile.from_pydata([(x * 0.5, y * 0.5, z) for x, y, z in quad], [], [(0, 1, 2, 3)])
    tile.materials.append(material)
    holder = bpy.data.objects.new("Holder", bpy.data.meshes.new("Holder"))
    scene.collection.objects.link(holder)
    source = bpy.data.objects.new("Tile", tile)
    source.pass_index = 9
    nodes = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    nodes.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    line = nodes.nodes.new("GeometryNodeMeshLine")
    line.inputs["Count"].default_value = 5
    line.inputs["Start Location"].default_value = (-1.2, -0.6, 0.0)
    line.inputs["Offset"].default_value = (0.6, 0.0, 0.0)
    tile_info = nodes.nodes.new("GeometryNodeObjectInfo")
    tile_info.inputs["Object"].default_value = source
    scatter = nodes.nodes.new("GeometryNodeInstanceOnPoints")
    group_out = nodes.nodes.new("NodeGroupOutput")
    nodes.links.new(line.outputs["Mesh"], scatter.inputs["Points"])
    nodes.links.new(tile_info.outputs["Geometry"], scatter.inputs["Instance"])
    nodes.links.new(scatter.outputs["Instances"], group_out.inputs["Geometry"])
    holder.modifiers.new("Scatter", "NODES").node_group = nodes
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.data.type, cam.data.ortho_scale = (0.0, 0.0, 3.0), 'ORTHO', 3.4
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 136, 80
    return scene


@pytest.mark.parametrize("output", ["Random", "Color", "Location", "Object Index", "Alpha"])
def test_object_info_gives_each_object_and_instance_cycles_value(output, tmp_path):
    """Object Info of three planes and five geometry-node instances, their Emission against
    Cycles': Random is Cycles' hash of a real object's name and an instance's random id,
    Color and Alpha the object's colour, Location its origin, Object Index its pass index and
    Material Index the material's."""
    scene = _object_info_scene(output)
    ref = render_cycles(scene, 4, str(tmp_path / "ref.exr"), passes=["Emission"], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='DRAFT')
    a, b = ours["Emission"][..., :3], ref["Emission"][..., :3]
    # Pixels well inside a plane or a tile: both images constant over the pixels two either side
    # (edges are antialiased differently: Cycles' 4 samples, our filter).
    inside = np.zeros(b.shape[:2], bool)
    inside[3:-3, 3:-3] = True
    for image in (a, b):
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                inside &= np.all(np.abs(np.roll(image, (dy, dx), axis=(0, 1)) - image) <= 1e-6 + 1e-5 * np.abs(image), axis=-1)
    assert inside.sum() > 400
    values = {tuple(v) for v in np.round(b[inside], 4)}
    assert len(values) >= (8 if output in ("Random", "Location") else 3), values
    np.testing.assert_allclose(a[inside], b[inside], rtol=1e-5, atol=1e-6)


def test_blackbody_colours_are_cycles_within_a_percent_from_3000_to_11000_kelvin(tmp_path):
    """Emission coloured by Blackbody at eleven temperatures, against Cycles (which evaluates a
    fit of the same curve): each channel within 1 % of the colour's largest from 3000 K to
    11000 K, 2 % at 2000 K, within 7 % at 1000-1500 K (a deep red glow); past 12000 K both hold the 12000 K colour; below
    800 K Cycles returns a constant red of its own (5.41), ours the 800 K colour (4.86)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    temperatures = [600, 1000, 1500, 2000, 3000, 4000, 5000, 6500, 8000, 11000, 15000]
    quad = [(-0.45, -0.45, 0.0), (0.45, -0.45, 0.0), (0.45, 0.45, 0.0), (-0.45, 0.45, 0.0)]
    for i, kelvin in enumerate(temperatures):
        material = bpy.data.materials.new(f"{kelvin} K")
        tree = material.node_tree
        for node in list(tree.nodes):
            tree.nodes.remove(node)
        blackbody, emission = tree.nodes.new("ShaderNodeBlackbody"), tree.nodes.new("ShaderNodeEmission")
        out = tree.nodes.new("ShaderNodeOutputMaterial")
        blackbody.inputs["Temperature"].default_value = kelvin
        _link(tree, blackbody.outputs["Color"], emission.inputs["Color"])
        _link(tree, emission.outputs["Emission"], out.inputs["Surface"])
        mesh = bpy.data.meshes.new(f"{kelvin}")
        mesh.from_pydata(quad, [], [(0, 1, 2, 3)])
        mesh.materials.append(material)
        obj = bpy.data.objects.new(f"{kelvin}", mesh)
        obj.location = (i - 5.0, 0.0, 0.0)
        scene.collection.objects.link(obj)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.data.type, cam.data.ortho_scale = (0.0, 0.0, 3.0), 'ORTHO', 11.0
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 110, 10
    ref = render_cycles(scene, 1, str(tmp_path / "ref.exr"), passes=["Emission"], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='DRAFT')
    for i, kelvin in enumerate(temperatures):
        a, b = ours["Emission"][5, 5 + 10 * i, :3], ref["Emission"][5, 5 + 10 * i, :3]
        tolerance = 0.01 if 3000 <= kelvin <= 11000 else 0.02 if 2000 <= kelvin <= 11000 else \
            0.07 if kelvin >= 800 else 0.12
        assert np.abs(a - b).max() <= tolerance * b.max(), (kelvin, a, b)


def test_the_base_colour_is_clamped_as_cycles_clamps_it():
    """Cycles takes max(base colour, 0) for the diffuse and min(that, 1) for a metal's F0 (svm
    closure.h): a node-driven base colour from -0.6 to 2.4 is clamped likewise, per sample (the
    vector_curves case, whose curve dips below 0, was 1.96e-2 against Cycles without it)."""
    from gi_addon.core import patterns
    scene, tree = _scene()
    coords, math = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeVectorMath")
    math.operation = 'MULTIPLY_ADD'
    math.inputs[1].default_value, math.inputs[2].default_value = (0.75,) * 3, (0.9,) * 3
    _link(tree, coords.outputs["Object"], math.inputs[0])
    _link(tree, math.outputs["Vector"], _bsdf(tree).inputs["Base Color"])
    _bsdf(tree).inputs["Metallic"].default_value = 0.5
    exported = _export()
    material = next(m for m in exported.materials if m.name == "nodes")
    metal = [lobe for lobe in material.lobes if lobe.texture >= PATTERN_BASE]
    assert len(metal) == 1, ([m.name for m in exported.materials], material.lobes, exported.warnings)
    metal = metal[0]
    rng = np.random.default_rng(3)
    n = 4000
    where = patterns.Where(rng.uniform(0, 1, (n, 2)), rng.uniform(-2, 2, (n, 3)), np.tile([0.0, 0.0, 1.0], (n, 1)),
                           np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros(n, np.int64))
    value = lambda index: patterns.texture_rgb(exported.images, exported.patterns, np.full(n, index),
                                               where, exported.objects)
    diffuse, f0 = value(material.diffuse_texture), value(metal.texture)
    assert diffuse.min() == 0.0 and diffuse.max() > 1.5 and f0.min() == 0.0 and f0.max() == 1.0
    assert (diffuse == 0.0).mean() > 0.05 and (f0 == 1.0).mean() > 0.2


def test_materials_with_the_same_graph_share_one_program():
    scene, tree = _scene()
    bricks(tree)
    first = bpy.context.scene.objects["Plane"]
    copy = first.copy()
    copy.data = first.data.copy()
    copy.data.materials[0] = first.data.materials[0].copy()
    copy.location.x += 5.0
    scene.collection.objects.link(copy)
    exported = _export()
    textures = {m.diffuse_texture for m in exported.materials[1:]}
    assert len(exported.materials) == 3 and textures == {PATTERN_BASE}
    assert len(exported.patterns) == 1


def test_generated_coordinates_come_from_the_mesh_texture_space():
    """Generated = (p − texspace location) / (2 · size) + ½ (Cycles mesh_texture_space): the
    plane's corners at 0 and 1."""
    scene, tree = _scene()
    exported = _export()
    plane = exported.objects[0]
    scale, offset = plane.generated
    corner = np.array([2.0, -2.0, 0.0]) * scale + offset
    np.testing.assert_allclose(corner[:2], [1.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("is_float", [True, False])
@pytest.mark.parametrize("mode", ["STRAIGHT", "CHANNEL_PACKED"])
@pytest.mark.parametrize("alpha_used", [False, True])
def test_image_alpha_associated_as_cycles(tmp_path, is_float, mode, alpha_used):
    """An image of colour (0.6, 0.3, 0.2), alpha 0.5 as emission: Cycles premultiplies a float
    image's colour (Blender stores it so) and a byte image's stored values, and divides by alpha
    again for a node whose Alpha output is used; Channel Packed keeps the colour (Emission pass
    at the plane's centre, within 0.2 %)."""
    scene, tree = _scene()
    image = bpy.data.images.new("half", 4, 4, alpha=True, float_buffer=is_float)
    pixels = np.tile(np.array([0.6, 0.3, 0.2, 0.5], np.float32), (16, 1))
    image.pixels.foreach_set(pixels.ravel())
    image.pack()
    image.alpha_mode = mode
    node, emission = tree.nodes.new("ShaderNodeTexImage"), tree.nodes.new("ShaderNodeEmission")
    node.image = image
    _link(tree, node.outputs["Color"], emission.inputs["Color"])
    _link(tree, emission.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    if alpha_used:
        add = tree.nodes.new("ShaderNodeMath")
        add.inputs[1].default_value = 0.5          # strength = alpha + 0.5 = 1
        _link(tree, node.outputs["Alpha"], add.inputs[0])
        _link(tree, add.outputs[0], emission.inputs["Strength"])
    ref = render_cycles(scene, 4, str(tmp_path / "ref.exr"), passes=["Emission"], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='DRAFT')
    y, x = SIZE[1] // 2, SIZE[0] // 2
    np.testing.assert_allclose(ours["Emission"][y, x, :3], ref["Emission"][y, x, :3], rtol=2e-3, atol=1e-4)
    if mode == "STRAIGHT" and not alpha_used:
        # Premultiplied: darker than the straight colour would be.
        assert ref["Emission"][y, x, 0] < 0.9 * (0.6 if is_float else 0.3185)


def test_a_material_of_500_nodes_renders_its_value():
    """A chain of 500 Math nodes (each adding 0.001 to what comes before) into the base colour:
    one program, compiled and evaluated, the albedo 0.5 + 0.1 as the chain sums it."""
    scene, tree = _scene()
    value = tree.nodes.new("ShaderNodeValue")
    value.outputs[0].default_value = 0.1
    last = value.outputs[0]
    for i in range(500):
        add = tree.nodes.new("ShaderNodeMath")
        add.inputs[1].default_value = 0.001
        _link(tree, last, add.inputs[0])
        last = add.outputs[0]
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    _link(tree, last, diffuse.inputs["Color"])
    _link(tree, diffuse.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='DRAFT')
    albedo = ours["Diffuse Color"][SIZE[1] // 2, SIZE[0] // 2, :3]
    np.testing.assert_allclose(albedo, 0.6, rtol=1e-3)
    assert not engine.last_render.get("warnings")


@pytest.mark.parametrize("strength", [0.0, 100.0])
def test_bump_at_extreme_strengths_stays_finite(strength):
    scene, tree = _scene()
    ridges(tree)
    tree.nodes["Bump"].inputs["Strength"].default_value = strength
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='DRAFT')
    assert np.isfinite(ours["Combined"]).all() and ours["Combined"][..., :3].max() > 0.1


def test_a_normal_map_of_zero_vectors_keeps_the_mesh_normal():
    """Colour (0.5, 0.5, 0.5) is the zero vector: the node falls back to the shading normal, as
    Cycles' does, so the plane shades as it would without it."""
    scene, tree = _scene()
    normal_map = tree.nodes.new("ShaderNodeNormalMap")
    normal_map.space = 'OBJECT'
    normal_map.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    _link(tree, normal_map.outputs["Normal"], _bsdf(tree).inputs["Normal"])
    scene.gi_addon.indirect_light = False
    mapped = render_passes(scene, preset='DRAFT')["Combined"][..., :3]
    tree.links.remove(_bsdf(tree).inputs["Normal"].links[0])
    plain = render_passes(scene, preset='DRAFT')["Combined"][..., :3]
    assert np.isfinite(mapped).all()
    np.testing.assert_allclose(mapped, plain, atol=1e-4)


def test_a_ramp_with_nan_colours_reads_them_as_zero():
    scene, tree = _scene()
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[1].color = (float("nan"), 0.5, 0.5, 1.0)
    gradient = tree.nodes.new("ShaderNodeTexGradient")
    _link(tree, gradient.outputs["Fac"], ramp.inputs["Fac"])
    _link(tree, ramp.outputs["Color"], _bsdf(tree).inputs["Base Color"])
    exported = _export()
    table = exported.images[-1].pixels
    assert np.isfinite(table).all() and table[0, -1, 0] == 0.0
    assert any("NaN" in w for w in exported.warnings)


def test_a_number_edited_in_a_node_shows_in_the_next_frame_without_compiling():
    """The second render of the same objects reuses the first's renderer: a checker colour
    edited in between reaches it through the program's constants table (the atlas uploaded
    again), its shaders unchanged: the frame equals a fresh render of the edited scene."""
    from gi_addon.gpu import programs
    scene, tree = _scene()
    checker_ramp(tree)
    scene.gi_addon.indirect_light = False
    before = render_passes(scene, preset='DRAFT')["Diffuse Color"][..., :3]
    compiled = len(programs._COMPILED)
    tree.nodes["Checker Texture"].inputs["Color1"].default_value = (0.9, 0.1, 0.6, 1.0)
    edited = render_passes(scene, preset='DRAFT')["Diffuse Color"][..., :3]
    assert len(programs._COMPILED) == compiled
    # Another shadow resolution: other settings, so a new renderer, the same Diffuse Color.
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.shadow_resolution = 512
    fresh = render_passes(scene)["Diffuse Color"][..., :3]
    np.testing.assert_allclose(edited, fresh, atol=1e-5)
    assert np.abs(edited - before).max() > 0.1


def _cutout_scene(alpha_linked: bool):
    """A checker-cut plane above a ground plane, the sun casting its holes on the ground."""
    scene, tree = _scene()
    ground_material = bpy.data.materials.new("ground")
    ground_material.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.6, 0.3, 1.0)
    bpy.ops.mesh.primitive_plane_add(size=8, location=(0.0, 0.0, -0.6))
    bpy.context.object.data.materials.append(ground_material)
    bsdf = _bsdf(tree)
    if alpha_linked:
        checker = tree.nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = 3.0
        _link(tree, checker.outputs["Fac"], bsdf.inputs["Alpha"])
    else:
        bsdf.inputs["Alpha"].default_value = 0.35
    return scene


def test_a_cut_out_lets_the_ground_and_the_sun_through_as_in_cycles(tmp_path):
    """Principled Alpha from a checker: the camera sees the ground through the holes and the
    ground gets the sun through them (the G-buffer and the shadow maps drop what is cut out).
    Combined against Cycles: measured 1.0e-3; opaque, the plane is 40 times as far."""
    scene = _cutout_scene(True)
    ref = render_cycles(scene, 64, str(tmp_path / "ref.exr"), passes=[], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='PREVIEW')
    assert not any("Alpha" in w for w in engine.last_render.get("warnings", []))
    error = rel_mse(ours["Combined"][..., :3], ref["Combined"][..., :3])
    assert error < 3e-3, error
    tree = bpy.data.materials["nodes"].node_tree
    tree.links.remove(_bsdf(tree).inputs["Alpha"].links[0])
    opaque = render_passes(scene, preset='PREVIEW')
    assert rel_mse(opaque["Combined"][..., :3], ref["Combined"][..., :3]) > 10 * error


def test_a_blended_alpha_shows_as_much_of_the_ground_as_cycles(tmp_path):
    """Principled Alpha 0.35: each kept sample shows the whole BSDF, 35 % of the samples are
    kept (hashed), so the pixel averages as Cycles' mix does: the image's mean within 1 % of
    Cycles', relMSE measured 1.5e-2 (the hash's grain over 9 supersamples). Before the opacity
    divided the kept samples, the mean was 40 % low."""
    scene = _cutout_scene(False)
    ref = render_cycles(scene, 64, str(tmp_path / "ref.exr"), passes=[], max_bounces=0)
    scene.gi_addon.indirect_light = False
    ours = render_passes(scene, preset='PREVIEW')
    a, b = ours["Combined"][..., :3], ref["Combined"][..., :3]
    np.testing.assert_allclose(a.mean(axis=(0, 1)), b.mean(axis=(0, 1)), rtol=0.01)
    assert rel_mse(a, b) < 3e-2
