"""Evaluate and time GLSL functions over numpy arrays, for numpy-twin parity tests and shader costs.

`evaluate_glsl(library_source, expression, inputs)` runs one fragment per array element: each input
array ((N,) or (N, 1..4) floats) is packed into an RGBA32F texture, fetched with `texelFetch` and
handed to the expression as a `float` / `vecC` variable of the same name; a full-screen triangle
renders into an RGBA32F target, read back as an (N, 4) float32 array (a float result lands in
column 0, a vec3 in columns 0..2). The expression is either a GLSL expression
(`"fresnel_exact(cos_theta, n, k)"`) or a function body with its own `return`, typed `vec4`
(anything containing `return`). `time_glsl` runs the same expression `iterations` times a pixel
over a large target, each time with the (chosen) inputs nudged by the loop counter and the results
summed, so the compiler can neither hoist nor drop the work, and reports seconds per frame. Both need Blender's
`gpu`: they call `run_in_gpu_context` themselves; the `*_in_context` variants are for code that is
already inside one (to batch many evaluations into a single throw-away render). A formula that
reads the scene's own textures or parameter blocks (the world map, the image atlas, a shadow-map
array) gets them as `textures` (sampler name -> GPUTexture, or (sampler type, GPUTexture) for
another type than 'FLOAT_2D', e.g. 'FLOAT_2D_ARRAY') and `blocks` (instance name -> (ParamBlock,
values), a uniform block as gpu/programs.py declares it, e.g. {'world_params': (WORLD_PARAMS,
resources.world_params)}), bound under the names the shaders use.
"""
from __future__ import annotations

import math
import time

import numpy as np

_VERTEX_SOURCE = "void main() { gl_Position = vec4(pos, 0.0, 1.0); }"

# Widen any scalar or vector result to the vec4 the target stores.
_TO_VEC4 = """
vec4 _gi_vec4(float x) { return vec4(x, 0.0, 0.0, 0.0); }
vec4 _gi_vec4(vec2 x) { return vec4(x, 0.0, 0.0); }
vec4 _gi_vec4(vec3 x) { return vec4(x, 0.0); }
vec4 _gi_vec4(vec4 x) { return x; }
"""

_GLSL_TYPES = {1: "float", 2: "vec2", 3: "vec3", 4: "vec4"}
_SWIZZLE = {1: ".x", 2: ".xy", 3: ".xyz", 4: ""}
# Texture width for N elements; well under every GL implementation's limit (16384 on llvmpipe).
_MAX_WIDTH = 2048


def _as_columns(name, values):
    array = np.asarray(values, dtype=np.float32)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or not 1 <= array.shape[1] <= 4:
        raise ValueError(f"input {name!r}: want shape (N,) or (N, 1..4), got {array.shape}")
    return array


def _prepare_inputs(inputs):
    if not inputs:
        raise ValueError("need at least one input array")
    columns = {name: _as_columns(name, values) for name, values in inputs.items()}
    lengths = {a.shape[0] for a in columns.values()}
    if len(lengths) != 1:
        raise ValueError(f"inputs differ in length: { {k: v.shape[0] for k, v in columns.items()} }")
    return columns, lengths.pop()


def _function_source(library_source, expression, columns):
    params = ", ".join(f"{_GLSL_TYPES[a.shape[1]]} {name}" for name, a in columns.items())
    body = expression if "return" in expression else f"return _gi_vec4({expression});"
    return f"{library_source}\n{_TO_VEC4}\nvec4 _gi_evaluate({params})\n{{\n{body}\n}}\n"


def _sampler_type_and_texture(value):
    return value if isinstance(value, tuple) else ("FLOAT_2D", value)


