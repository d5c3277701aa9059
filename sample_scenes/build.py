"""Builds the scenes gi_addon is tested and shown with, and saves each as a .blend beside this file.

Every scene uses only Blender's own materials, lights and world, so the same file renders in Cycles
(the ground truth) and in Localized GI. Each `build_<name>()` resets the current file to empty
factory settings, builds the scene in it and returns the bpy scene, so tests can build one in
memory; `python sample_scenes/build.py [name ...]` builds and saves all (or the named) scenes.

Conventions shared by all scenes: metres, Z up; render 320×240 unless a camera scene says
otherwise; `view_transform = 'Standard'` and exposure 0 so a PNG is plain sRGB of the linear
values; Cycles on the CPU with the light passes, Depth, Normal and Object Index enabled. Metals
carry distinct `pass_index` > 0 (everything else 0, except in the camera scenes, where every
object has its own index so silhouettes can be told apart), so reflective pixels are found from
the Object Index pass.
"""
from __future__ import annotations

import math
import os
import sys

import bpy  # first: bpy makes bmesh and mathutils importable
import bmesh
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))

# Complex IOR n + ik of the metals at RGB (red, green, blue), as given in the project brief
# (values of the common RGB fits to Johnson & Christy 1972 used by pbrt/Mitsuba scenes).
METALS = {
    "gold": ((0.156, 0.424, 1.383), (3.602, 2.472, 1.915)),
    "silver": ((0.052, 0.060, 0.040), (4.409, 3.597, 2.648)),
    "copper": ((0.238, 1.007, 1.240), (3.626, 2.582, 2.393)),
}

RED = (0.63, 0.065, 0.05)
GREEN = (0.14, 0.45, 0.091)
WHITE = (0.73, 0.73, 0.73)
ALBEDO_08 = (0.8, 0.8, 0.8)

CYCLES_SAMPLES = 128


# --------------------------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------------------------

def reset() -> bpy.types.Scene:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def diffuse_material(name: str, color) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0   # Lambert, not Oren-Nayar
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    mat.diffuse_color = (*color, 1.0)
    return mat


def conductor_material(name: str, metal: str, roughness: float) -> bpy.types.Material:
    """Metallic BSDF in Physical Conductor mode with the metal's RGB n and k (GGX)."""
    n, k = METALS[metal]
    mat = bpy.data.materials.new(name)
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfMetallic")
    bsdf.distribution = "GGX"
    bsdf.fresnel_type = "PHYSICAL_CONDUCTOR"
    bsdf.inputs["IOR"].default_value = n
    bsdf.inputs["Extinction"].default_value = k
    bsdf.inputs["Roughness"].default_value = roughness
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _mesh_object(name: str, bm: bmesh.types.BMesh, material, location=(0, 0, 0),
                 rotation=(0, 0, 0), smooth=False, pass_index=0) -> bpy.types.Object:
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    if smooth:
        mesh.shade_smooth()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    obj.rotation_euler = rotation
    obj.pass_index = pass_index
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_box(name, size, material, location=(0, 0, 0), rotation=(0, 0, 0), pass_index=0):
    """Axis-aligned box of size (sx, sy, sz) centred on `location` before rotation."""
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=Vector(size), verts=bm.verts)
    return _mesh_object(name, bm, material, location, rotation, pass_index=pass_index)


def add_sphere(name, radius, material, location, pass_index=0):
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=32, v_segments=16, radius=radius)
    return _mesh_object(name, bm, material, location, smooth=True, pass_index=pass_index)


def add_suzanne(name, scale, material, location, rotation=(0, 0, 0), pass_index=0):
    bm = bmesh.new()
    bmesh.ops.create_monkey(bm)
    bmesh.ops.scale(bm, vec=Vector((scale, scale, scale)), verts=bm.verts)
    return _mesh_object(name, bm, material, location, rotation, smooth=True,
                        pass_index=pass_index)


def add_quad(name, corners, material, pass_index=0):
    """One planar quad from four world-space corners, counter-clockwise seen from its front."""
    bm = bmesh.new()
    verts = [bm.verts.new(c) for c in corners]
    bm.faces.new(verts)
    return _mesh_object(name, bm, material, pass_index=pass_index)


