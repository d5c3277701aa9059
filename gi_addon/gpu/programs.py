"""Shader programs, compiled once by name and defines, each declaring only what it reads.

A full-screen pass is described by a `PassProgram`: its GLSL file, the libraries it is built
from, its outputs, and its own uniform block (`ParamBlock`, a named std140 struct whose fields
mean one thing only, read in GLSL as `pass_params.<field>`). The samplers a program declares are the known sampler names its source
actually uses, so no pass binds more than it reads; more than `MAX_SAMPLERS` (the 16 every
OpenGL implementation must support) is refused. Passes that look up the world share the
`WorldParams` block (`world_params.rotation`, `world_params.color`). Geometry programs (the
G-buffer and shadow rasterizers) take push constants. Compiled programs are kept for the whole
Blender session (`_COMPILED`, keyed by everything that makes them: source, defines, interface),
so only the first frame pays for compiling; Blender's GPU contexts share shader objects
(unregister drops them).
"""
from __future__ import annotations

import atexit
import re
import time
from dataclasses import dataclass

import numpy as np

from .shaders import library, load_glsl

MAX_SAMPLERS = 16

# Every sampler a pass may read, in the slot order programs declare them.
SAMPLERS = (
    "g_position", "g_normal", "g_geometric", "g_uv",          # G-buffer (samples.glsl)
    "material_table", "image_table", "image_atlas",            # materials (brdf.glsl, images.glsl)
    "light_table", "light_link_table", "visibility", "shadow_maps", "shadow_table",  # lights, shadows
    "world_map", "world_sh", "world_rough",                    # the world (environment.glsl)
    "object_table", "cube_map", "capture_ids",                 # captures (objects.glsl, mirror.glsl)
    "cluster_regions", "cluster_direction", "cluster_radiance", "cluster_area",  # clusters
    "cluster_sky", "ggx_albedo_lut",
    "capture_boxes", "capture_levels",                         # filtered captures
    "shaded_diffuse_direct", "shaded_diffuse_indirect",        # a view's buffers (compose.glsl)
    "shaded_diffuse_color", "shaded_glossy_direct", "shaded_glossy_indirect",
    "shaded_mirror_direct", "shaded_mirror_indirect", "shaded_capture_diffuse",
    "shaded_cluster_lobe0", "shaded_cluster_lobe1", "shaded_cluster_lobe2", "shaded_cluster_diffuse",
    "shaded_transmission", "self_map",                         # glass (compose.glsl, refraction.glsl)
    "shaded_emission", "shaded_environment", "shaded_combined",
    "shaded_glossy_color", "shaded_transmission_color", "rate_slots", "rate_samples",  # adaptive shading
    "film_input", "film_taps",                                 # the film
    "vpl_position", "vpl_normal", "vpl_intensity", "vpl_glossy", "vpl_towards",  # VPLs
    "vpl_total", "vpl_bits", "vpl_sum0", "vpl_sum1", "vpl_sum2", "vpl_sum3", "vpl_sum4", "vpl_sum5",
    "vpl_point_position", "vpl_point_normal", "vpl_point_direct", "vpl_radiance",
)

# What the G-buffer reads where materials turn their normals (gpu/gbuffer.py rasterize).
NORMAL_SAMPLERS = ("material_table", "image_table", "image_atlas", "object_table")

# Samplers that are not plain 2D textures.
SAMPLER_TYPES = {"shadow_maps": 'FLOAT_2D_ARRAY'}

# Compiled shaders of this session, by (kind, name, defines); see the module docstring.
_COMPILED: dict = {}
# Seconds this session spent compiling them: a frame's time limit leaves them out (the first
# frame in a process compiles what later frames reuse), and its stage line shows them apart.
_COMPILING = {"seconds": 0.0, "programs": 0}


def compile_seconds() -> float:
    """Seconds spent compiling programs in this session so far."""
    return _COMPILING["seconds"]


def _create(gpu, info):
    start = time.perf_counter()
    program = gpu.shader.create_from_info(info)
    _COMPILING["seconds"] += time.perf_counter() - start
    _COMPILING["programs"] += 1
    return program