def _make_shader(function_source, columns, fragment_main, push_constants=(), textures=None,
                 blocks=None):
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC2", "pos")
    for slot, name in enumerate(columns):
        info.sampler(slot, "FLOAT_2D", f"_gi_in_{name}")
    for slot, (name, value) in enumerate((textures or {}).items(), start=len(columns)):
        info.sampler(slot, _sampler_type_and_texture(value)[0], name)
    if blocks:
        types = {block.type_name: block for block, _ in blocks.values()}
        info.typedef_source("".join(block.struct() for block in types.values()))
        for slot, (name, (block, _)) in enumerate(blocks.items()):
            info.uniform_buf(slot, block.type_name, name)
    for kind, name in push_constants:
        info.push_constant(kind, name)
    info.fragment_out(0, "VEC4", "_gi_result")
    info.vertex_source(_VERTEX_SOURCE)
    info.fragment_source(function_source + fragment_main)
    return gpu.shader.create_from_info(info)


def _fetches(columns):
    return "\n".join(
        f"  {_GLSL_TYPES[a.shape[1]]} _gi_v_{name} = texelFetch(_gi_in_{name}, p, 0){_SWIZZLE[a.shape[1]]};"
        for name, a in columns.items())


def _texture(array, width, height):
    import gpu

    padded = np.zeros((width * height, 4), dtype=np.float32)
    padded[:array.shape[0], :array.shape[1]] = array
    data = gpu.types.Buffer("FLOAT", width * height * 4, padded.ravel())
    return gpu.types.GPUTexture((width, height), format="RGBA32F", data=data)


def _draw(shader, textures, width, height, uniforms=None, extra_textures=None, blocks=None):
    """Draw a full-screen triangle into a fresh RGBA32F target; return it as (height, width, 4)."""
    import gpu
    from gpu_extras.batch import batch_for_shader

    target = gpu.types.GPUTexture((width, height), format="RGBA32F")
    framebuffer = gpu.types.GPUFrameBuffer(color_slots=(target,))
    # One triangle covering the viewport: no diagonal seam, every pixel shaded exactly once.
    batch = batch_for_shader(shader, "TRIS", {"pos": ((-1.0, -1.0), (3.0, -1.0), (-1.0, 3.0))})
    with framebuffer.bind():
        gpu.state.viewport_set(0, 0, width, height)
        gpu.state.blend_set("NONE")
        gpu.state.depth_test_set("NONE")
        shader.bind()
        for name, texture in textures.items():
            shader.uniform_sampler(f"_gi_in_{name}", texture)
        for name, value in (extra_textures or {}).items():
            shader.uniform_sampler(name, _sampler_type_and_texture(value)[1])
        for name, ubo in (blocks or {}).items():
            shader.uniform_block(name, ubo)
        for name, value in (uniforms or {}).items():
            shader.uniform_int(name, value)
        batch.draw(shader)
        flat = gpu.types.Buffer("FLOAT", width * height * 4)
        framebuffer.read_color(0, 0, width, height, 4, 0, "FLOAT", data=flat)
    return np.asarray(flat, dtype=np.float32).reshape(height, width, 4)


def _layout(count):
    width = max(1, min(count, _MAX_WIDTH))
    return width, max(1, math.ceil(count / width))


def _uniform_buffers(blocks):
    import gpu

    return {name: gpu.types.GPUUniformBuf(block.pack(values))
            for name, (block, values) in (blocks or {}).items()}


def evaluate_glsl_in_context(library_source: str, expression: str, inputs: dict,
                             textures: dict | None = None, blocks: dict | None = None) -> np.ndarray:
    """evaluate_glsl for callers already inside run_in_gpu_context, with optional `textures`
    (sampler name -> GPUTexture, or (sampler type, GPUTexture)) and `blocks` (instance name ->
    (ParamBlock, values)) that the library reads under those names (see the module docstring)."""
    columns, count = _prepare_inputs(inputs)
    width, height = _layout(count)
    args = ", ".join(f"_gi_v_{name}" for name in columns)
    fragment_main = (f"void main()\n{{\n  ivec2 p = ivec2(gl_FragCoord.xy);\n{_fetches(columns)}\n"
                     f"  _gi_result = _gi_evaluate({args});\n}}\n")
    shader = _make_shader(_function_source(library_source, expression, columns), columns, fragment_main,
                          textures=textures, blocks=blocks)
    input_textures = {name: _texture(a, width, height) for name, a in columns.items()}
    image = _draw(shader, input_textures, width, height, extra_textures=textures,
                  blocks=_uniform_buffers(blocks))
    return image.reshape(-1, 4)[:count].copy()