def add_room(width, depth, height, materials: dict, open_front=False):
    """Box room x ∈ [-w/2, w/2], y ∈ [-d/2, d/2], z ∈ [0, h], faces pointing inward.

    `materials` maps Floor, Ceiling, BackWall, LeftWall, RightWall (and FrontWall) to materials.
    The back wall is at +y; the camera looks in along +y.
    """
    x0, x1, y0, y1, z1 = -width / 2, width / 2, -depth / 2, depth / 2, height
    quads = {
        "Floor": [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)],
        "Ceiling": [(x0, y0, z1), (x0, y1, z1), (x1, y1, z1), (x1, y0, z1)],
        "BackWall": [(x0, y1, 0), (x1, y1, 0), (x1, y1, z1), (x0, y1, z1)],
        "LeftWall": [(x0, y0, 0), (x0, y1, 0), (x0, y1, z1), (x0, y0, z1)],
        "RightWall": [(x1, y0, 0), (x1, y0, z1), (x1, y1, z1), (x1, y1, 0)],
    }
    if not open_front:
        quads["FrontWall"] = [(x0, y0, 0), (x0, y0, z1), (x1, y0, z1), (x1, y0, 0)]
    return {name: add_quad(name, c, materials[name]) for name, c in quads.items()}


def look_at(obj, target):
    direction = Vector(target) - obj.location
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def add_camera(location, target, lens=35.0, name="Camera") -> bpy.types.Object:
    cam = bpy.data.cameras.new(name)
    cam.lens = lens
    cam.sensor_width = 36.0
    cam.clip_start = 0.05
    cam.clip_end = 100.0
    obj = bpy.data.objects.new(name, cam)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    look_at(obj, target)
    bpy.context.scene.camera = obj
    return obj


def add_light(name, kind, energy, location, target=None, **settings) -> bpy.types.Object:
    light = bpy.data.lights.new(name, kind)
    light.energy = energy
    for key, value in settings.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new(name, light)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    if target is not None:
        look_at(obj, target)
    return obj


def set_world_color(color, strength=1.0):
    world = bpy.data.worlds.new("World")
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*color, 1.0)
    bg.inputs["Strength"].default_value = strength
    world.color = color
    bpy.context.scene.world = world
    return world


def configure_render(scene, resolution=(320, 240), samples=CYCLES_SAMPLES, max_bounces=8):
    """The render settings every sample scene shares (see the module docstring)."""
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.display_settings.display_device = "sRGB"
    scene.sequencer_colorspace_settings.name = "sRGB"

    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = samples
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.film_exposure = 1.0   # Cycles' film exposure is a multiplier: 1.0 = 0 EV
    cycles.seed = 0
    cycles.max_bounces = max_bounces
    cycles.diffuse_bounces = max_bounces
    cycles.glossy_bounces = max_bounces
    cycles.caustics_reflective = True
    cycles.sample_clamp_direct = 0.0
    cycles.sample_clamp_indirect = 0.0

    layer = scene.view_layers[0]
    for name in ("combined", "z", "normal", "object_index",
                 "diffuse_direct", "diffuse_indirect", "diffuse_color",
                 "glossy_direct", "glossy_indirect", "glossy_color",
                 "emit", "environment"):
        setattr(layer, "use_pass_" + name, True)
    return scene


# --------------------------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------------------------

def build_cornell_metals() -> bpy.types.Scene:
    """2 m Cornell box (red left, green right, open front) with gold, silver and copper."""
    scene = reset()
    scene.name = "cornell_metals"
    white = diffuse_material("White", WHITE)
    add_room(2.0, 2.0, 2.0, {
        "Floor": white, "Ceiling": white, "BackWall": white,
        "LeftWall": diffuse_material("Red", RED),
        "RightWall": diffuse_material("Green", GREEN),
    }, open_front=True)
    add_sphere("GoldSphere", 0.35, conductor_material("PolishedGold", "gold", 0.02),
               (-0.5, -0.1, 0.35), pass_index=1)
    add_sphere("SilverSphere", 0.3, conductor_material("PolishedSilver", "silver", 0.0),
               (0.55, -0.35, 0.3), pass_index=2)
    add_box("CopperCube", (0.5, 0.5, 0.5), conductor_material("RoughCopper", "copper", 0.4),
            (0.15, 0.55, 0.25), rotation=(0, 0, math.radians(25)), pass_index=3)
    add_light("AreaLight", "AREA", 30.0, (0.0, 0.0, 1.98), shape="SQUARE", size=0.5)
    add_camera((0.0, -3.7, 1.0), (0.0, 0.0, 0.9), lens=40.0)
    set_world_color((0.0, 0.0, 0.0))
    return configure_render(scene, max_bounces=8)


