"""Shader nodes read into node programs (core/patterns.py): the bpy side of procedural textures.

`ProgramReader.program(at)` follows what feeds an input socket (through reroutes, muted nodes
and groups, `nodes.follow`) and turns the nodes on the way into a `Program`, converting values
between float, colour and vector as Cycles converts them (a colour to a float by its luminance,
a vector by the mean of its components, a float to a triple by repeating it). A node outside
`SUPPORTED` makes the whole input fall back to the reader's constant (with a note naming the
node), as it did before programs existed. Color Ramps are baked to RAMP_TABLE_SIZE + 1 entries by
Blender's own evaluate, as Cycles bakes them, and stored as one-row images of the atlas.
"""
from __future__ import annotations

import contextlib
import sys

import numpy as np

from ..core import patterns
from ..core.closures import finite
from ..core.color import as_rgb
from .nodes import Socket, Source, follow, node_label

# Cycles' default for an unlinked texture Vector: Generated (Image Texture: UV).
SUPPORTED = {
    'ShaderNodeValue': "Value", 'ShaderNodeRGB': "RGB", 'ShaderNodeTexCoord': "Texture Coordinate",
    'ShaderNodeUVMap': "UV Map", 'ShaderNodeMapping': "Mapping", 'ShaderNodeMath': "Math",
    'ShaderNodeVectorMath': "Vector Math", 'ShaderNodeMix': "Mix", 'ShaderNodeMixRGB': "Mix (legacy)",
    'ShaderNodeInvert': "Invert Color", 'ShaderNodeRGBToBW': "RGB to BW",
    'ShaderNodeSeparateXYZ': "Separate XYZ", 'ShaderNodeCombineXYZ': "Combine XYZ",
    'ShaderNodeSeparateColor': "Separate Color", 'ShaderNodeCombineColor': "Combine Color",
    'ShaderNodeClamp': "Clamp", 'ShaderNodeMapRange': "Map Range", 'ShaderNodeValToRGB': "Color Ramp",
    'ShaderNodeHueSaturation': "Hue/Saturation/Value", 'ShaderNodeGamma': "Gamma",
    'ShaderNodeBrightContrast': "Brightness/Contrast", 'ShaderNodeTexChecker': "Checker Texture",
    'ShaderNodeTexGradient': "Gradient Texture", 'ShaderNodeTexBrick': "Brick Texture",
    'ShaderNodeTexImage': "Image Texture", 'ShaderNodeTexNoise': "Noise Texture",
    'ShaderNodeTexWhiteNoise': "White Noise Texture", 'ShaderNodeTexMagic': "Magic Texture",
    'ShaderNodeTexWave': "Wave Texture", 'ShaderNodeFresnel': "Fresnel",
    'ShaderNodeLayerWeight': "Layer Weight", 'ShaderNodeBump': "Bump",
    'ShaderNodeNormalMap': "Normal Map", 'ShaderNodeTexVoronoi': "Voronoi Texture (2D, 3D)",
    'ShaderNodeRGBCurve': "RGB Curves",
    'ShaderNodeVectorCurve': "Vector Curves", 'ShaderNodeFloatCurve': "Float Curve",
    'ShaderNodeObjectInfo': "Object Info", 'ShaderNodeNewGeometry': "Geometry",
    'ShaderNodeVectorRotate': "Vector Rotate", 'ShaderNodeBlackbody': "Blackbody",
}
MAX_PROGRAM_NODES = 4096


@contextlib.contextmanager
def _deep_graphs():
    """Room for a chain of MAX_PROGRAM_NODES nodes read recursively (a few frames a node)."""
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 8 * MAX_PROGRAM_NODES))
    try:
        yield
    finally:
        sys.setrecursionlimit(limit)


class Unsupported(Exception):
    """A node (or a setting of one) that programs do not evaluate: the input keeps its constant."""


def _output_kind(socket) -> str:
    return 'f' if socket.type in ('VALUE', 'INT', 'BOOLEAN') else \
        'vector' if socket.type == 'VECTOR' else 'color'


def _by_identifier(sockets, identifier: str):
    for s in sockets:
        if s.identifier == identifier:
            return s
    raise Unsupported(f"no socket {identifier!r}")


