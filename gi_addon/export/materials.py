"""Blender materials read into the renderer's `Material`: the bpy side of material export.

Reads what Cycles would render from the active Material Output: Principled BSDF (its metallic
F82-tint lobe, its dielectric specular layer with the Specular IOR Level rescaling Cycles applies,
its diffuse base), Diffuse, Glossy, Metallic (Physical Conductor n, k or F82), Emission, Mix and
Add Shader, and Image Textures on colour inputs (pixels made scene-linear), wherever they sit:
every socket is followed through reroutes, muted nodes and node groups by `nodes.follow`. The
numbers read go to `gi_addon.core.closures` (Principled lobes, Mix/Add arithmetic, packing into
Lambert + two lobes + emission) and image pixels through `gi_addon.core.color`. A NaN or infinite
value is read as Cycles renders it (`closures.finite`, `closures.saturate`) with a warning naming
the socket. Everything else gets a named approximation (the socket's own default value, an
image's average) and one warning per material, never an exception. `NodeReader` is shared with
the world exporter; images are read by export/images.py.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..core.closures import (Closure, PrincipledInputs, finite, glass_closure, material_from_closure,
                             principled_closure, saturate)
from ..core import layering
from ..core.patterns import is_pattern
from ..core.color import as_rgb, luminance
from ..scene import FRESNEL_CONDUCTOR, FRESNEL_F82, FRESNEL_NONE, Material, SpecularLobe
from .images import MISSING_TEXTURE_COLOR, ImageTable
from .nodes import Socket, Source, active_output, follow, node_label, uses_nodes
from .patterns import ProgramReader

# Cycles' default surface (no material, empty slot): Diffuse BSDF with colour 0.8.
DEFAULT_MATERIAL_NAME = "Default"
CONSTANT_NODES = {'ShaderNodeRGB', 'ShaderNodeValue'}
MAX_SHADER_DEPTH = 64


class NodeReader:
    """Evaluates sockets of one node tree to finite constants and image references, noting each
    approximation it makes (shared by materials and the world). Sockets come as `nodes.Socket`,
    so a node inside a group reads its inputs in that group's context."""

    def __init__(self, owner: str, images: ImageTable):
        self.owner = owner
        self.images = images
        self.notes: list[str] = []
        self.programs = ProgramReader(images, self.note)

    def note(self, text: str) -> None:
        if text and text not in self.notes:
            self.notes.append(text)

    def color(self, at: Socket, low: float | None = None, high: float | None = None) -> tuple[np.ndarray, int]:
        """(rgb, texture index): the socket's colour is rgb × texture (-1: constant), the
        texture an image or a node program (core/patterns.py); a program's colour clamped to
        [low, high] where they are given (an image's is read as it is)."""
        src = follow(at)
        if not src.is_linked:
            return self.unlinked_value(src), -1
        node = src.node
        kind = node.bl_idname
        if kind in CONSTANT_NODES:
            return self.finite_value(src.output), -1
        if kind == 'ShaderNodeTexEnvironment' or (kind == 'ShaderNodeTexImage' and _plain_image(src)):
            index = self.image_index(src)
            if index < 0:
                return MISSING_TEXTURE_COLOR.copy(), -1
            return np.ones(3), index
        program, why = self.programs.program(at)
        if program is not None:
            if low is not None or high is not None:
                program = program.clamped(low, high)
            return np.ones(3), self.images.patterns.add(program)
        if kind == 'ShaderNodeTexImage' and src.output.identifier != 'Alpha':
            self.note(why)
            index = self.image_index(src)
            return (np.ones(3), index) if index >= 0 else (MISSING_TEXTURE_COLOR.copy(), -1)
        return self.approximate(at, node, why), -1

    def scalar(self, at: Socket) -> float:
        """The socket's value as one finite number (colours by their luminance)."""
        value, socket = self._raw_scalar(at)
        (value,), bad = finite([value])
        if bad:
            self._nonfinite(socket, f"{value:.3g}")
        return float(value)

    def factor(self, at: Socket) -> float:
        """The socket's value clamped into [0, 1] as Cycles clamps a factor (NaN → 0)."""
        value, socket = self._raw_scalar(at)
        value, bad = saturate(value)
        if bad:
            self._nonfinite(socket, f"{value:.3g}")
        return value

    def finite_value(self, socket) -> np.ndarray:
        """A socket's own default value as finite RGB (NaN and infinite channels 0)."""
        value, bad = finite(as_rgb(socket.default_value))
        if bad:
            self._nonfinite(socket, "0 in those channels" if np.ndim(socket.default_value)
                            else "0")
        return value

    def unlinked_value(self, src: Source) -> np.ndarray:
        """What an unlinked chain is worth as RGB (see `nodes`): its holder's default, or 0."""
        self.note(src.reason)
        if src.holder is None or not hasattr(src.holder, "default_value"):
            return np.zeros(3)
        return self.finite_value(src.holder)

    def approximate(self, at: Socket, node, why: str = "") -> np.ndarray:
        """A linked input we cannot evaluate: the socket's own default value, with a note
        (`why`: the node program's reason, else `node` is named as not supported)."""
        value = self.finite_value(at.socket) if hasattr(at.socket, "default_value") \
            else np.zeros(3)
        shown = f"{value[0]:.3g}" if np.all(value == value[0]) else \
            "(" + ", ".join(f"{v:.3g}" for v in value) + ")"
        reason = why or f"{node_label(node)} is not supported"
        self.note(f"{reason} (feeding '{at.name}'): '{at.name}' = {shown} used")
        return value

    def image_index(self, src: Source) -> int:
        node = src.node
        image = node.image
        if image is None:
            self.note(f"{node_label(node)} has no image: shown magenta as Cycles does")
            return -1
        notes: list[str] = []
        index = self.images.index_of(image, notes, getattr(node, "image_user", None))
        for text in notes:
            self.note(text)
        if node.bl_idname == 'ShaderNodeTexImage':
            vector = follow(src.input('Vector'))
            if vector.is_linked and not (vector.node.bl_idname == 'ShaderNodeUVMap' or
                                         (vector.node.bl_idname == 'ShaderNodeTexCoord'
                                          and vector.output.name == 'UV')):
                self.note(f"{node_label(node)}: vector from {node_label(vector.node)} "
                          "ignored, the render UV map used")
            if node.projection != 'FLAT':
                self.note(f"{node_label(node)}: {node.projection} projection read as FLAT")
        return index

    def _raw_scalar(self, at: Socket) -> tuple[float, object]:
        """(value, the socket whose value it is, or None) before the non-finite rule."""
        src = follow(at)
        if not src.is_linked:
            self.note(src.reason)
            holder = src.holder
            if holder is None or not hasattr(holder, "default_value"):
                return 0.0, None
            return _socket_scalar(holder), holder
        node = src.node
        if node.bl_idname in CONSTANT_NODES:
            return luminance(as_rgb(src.output.default_value)), src.output
        rgb, index = self.color(at)
        if index < 0:
            return luminance(rgb), None
        mean = luminance(rgb * self.images.mean_color(index))
        self.note(f"{node_label(node)} on '{at.name}': its average {mean:.3g} used")
        return mean, None

    def _nonfinite(self, socket, shown: str) -> None:
        where = f"{node_label(socket.node)}: '{socket.name}'" if socket is not None else \
            "a computed value"
        self.note(f"{where} is NaN or infinite: read as {shown}, as Cycles renders it")


