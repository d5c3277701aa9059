"""Blender shader node trees reduced to the renderer's `Material`: Lambert, GGX lobes, emission.

Reads what Cycles would render from the active Material Output: Principled BSDF (its metallic
F82-tint lobe, its dielectric specular layer with the Specular IOR Level rescaling Cycles applies,
its diffuse base), Diffuse, Glossy, Metallic (Physical Conductor n, k or F82), Emission, Mix and
Add Shader, and Image Textures on colour inputs (pixels made scene-linear). Everything else gets a
named approximation (the socket's own default value, an image's average) and one warning per
material, never an exception. `NodeReader` is shared with the world exporter.

Texture convention for `SpecularLobe.texture`: with FRESNEL_F82 the image multiplies `param_a`
(F0, the base colour); with every other Fresnel mode it multiplies `weight`.
"""
from __future__ import annotations

import warnings as _warnings
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..scene import (FRESNEL_CONDUCTOR, FRESNEL_DIELECTRIC, FRESNEL_F82, FRESNEL_NONE, Image,
                    Material, SpecularLobe)

# What Cycles shows for a texture whose file is missing.
MISSING_TEXTURE_COLOR = np.array([1.0, 0.0, 1.0])
# Cycles' default surface (no material, empty slot): Diffuse BSDF with colour 0.8.
DEFAULT_MATERIAL_NAME = "Default"
MAX_LOBES = 2
# Rec.709 luminance: Blender's implicit colour → float socket conversion.
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
# Colour spaces whose byte pixels Blender hands out unconverted and that are already linear.
LINEAR_COLORSPACES = {'Linear Rec.709', 'Linear CIE-XYZ E', 'Linear CIE-XYZ D65', 'Non-Color',
                      'Linear FilmLight E-Gamut', 'Linear Rec.2020', 'Linear DCI-P3 D65',
                      'ACEScg', 'ACES2065-1', 'Raw', 'Linear'}


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding (the piecewise curve OCIO's 'sRGB' space uses)."""
    encoded = np.asarray(encoded, np.float32)
    return np.where(encoded <= 0.04045, encoded / 12.92,
                    ((np.maximum(encoded, 0.04045) + 0.055) / 1.055) ** 2.4).astype(np.float32)


def f0_from_ior(ior: float) -> float:
    """Normal-incidence reflectance of a dielectric (Cycles `F0_from_ior`)."""
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def ior_from_f0(f0: float) -> float:
    """Inverse of `f0_from_ior`, with Cycles' clamp of F0 to [0, 0.99] (`ior_from_F0`)."""
    sqrt_f0 = np.sqrt(np.clip(f0, 0.0, 0.99))
    return float((1.0 + sqrt_f0) / (1.0 - sqrt_f0))


def principled_specular_ior(ior: float, specular_ior_level: float) -> float:
    """The IOR the Principled BSDF's dielectric layer really uses.

    Cycles (svm_node_closure_bsdf, "Apply IOR adjustment"): F0 = F0_from_ior(ior) scaled by
    2·level, turned back into an IOR; level 0.5 leaves the IOR input untouched, level 0 turns the
    specular layer off (IOR 1), level 1 doubles F0. An IOR below 1 stays below 1.
    """
    ior = max(float(ior), 1e-5)
    level = max(float(specular_ior_level), 0.0)
    if level == 0.5:
        return ior
    eta = ior_from_f0(f0_from_ior(ior) * 2.0 * level)
    if ior < 1.0:
        eta = 1.0 / eta
    return eta


def _rgb(value) -> np.ndarray:
    values = np.asarray(value, np.float64).ravel()
    if values.size == 1:
        return np.full(3, float(values[0]))
    return values[:3].copy()


def _luminance(rgb: np.ndarray) -> float:
    return float(np.dot(LUMINANCE_WEIGHTS, rgb))


class ImageTable:
    """Scene-wide list of exported images; pixels read once per image (and across frames when
    a persistent `cache` dict is given)."""

    def __init__(self, cache: dict | None = None):
        self.images: list[Image] = []
        self._index: dict[str, int] = {}
        self._cache = cache if cache is not None else {}

    def index_of(self, image: bpy.types.Image, notes: list[str]) -> int:
        """Index of the image's scene-linear pixels, or -1 (with a note) if it has none."""
        name = image.name
        if name in self._index:
            return self._index[name]
        pixels = self._pixels(image, notes)
        if pixels is None:
            self._index[name] = -1
            return -1
        self.images.append(Image(name=name, pixels=pixels))
        self._index[name] = len(self.images) - 1
        return self._index[name]

    def mean_color(self, index: int) -> np.ndarray:
        if index < 0:
            return MISSING_TEXTURE_COLOR.copy()
        return self.images[index].pixels[..., :3].reshape(-1, 3).mean(axis=0).astype(np.float64)

    def _pixels(self, image: bpy.types.Image, notes: list[str]) -> np.ndarray | None:
        key = (image.name, image.filepath, image.colorspace_settings.name, image.source)
        cached = self._cache.get(key)
        if cached is not None and not image.is_dirty:
            return cached
        if image.source in {'SEQUENCE', 'MOVIE', 'TILED'}:
            notes.append(f"image '{image.name}' is a {image.source.lower()}: its current "
                         "frame/first tile is used")
        # `size` asks Blender for the image buffer, which loads the file if it is not loaded yet.
        width, height = image.size[:]
        if not image.has_data or width == 0 or height == 0:
            notes.append(f"image '{image.name}' has no pixels (file "
                         f"'{bpy.path.abspath(image.filepath) or image.filepath}' missing or "
                         "unreadable): shown magenta as Cycles does")
            return None
        channels = image.channels
        flat = np.empty(width * height * channels, np.float32)
        image.pixels.foreach_get(flat)
        pixels = flat.reshape(height, width, channels)
        if channels != 4:
            rgba = np.ones((height, width, 4), np.float32)
            rgba[..., :min(channels, 3)] = pixels[..., :3]
            if channels == 1:
                rgba[..., 1] = rgba[..., 2] = pixels[..., 0]
            pixels = rgba
        colorspace = image.colorspace_settings.name
        # Blender converts float images to scene linear when it loads them, but hands byte
        # images out as stored (0..1 of the encoded values): decode those ourselves.
        if not image.is_float:
            if colorspace == 'sRGB':
                pixels[..., :3] = srgb_to_linear(pixels[..., :3])
            elif colorspace not in LINEAR_COLORSPACES:
                notes.append(f"image '{image.name}' in colour space '{colorspace}': decoded as "
                             "sRGB")
                pixels[..., :3] = srgb_to_linear(pixels[..., :3])
        pixels = np.ascontiguousarray(pixels, np.float32)
        self._cache[key] = pixels
        return pixels


@dataclass
class Closure:
    """A shader's reflectance before it is packed into a `Material` (sums of weighted terms)."""
    diffuse: list[tuple[np.ndarray, int]] = field(default_factory=list)   # (rgb, texture)
    lobes: list[SpecularLobe] = field(default_factory=list)
    emission: list[tuple[np.ndarray, int]] = field(default_factory=list)  # (radiance rgb, texture)

    def scaled(self, factor: float) -> Closure:
        return Closure(
            diffuse=[(rgb * factor, tex) for rgb, tex in self.diffuse],
            lobes=[SpecularLobe(weight=l.weight * factor, roughness=l.roughness,
                                fresnel_mode=l.fresnel_mode, param_a=l.param_a.copy(),
                                param_b=l.param_b.copy(), texture=l.texture) for l in self.lobes],
            emission=[(rgb * factor, tex) for rgb, tex in self.emission],
        )

    def plus(self, other: Closure) -> Closure:
        return Closure(self.diffuse + other.diffuse, self.lobes + other.lobes,
                       self.emission + other.emission)


class NodeReader:
    """Evaluates sockets of one node tree to constants and image references, noting each
    approximation it makes (shared by materials and the world)."""

    def __init__(self, owner: str, images: ImageTable):
        self.owner = owner
        self.images = images
        self.notes: list[str] = []

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    @staticmethod
    def source(socket) -> bpy.types.NodeSocket | None:
        """The output socket feeding `socket`, through reroutes and muted nodes (None: unlinked)."""
        for _ in range(256):  # a cycle-proof bound on chains of reroutes
            if not socket.is_linked:
                return None
            link = socket.links[0]
            if not link.is_valid or link.is_muted:
                return None
            node = link.from_node
            if node.bl_idname == 'NodeReroute':
                socket = node.inputs[0]
                continue
            if node.mute:
                passthrough = [l for l in node.internal_links if l.to_socket == link.from_socket]
                if not passthrough:
                    return None
                socket = passthrough[0].from_socket
                continue
            return link.from_socket
        return None

    def color(self, socket) -> tuple[np.ndarray, int]:
        """(rgb, image index): the socket's colour is rgb × image (image -1: constant)."""
        src = self.source(socket)
        if src is None:
            return _rgb(socket.default_value), -1
        node = src.node
        kind = node.bl_idname
        if kind in {'ShaderNodeTexImage', 'ShaderNodeTexEnvironment'}:
            index = self.image_index(node)
            if index < 0:
                return MISSING_TEXTURE_COLOR.copy(), -1
            if src.name == 'Alpha':
                alpha = float(self.images.images[index].pixels[..., 3].mean())
                self.note(f"{_node_label(node)}: Alpha output used as its average {alpha:.3g}")
                return np.full(3, alpha), -1
            return np.ones(3), index
        if kind in {'ShaderNodeRGB', 'ShaderNodeValue'}:
            return _rgb(src.default_value), -1
        return self.approximate(socket, node), -1

    def scalar(self, socket) -> float:
        src = self.source(socket)
        if src is None:
            return float(np.mean(_rgb(socket.default_value))) \
                if np.ndim(socket.default_value) else float(socket.default_value)
        node = src.node
        if node.bl_idname in {'ShaderNodeValue', 'ShaderNodeRGB'}:
            return _luminance(_rgb(src.default_value))
        if node.bl_idname == 'ShaderNodeTexImage':
            rgb, index = self.color(socket)
            mean = _luminance(rgb * (self.images.mean_color(index) if index >= 0 else 1.0))
            self.note(f"{_node_label(node)} on '{socket.name}': its average {mean:.3g} used")
            return mean
        return float(np.mean(self.approximate(socket, node)))

    def approximate(self, socket, node) -> np.ndarray:
        """A linked input we cannot evaluate: the socket's own default value, with a note."""
        value = _rgb(socket.default_value) if hasattr(socket, "default_value") else np.zeros(3)
        shown = f"{value[0]:.3g}" if np.all(value == value[0]) else \
            "(" + ", ".join(f"{v:.3g}" for v in value) + ")"
        self.note(f"{_node_label(node)} feeding '{socket.name}' is not supported: "
                  f"'{socket.name}' = {shown} used")
        return value

    def image_index(self, node) -> int:
        image = node.image
        if image is None:
            self.note(f"{_node_label(node)} has no image: shown magenta as Cycles does")
            return -1
        notes: list[str] = []
        index = self.images.index_of(image, notes)
        for text in notes:
            self.note(text)
        if node.bl_idname == 'ShaderNodeTexImage':
            vector = self.source(node.inputs['Vector'])
            if vector is not None and not (vector.node.bl_idname == 'ShaderNodeUVMap' or
                                           (vector.node.bl_idname == 'ShaderNodeTexCoord'
                                            and vector.name == 'UV')):
                self.note(f"{_node_label(node)}: vector from {_node_label(vector.node)} "
                          "ignored, the render UV map used")
            if node.projection != 'FLAT':
                self.note(f"{_node_label(node)}: {node.projection} projection read as FLAT")
        return index


def _node_label(node) -> str:
    kind = node.bl_label if hasattr(node, "bl_label") else node.bl_idname
    return f"{kind} node '{node.name}'" if node.name != kind else f"{kind} node"


class MaterialReader(NodeReader):
    """Turns a material's node tree into a `Closure`, then a `Material`."""

    def shader(self, socket, depth: int = 0) -> Closure:
        src = self.source(socket)
        if src is None:
            return Closure()
        if depth > 64:
            self.note("shader nodes nested too deeply: the rest is left out")
            return Closure()
        if src.type != 'SHADER':
            # Cycles turns a colour linked into a shader socket into an emission shader.
            rgb, tex = self.color(socket)
            return Closure(emission=[(rgb, tex)])
        node = src.node
        read = getattr(self, "_" + node.bl_idname, None)
        if read is None:
            return self._unknown_shader(node)
        return read(node, depth)

    def _ShaderNodeMixShader(self, node, depth) -> Closure:
        fac = float(np.clip(self.scalar(node.inputs[0]), 0.0, 1.0))
        first = self.shader(node.inputs[1], depth + 1).scaled(1.0 - fac)
        second = self.shader(node.inputs[2], depth + 1).scaled(fac)
        return first.plus(second)

    def _ShaderNodeAddShader(self, node, depth) -> Closure:
        return self.shader(node.inputs[0], depth + 1).plus(self.shader(node.inputs[1], depth + 1))

    def _ShaderNodeBsdfDiffuse(self, node, depth) -> Closure:
        rgb, tex = self.color(node.inputs['Color'])
        if self.scalar(node.inputs['Roughness']) > 0.0:
            self.note(f"{_node_label(node)}: Oren-Nayar roughness ignored (Lambert)")
        self._normal_ignored(node)
        return Closure(diffuse=[(rgb, tex)])

    def _ShaderNodeEmission(self, node, depth) -> Closure:
        # A Cycles Emission shader of strength 1 has radiance equal to its colour.
        rgb, tex = self.color(node.inputs['Color'])
        return Closure(emission=[(rgb * self.scalar(node.inputs['Strength']), tex)])

    def _ShaderNodeBsdfAnisotropic(self, node, depth) -> Closure:
        # Glossy BSDF: its identifier since Blender 4.0, when it absorbed Anisotropic BSDF.
        rgb, tex = self.color(node.inputs['Color'])
        self._distribution(node)
        self._anisotropy_ignored(node, 'Anisotropy')
        self._normal_ignored(node)
        return Closure(lobes=[SpecularLobe(
            weight=rgb, roughness=float(np.clip(self.scalar(node.inputs['Roughness']), 0, 1)),
            fresnel_mode=FRESNEL_NONE, texture=tex)])

    def _ShaderNodeBsdfMetallic(self, node, depth) -> Closure:
        roughness = float(np.clip(self.scalar(node.inputs['Roughness']), 0, 1))
        self._distribution(node)
        self._anisotropy_ignored(node, 'Anisotropy')
        self._normal_ignored(node)
        self._thin_film_ignored(node)
        if node.fresnel_type == 'PHYSICAL_CONDUCTOR':
            n, _ = self._constant_color(node.inputs['IOR'])
            k, _ = self._constant_color(node.inputs['Extinction'])
            return Closure(lobes=[SpecularLobe(
                weight=np.ones(3), roughness=roughness, fresnel_mode=FRESNEL_CONDUCTOR,
                param_a=np.maximum(n, 1e-5), param_b=np.maximum(k, 0.0))])
        base, tex = self.color(node.inputs['Base Color'])
        tint, _ = self._constant_color(node.inputs['Edge Tint'])
        return Closure(lobes=[SpecularLobe(
            weight=np.ones(3), roughness=roughness, fresnel_mode=FRESNEL_F82,
            param_a=np.clip(base, 0, 1), param_b=np.clip(tint, 0, 1), texture=tex)])

    def _ShaderNodeBsdfPrincipled(self, node, depth) -> Closure:
        inputs = node.inputs
        base, base_tex = self.color(inputs['Base Color'])
        base = np.maximum(base, 0.0)
        metallic = float(np.clip(self.scalar(inputs['Metallic']), 0, 1))
        roughness = float(np.clip(self.scalar(inputs['Roughness']), 0, 1))
        ior = self.scalar(inputs['IOR'])
        level = self.scalar(inputs['Specular IOR Level'])
        tint, _ = self._constant_color(inputs['Specular Tint'])
        tint = np.maximum(tint, 0.0)
        transmission = float(np.clip(self.scalar(inputs['Transmission Weight']), 0, 1))
        emission_rgb, emission_tex = self.color(inputs['Emission Color'])
        emission_strength = self.scalar(inputs['Emission Strength'])
        self._distribution(node)
        self._normal_ignored(node)
        self._anisotropy_ignored(node, 'Anisotropic')
        self._thin_film_ignored(node)
        for name in ('Coat Weight', 'Sheen Weight', 'Subsurface Weight'):
            if self.scalar(inputs[name]) > 0.0:
                self.note(f"{_node_label(node)}: {name} > 0 not supported, left out")
        if self.scalar(inputs['Alpha']) < 1.0:
            self.note(f"{_node_label(node)}: Alpha < 1 not supported, rendered opaque")
        if transmission > 0.0:
            self.note(f"{_node_label(node)}: Transmission Weight {transmission:.3g} not "
                      "supported, its share left out")

        closure = Closure()
        if emission_strength != 0.0 and np.any(emission_rgb != 0.0):
            closure.emission.append((emission_rgb * emission_strength, emission_tex))
        if metallic > 0.0:
            # Cycles: F82-tint lobe, F0 = clamped base colour, F82 tint = min(specular tint, 1).
            closure.lobes.append(SpecularLobe(
                weight=np.full(3, metallic), roughness=roughness, fresnel_mode=FRESNEL_F82,
                param_a=np.minimum(base, 1.0), param_b=np.minimum(tint, 1.0), texture=base_tex))
        dielectric = (1.0 - metallic) * (1.0 - transmission)
        eta = principled_specular_ior(ior, level)
        if dielectric > 0.0 and eta != 1.0:
            # Cycles scales F0 (not F90) by the tint; as a lobe weight the tint scales both.
            closure.lobes.append(SpecularLobe(
                weight=tint * dielectric, roughness=roughness, fresnel_mode=FRESNEL_DIELECTRIC,
                param_a=np.full(3, eta), param_b=np.zeros(3)))
        if dielectric > 0.0:
            closure.diffuse.append((base * dielectric, base_tex))
        return closure

    def _unknown_shader(self, node) -> Closure:
        for name in ('Color', 'Base Color'):
            if name in node.inputs:
                rgb = _rgb(node.inputs[name].default_value) \
                    if hasattr(node.inputs[name], "default_value") else np.full(3, 0.8)
                self.note(f"{_node_label(node)} is not supported: approximated as a diffuse "
                          f"surface of its {name}")
                return Closure(diffuse=[(rgb, -1)])
        self.note(f"{_node_label(node)} is not supported: approximated as diffuse 0.8 grey")
        return Closure(diffuse=[(np.full(3, 0.8), -1)])

    def _constant_color(self, socket) -> tuple[np.ndarray, int]:
        rgb, tex = self.color(socket)
        if tex >= 0:
            mean = self.images.mean_color(tex)
            self.note(f"image on '{socket.name}' replaced by its average colour")
            return rgb * mean, -1
        return rgb, -1

    def _distribution(self, node) -> None:
        # Multiscatter GGX is GGX plus the energy single scattering loses: read as plain GGX.
        distribution = getattr(node, "distribution", 'GGX')
        if distribution not in {'GGX', 'MULTI_GGX'}:
            self.note(f"{_node_label(node)}: {distribution} distribution read as GGX")

    def _normal_ignored(self, node) -> None:
        for name in ('Normal', 'Coat Normal', 'Tangent'):
            if name in node.inputs and self.source(node.inputs[name]) is not None:
                self.note(f"{_node_label(node)}: linked '{name}' ignored (geometry normal used)")

    def _anisotropy_ignored(self, node, name) -> None:
        if name in node.inputs and self.scalar(node.inputs[name]) != 0.0:
            self.note(f"{_node_label(node)}: {name} ignored (isotropic GGX)")

    def _thin_film_ignored(self, node) -> None:
        if 'Thin Film Thickness' in node.inputs and \
                self.scalar(node.inputs['Thin Film Thickness']) > 0.0:
            self.note(f"{_node_label(node)}: thin film ignored")

    def to_material(self, name: str, closure: Closure) -> Material:
        material = Material(name=name)
        material.diffuse_color, material.diffuse_texture = self._merge_terms(
            closure.diffuse, "diffuse")
        emission, emission_tex = self._merge_terms(closure.emission, "emission")
        if emission_tex >= 0:
            self.note("textured emission replaced by its average colour")
            emission = emission * self.images.mean_color(emission_tex)
        material.emission = emission
        material.lobes = self._merge_lobes(closure.lobes)
        return material

    def _merge_terms(self, terms, what: str) -> tuple[np.ndarray, int]:
        """Sum of rgb × texture terms as one rgb × texture (the average kept if textures mix)."""
        if not terms:
            return np.zeros(3), -1
        textures = {tex for _, tex in terms if tex >= 0}
        if not textures:
            return sum(rgb for rgb, _ in terms), -1
        if len(textures) == 1 and all(tex >= 0 for _, tex in terms):
            return sum(rgb for rgb, _ in terms), textures.pop()
        # Keep the strongest image and scale so that the average colour is right.
        strength = {t: sum(_luminance(rgb * self.images.mean_color(t))
                           for rgb, tex in terms if tex == t) for t in textures}
        kept = max(strength, key=strength.get)
        mean_kept = np.maximum(self.images.mean_color(kept), 1e-6)
        average = sum(rgb * (self.images.mean_color(tex) if tex >= 0 else 1.0)
                      for rgb, tex in terms)
        self.note(f"{what}: constant and textured (or two textured) terms summed; image "
                  f"'{self.images.images[kept].name}' kept, scaled to the average colour")
        return average / mean_kept, kept

    def _merge_lobes(self, lobes: list[SpecularLobe]) -> list[SpecularLobe]:
        merged: list[SpecularLobe] = []
        for lobe in lobes:
            if not np.any(lobe.weight > 0.0):
                continue
            for other in merged:
                if (other.fresnel_mode == lobe.fresnel_mode and other.texture == lobe.texture
                        and np.allclose(other.param_a, lobe.param_a)
                        and np.allclose(other.param_b, lobe.param_b)
                        and abs(other.roughness - lobe.roughness) < 1e-6):
                    other.weight = other.weight + lobe.weight
                    break
            else:
                merged.append(lobe)
        if len(merged) <= MAX_LOBES:
            return merged
        merged.sort(key=lambda l: -_luminance(l.weight))
        kept, dropped = merged[:MAX_LOBES], merged[MAX_LOBES:]
        for lobe in dropped:
            # Fold a dropped lobe's weight into the kept lobe most like it (same Fresnel first).
            target = next((k for k in kept if k.fresnel_mode == lobe.fresnel_mode), kept[-1])
            total = _luminance(target.weight) + _luminance(lobe.weight)
            if total > 0:
                target.roughness = float((target.roughness * _luminance(target.weight) +
                                          lobe.roughness * _luminance(lobe.weight)) / total)
            target.weight = target.weight + lobe.weight
        self.note(f"{len(merged)} specular lobes merged into {MAX_LOBES}")
        return kept


def _active_output(node_tree, kind: str):
    outputs = [n for n in node_tree.nodes if n.bl_idname == kind]
    ranked = sorted(outputs, key=lambda n: (
        getattr(n, "target", 'ALL') not in {'ALL', 'CYCLES'},
        not getattr(n, "is_active_output", False)))
    return ranked[0] if ranked else None


def _uses_nodes(datablock) -> bool:
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", DeprecationWarning)  # use_nodes goes away in 6.0
        return bool(getattr(datablock, "use_nodes", True))


def default_material() -> Material:
    return Material(name=DEFAULT_MATERIAL_NAME, diffuse_color=np.full(3, 0.8))


def read_material(material: bpy.types.Material, images: ImageTable) -> Material:
    """The renderer's description of a Blender material (notes in `Material.warnings`, one
    combined warning per material)."""
    reader = MaterialReader(material.name, images)
    tree = material.node_tree if _uses_nodes(material) else None
    output = _active_output(tree, 'ShaderNodeOutputMaterial') if tree is not None else None
    surface = output.inputs['Surface'] if output is not None else None
    if surface is None or reader.source(surface) is None:
        why = ("does not use nodes" if tree is None else
               "has no Material Output node" if output is None else
               "has nothing linked to its Material Output's Surface")
        viewport = _rgb(material.diffuse_color)
        result = Material(name=material.name, diffuse_color=viewport)
        result.warnings.append(
            f"Material '{material.name}' {why}: rendered as diffuse with its viewport colour "
            f"({viewport[0]:.3g}, {viewport[1]:.3g}, {viewport[2]:.3g})")
        return result
    try:
        result = reader.to_material(material.name, reader.shader(surface))
    except Exception as error:  # never let an odd node tree stop the render
        reader.note(f"could not be read ({type(error).__name__}: {error})")
        result = Material(name=material.name, diffuse_color=_rgb(material.diffuse_color))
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