class ProgramReader:
    """Builds programs for one material (or world); `images` is the scene's ImageTable (image
    nodes and baked ramps), `note` the reader's note function."""

    def __init__(self, images, note):
        self.images = images
        self.note = note
        self._memo: dict = {}
        self.uses_tangents = False     # a tangent-space Normal Map was read
        self.material_index = 0        # Object Info's Material Index: the material's pass index

    def program(self, at: Socket) -> tuple[patterns.Program | None, str]:
        """The program of what feeds `at` as an RGB triple, or (None, why not) if a node on the
        way is not supported."""
        program = patterns.Program()
        try:
            with _deep_graphs():
                program.output = program.as_triple(self._value(program, at, 'color'))
        except Unsupported as why:
            return None, str(why)
        return program, ""

    def factor_program(self, at: Socket) -> patterns.Program | None:
        """The program of a factor clamped into [0, 1] (a Mix Shader's), as a grey triple; None
        if a node on the way is not supported (the reader then reads it as a constant)."""
        program = patterns.Program()
        try:
            with _deep_graphs():
                value = self._value(program, at, 'f')
        except Unsupported:
            return None
        program.output = program.as_triple(
            program.add('clamp', value, program.value(0.0), program.value(1.0), params=('MINMAX',)))
        return program

    def normal_program(self, at: Socket) -> tuple[patterns.Program | None, str]:
        """The program of a shader's Normal input (world space, from Bump, Normal Map or any
        vector nodes), or (None, why not)."""
        program = patterns.Program()
        try:
            with _deep_graphs():
                program.output = self._value(program, at, 'vector', self._shading_normal)
        except Unsupported as why:
            return None, str(why)
        return program, ""

    @staticmethod
    def _shading_normal(program) -> int:
        return program.add('coordinate', params=('SHADING_NORMAL',))

    # --- values of sockets ------------------------------------------------------------------
    def _value(self, program: patterns.Program, at: Socket, want: str, default=None) -> int:
        """The node index of `at`'s value as `want` ('f', 'color' or 'vector'); an unlinked
        socket is its default value, or `default` (a program node builder) if it has none. A
        node output read twice is read once (`_read`), so a graph that reuses outputs stays
        linear in its size."""
        if len(program.nodes) > MAX_PROGRAM_NODES:
            raise Unsupported(f"more than {MAX_PROGRAM_NODES} nodes")
        src = follow(at)
        if not src.is_linked:
            if default is not None and (src.holder is None or getattr(src.holder, "hide_value", False)):
                return self._convert(program, default(program), 'vector', want)
            holder = src.holder
            if holder is None or not hasattr(holder, "default_value"):
                return self._constant(program, np.zeros(3), want)
            value, _ = finite(as_rgb(holder.default_value) if np.ndim(holder.default_value)
                              else [float(holder.default_value)] * 3)
            if np.ndim(holder.default_value) == 0:
                return self._constant(program, value, want, scalar=True)
            kind = 'vector' if holder.type == 'VECTOR' else 'color'
            node = program.color(value)
            return self._convert(program, node, kind, want)
        return self._convert(program, self._read(program, src), _output_kind(src.output), want)

    def _read(self, program, src: Source) -> int:
        key = (id(program), src.output.as_pointer(), tuple(g.as_pointer() for g in src.groups))
        if key not in self._memo:
            read = getattr(self, "_" + src.node.bl_idname, None)
            if read is None:
                raise Unsupported(f"{node_label(src.node)} is not supported")
            self._memo[key] = read(program, src)
        return self._memo[key]

    def _constant(self, program, value, want, scalar=False) -> int:
        if want == 'f':
            return program.value(value[0] if scalar else
                                 float(np.dot(value, [0.2126, 0.7152, 0.0722])))
        return program.color(value)

    def _convert(self, program, node: int, kind: str, want: str) -> int:
        if want == 'f':
            return program.as_float(node, vector=kind == 'vector')
        return program.as_triple(node)

    def _f(self, program, src: Source, key) -> int:
        return self._value(program, src.input(key), 'f')

    def _v(self, program, src: Source, key, default=None) -> int:
        return self._value(program, src.input(key), 'vector', default)

    def _c(self, program, src: Source, key) -> int:
        return self._value(program, src.input(key), 'color')

    def _socket(self, src: Source, identifier: str) -> Socket:
        return Socket(_by_identifier(src.node.inputs, identifier), src.groups)

    @staticmethod
    def _generated(program) -> int:
        return program.add('coordinate', params=('GENERATED',))

    @staticmethod
    def _uv(program) -> int:
        return program.add('coordinate', params=('UV',))

    # --- input and converter nodes --------------------------------------------------------
    def _ShaderNodeValue(self, program, src):
        return program.value(finite([src.output.default_value])[0][0])

    def _ShaderNodeRGB(self, program, src):
        return program.color(finite(as_rgb(src.output.default_value))[0])

    def _ShaderNodeTexCoord(self, program, src):
        name = src.output.identifier
        if src.node.object is not None and name == 'Object':
            raise Unsupported(f"{node_label(src.node)}: Object coordinates of another object")
        if getattr(src.node, "from_instancer", False):
            raise Unsupported(f"{node_label(src.node)}: From Instancer")
        kind = {'UV': 'UV', 'Generated': 'GENERATED', 'Object': 'OBJECT', 'Normal': 'NORMAL',
                'Reflection': 'REFLECTION'}.get(name)
        if kind is None:
            raise Unsupported(f"{node_label(src.node)}: its {name} output is not supported")
        return program.add('coordinate', params=(kind,))

    def _ShaderNodeNewGeometry(self, program, src):
        output = src.output.identifier
        if output not in ('Position', 'Normal', 'True Normal', 'Incoming'):
            raise Unsupported(f"{node_label(src.node)}: its {output} output is not supported")
        return program.add('geometry', params=(output,))

    def _ShaderNodeObjectInfo(self, program, src):
        output = src.output.identifier
        if output == 'Material Index':
            return program.value(float(self.material_index))
        if output not in patterns.OBJECT_INFO:
            raise Unsupported(f"{node_label(src.node)}: its {output} output is not supported")
        return program.add('object_info' if output in ('Location', 'Color') else 'object_info_value',
                           params=(output,))

    def _ShaderNodeUVMap(self, program, src):
        if getattr(src.node, "from_instancer", False):
            raise Unsupported(f"{node_label(src.node)}: From Instancer")
        if src.node.uv_map:
            self.note(f"{node_label(src.node)}: UV map '{src.node.uv_map}' read as the render UV map")
        return self._uv(program)

    def _ShaderNodeMapping(self, program, src):
        v = self._v(program, src, 'Vector')
        loc = self._v(program, src, 'Location') if 'Location' in src.node.inputs else program.color((0, 0, 0))
        rot = self._v(program, src, 'Rotation') if 'Rotation' in src.node.inputs else program.color((0, 0, 0))
        scale = self._v(program, src, 'Scale')
        return program.add('mapping', v, loc, rot, scale, params=(src.node.vector_type,))

    def _ShaderNodeMath(self, program, src):
        op = src.node.operation
        if op not in patterns.MATH_OPS:
            raise Unsupported(f"{node_label(src.node)}: {op} is not supported")
        a, b, c = (self._f(program, src, i) for i in range(3))
        return program.add('math', a, b, c, params=(op, bool(src.node.use_clamp)))

    def _ShaderNodeVectorMath(self, program, src):
        op = src.node.operation
        a, b, c = (self._v(program, src, i) for i in range(3))
        if op in patterns.VECTOR_VALUE_OPS:
            if src.output.identifier != 'Value':
                return program.color((0, 0, 0))
            return program.add('vector_value', a, b, params=(op,))
        if op not in patterns.VECTOR_OPS:
            raise Unsupported(f"{node_label(src.node)}: {op} is not supported")
        if src.output.identifier == 'Value':
            return program.value(0.0)
        scale = self._f(program, src, 'Scale') if 'Scale' in src.node.inputs else program.value(1.0)
        return program.add('vector', a, b, c, scale, params=(op,))

    def _ShaderNodeMix(self, program, src):
        node = src.node
        kind = node.data_type
        if kind == 'FLOAT':
            fac = self._value(program, self._socket(src, 'Factor_Float'), 'f')
            a = self._value(program, self._socket(src, 'A_Float'), 'f')
            b = self._value(program, self._socket(src, 'B_Float'), 'f')
            return program.add('mix_float', fac, a, b, params=(bool(node.clamp_factor),))
        if kind == 'VECTOR':
            uniform = node.factor_mode == 'UNIFORM'
            fac = self._value(program, self._socket(src, 'Factor_Float' if uniform else 'Factor_Vector'),
                              'f' if uniform else 'vector')
            a = self._value(program, self._socket(src, 'A_Vector'), 'vector')
            b = self._value(program, self._socket(src, 'B_Vector'), 'vector')
            return program.add('mix_vector', fac, a, b, params=(bool(node.clamp_factor),))
        if kind == 'RGBA':
            if node.blend_type not in patterns.BLEND_TYPES:
                raise Unsupported(f"{node_label(node)}: blend {node.blend_type} is not supported")
            fac = self._value(program, self._socket(src, 'Factor_Float'), 'f')
            a = self._value(program, self._socket(src, 'A_Color'), 'color')
            b = self._value(program, self._socket(src, 'B_Color'), 'color')
            return program.add('mix_color', fac, a, b, params=(
                node.blend_type, bool(node.clamp_factor), bool(node.clamp_result)))
        raise Unsupported(f"{node_label(node)}: {kind} mixing is not supported")

    def _ShaderNodeMixRGB(self, program, src):
        node = src.node
        if node.blend_type not in patterns.BLEND_TYPES:
            raise Unsupported(f"{node_label(node)}: blend {node.blend_type} is not supported")
        fac = self._f(program, src, 'Fac')
        a, b = self._c(program, src, 'Color1'), self._c(program, src, 'Color2')
        # The legacy node always clamps its factor (Cycles svm_mix).
        return program.add('mix_color', fac, a, b, params=(node.blend_type, True, bool(node.use_clamp)))

    def _ShaderNodeInvert(self, program, src):
        return program.add('invert', self._f(program, src, 'Fac'), self._c(program, src, 'Color'))

    def _ShaderNodeRGBToBW(self, program, src):
        return program.add('luminance', self._c(program, src, 'Color'))

    def _ShaderNodeSeparateXYZ(self, program, src):
        v = self._v(program, src, 'Vector')
        return program.add('component', v, params=("XYZ".index(src.output.identifier),))

    def _ShaderNodeCombineXYZ(self, program, src):
        return program.add('combine', *(self._f(program, src, k) for k in "XYZ"))

    def _ShaderNodeSeparateColor(self, program, src):
        mode = src.node.mode
        converted = program.add('from_rgb', self._c(program, src, 'Color'), params=(mode,))
        return program.add('component', converted, params=(src.node.outputs[:].index(src.output),))

    def _ShaderNodeCombineColor(self, program, src):
        parts = [self._f(program, src, i) for i in range(3)]
        return program.add('to_rgb', program.add('combine', *parts), params=(src.node.mode,))

    def _ShaderNodeClamp(self, program, src):
        return program.add('clamp', self._f(program, src, 'Value'), self._f(program, src, 'Min'),
                           self._f(program, src, 'Max'), params=(src.node.clamp_type,))

    def _ShaderNodeMapRange(self, program, src):
        node = src.node
        clamp = bool(node.clamp) and node.interpolation_type in ('LINEAR', 'STEPPED')
        if node.data_type == 'FLOAT_VECTOR':
            args = [self._value(program, self._socket(src, k), 'v')
                    for k in ('Vector', 'From_Min_FLOAT3', 'From_Max_FLOAT3', 'To_Min_FLOAT3',
                              'To_Max_FLOAT3', 'Steps_FLOAT3')]
            return program.add('map_range_vector', *args, params=(node.interpolation_type, clamp))
        if node.data_type != 'FLOAT':
            raise Unsupported(f"{node_label(node)}: {node.data_type} mapping is not supported")
        args = [self._value(program, self._socket(src, k), 'f')
                for k in ('Value', 'From Min', 'From Max', 'To Min', 'To Max', 'Steps')]
        return program.add('map_range', *args, params=(node.interpolation_type, clamp))

    def _ShaderNodeBlackbody(self, program, src):
        table = self.images.table("blackbody", patterns.blackbody_table().astype(np.float32))
        return program.add('blackbody', self._f(program, src, 'Temperature'), params=(table,))

    def _ShaderNodeVectorRotate(self, program, src):
        node = src.node
        args = [self._socket(src, k) for k in ('Vector', 'Center', 'Axis', 'Rotation')]
        args = [self._value(program, a, 'v') for a in args] + \
            [self._value(program, self._socket(src, 'Angle'), 'f')]
        return program.add('vector_rotate', *args, params=(node.rotation_type, bool(node.invert)))

    def _ShaderNodeValToRGB(self, program, src):
        node = src.node
        fac = self._f(program, src, 'Fac')
        table = self._ramp_table(node)
        interpolate = node.color_ramp.interpolation != 'CONSTANT'
        op = 'ramp_alpha' if src.output.identifier == 'Alpha' else 'ramp'
        return program.add(op, fac, params=(table, interpolate))

    def _ShaderNodeRGBCurve(self, program, src):
        table, low, high, extrapolate = self._curve_table(src.node, 4)
        return program.add('curves', self._f(program, src, 'Fac'), self._c(program, src, 'Color'),
                           params=(table, low, high, extrapolate))

    def _ShaderNodeVectorCurve(self, program, src):
        table, low, high, extrapolate = self._curve_table(src.node, 3)
        return program.add('curves', self._f(program, src, 'Fac'), self._v(program, src, 'Vector'),
                           params=(table, low, high, extrapolate))

    def _ShaderNodeFloatCurve(self, program, src):
        table, low, high, extrapolate = self._curve_table(src.node, 1)
        return program.add('float_curve', self._f(program, src, 'Factor'),
                           self._f(program, src, 'Value'), params=(table, low, high, extrapolate))

    def _ShaderNodeHueSaturation(self, program, src):
        return program.add('hue_saturation', *(self._f(program, src, k) for k in
                                               ('Hue', 'Saturation', 'Value', 'Fac')),
                           self._c(program, src, 'Color'))

    def _ShaderNodeGamma(self, program, src):
        return program.add('gamma', self._c(program, src, 'Color'), self._f(program, src, 'Gamma'))

    def _ShaderNodeBrightContrast(self, program, src):
        return program.add('bright_contrast', self._c(program, src, 'Color'),
                           self._f(program, src, 'Bright'), self._f(program, src, 'Contrast'))

    # --- textures -------------------------------------------------------------------------
    def _ShaderNodeTexChecker(self, program, src):
        args = (self._v(program, src, 'Vector', self._generated), self._c(program, src, 'Color1'),
                self._c(program, src, 'Color2'), self._f(program, src, 'Scale'))
        return program.add('checker_fac' if src.output.identifier == 'Fac' else 'checker', *args)

    def _ShaderNodeTexGradient(self, program, src):
        v = self._v(program, src, 'Vector', self._generated)
        fac = program.add('gradient', v, params=(src.node.gradient_type,))
        return fac if src.output.identifier == 'Fac' else program.as_triple(fac)

    def _ShaderNodeTexBrick(self, program, src):
        node = src.node
        args = [self._v(program, src, 'Vector', self._generated)]
        args += [self._c(program, src, k) for k in ('Color1', 'Color2', 'Mortar')]
        args += [self._f(program, src, k) for k in ('Scale', 'Mortar Size', 'Mortar Smooth', 'Bias',
                                                     'Brick Width', 'Row Height')]
        params = (float(node.offset), int(node.offset_frequency), float(node.squash),
                  int(node.squash_frequency))
        return program.add('brick_fac' if src.output.identifier == 'Fac' else 'brick', *args, params=params)

    def _ShaderNodeTexNoise(self, program, src):
        node = src.node
        # W is available in 1D and 4D, Offset and Gain only with the types that read them, and
        # Normalize matters with fBm only.
        available = {socket.identifier for socket in node.inputs if not socket.is_unavailable}
        args = [self._v(program, src, 'Vector', self._generated) if 'Vector' in available
                else program.color((0.0, 0.0, 0.0)),
                self._f(program, src, 'W') if 'W' in available else program.value(0.0)]
        args += [self._f(program, src, k) for k in ('Scale', 'Detail', 'Roughness', 'Lacunarity')]
        args += [self._f(program, src, k) if k in available else program.value(d)
                 for k, d in (('Offset', 0.0), ('Gain', 1.0))]
        args.append(self._f(program, src, 'Distortion'))
        op = 'noise_fac' if src.output.identifier == 'Fac' else 'noise'
        normalize = bool(node.normalize) and node.noise_type == 'FBM'
        return program.add(op, *args, params=(normalize, int(node.noise_dimensions[0]), node.noise_type))

    def _ShaderNodeTexVoronoi(self, program, src):
        node = src.node
        dimensions = int(node.voronoi_dimensions[0])
        if dimensions not in (2, 3):
            raise Unsupported(f"{node_label(node)}: {node.voronoi_dimensions} is not supported "
                              "(2D and 3D are)")
        output = src.output.identifier
        if output == 'W':
            return program.value(0.0)         # Cycles: 0 in 2D and 3D
        # W is read in 1D and 4D only (not available in 2D and 3D); Smoothness and Exponent are
        # available only with their feature and metric: their defaults serve otherwise.
        args = [self._v(program, src, 'Vector', self._generated), program.value(0.0)]
        args += [self._f(program, src, k) for k in ('Scale', 'Detail', 'Roughness', 'Lacunarity')]
        available = {socket.identifier for socket in node.inputs if not socket.is_unavailable}
        args += [self._f(program, src, k) if k in available else program.value(d)
                 for k, d in (('Smoothness', 1.0), ('Exponent', 0.5))]
        args.append(self._f(program, src, 'Randomness'))
        params = (dimensions, node.feature, node.distance, bool(node.normalize), output)
        return program.add('voronoi' if output in ('Color', 'Position') else 'voronoi_fac', *args,
                           params=params)

    def _ShaderNodeTexMagic(self, program, src):
        args = [self._v(program, src, 'Vector', self._generated)]
        args += [self._f(program, src, k) for k in ('Scale', 'Distortion')]
        op = 'magic_fac' if src.output.identifier == 'Fac' else 'magic'
        return program.add(op, *args, params=(int(src.node.turbulence_depth),))

    def _ShaderNodeTexWhiteNoise(self, program, src):
        dimensions = int(src.node.noise_dimensions[0])
        # Cycles: an unlinked Vector is (0, 0, 0), not a texture coordinate.
        args = [self._v(program, src, 'Vector'), self._f(program, src, 'W')]
        op = 'white_noise_fac' if src.output.identifier == 'Value' else 'white_noise'
        return program.add(op, *args, params=(dimensions,))

    def _ShaderNodeTexWave(self, program, src):
        node = src.node
        rings = node.wave_type == 'RINGS'
        direction = node.rings_direction if rings else node.bands_direction
        args = [self._v(program, src, 'Vector', self._generated)]
        args += [self._f(program, src, k) for k in ('Scale', 'Distortion', 'Detail', 'Detail Scale',
                                                     'Detail Roughness', 'Phase Offset')]
        return program.add('wave', *args, params=(rings, direction, node.wave_profile))

    def _ShaderNodeTexImage(self, program, src):
        node = src.node
        if node.projection != 'FLAT':
            raise Unsupported(f"{node_label(node)}: {node.projection} projection is not supported")
        magenta = lambda: program.color((1.0, 0.0, 1.0)) if src.output.identifier != 'Alpha' \
            else program.value(1.0)
        if node.image is None:
            self.note(f"{node_label(node)} has no image: shown magenta as Cycles does")
            return magenta()
        notes: list[str] = []
        # Cycles unassociates the colour of a node whose Alpha output is used: a float image's
        # after filtering (below), a byte image's as it is read (ImageTable._read).
        unassociated = node.outputs['Alpha'].is_linked
        index = self.images.index_of(node.image, notes, getattr(node, "image_user", None), unassociated)
        divide = unassociated and node.image.is_float and node.image.alpha_mode in ('STRAIGHT', 'PREMUL')
        for text in notes:
            self.note(text)
        if node.extension != 'REPEAT':
            self.note(f"{node_label(node)}: {node.extension} extension read as Repeat")
        if node.interpolation not in ('Linear', 'Smart'):
            self.note(f"{node_label(node)}: {node.interpolation} interpolation read as Linear")
        if index < 0:
            return magenta()
        v = self._v(program, src, 'Vector', self._uv)
        if src.output.identifier == 'Alpha':
            return program.add('image_alpha', v, params=(index,))
        return program.add('image', v, params=(index, divide))

    def _ShaderNodeFresnel(self, program, src):
        self._normal_ignored(src)
        return program.add('fresnel', self._f(program, src, 'IOR'))

    def _ShaderNodeLayerWeight(self, program, src):
        self._normal_ignored(src)
        return program.add('layer_weight', self._f(program, src, 'Blend'), params=(src.output.identifier,))

    def _ShaderNodeBump(self, program, src):
        node = src.node
        height = patterns.Program()
        height.output = height.as_triple(self._value(height, src.input('Height'), 'f'))
        index = self.images.patterns.add(height)
        args = [self._f(program, src, k) for k in ('Strength', 'Distance')]
        args.append(self._f(program, src, 'Filter Width') if 'Filter Width' in node.inputs
                    else program.value(1.0))
        args.append(self._v(program, src, 'Normal', self._shading_normal))
        return program.add('bump', *args, params=(index, bool(node.invert)))

    def _ShaderNodeNormalMap(self, program, src):
        node = src.node
        if node.space == 'TANGENT':
            self.uses_tangents = True
            if node.uv_map:
                self.note(f"{node_label(node)}: UV map '{node.uv_map}' read as the render UV map")
        return program.add('normal_map', self._f(program, src, 'Strength'),
                           self._c(program, src, 'Color'), params=(node.space,))

    def _normal_ignored(self, src):
        if follow(src.input('Normal')).is_linked:
            self.note(f"{node_label(src.node)}: linked Normal ignored (shading normal used)")

    # --- baked tables ---------------------------------------------------------------------
    def _curve_table(self, node, curves: int) -> tuple[int, float, float, bool]:
        """A Curves node's mapping baked as Cycles bakes it (blender/util.h
        curvemapping_color_to_array, curvemapping_float_to_array): RAMP_TABLE_SIZE + 1 entries
        over [min_x, max_x], the least first and greatest last point x of its curves; RGB Curves'
        channels each through the combined curve (C) first. Its image index, min_x, max_x and
        whether the curve extrapolates."""
        mapping = node.mapping
        maps = list(mapping.curves)[:curves]
        low = min(c.points[0].location[0] for c in maps)
        high = max(c.points[len(c.points) - 1].location[0] for c in maps)
        mapping.initialize()
        size = patterns.RAMP_TABLE_SIZE
        table = np.zeros((size + 1, 4), np.float64)
        for i in range(size + 1):
            t = low + i / size * (high - low)
            if curves == 4:
                combined = mapping.evaluate(maps[3], t)
                table[i, :3] = [mapping.evaluate(maps[c], combined) for c in range(3)]
            else:
                table[i, :curves] = [mapping.evaluate(maps[c], t) for c in range(curves)]
        table, bad = finite(table.astype(np.float32))
        if bad:
            self.note(f"{node_label(node)}: NaN or infinite curve values read as 0")
        index = self.images.table(f"{node.id_data.name}/{node.name} curves", table)
        return index, float(low), float(high), mapping.extend == 'EXTRAPOLATED'

    def _ramp_table(self, node) -> int:
        """The image index of the node's Color Ramp baked as Cycles bakes it
        (RAMP_TABLE_SIZE + 1 evaluations at i / RAMP_TABLE_SIZE: a Constant ramp's step at 0.3
        falls at 77/256 in Cycles 5.0.1, measured; 256 at i / 255 put it at 77/255)."""
        ramp = node.color_ramp
        size = patterns.RAMP_TABLE_SIZE
        table = np.array([ramp.evaluate(i / size) for i in range(size + 1)], np.float32)
        table, bad = finite(table)
        if bad:
            self.note(f"{node_label(node)}: NaN or infinite colours read as 0")
        return self.images.table(f"{node.id_data.name}/{node.name} ramp", table.astype(np.float32))