def mirror_material(name: str, roughness: float = 0.0, color=(1.0, 1.0, 1.0)) -> bpy.types.Material:
    """Glossy BSDF (GGX): reflectance `color` at every angle, so a mirror shows radiance as is."""
    mat = bpy.data.materials.new(name)
    nodes = mat.node_tree.nodes
    nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfAnisotropic")
    bsdf.distribution = "GGX"
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


MIRROR_BOX_WALLS = {"Floor": (0.8, 0.8, 0.8), "Ceiling": (0.9, 0.85, 0.3),
                    "BackWall": (0.2, 0.3, 0.8), "FrontWall": (0.8, 0.4, 0.1),
                    "LeftWall": RED, "RightWall": GREEN}


def build_mirror_box(open_room: bool = False) -> bpy.types.Scene:
    """A mirror sphere at the centre of a 2 m box room whose six planar walls differ in colour.

    Closed: lit by an area light under the ceiling. Open (no ceiling, no front wall): lit by a sun
    and a sky, so reflection rays leave to the sky and the image does not depend on scale."""
    scene = reset()
    scene.name = "mirror_box_open" if open_room else "mirror_box"
    walls = {name: diffuse_material(name, color) for name, color in MIRROR_BOX_WALLS.items()}
    rooms = add_room(2.0, 2.0, 2.0, walls, open_front=open_room)
    if open_room:
        ceiling = rooms.pop("Ceiling")
        bpy.data.objects.remove(ceiling)
    add_sphere("MirrorSphere", 0.4, mirror_material("Mirror"), (0.0, 0.0, 1.0), pass_index=1)
    if open_room:
        add_light("Sun", "SUN", 3.0, (1.0, -2.0, 4.0), target=(0, 0, 0), angle=math.radians(1.0))
        set_world_color((0.4, 0.6, 1.0), strength=1.0)
        add_camera((0.5, -2.6, 2.2), (0.0, 0.0, 0.9), lens=35.0)
    else:
        add_light("AreaLight", "AREA", 40.0, (0.0, 0.0, 1.95), shape="SQUARE", size=0.4)
        set_world_color((0.0, 0.0, 0.0))
        add_camera((0.35, -0.95, 1.35), (0.0, 0.0, 1.0), lens=24.0)
    return configure_render(scene, max_bounces=8)


def build_mirror_box_open() -> bpy.types.Scene:
    return build_mirror_box(open_room=True)


def build_metal_sun_sky() -> bpy.types.Scene:
    """Metals on a large diffuse floor under a sun and a plain light-blue sky."""
    scene = reset()
    scene.name = "metal_sun_sky"
    add_quad("Floor", [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)],
             diffuse_material("FloorGrey", (0.3, 0.3, 0.3)))
    add_suzanne("GoldSuzanne", 0.6, conductor_material("PolishedGold", "gold", 0.03),
                (0.0, 0.0, 0.55), rotation=(math.radians(-30), 0, math.radians(20)),
                pass_index=1)
    add_sphere("SilverSphere", 0.4, conductor_material("PolishedSilver", "silver", 0.0),
               (-1.3, 0.5, 0.4), pass_index=2)
    add_sphere("RoughCopperSphere", 0.4, conductor_material("RoughCopper", "copper", 0.4),
               (1.3, 0.4, 0.4), pass_index=3)
    add_light("Sun", "SUN", 3.0, (2.0, -2.0, 4.0), target=(0, 0, 0), angle=math.radians(2.0))
    set_world_color((0.4, 0.6, 1.0), strength=1.0)
    add_camera((0.0, -4.5, 1.6), (0.0, 0.2, 0.45), lens=40.0)
    return configure_render(scene, max_bounces=8)