def _socket_scalar(socket) -> float:
    """A socket's default value as one number, converted as Cycles converts it into a float
    input (colour: luminance, vector: average)."""
    value = socket.default_value
    if np.ndim(value) == 0:
        return float(value)
    if socket.type == 'RGBA':
        return luminance(as_rgb(value))
    return float(np.mean(np.asarray(value, np.float64)))


class MaterialReader(NodeReader):
    """Turns a material's node tree into a `Closure`, then a `Material`."""

    def shader(self, at: Socket, depth: int = 0) -> Closure:
        src = follow(at)
        if not src.is_linked:
            self.note(src.reason)
            return Closure()
        if depth > MAX_SHADER_DEPTH:
            self.note("shader nodes nested too deeply: the rest is left out")
            return Closure()
        if src.output.type != 'SHADER':
            # Cycles turns a colour linked into a shader socket into an emission shader.
            rgb, tex = self.color(at)
            return Closure(emission=[(rgb, tex)])
        read = getattr(self, "_" + src.node.bl_idname, None)
        if read is None:
            return self._unknown_shader(src)
        return read(src, depth)

    def _ShaderNodeBsdfTransparent(self, src: Source, depth) -> Closure:
        rgb, tex = self.color(src.input('Color'))
        return Closure(transparent=[(rgb, tex)])

    def _ShaderNodeHoldout(self, src: Source, depth) -> Closure:
        return Closure(holdout=1.0)

    def _ShaderNodeMixShader(self, src: Source, depth) -> Closure:
        factor = self._factor_program(src.input(0))
        if factor is not None:
            # Mixed per shading sample: each shader's terms weighted by the factor's program.
            mean = float(np.clip(luminance(self.images.mean_color(factor)), 0.0, 1.0))
            first = self.shader(src.input(1), depth + 1).scaled_by_texture(
                factor, True, self.images.patterns, 1.0 - mean)
            second = self.shader(src.input(2), depth + 1).scaled_by_texture(
                factor, False, self.images.patterns, mean)
            return first.plus(second)
        fac = self.factor(src.input(0))
        first = self.shader(src.input(1), depth + 1).scaled(1.0 - fac)
        second = self.shader(src.input(2), depth + 1).scaled(fac)
        return first.plus(second)

    def _mapped_factor(self, at: Socket) -> tuple[int, float]:
        """(texture index, average) of a factor input driven by nodes (a metallic or roughness
        map), or (-1, its constant value)."""
        index = self._factor_program(at)
        if index is None:
            return -1, self.factor(at)
        return index, float(np.clip(luminance(self.images.mean_color(index)), 0.0, 1.0))

    def _averaged_factor(self, at: Socket, clamp: bool = True) -> float:
        """A scalar input read as one number: a driven one (a texture on Coat Weight) by its
        average, with a note."""
        index = self._factor_program(at)
        if index is None:
            return self.factor(at) if clamp else self.scalar(at)
        mean = float(luminance(self.images.mean_color(index)))
        mean = float(np.clip(mean, 0.0, 1.0)) if clamp else mean
        self.note(f"nodes on '{at.name}' replaced by their average ({mean:.3g})")
        return mean

    def _factor_program(self, at: Socket) -> int | None:
        """The texture index of a factor that node programs evaluate per sample (clamped into
        [0, 1] as Cycles clamps a Mix Shader's), or None for a constant or unsupported one."""
        src = follow(at)
        if not src.is_linked or src.node.bl_idname in CONSTANT_NODES:
            return None
        program = self.programs.factor_program(at)
        return None if program is None else self.images.patterns.add(program)

    def _ShaderNodeAddShader(self, src: Source, depth) -> Closure:
        return self.shader(src.input(0), depth + 1).plus(self.shader(src.input(1), depth + 1))

    def _ShaderNodeBsdfDiffuse(self, src: Source, depth) -> Closure:
        rgb, tex = self.color(src.input('Color'))
        if self.scalar(src.input('Roughness')) > 0.0:
            self.note(f"{node_label(src.node)}: Oren-Nayar roughness ignored (Lambert)")
        return Closure(diffuse=[(rgb, tex)], normal=self._normal(src))

    def _ShaderNodeEmission(self, src: Source, depth) -> Closure:
        # A Cycles Emission shader of strength 1 has radiance equal to its colour.
        rgb, tex = self.color(src.input('Color'))
        return Closure(emission=[(rgb * self.scalar(src.input('Strength')), tex)])

    def _ShaderNodeBsdfAnisotropic(self, src: Source, depth) -> Closure:
        # Glossy BSDF: its identifier since Blender 4.0, when it absorbed Anisotropic BSDF.
        rgb, tex = self.color(src.input('Color'))
        multiscatter = self._distribution(src)
        self._anisotropy_ignored(src, 'Anisotropy')
        normal = self._normal(src)
        # Cycles: a constant Fresnel of the colour (the texture's average for a textured one).
        colour = rgb * (self.images.mean_color(tex) if tex >= 0 else 1.0)
        roughness_map, roughness = self._mapped_factor(src.input('Roughness'))
        return Closure(lobes=[SpecularLobe(
            weight=rgb, roughness=roughness, roughness_texture=roughness_map,
            fresnel_mode=FRESNEL_NONE, texture=tex,
            multiscatter=np.clip(colour, 0.0, 1.0) if multiscatter else None)], normal=normal)

    def _ShaderNodeBsdfMetallic(self, src: Source, depth) -> Closure:
        roughness_map, roughness = self._mapped_factor(src.input('Roughness'))
        multiscatter = self._distribution(src)
        self._anisotropy_ignored(src, 'Anisotropy')
        normal = self._normal(src)
        self._thin_film_ignored(src)
        if src.node.fresnel_type == 'PHYSICAL_CONDUCTOR':
            n, _ = self._constant_color(src.input('IOR'))
            k, _ = self._constant_color(src.input('Extinction'))
            n, k = np.maximum(n, 1e-5), np.maximum(k, 0.0)
            return Closure(lobes=[SpecularLobe(
                weight=np.ones(3), roughness=roughness, fresnel_mode=FRESNEL_CONDUCTOR,
                roughness_texture=roughness_map, param_a=n, param_b=k,
                multiscatter=layering.conductor_fss(n, k) if multiscatter else None)], normal=normal)
        base, tex = self.color(src.input('Base Color'))
        tint, _ = self._constant_color(src.input('Edge Tint'))
        f0, edge = np.clip(base, 0, 1), np.clip(tint, 0, 1)
        mean_f0 = np.clip(f0 * (self.images.mean_color(tex) if tex >= 0 else 1.0), 0, 1)
        return Closure(lobes=[SpecularLobe(
            weight=np.ones(3), roughness=roughness, fresnel_mode=FRESNEL_F82,
            param_a=f0, param_b=edge, texture=tex, roughness_texture=roughness_map,
            multiscatter=layering.f82_fss(mean_f0, layering.f82_b_from_tint(mean_f0, edge)) if multiscatter else None)],
            normal=normal)

    def _ShaderNodeBsdfGlass(self, src: Source, depth, reflection: bool = True) -> Closure:
        color, _ = self._constant_color(src.input('Color'))
        roughness = self._averaged_factor(src.input('Roughness'))
        multiscatter = self._distribution(src)
        normal = self._normal(src)
        if reflection:
            self._thin_film_ignored(src)
        closure = glass_closure(color, self.scalar(src.input('IOR')), roughness, multiscatter, reflection)
        closure.normal = normal
        return closure

    def _ShaderNodeBsdfRefraction(self, src: Source, depth) -> Closure:
        return self._ShaderNodeBsdfGlass(src, depth, reflection=False)

    def _ShaderNodeBsdfPrincipled(self, src: Source, depth) -> Closure:
        node = src.node
        # Cycles clamps the base colour: at 0, and at 1 for a metal's F0 (svm closure.h).
        base, base_tex = self.color(src.input('Base Color'), low=0.0)
        metallic_map, metallic = self._mapped_factor(src.input('Metallic'))
        # From the program already read (reading the socket again reused the reader's memo of
        # node indices from the first program: an IndexError, depending on object ids).
        base_f0 = self.images.patterns.add(self.images.patterns.program(base_tex).clamped(0.0, 1.0)) \
            if is_pattern(base_tex) and (metallic > 0.0 or metallic_map >= 0) else None
        roughness_map, roughness = self._mapped_factor(src.input('Roughness'))
        inputs = PrincipledInputs(
            base_color=base, base_texture=base_tex, base_texture_f0=base_f0,
            metallic=metallic, metallic_texture=metallic_map,
            roughness=roughness, roughness_texture=roughness_map, patterns=self.images.patterns,
            ior=self.scalar(src.input('IOR')),
            specular_ior_level=self.scalar(src.input('Specular IOR Level')),
            specular_tint=self._constant_color(src.input('Specular Tint'))[0],
            transmission=self.factor(src.input('Transmission Weight')),
            multiscatter=getattr(node, "distribution", 'MULTI_GGX') == 'MULTI_GGX')
        inputs.coat_weight = max(self._averaged_factor(src.input('Coat Weight'), clamp=False), 0.0)
        if inputs.coat_weight > 0.0:
            inputs.coat_roughness = self._averaged_factor(src.input('Coat Roughness'))
            inputs.coat_ior = self._averaged_factor(src.input('Coat IOR'), clamp=False)
            inputs.coat_tint = self._constant_color(src.input('Coat Tint'))[0]
        inputs.emission_color, inputs.emission_texture = self.color(src.input('Emission Color'))
        inputs.emission_strength = self.scalar(src.input('Emission Strength'))
        self._distribution(src)
        normal = self._normal(src)
        self._anisotropy_ignored(src, 'Anisotropic')
        self._thin_film_ignored(src)
        for name in ('Sheen Weight', 'Subsurface Weight'):
            if self.scalar(src.input(name)) > 0.0:
                self.note(f"{node_label(node)}: {name} > 0 not supported, left out")
        alpha_map, alpha = self._mapped_factor(src.input('Alpha'))
        closure = principled_closure(inputs)
        closure.normal = normal
        # Cycles: the BSDF weighed by Alpha, a Transparent BSDF by 1 − Alpha (the opacity then
        # divides the BSDF again: closures._hashed_opacity).
        if alpha_map >= 0:
            closure = closure.scaled_by_texture(alpha_map, False, self.images.patterns, alpha)
            closure.transparent.append((np.ones(3), self.images.patterns.product(-1, alpha_map, True)))
        elif alpha < 1.0:
            closure = closure.scaled(alpha)
            closure.transparent.append((np.full(3, 1.0 - alpha), -1))
        return closure

    def _unknown_shader(self, src: Source) -> Closure:
        node = src.node
        for name in ('Color', 'Base Color'):
            if name in node.inputs:
                socket = node.inputs[name]
                rgb = self.finite_value(socket) if hasattr(socket, "default_value") \
                    else np.full(3, 0.8)
                self.note(f"{node_label(node)} is not supported: approximated as a diffuse "
                          f"surface of its {name}")
                return Closure(diffuse=[(rgb, -1)])
        self.note(f"{node_label(node)} is not supported: approximated as diffuse 0.8 grey")
        return Closure(diffuse=[(np.full(3, 0.8), -1)])

    def _constant_color(self, at: Socket) -> tuple[np.ndarray, int]:
        rgb, tex = self.color(at)
        if tex >= 0:
            mean = self.images.mean_color(tex)
            self.note(f"image on '{at.name}' replaced by its average colour")
            return rgb * mean, -1
        return rgb, -1

    def _distribution(self, src: Source) -> bool:
        """Whether the node's lobe is Multiscatter GGX (GGX with the energy single scattering
        loses given back, core/layering.py); other distributions are read as GGX, with a note."""
        distribution = getattr(src.node, "distribution", 'GGX')
        if distribution not in {'GGX', 'MULTI_GGX'}:
            self.note(f"{node_label(src.node)}: {distribution} distribution read as GGX")
        return distribution == 'MULTI_GGX'

    def _normal(self, src: Source) -> int:
        """The node program of a shader's linked Normal (Bump, Normal Map, …: the shading
        normal the G-buffer takes), -1 for none; a linked Coat Normal or Tangent is noted as
        left out."""
        for name in ('Coat Normal', 'Tangent'):
            if name in src.node.inputs and follow(src.input(name)).is_linked:
                self.note(f"{node_label(src.node)}: linked '{name}' ignored")
        if 'Normal' not in src.node.inputs or not follow(src.input('Normal')).is_linked:
            return -1
        program, why = self.programs.normal_program(src.input('Normal'))
        if program is None:
            self.note(f"{why} (feeding '{node_label(src.node)}: Normal'): the mesh's normal used")
            return -1
        return self.images.patterns.add(program)

    def _anisotropy_ignored(self, src: Source, name) -> None:
        if name in src.node.inputs and self.scalar(src.input(name)) != 0.0:
            self.note(f"{node_label(src.node)}: {name} ignored (isotropic GGX)")

    def _thin_film_ignored(self, src: Source) -> None:
        if 'Thin Film Thickness' in src.node.inputs and \
                self.scalar(src.input('Thin Film Thickness')) > 0.0:
            self.note(f"{node_label(src.node)}: thin film ignored")

    def to_material(self, name: str, closure: Closure) -> Material:
        material, notes = material_from_closure(name, closure, self.images)
        material.needs_tangents = self.programs.uses_tangents and material.normal_texture >= 0
        for text in notes:
            self.note(text)
        return material