def clear_compiled():
    """Drop the session's compiled shaders (add-on unregister, and at exit, before Blender's own
    exit handler, registered earlier, tears the GPU down)."""
    _COMPILED.clear()


atexit.register(clear_compiled)


_GLSL_TYPES = {"float": ("float", 4, 4), "int": ("int", 4, 4), "vec4": ("vec4", 16, 16),
               "ivec4": ("ivec4", 16, 16), "mat4": ("mat4", 16, 64)}


@dataclass(frozen=True)
class ParamBlock:
    """A std140 uniform block: (field, type) pairs, types float, int, vec4, ivec4, mat4."""
    type_name: str
    fields: tuple[tuple[str, str], ...]

    def layout(self) -> tuple[list[tuple[str, str, int]], int]:
        """(name, type, byte offset) per field and the block's size, by std140's rules."""
        offset, out = 0, []
        for name, kind in self.fields:
            _, align, size = _GLSL_TYPES[kind]
            offset = -(-offset // align) * align
            out.append((name, kind, offset))
            offset += size
        return out, -(-offset // 16) * 16

    def struct(self) -> str:
        body = "".join(f"  {_GLSL_TYPES[k][0]} {n};\n" for n, k in self.fields)
        return f"struct {self.type_name} {{\n{body}}};\n"

    def pack(self, values: dict) -> bytes:
        """The block's bytes; matrices are numpy (4, 4) row-major, written column-major."""
        fields, size = self.layout()
        unknown = set(values) - {n for n, _ in self.fields}
        if unknown:
            raise KeyError(f"{self.type_name} has no field {sorted(unknown)}")
        data = bytearray(size)
        for name, kind, offset in fields:
            v = values.get(name)
            if kind == "mat4":
                a = np.eye(4) if v is None else np.asarray(v, np.float64).reshape(4, 4)
                raw = np.asarray(a, np.float32).T.tobytes()
            elif kind in ("vec4", "ivec4"):
                dtype = np.int32 if kind == "ivec4" else np.float32
                a = np.zeros(4) if v is None else np.asarray(v).ravel()
                raw = np.pad(np.asarray(a, dtype)[:4], (0, max(0, 4 - len(a)))).astype(dtype).tobytes()
            else:
                dtype = np.int32 if kind == "int" else np.float32
                raw = np.asarray(0 if v is None else v, dtype).reshape(()).tobytes()
            data[offset:offset + len(raw)] = raw
        return bytes(data)


WORLD_PARAMS = ParamBlock("WorldParams", (("rotation", "mat4"), ("color", "vec4")))
# motion.glsl's raster projections of the three frames (core/motion.py raster_from_world).
MOTION_PARAMS = ParamBlock("MotionParams", (("raster_now", "mat4"), ("raster_pre", "mat4"),
                                            ("raster_post", "mat4")))


@dataclass(frozen=True)
class PassProgram:
    """A full-screen pass: shaders/<shader> on top of `libraries`, writing `outputs`."""
    shader: str
    libraries: tuple[str, ...]
    outputs: tuple[str, ...]
    params: ParamBlock | None = None


def _strip_comments(source: str) -> str:
    return re.sub(r"//[^\n]*", "", re.sub(r"/\*.*?\*/", "", source, flags=re.S))


_SAMPLER_USE = re.compile(r"(?<![.\w])(" + "|".join(map(re.escape, SAMPLERS)) + r")\b")


def used_samplers(source: str) -> tuple[str, ...]:
    """The known sampler names that `source` (comments removed) refers to, in slot order (one
    scan of the source: a search a sampler took 0.3 s of the first frame's compiles)."""
    found = set(_SAMPLER_USE.findall(_strip_comments(source)))
    return tuple(s for s in SAMPLERS if s in found)


class Programs:
    """Compiled programs of one renderer, by (shader, defines)."""

    def __init__(self, defines: dict | None = None, patterns: str | None = None,
                 normal_patterns: str | None = None):
        import gpu
        self.gpu = gpu
        self.defines = dict(defines or {})
        # The scene's node programs (core/patterns.py glsl_programs), None for none: part of what
        # makes a program, so a scene with other programs compiles its own; the G-buffer's (the
        # shading normals') apart.
        self.patterns = patterns
        self.normal_patterns = normal_patterns
        self._cache = _COMPILED
        self._blocks: dict = {}
        fmt = gpu.types.GPUVertFormat()
        fmt.attr_add(id="pos", comp_type='F32', len=2, fetch_mode='FLOAT')
        vbo = gpu.types.GPUVertBuf(fmt, 3)
        vbo.attr_fill("pos", np.array([(-1, -1), (3, -1), (-1, 3)], np.float32))
        self.fullscreen_triangle = gpu.types.GPUBatch(type='TRIS', buf=vbo)

    def fullscreen(self, spec: PassProgram, defines: dict | None = None):
        """The compiled program of a pass and the samplers it declares."""
        all_defines = {**self.defines, **(defines or {})}
        patterns = self.patterns if "images.glsl" in spec.libraries else None
        key = ("pass", spec, tuple(sorted(all_defines.items())), patterns)
        if key in self._cache:
            return self._cache[key]
        gpu = self.gpu
        source = library("common.glsl", *spec.libraries, defines=all_defines, patterns=patterns) + \
            load_glsl(spec.shader)
        samplers = used_samplers(source)
        if len(samplers) > MAX_SAMPLERS:
            raise RuntimeError(f"pass {spec.shader} reads {len(samplers)} textures, more than the "
                               f"{MAX_SAMPLERS} every GPU supports: {', '.join(samplers)}")
        code = _strip_comments(source)
        blocks = [b for b, name in ((WORLD_PARAMS, "world_params"), (spec.params, "pass_params"))
                  if b is not None and re.search(rf"\b{name}\b", code)]
        info = gpu.types.GPUShaderCreateInfo()
        if blocks:
            info.typedef_source("".join(b.struct() for b in blocks))
        for slot, block in enumerate(blocks):
            info.uniform_buf(slot, block.type_name, "world_params" if block is WORLD_PARAMS else "pass_params")
        info.vertex_in(0, 'VEC2', "pos")
        for slot, sampler in enumerate(samplers):
            info.sampler(slot, SAMPLER_TYPES.get(sampler, 'FLOAT_2D'), sampler)
        for slot, out in enumerate(spec.outputs):
            info.fragment_out(slot, 'VEC4', out)
        info.vertex_source("void main() { gl_Position = vec4(pos, 0.0, 1.0); }")
        info.fragment_source(source)
        program = (_create(gpu, info), samplers, tuple(blocks))
        self._cache[key] = program
        return program

    def block(self, block: ParamBlock, values: dict):
        """A uniform buffer holding `values`: one per block type, updated before each draw (GL
        orders the update after the draws already issued)."""
        data = block.pack(values)
        ubo = self._blocks.get(block)
        if ubo is None:
            ubo = self._blocks[block] = self.gpu.types.GPUUniformBuf(data)
        else:
            ubo.update(data)
        return ubo

    def draw(self, spec: PassProgram, textures: dict, params: dict | None = None,
             world: dict | None = None, defines: dict | None = None):
        """Bind `spec` with its textures and blocks and draw the full-screen triangle into the
        bound framebuffer's viewport. Every sampler the pass reads must be in `textures`."""
        program, samplers, blocks = self.fullscreen(spec, defines)
        program.bind()
        for block in blocks:
            values = world if block is WORLD_PARAMS else params
            name = "world_params" if block is WORLD_PARAMS else "pass_params"
            program.uniform_block(name, self.block(block, values or {}))
        missing = [s for s in samplers if s not in textures]
        if missing:
            raise KeyError(f"pass {spec.shader} needs textures {missing}")
        for sampler in samplers:
            program.uniform_sampler(sampler, textures[sampler])
        self.fullscreen_triangle.draw(program)

    def geometry(self, name: str, blur: bool = False, normals: bool = False, tangents: bool = False):
        """The G-buffer (gbuffer.glsl), motion-vector (motion.glsl) or shadow (shadow.glsl)
        rasterizer; blur: the G-buffer's corners moved over the shutter (MOTION_BLUR); normals:
        materials turn their shading normals and drop samples by their opacity by node programs
        (the G-buffer's MATERIAL_NORMALS, the shadow maps' MATERIAL_OPACITY, reading
        NORMAL_SAMPLERS)."""
        normals = normals and name in ("gbuffer.glsl", "shadow.glsl") and self.normal_patterns is not None
        tangents = tangents and normals
        key = ("geometry", name, blur, self.normal_patterns if normals else None,
               tuple(sorted(self.defines.items())) if normals else (), tangents)
        if key in self._cache:
            return self._cache[key]
        gpu = self.gpu
        info = gpu.types.GPUShaderCreateInfo()
        info.push_constant('MAT4', "clip_from_world")
        iface = gpu.types.GPUStageInterfaceInfo(f"gi_{name.split('.')[0]}_iface")
        iface.smooth('VEC3', "world_position")
        if name == "gbuffer.glsl":
            info.push_constant('VEC4', "eye")
            info.push_constant('VEC4', "eye_forward")
            info.push_constant('FLOAT', "exclude_object")
            info.push_constant('FLOAT', "only_object")
            for slot, (attr, kind) in enumerate((("position", 'VEC3'), ("normal", 'VEC3'),
                                                ("face_normal", 'VEC3'), ("uv", 'VEC2'),
                                                ("index", 'VEC2'))):
                info.vertex_in(slot, kind, attr)
            slot = 5
            if tangents:
                info.define("MATERIAL_TANGENTS")
                info.vertex_in(slot, 'VEC4', "tangent")
                iface.smooth('VEC4', "corner_tangent")
                slot += 1
            if blur:
                info.define("MOTION_BLUR")
                info.push_constant('VEC4', "shutter")
                for slot, attr in enumerate(("shift_a", "shift_b", "turn_a", "turn_b",
                                             "face_turn_a", "face_turn_b"), start=slot):
                    info.vertex_in(slot, 'VEC3', attr)
            iface.smooth('VEC3', "shading_normal")
            iface.smooth('VEC3', "geometric_normal")
            iface.smooth('VEC2', "texcoord")
            iface.flat('VEC2', "ids")
            for slot, out in enumerate(("out_position", "out_normal", "out_geometric", "out_uv")):
                info.fragment_out(slot, 'VEC4', out)
            if normals:
                info.define("MATERIAL_NORMALS")
                for slot, sampler in enumerate(NORMAL_SAMPLERS):
                    info.sampler(slot, 'FLOAT_2D', sampler)
        elif name == "motion.glsl":
            info.typedef_source(MOTION_PARAMS.struct())
            info.uniform_buf(0, MOTION_PARAMS.type_name, "pass_params")
            for slot, attr in enumerate(("position", "pre", "post")):
                info.vertex_in(slot, 'VEC3', attr)
            iface.smooth('VEC3', "pre_position")
            iface.smooth('VEC3', "post_position")
            info.fragment_out(0, 'VEC4', "out_motion")
            info.fragment_out(1, 'VEC4', "out_weight")
        else:
            info.push_constant('VEC4', "origin")
            info.push_constant('VEC4', "travel")
            info.vertex_in(0, 'VEC3', "position")
            info.fragment_out(0, 'VEC4', "out_depth")
            if normals:
                # Shadow maps of surfaces with an opacity program (MATERIAL_OPACITY).
                info.define("MATERIAL_OPACITY")
                info.vertex_in(1, 'VEC2', "uv")
                info.vertex_in(2, 'VEC2', "index")
                iface.smooth('VEC2', "texcoord")
                iface.flat('VEC2', "ids")
                for slot, sampler in enumerate(NORMAL_SAMPLERS):
                    info.sampler(slot, 'FLOAT_2D', sampler)
        info.vertex_out(iface)
        if normals:
            src = library("common.glsl", "fresnel.glsl", "images.glsl", defines=self.defines,
                          patterns=self.normal_patterns) + load_glsl(name)
        else:
            src = library("common.glsl") + load_glsl(name)
        info.vertex_source("#define VERTEX\n" + src)
        info.fragment_source(src)
        program = _create(gpu, info)
        self._cache[key] = program
        return program