def build_diffuse_room() -> bpy.types.Scene:
    """A closed diffuse room lit by one area light: indirect light matters everywhere."""
    scene = reset()
    scene.name = "diffuse_room"
    white = diffuse_material("White", WHITE)
    add_room(4.0, 4.0, 2.5, {
        "Floor": diffuse_material("Wood", (0.45, 0.3, 0.18)),
        "Ceiling": white, "FrontWall": white,
        "BackWall": diffuse_material("Blue", (0.15, 0.25, 0.6)),
        "LeftWall": diffuse_material("Red", RED),
        "RightWall": diffuse_material("Green", GREEN),
    })
    add_box("TallBox", (0.6, 0.6, 1.4), white, (-0.8, 0.8, 0.7),
            rotation=(0, 0, math.radians(20)))
    add_box("ShortBox", (0.7, 0.7, 0.5), diffuse_material("Yellow", (0.7, 0.6, 0.15)),
            (0.7, 0.3, 0.25), rotation=(0, 0, math.radians(-15)))
    add_box("Bench", (1.2, 0.4, 0.35), white, (0.2, 1.6, 0.175))
    add_light("CeilingLight", "AREA", 60.0, (0.0, 0.0, 2.45), shape="SQUARE", size=0.6)
    add_camera((0.3, -1.85, 1.3), (0.0, 0.8, 0.7), lens=20.0)
    set_world_color((0.0, 0.0, 0.0))
    return configure_render(scene, max_bounces=8)


def principled_material(name: str, color, roughness: float, ior: float = 1.5) -> bpy.types.Material:
    """Principled BSDF dielectric (metallic 0): diffuse base under a GGX specular layer."""
    mat = bpy.data.materials.new(name)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Metallic"].default_value = 0.0
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["IOR"].default_value = ior
    mat.diffuse_color = (*color, 1.0)
    return mat


# Poly Haven's "Portland Landing Pad" as Blender ships it (studiolights/world/city.exr, CC0; see
# hdri/README.md): a clear sky with the sun 48 degrees up, off the image centre and the seam.
HDRI_PATH = os.path.join(HERE, "hdri", "city.exr")
HDRI_ROTATION_Z = math.radians(40.0)


def set_world_hdri(path: str, rotation_z: float, strength: float = 1.0):
    """World = equirectangular image looked up in the direction turned by `rotation_z` about Z.

    The Mapping node (Point) turns the lookup vector: the world direction d shows the image's
    direction Rz(rotation_z)·d, so what the image holds at azimuth a appears at a − rotation_z.
    The image is loaded by absolute path, so a scene built in memory renders; saving the .blend
    makes the path relative to it ('//hdri/...'), so the saved file works on any machine.
    """
    world = bpy.data.worlds.new("World")
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = nodes["Background"]
    background.inputs["Strength"].default_value = strength
    coords = nodes.new("ShaderNodeTexCoord")
    mapping = nodes.new("ShaderNodeMapping")
    mapping.vector_type = "POINT"
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, rotation_z)
    texture = nodes.new("ShaderNodeTexEnvironment")
    texture.projection = "EQUIRECTANGULAR"
    texture.interpolation = "Linear"
    texture.image = bpy.data.images.load(path, check_existing=True)
    links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    links.new(texture.outputs["Color"], background.inputs["Color"])
    world.color = (0.5, 0.5, 0.5)
    bpy.context.scene.world = world
    return world


def build_world_hdri() -> bpy.types.Scene:
    """Metals, a plastic box and a diffuse Suzanne on a grey floor, lit by a real HDRI with an
    off-centre sun (rotated 40 degrees about Z) and a small point light from the other side.

    The camera looks along +x with the horizon in frame, so the sky shows above the objects
    (the Environment pass) and the mirror sphere reflects the sky and the floor. After the
    rotation the image's sun lies at azimuth -76 degrees, elevation 48 degrees: to the right of
    the view and a little ahead, so shadows fall to the left and towards the camera; the point
    light lights the left sides.
    """
    scene = reset()
    scene.name = "world_hdri"
    add_quad("Floor", [(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)],
             diffuse_material("FloorGrey", (0.3, 0.3, 0.3)))
    add_sphere("SilverSphere", 0.5, conductor_material("PolishedSilver", "silver", 0.0),
               (0.2, 0.35, 0.5), pass_index=1)
    add_sphere("GoldSphere", 0.4, conductor_material("RoughGold", "gold", 0.3),
               (0.4, -1.05, 0.4), pass_index=2)
    add_box("PlasticBox", (0.5, 0.5, 0.5), principled_material("RedPlastic", (0.7, 0.05, 0.04), 0.25),
            (-1.0, -0.35, 0.25), rotation=(0, 0, math.radians(30)))
    add_suzanne("Suzanne", 0.45, diffuse_material("PaleBlue", (0.35, 0.5, 0.7)),
                (1.0, 1.45, 0.45), rotation=(math.radians(-20), 0, math.radians(-110)))
    add_light("PointLight", "POINT", 150.0, (-0.6, 3.0, 1.4), shadow_soft_size=0.1)
    set_world_hdri(HDRI_PATH, HDRI_ROTATION_Z, strength=1.0)
    add_camera((-4.6, -0.25, 1.35), (0.2, 0.1, 0.55), lens=35.0)
    return configure_render(scene, max_bounces=8)


