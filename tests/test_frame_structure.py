"""The frame's structure (issue 8): one pass table drives registration, the film and the EXR;
programs declare only the samplers they read, at most 16; Python and GLSL share constants from
one source; the per-pass parameter blocks follow std140."""
from __future__ import annotations

import importlib
import pkgutil
import re

import bpy
import numpy as np
import pytest

from engine_render import open_sample, render_passes
from helpers import render_result_passes
from gi_addon import engine, render_passes as table
from gi_addon.gpu import programs as prog
from gi_addon.gpu.shaders import SHADER_DIR, constants_header, shared_constants


def test_every_view_layer_switch_in_the_table_is_turned_on_by_enable_all_passes():
    """All but Combined (always on) and the passes made only on request (Vector: it exports the
    frames before and after), which it leaves as the file has them."""
    scene = open_sample("lights_point")
    layer = scene.view_layers[0]
    switches = [p.view_layer_property for p in table.RENDER_PASSES if p.view_layer_property]
    asked = [p.view_layer_property for p in table.RENDER_PASSES if p.on_request]
    assert asked == ["use_pass_vector"]
    for on in (False, True):
        for name in switches:
            setattr(layer, name, False)
        for name in asked:
            setattr(layer, name, on)
        engine.enable_all_passes(layer)
        assert all(getattr(layer, name) for name in switches if name not in asked)
        assert all(getattr(layer, name) == on for name in asked)
    assert len(switches) == len(table.RENDER_PASSES) - 1


@pytest.mark.slow
def test_registered_passes_the_film_and_the_exr_all_follow_the_one_pass_table(tmp_path):
    scene = open_sample("cornell_metals")
    scene.view_layers[0].use_pass_vector = True        # the one pass made only on request
    passes = render_passes(scene, 32, 24)   # through Blender: registered passes, EXR written
    names = [p.name for p in table.RENDER_PASSES]
    assert sorted(passes) == sorted(names)
    for p in table.RENDER_PASSES:
        assert passes[p.name].shape == (24, 32, len(p.channels)), p.name
    assert np.all(passes["Vector"] == 0)                # nothing is animated
    # The film composes exactly the table's passes, from the buffers it names.
    filtered = {s: np.zeros((2, 3, 4), np.float32) for s in table.filtered_sources()}
    pixels = table.compose_pixels(filtered, np.zeros((2, 3, 2), np.float32))
    assert list(pixels) == names
    # And in the EXR, in the order Cycles writes them.
    import OpenImageIO as oiio
    path = tmp_path / "order.exr"
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    inp = oiio.ImageInput.open(str(path))
    order, i = [], 0
    while inp.seek_subimage(i, 0):
        order.append(inp.spec().channelnames[0].split(".")[1])
        i += 1
    inp.close()
    assert order == names


def test_light_passes_divide_by_their_colour_the_way_cycles_does():
    a = np.array([[0.3, 0.6, 0.9], [0.2, 0.4, 0.6], [1.0, 1.0, 1.0]])
    b = np.array([[0.5, 0.5, 0.5], [0.5, 0.0, 0.5], [0.0, 0.0, 0.0]])
    out = table.safe_divide_even_color(a, b)
    np.testing.assert_allclose(out[0], [0.6, 1.2, 1.8])
    np.testing.assert_allclose(out[1], [0.4, 0.8, 1.2])     # a zero channel takes the others' mean
    np.testing.assert_allclose(out[2], [0.0, 0.0, 0.0])     # no colour at all: no light pass


def _pass_programs():
    import gi_addon.gpu as package
    specs = {}
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if isinstance(value, prog.PassProgram):
                specs[value.shader] = value
    return specs


def test_every_pass_compiles_and_declares_only_what_it_reads_and_at_most_16_samplers():
    from gi_addon.core.quality import FRESNEL_MODELS
    from gpu_context import run_in_gpu_context
    specs = _pass_programs()
    assert {"direct.glsl", "world_light.glsl", "mirror.glsl", "surface.glsl", "visibility.glsl",
            "compose.glsl", "capture.glsl", "film.glsl", "film_nearest.glsl", "sky.glsl"} <= set(specs)

    def compile_all():
        programs = prog.Programs({"FRESNEL_MODEL": FRESNEL_MODELS.index("exact")})
        return {name: programs.fullscreen(spec)[1] for name, spec in specs.items()}

    declared = run_in_gpu_context(compile_all)
    for name, samplers in declared.items():
        assert len(samplers) <= prog.MAX_SAMPLERS, (name, samplers)
        for s in samplers:   # each is read by the pass itself or a library it is built on
            assert any(re.search(rf"(?<![.\w]){s}\b", (SHADER_DIR / lib).read_text())
                       for lib in (name, *specs[name].libraries, "common.glsl")), (name, s)
        assert "light_table" not in samplers or "lights.glsl" in specs[name].libraries
    assert max(len(s) for s in declared.values()) <= 15     # vpl_gather.glsl: 15 (with the totals, for π)
    assert "image_atlas" not in declared["compose.glsl"] and len(declared["film.glsl"]) == 2