def _plain_image(src: Source) -> bool:
    """An Image Texture's Color at the render UV map (its Vector unlinked, or from a UV Map or
    a Texture Coordinate's UV): read as the image itself, no program needed."""
    if src.output.identifier == 'Alpha' or src.node.outputs['Alpha'].is_linked:
        return False
    vector = follow(src.input('Vector'))
    return not vector.is_linked or vector.node.bl_idname == 'ShaderNodeUVMap' and \
        not vector.node.uv_map or (vector.node.bl_idname == 'ShaderNodeTexCoord'
                                   and vector.output.name == 'UV' and not vector.node.from_instancer)


def default_material() -> Material:
    return Material(name=DEFAULT_MATERIAL_NAME, diffuse_color=np.full(3, 0.8))


def _linked(socket) -> bool:
    """Whether something reaches this socket (through reroutes, muted nodes and groups)."""
    if socket is None:
        return False
    source = follow(Socket(socket))
    return source is not None and source.is_linked


def read_material(material: bpy.types.Material, images: ImageTable) -> Material:
    """The renderer's description of a Blender material (notes in `Material.warnings`, one
    combined warning per material)."""
    reader = MaterialReader(material.name, images)
    reader.programs.material_index = int(material.pass_index)
    tree = material.node_tree if uses_nodes(material) else None
    output = active_output(tree, 'ShaderNodeOutputMaterial') if tree is not None else None
    surface = Socket(output.inputs['Surface']) if output is not None else None
    source = follow(surface) if surface is not None else None
    volume = output is not None and _linked(output.inputs.get('Volume'))
    if volume:
        reader.note("its Volume shader is left out (Localized GI renders surfaces only; Cycles "
                    "renders the volume)")
    if output is not None and _linked(output.inputs.get('Displacement')):
        method = getattr(material, "displacement_method", 'BUMP')
        what = {'BUMP': "bumps its normals with it", 'DISPLACEMENT': "moves its surface with it",
                'BOTH': "moves its surface and bumps its normals with it"}.get(method, "uses it")
        reader.note(f"its Displacement is left out (the surface renders flat; Cycles {what})")
    # A chain that ends inside a group is a (black) closure, not a missing surface.
    if source is None or (not source.is_linked and source.holder == surface.socket):
        why = ("does not use nodes" if tree is None else
               "has no Material Output node" if output is None else
               "has only a Volume shader, which Localized GI leaves out (Cycles renders the "
               "volume, its surface transparent)" if volume else
               "has nothing linked to its Material Output's Surface")
        viewport, _ = finite(as_rgb(material.diffuse_color))
        result = Material(name=material.name, diffuse_color=viewport)
        result.warnings.append(
            f"Material '{material.name}' {why}: rendered as diffuse with its viewport colour "
            f"({viewport[0]:.3g}, {viewport[1]:.3g}, {viewport[2]:.3g})")
        return result
    try:
        result = reader.to_material(material.name, reader.shader(surface))
    except Exception as error:  # never let an odd node tree stop the render
        reader.note(f"could not be read ({type(error).__name__}: {error})")
        result = Material(name=material.name,
                          diffuse_color=finite(as_rgb(material.diffuse_color))[0])
    if reader.notes:
        result.warnings.append(f"Material '{material.name}': " + "; ".join(reader.notes))
    return result


class MaterialTable:
    """Scene-wide material list; index 0 is Cycles' default surface for empty slots."""

    def __init__(self, images: ImageTable):
        self.images = images
        self.materials: list[Material] = [default_material()]
        self._index: dict[str, int] = {}

    def index_of(self, material: bpy.types.Material | None) -> int:
        if material is None:
            return 0
        key = material.original.name if material.original is not None else material.name
        if key not in self._index:
            self.materials.append(read_material(material, self.images))
            self._index[key] = len(self.materials) - 1
        return self._index[key]

    def warnings(self) -> list[str]:
        return [w for m in self.materials for w in m.warnings]