def build_rough_metals(world_lit: bool = False) -> bpy.types.Scene:
    """Rough metals near coloured walls (method III): a copper sphere of roughness 0.2 beside a
    red wall, a silver Suzanne of roughness 0.4 before a blue back wall, a gold box of roughness
    0.7 beside a green wall, in a 2.4 m room with a white floor and an open front.

    Lit by a rectangular area light from the left and above, tilted towards the objects, under
    a white ceiling and a black world. The world-lit variant (rough_metals_hdri) has no ceiling
    and no area light: the city HDRI, rotated 40 degrees, lights the room from above, so the
    metals show sky, walls and floor at once.
    """
    scene = reset()
    scene.name = "rough_metals_hdri" if world_lit else "rough_metals"
    walls = {"Floor": diffuse_material("White", WHITE), "Ceiling": diffuse_material("Ceiling", WHITE),
             "BackWall": diffuse_material("Blue", (0.1, 0.18, 0.6)),
             "LeftWall": diffuse_material("Red", RED), "RightWall": diffuse_material("Green", GREEN)}
    rooms = add_room(2.4, 2.4, 2.0, walls, open_front=True)
    add_sphere("CopperSphere", 0.33, conductor_material("CopperRough02", "copper", 0.2),
               (-0.72, 0.05, 0.33), pass_index=1)
    add_suzanne("SilverSuzanne", 0.36, conductor_material("SilverRough04", "silver", 0.4),
                (0.05, 0.75, 0.42), rotation=(math.radians(-15), 0, math.radians(20)), pass_index=2)
    add_box("GoldBox", (0.45, 0.45, 0.6), conductor_material("GoldRough07", "gold", 0.7),
            (0.78, -0.05, 0.3), rotation=(0, 0, math.radians(-30)), pass_index=3)
    if world_lit:
        bpy.data.objects.remove(rooms.pop("Ceiling"))
        set_world_hdri(HDRI_PATH, HDRI_ROTATION_Z, strength=1.0)
        add_camera((0.0, -3.6, 2.1), (0.0, 0.2, 0.45), lens=32.0)
    else:
        add_light("AreaLight", "AREA", 90.0, (-0.7, -0.5, 1.7), target=(0.2, 0.4, 0.2),
                  shape="RECTANGLE", size=0.6, size_y=0.35)
        set_world_color((0.0, 0.0, 0.0))
        add_camera((0.0, -3.6, 1.4), (0.0, 0.2, 0.45), lens=32.0)
    return configure_render(scene, max_bounces=8)


def build_rough_metals_hdri() -> bpy.types.Scene:
    return build_rough_metals(world_lit=True)


# Light test scenes: one light of each kind over the same floor, wall and shadow-casting box.
# Energies (W, or W/m² for the sun) give lit floor and wall values of about 0.1–0.8.
LIGHT_KINDS = {
    "point": dict(type="POINT", energy=60.0, location=(-1.0, -1.0, 1.6),
                  settings=dict(shadow_soft_size=0.0)),
    "point_sized": dict(type="POINT", energy=60.0, location=(-1.0, -1.0, 1.6),
                        settings=dict(shadow_soft_size=0.25)),
    "spot": dict(type="SPOT", energy=120.0, location=(-1.2, -1.2, 2.0),
                 settings=dict(spot_size=math.radians(45), spot_blend=0.3,
                               shadow_soft_size=0.0)),
    "sun": dict(type="SUN", energy=2.0, location=(-1.0, -1.0, 2.0),
                settings=dict(angle=math.radians(5.0))),
    "area_square": dict(type="AREA", energy=30.0, location=(-1.0, -1.0, 1.8),
                        settings=dict(shape="SQUARE", size=0.5)),
    "area_rectangle": dict(type="AREA", energy=30.0, location=(-1.0, -1.0, 1.8),
                           settings=dict(shape="RECTANGLE", size=0.8, size_y=0.3)),
    "area_disk": dict(type="AREA", energy=30.0, location=(-1.0, -1.0, 1.8),
                      settings=dict(shape="DISK", size=0.5)),
    "area_ellipse": dict(type="AREA", energy=30.0, location=(-1.0, -1.0, 1.8),
                         settings=dict(shape="ELLIPSE", size=0.8, size_y=0.3)),
}
LIGHT_TARGET = (0.2, 0.4, 0.0)