def test_samplers_are_found_by_use_not_by_a_struct_field_of_the_same_name():
    source = "struct E { vec3 emission; };\nvec3 f(E e) { return e.emission + texelFetch(world_map, ivec2(0), 0).rgb; }"
    assert prog.used_samplers(source) == ("world_map",)
    assert prog.used_samplers("/* world_sh */ float x;") == ()


def test_no_shader_file_defines_a_constant_python_owns():
    owned = set(shared_constants())
    for path in SHADER_DIR.glob("*.glsl"):
        for name in re.findall(r"^\s*#define\s+(\w+)", path.read_text(), flags=re.M):
            assert name not in owned, f"{path.name} defines {name}, which Python owns"


def test_the_generated_header_holds_the_python_values():
    header = constants_header()
    values = dict(re.findall(r"#define (\w+) (\S+)", header))
    for name, value in shared_constants().items():
        assert float(values[name]) == pytest.approx(float(value), rel=1e-8), name
    from gi_addon import scene
    from gi_addon.core import quality, reflections
    assert values["FRESNEL_F82"] == str(scene.FRESNEL_F82)
    assert int(values["FRESNEL_MODEL_FITTED"]) == quality.FRESNEL_MODELS.index("fitted")
    assert int(values["METHOD_LINEAR_SECANT"]) == reflections.METHOD_IDS["linear_secant"]


def test_parameter_blocks_follow_std140_alignment():
    block = prog.ParamBlock("T", (("a", "float"), ("m", "mat4"), ("b", "int"), ("c", "float"),
                                  ("v", "vec4"), ("i", "ivec4")))
    fields, size = block.layout()
    offsets = {name: offset for name, _, offset in fields}
    assert offsets == {"a": 0, "m": 16, "b": 80, "c": 84, "v": 96, "i": 112}
    assert size == 128
    m = np.arange(16, dtype=np.float64).reshape(4, 4)
    data = np.frombuffer(block.pack({"a": 1.5, "m": m, "b": 7, "v": (1, 2, 3, 4)}), np.uint8)
    as_float = data.view(np.float32)
    assert as_float[0] == 1.5
    np.testing.assert_array_equal(as_float[4:20].reshape(4, 4), m.T)   # column-major
    assert data[80:84].view(np.int32)[0] == 7
    with pytest.raises(KeyError):
        block.pack({"nonexistent": 1})


def test_no_uniform_field_means_two_things():
    """Each pass has its own named block: a field name is only ever read through its own pass's
    struct (pass_params.<field>), and the shared world block has its own fields. A library may
    read its pass's fields too (mirror_search.glsl): they count for the passes built on it."""
    specs = _pass_programs()
    for name, spec in specs.items():
        source = "".join((SHADER_DIR / n).read_text() for n in (name, *spec.libraries))
        used = set(re.findall(r"pass_params\.(\w+)", source))
        declared = {f for f, _ in spec.params.fields} if spec.params else set()
        assert used <= declared, (name, used - declared)
        assert used == declared, (name, "declared but unused", declared - used)


def test_the_film_makes_only_the_passes_the_view_layer_has_on(tmp_path):
    """A view layer with Combined and Depth alone gets them bit for bit as with every pass on,
    and the film filters only what they need (render_passes.filtered_sources)."""
    made = []
    from gi_addon.gpu.renderer import FrameRenderer
    original = FrameRenderer.film_sources

    def counting(self, buffers, ss, filter_width, names=None, *args, **kwargs):
        filtered, nearest = original(self, buffers, ss, filter_width, names, *args, **kwargs)
        made.append(sorted(filtered))
        return filtered, nearest
    FrameRenderer.film_sources = counting
    try:
        scene = open_sample("lights_point")
        every = render_passes(scene, 48, 36, preset="DRAFT")
        layer = scene.view_layers[0]
        for p in table.RENDER_PASSES:
            if p.view_layer_property and p.name != "Depth":
                setattr(layer, p.view_layer_property, False)
        bpy.ops.render.render(write_still=False, scene=scene.name)
        assert engine.last_render["status"] == "FINISHED"
        two = render_result_passes(tmp_path / "two.exr", scene)
    finally:
        FrameRenderer.film_sources = original
    assert set(two) == {"Combined", "Depth"}
    np.testing.assert_array_equal(two["Combined"], every["Combined"])
    np.testing.assert_array_equal(two["Depth"], every["Depth"])
    assert made[-1] == ["combined"] and len(made[0]) > 5