def evaluate_glsl(library_source: str, expression: str, inputs: dict) -> np.ndarray:
    """(N, 4) float32: `expression` (GLSL, over the named inputs) evaluated on the GPU per element.

    library_source: GLSL functions the expression calls (e.g. load_glsl('fresnel.glsl')).
    expression: a GLSL expression of float/vec2/vec3/vec4 type, or a body returning vec4.
    inputs: name -> array of shape (N,) (a `float` in GLSL) or (N, C), C in 1..4 (a `vecC`).
    Formulas that read textures or parameter blocks need evaluate_glsl_in_context, inside the
    GPU context the textures were made in.
    """
    from gpu_context import run_in_gpu_context

    return run_in_gpu_context(evaluate_glsl_in_context, library_source, expression, inputs)


def time_glsl_in_context(library_source: str, expression: str, inputs: dict, iterations: int = 64,
                         size: tuple = (1024, 1024), repeats: int = 5, varying=None) -> float:
    """time_glsl for callers already inside run_in_gpu_context."""
    columns, _ = _prepare_inputs(inputs)
    varying = tuple(columns) if varying is None else tuple(varying)
    unknown = set(varying) - set(columns)
    if unknown:
        raise ValueError(f"varying names {sorted(unknown)} are not inputs")
    width, height = size
    count = width * height
    # Tile the inputs over the whole target, so every pixel does real work on real values.
    columns = {name: np.resize(a, (count, a.shape[1])) for name, a in columns.items()}
    nudged = ", ".join(f"_gi_v_{name} + jitter" if name in varying else f"_gi_v_{name}"
                       for name in columns)
    fragment_main = (
        "void main()\n{\n  ivec2 p = ivec2(gl_FragCoord.xy);\n" + _fetches(columns) + "\n"
        "  vec4 sum = vec4(0.0);\n"
        "  for (int i = 0; i < _gi_iterations; i++) {\n"
        # Varying inputs depend on i, so no call can be hoisted out of the loop (only the parts
        # that depend on constant inputs alone can); the sum keeps every call alive.
        "    float jitter = float(i) * 1e-7;\n"
        f"    sum += _gi_evaluate({nudged});\n"
        "  }\n  _gi_result = sum;\n}\n")
    shader = _make_shader(_function_source(library_source, expression, columns), columns,
                          fragment_main, push_constants=(("INT", "_gi_iterations"),))
    textures = {name: _texture(a, width, height) for name, a in columns.items()}
    uniforms = {"_gi_iterations": int(iterations)}
    _draw(shader, textures, width, height, uniforms)  # the first draw also pays for JIT compiling
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        _draw(shader, textures, width, height, uniforms)  # the read-back waits for the GPU
        seconds.append(time.perf_counter() - start)
    return float(np.median(seconds))


def time_glsl(library_source: str, expression: str, inputs: dict, iterations: int = 64,
              size: tuple = (1024, 1024), repeats: int = 5, varying=None) -> float:
    """Median seconds to render a size[0] x size[1] frame evaluating `expression` `iterations` times a pixel.

    Arguments as in evaluate_glsl; inputs (any length) are tiled over the frame. `varying` names
    the inputs that change from one iteration to the next (default: all). Name only the per-pixel
    ones (e.g. cos_theta) to time a function the way a renderer calls it, with per-material
    inputs constant: then work that depends on those alone may be hoisted out of the loop, as a
    renderer would precompute it. The figure includes the loop, the fetches and the read-back;
    compare two expressions by timing both (and a trivial one, e.g. the bare varying input, to
    subtract that overhead).
    """
    from gpu_context import run_in_gpu_context

    return run_in_gpu_context(time_glsl_in_context, library_source, expression, inputs,
                              iterations, size, repeats, varying)