def _build_lights(kind: str) -> bpy.types.Scene:
    spec = LIGHT_KINDS[kind]
    scene = reset()
    scene.name = "lights_" + kind
    white = diffuse_material("White08", ALBEDO_08)
    add_quad("Floor", [(-4, -4, 0), (4, -4, 0), (4, 1.2, 0), (-4, 1.2, 0)], white)
    add_quad("BackWall", [(-4, 1.2, 0), (4, 1.2, 0), (4, 1.2, 3.5), (-4, 1.2, 3.5)], white)
    add_box("Box", (0.6, 0.6, 0.6), white, (0.0, 0.3, 0.3), rotation=(0, 0, math.radians(15)))
    add_light("Light", spec["type"], spec["energy"], spec["location"], target=LIGHT_TARGET,
              **spec["settings"])
    add_camera((0.3, -3.6, 1.5), (0.2, 0.4, 0.45), lens=35.0)
    set_world_color((0.0, 0.0, 0.0))
    return configure_render(scene, max_bounces=4)


# Camera test scenes: sharp silhouettes at several depths, a backdrop that covers only part
# of the frame (so both object/object and object/background edges appear), and every object
# with its own pass index.
CAMERA_KINDS = ("perspective", "orthographic", "shifted", "nonsquare")


def _build_camera(kind: str) -> bpy.types.Scene:
    scene = reset()
    scene.name = "camera_" + kind
    grey = diffuse_material("Grey", (0.6, 0.6, 0.6))
    add_box("NearBox", (0.6, 0.6, 0.6), diffuse_material("Orange", (0.8, 0.4, 0.1)),
            (-0.9, -1.0, 0.3), rotation=(0, 0, math.radians(30)), pass_index=1)
    add_sphere("MidSphere", 0.5, diffuse_material("Blue", (0.2, 0.3, 0.8)), (0.4, 1.0, 0.7),
               pass_index=2)
    add_box("FarBox", (0.8, 0.8, 1.6), grey, (1.6, 3.0, 0.8),
            rotation=(0, 0, math.radians(-20)), pass_index=3)
    add_box("ThinPost", (0.08, 0.08, 1.8), diffuse_material("Red", RED), (-0.2, 0.2, 0.9),
            pass_index=4)
    # Backdrop: a vertical plane behind everything, narrower than the view and lifted off the
    # bottom of the frame, so the empty world shows around it.
    add_quad("Backdrop", [(-2.0, 5.0, 0.3), (2.2, 5.0, 0.3), (2.2, 5.0, 2.6), (-2.0, 5.0, 2.6)],
             grey, pass_index=5)
    cam = add_camera((0.0, -4.5, 1.6), (0.1, 1.0, 0.8), lens=35.0)
    resolution = (320, 240)
    if kind == "orthographic":
        cam.data.type = "ORTHO"
        cam.data.ortho_scale = 5.5
    elif kind == "shifted":
        cam.data.shift_x = 0.2
        cam.data.shift_y = -0.1
    elif kind == "nonsquare":
        resolution = (160, 90)
        cam.data.sensor_fit = "VERTICAL"
        cam.data.sensor_height = 24.0
    add_light("Sun", "SUN", 3.0, (1.0, -2.0, 4.0), target=(0, 0, 0), angle=math.radians(3.0))
    set_world_color((0.05, 0.05, 0.05))
    return configure_render(scene, resolution=resolution, samples=16, max_bounces=2)


ANIMATION_FRAMES = (1, 8)


