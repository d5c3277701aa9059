"""The scene world as a `World`: a uniform colour or an equirectangular environment image.

Reads the active World Output's Background node (colour × strength), an Environment Texture on
its colour (with the rotation of a Mapping node in front of it), or, when the world does not use
nodes, `world.color`. Sockets are followed through reroutes, muted nodes and node groups
(`nodes.follow`), and NaN or infinite values read as Cycles renders them. Other nodes get a named
approximation and one warning; no world is black.
"""
from __future__ import annotations

import bpy
import mathutils
import numpy as np

from ..core.closures import finite
from ..core.color import as_rgb
from ..scene import World
from .images import MISSING_TEXTURE_COLOR, ImageTable
from .materials import NodeReader
from .nodes import Socket, Source, active_output, follow, node_label, uses_nodes


def _texture_rotation(reader: NodeReader, env: Source) -> np.ndarray:
    """world_from_texture: maps a direction in the image's frame to world space.

    The Environment Texture looks its image up in direction d_texture = Mapping(d_world). A
    'POINT'/'VECTOR'/'NORMAL' Mapping rotates by R (d_texture = R·d_world), a 'TEXTURE' one by
    R⁻¹, so world_from_texture is Rᵀ or R respectively.
    """
    src = follow(env.input('Vector'))
    if not src.is_linked:
        return np.eye(3)
    node = src.node
    if node.bl_idname == 'ShaderNodeTexCoord':
        if src.output.name != 'Generated':
            reader.note(f"{node_label(node)} output '{src.output.name}' read as Generated")
        return np.eye(3)
    if node.bl_idname != 'ShaderNodeMapping':
        reader.note(f"{node_label(node)} feeding the environment vector ignored")
        return np.eye(3)
    vector_type = node.vector_type
    rotation_input = node.inputs.get('Rotation')
    euler = reader.finite_value(rotation_input) if rotation_input is not None else np.zeros(3)
    rotation = np.array(mathutils.Euler(euler.tolist(), 'XYZ').to_matrix(), np.float64)
    scale_input = node.inputs.get('Scale')
    if scale_input is not None and not np.allclose(reader.finite_value(scale_input), 1.0):
        reader.note(f"{node_label(node)}: scale ignored for the environment direction")
    upstream = follow(src.input('Vector'))
    if upstream.is_linked and not (upstream.node.bl_idname == 'ShaderNodeTexCoord'
                                   and upstream.output.name == 'Generated'):
        reader.note(f"{node_label(upstream.node)} in front of the mapping ignored")
    return rotation if vector_type == 'TEXTURE' else rotation.T


def read_world(world: bpy.types.World | None, images: ImageTable) -> World:
    if world is None:
        return World()
    reader = NodeReader(world.name, images)
    viewport, bad = finite(as_rgb(world.color))
    if bad:
        reader.note("viewport colour is NaN or infinite: read as 0 in those channels")
    result = World(color=viewport)
    tree = world.node_tree if uses_nodes(world) else None
    if tree is None:
        _add_warning(result, world, reader)
        return result
    output = active_output(tree, 'ShaderNodeOutputWorld')
    if output is not None and output.inputs.get('Volume') is not None:
        volume = follow(Socket(output.inputs['Volume']))
        if volume is not None and volume.is_linked:
            reader.note("its Volume shader is left out (Localized GI renders no world volume; "
                        "Cycles fills the scene with it)")
    surface = follow(Socket(output.inputs['Surface'])) if output is not None else None
    if surface is None or not surface.is_linked:
        result.color = np.zeros(3)  # Cycles renders a node world with no surface as black
        if surface is not None and surface.reason:
            reader.note(surface.reason)
        else:
            reader.note("nothing linked to the World Output's Surface: black")
    elif surface.node.bl_idname != 'ShaderNodeBackground':
        reader.note(f"{node_label(surface.node)} on the world surface is not supported: "
                    "approximated by the viewport world colour")
    else:
        strength = reader.scalar(surface.input('Strength'))
        color_src = follow(surface.input('Color'))
        if color_src.is_linked and color_src.node.bl_idname == 'ShaderNodeTexEnvironment':
            env = color_src.node
            if env.projection != 'EQUIRECTANGULAR':
                reader.note(f"{node_label(env)}: {env.projection} projection read as "
                            "equirectangular")
            index = reader.image_index(color_src)
            if index < 0:
                result.color = MISSING_TEXTURE_COLOR * strength
            else:
                result.texture = index
                result.strength = float(strength)
                result.world_from_texture = _texture_rotation(reader, color_src)
                # The average radiance, for whoever needs the world as one colour.
                result.color = images.mean_color(index) * strength
        else:
            rgb, index = reader.color(surface.input('Color'))
            if index >= 0:
                reader.note("image texture on the world colour (not an Environment Texture) "
                            "replaced by its average colour")
                rgb = rgb * images.mean_color(index)
            result.color = rgb * strength
    # Finite inputs can still multiply past the float32 range; Cycles' film drops that.
    result.color, overflowed = finite(result.color)
    if overflowed:
        reader.note("world colour × strength past the float range: read as 0 where it "
                    "overflows, as Cycles renders it")
    _add_warning(result, world, reader)
    return result


def _add_warning(result: World, world: bpy.types.World, reader: NodeReader) -> None:
    if reader.notes:
        result.warnings.append(f"World '{world.name}': " + "; ".join(reader.notes))
