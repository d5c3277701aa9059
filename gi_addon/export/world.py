"""The scene world as a `World`: a uniform colour or an equirectangular environment image.

Reads the active World Output's Background node (colour × strength), an Environment Texture on
its colour (with the rotation of a Mapping node in front of it), or, when the world does not use
nodes, `world.color`. Other nodes get a named approximation and one warning; no world is black.
"""
from __future__ import annotations

import bpy
import mathutils
import numpy as np

from .materials import ImageTable, NodeReader, _active_output, _node_label, _rgb, _uses_nodes
from ..scene import World


def _texture_rotation(reader: NodeReader, env_node) -> np.ndarray:
    """world_from_texture: maps a direction in the image's frame to world space.

    The Environment Texture looks its image up in direction d_texture = Mapping(d_world). A
    'POINT'/'VECTOR'/'NORMAL' Mapping rotates by R (d_texture = R·d_world), a 'TEXTURE' one by
    R⁻¹, so world_from_texture is Rᵀ or R respectively.
    """
    src = reader.source(env_node.inputs['Vector'])
    if src is None:
        return np.eye(3)
    node = src.node
    if node.bl_idname == 'ShaderNodeTexCoord':
        if src.name != 'Generated':
            reader.note(f"{_node_label(node)} output '{src.name}' read as Generated")
        return np.eye(3)
    if node.bl_idname != 'ShaderNodeMapping':
        reader.note(f"{_node_label(node)} feeding the environment vector ignored")
        return np.eye(3)
    vector_type = node.vector_type
    rotation_input = node.inputs.get('Rotation')
    euler = rotation_input.default_value if rotation_input is not None else (0.0, 0.0, 0.0)
    rotation = np.array(mathutils.Euler(euler[:], 'XYZ').to_matrix(), np.float64)
    scale_input = node.inputs.get('Scale')
    if scale_input is not None and not np.allclose(scale_input.default_value[:], 1.0):
        reader.note(f"{_node_label(node)}: scale ignored for the environment direction")
    upstream = reader.source(node.inputs['Vector'])
    if upstream is not None and not (upstream.node.bl_idname == 'ShaderNodeTexCoord'
                                     and upstream.name == 'Generated'):
        reader.note(f"{_node_label(upstream.node)} in front of the mapping ignored")
    return rotation if vector_type == 'TEXTURE' else rotation.T


def read_world(world: bpy.types.World | None, images: ImageTable) -> World:
    if world is None:
        return World()
    reader = NodeReader(world.name, images)
    result = World(color=_rgb(world.color))
    tree = world.node_tree if _uses_nodes(world) else None
    if tree is None:
        return result
    output = _active_output(tree, 'ShaderNodeOutputWorld')
    surface = reader.source(output.inputs['Surface']) if output is not None else None
    if surface is None:
        result.color = np.zeros(3)  # Cycles renders a node world with no surface as black
        reader.note("nothing linked to the World Output's Surface: black")
    elif surface.node.bl_idname != 'ShaderNodeBackground':
        reader.note(f"{_node_label(surface.node)} on the world surface is not supported: "
                    "approximated by the viewport world colour")
    else:
        background = surface.node
        strength = reader.scalar(background.inputs['Strength'])
        color_src = reader.source(background.inputs['Color'])
        if color_src is not None and color_src.node.bl_idname == 'ShaderNodeTexEnvironment':
            env = color_src.node
            if env.projection != 'EQUIRECTANGULAR':
                reader.note(f"{_node_label(env)}: {env.projection} projection read as "
                            "equirectangular")
            index = reader.image_index(env)
            if index < 0:
                result.color = np.array([1.0, 0.0, 1.0]) * strength
            else:
                result.texture = index
                result.strength = float(strength)
                result.world_from_texture = _texture_rotation(reader, env)
                # The average radiance, for whoever needs the world as one colour.
                result.color = images.mean_color(index) * strength
        else:
            rgb, index = reader.color(background.inputs['Color'])
            if index >= 0:
                reader.note("image texture on the world colour (not an Environment Texture) "
                            "replaced by its average colour")
                rgb = rgb * images.mean_color(index)
            result.color = rgb * strength
    if reader.notes:
        result.warnings.append(f"World '{world.name}': " + "; ".join(reader.notes))
    return result