def animate_cornell_metals(scene: bpy.types.Scene) -> bpy.types.Scene:
    """cornell_metals (open or built) animated over frames 1-8, the animation the temporal
    benchmark renders (bench/animation.py): the gold sphere rolls 0.3 m to the right over frames
    1-4, then the area light slides 0.3 m to the right over frames 4-7; frame 8 is frame 7 again.
    Linear keys, so each of those frames moves by the same step."""
    gold, light = bpy.data.objects["GoldSphere"], bpy.data.objects["AreaLight"]
    for obj, (first, last) in ((gold, (1, 4)), (light, (4, 7))):
        x = obj.location.x
        for frame, at in ((first, x), (last, x + 0.3)):
            obj.location.x = at
            obj.keyframe_insert("location", index=0, frame=frame)
        for key in _fcurve_keys(obj):
            key.interpolation = 'LINEAR'
    scene.frame_start, scene.frame_end = ANIMATION_FRAMES
    scene.frame_set(ANIMATION_FRAMES[0])
    return scene


def animate_camera_scene(scene: bpy.types.Scene, case: str = "object") -> bpy.types.Scene:
    """camera_perspective animated for motion blur, at frame 2 of 1-3: "object", the sphere
    crossing a third of the frame (2 m over the two frames) and the near box turning 1.6 rad;
    "camera", the camera turning 0.3 rad about its vertical axis. Blender's default (eased)
    keys."""
    if case == "object":
        sphere, box = bpy.data.objects["MidSphere"], bpy.data.objects["NearBox"]
        for frame, location, turn in ((1, (-0.6, 1.0, 0.5), 0.0), (3, (1.4, 1.0, 0.9), 1.6)):
            sphere.location = location
            sphere.keyframe_insert("location", frame=frame)
            box.rotation_euler = (0.0, 0.0, turn)
            box.keyframe_insert("rotation_euler", frame=frame)
    else:
        camera = scene.camera
        r = tuple(camera.rotation_euler)
        camera.keyframe_insert("rotation_euler", frame=1)
        camera.rotation_euler = (r[0], r[1], r[2] + 0.3)
        camera.keyframe_insert("rotation_euler", frame=3)
    scene.frame_start, scene.frame_end = 1, 3
    scene.frame_set(2)
    return scene


def _fcurve_keys(obj):
    """The keyframe points of an object's action, in Blender 5's layered actions (channel bags
    per slot) or older flat ones."""
    action = obj.animation_data.action
    curves = list(getattr(action, "fcurves", None) or [])
    for layer in getattr(action, "layers", ()):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", ()):
                curves += list(bag.fcurves)
    return [k for c in curves for k in c.keyframe_points]


def _register_variants():
    # globals(), not sys.modules[__name__]: the file is also loaded by path (importlib) in tests.
    namespace = globals()
    families = (("lights", LIGHT_KINDS, _build_lights, "Direct-light test scene lit by one {} light."),
                ("camera", CAMERA_KINDS, _build_camera, "Silhouette/depth test scene seen by a {} camera."))
    for prefix, kinds, make, doc in families:
        for kind in kinds:
            def build(kind=kind, make=make):
                return make(kind)
            build.__name__ = build.__qualname__ = f"build_{prefix}_{kind}"
            build.__doc__ = doc.format(kind.replace('_', ' '))
            namespace[build.__name__] = build


_register_variants()

SCENES = ["cornell_metals", "metal_sun_sky", "diffuse_room", "mirror_box", "mirror_box_open",
          "world_hdri", "rough_metals", "rough_metals_hdri"] + \
         ["lights_" + k for k in LIGHT_KINDS] + ["camera_" + k for k in CAMERA_KINDS]


def builder(name: str):
    """The build function of scene `name`."""
    return globals()["build_" + name]


def blend_path(name: str) -> str:
    return os.path.join(HERE, name + ".blend")


def save(name: str) -> str:
    builder(name)()
    path = blend_path(name)
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
    return path


def main(argv):
    names = argv or SCENES
    unknown = sorted(set(names) - set(SCENES))
    if unknown:
        raise SystemExit(f"unknown scenes {unknown}; known: {SCENES}")
    for name in names:
        path = save(name)
        print(f"{name}: {path} ({os.path.getsize(path) / 1024:.0f} KiB)")


if __name__ == "__main__":
    main(sys.argv[1:])
