"""Glass through distance impostors (core/refraction.py, shaders/refraction*.glsl): the twin against
the exact refraction through a sphere, the GLSL against its twin, what the exporter makes of glass
shaders, and a glass sphere under a real HDRI over a checker floor against Cycles, with the
improvement over classic refraction (the environment infinitely far)."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from gi_addon.core import closures, refraction
from gi_addon.core.clusters import texel_directions
from gi_addon.scene import FRESNEL_DIELECTRIC

RNG = np.random.default_rng(29)
ETA = 1.45
F0 = np.full(3, closures.f0_from_ior(ETA))
TINT = np.array([1.0, 0.8, 0.6])


def sphere_self_map(size: int, centre: np.ndarray):
    """The self map of a unit sphere centred at `centre`, seen from o = 0 (inside it): each
    texel's exact distance and normal."""
    d = texel_directions(size)
    b = d @ centre
    dist = b + np.sqrt(b * b - (centre @ centre - 1.0))
    normals = d * dist[..., None] - centre
    return refraction.self_map_from_arrays(dist, normals / np.linalg.norm(normals, axis=-1, keepdims=True),
                                           np.zeros(3), 0)


def entries(count: int, centre: np.ndarray):
    """Random entry points on the unit sphere about `centre` (relative to o), their normals and
    directions towards a viewer outside."""
    n = RNG.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    v = RNG.normal(size=(count, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    v = np.where(np.sum(v * n, -1, keepdims=True) < 0.0, -v, v)
    return centre + n, n, v


def exact_sphere(x, n, v, centre):
    """Where the ray leaves the sphere and along which direction, and that of its first
    internal reflection (exact: a chord of a sphere is −2 (n·t) long)."""
    t1, _ = refraction.refract(-v, n, 1.0 / ETA)
    p = x + t1 * (-2.0 * np.sum(n * t1, -1))[:, None]
    m = p - centre
    out, _ = refraction.refract(t1, -m, ETA)
    back = t1 - 2.0 * np.sum(m * t1, -1, keepdims=True) * m
    p2 = p + back * (-2.0 * np.sum(m * back, -1))[:, None]
    out2, _ = refraction.refract(back, -(p2 - centre), ETA)
    return p, out, p2, out2


def _angle(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1.0, 1.0)))


CENTRE = np.array([0.25, -0.1, 0.15])      # o off the sphere's centre: every texel differs


def test_the_twin_leaves_a_sphere_where_the_exact_ray_does():
    """Through a unit sphere whose self map is seen from off its centre (64² a face): the exit
    point within the map's precision (nearest-texel distances), the directions within 2° for
    99 % of the rays and 0.1° for half (bilinear normals at a point the distances place; rays
    entering near grazing are left out: their inside angle is the critical one), the second
    path's too."""
    sm = sphere_self_map(64, CENTRE)
    x, n, v = entries(2000, CENTRE)
    (p, t, w), (p2, t2, w2) = refraction.trace_through(sm, x, n, v, ETA, F0, TINT, TINT, 16, 4)
    pe, te, p2e, t2e = exact_sphere(x, n, v, CENTRE)
    grazing = np.sum(n * v, -1) < 0.1
    keep = ~grazing
    assert np.percentile(np.linalg.norm(p - pe, axis=-1)[keep], 99) < 1e-2
    assert np.percentile(_angle(t, te)[keep], 99) < 2.0 and np.median(_angle(t, te)) < 0.1
    assert np.percentile(_angle(t2, t2e)[keep], 95) < 2.0
    assert np.all(w >= 0.0) and np.all(w2 >= 0.0)
    # Throughput: the tint twice and (1 − F) at each interface; the reflected path F more.
    cos_in = np.sum(n * v, -1)
    inside = np.abs(np.sum((pe - CENTRE) * (pe - x), -1)) / np.linalg.norm(pe - x, axis=-1)
    expect = (refraction.transmission(cos_in, ETA, F0) * refraction.transmission(inside, 1 / ETA, F0)
              * TINT * TINT)
    # (within 2 % for 99 % of those entering at under 70°; closer to grazing the inside angle
    # nears the critical one, where 1 − F falls steeply)
    close = np.abs(w - expect).max(-1) <= 2e-2 * expect.max(-1) + 1e-4
    assert close[cos_in > 0.35].mean() > 0.99
    assert np.all(w2[keep].mean(0) < 0.1 * w[keep].mean(0))


def test_total_internal_reflection_stays_inside_a_cube():
    """A cube seen from its centre: rays entering the top at a slant meet a side face past the
    critical angle and reflect (a thick slab's rays leave parallel to how they came in)."""
    size = 32
    d = texel_directions(size)
    axis = np.argmax(np.abs(d), axis=-1)
    dist = 1.0 / np.abs(np.take_along_axis(d, axis[..., None], -1)[..., 0])
    normals = np.zeros_like(d)
    np.put_along_axis(normals, axis[..., None], np.sign(np.take_along_axis(d, axis[..., None], -1)), -1)
    sm = refraction.self_map_from_arrays(dist, normals, np.zeros(3), 0)
    # Straight down through the top: out through the bottom, undeviated.
    x = np.array([[0.3, -0.2, 1.0]])
    (p, t, w), _ = refraction.trace_through(sm, x, np.array([[0, 0, 1.0]]), np.array([[0, 0, 1.0]]),
                                            ETA, F0, TINT, TINT, 32, 6)
    np.testing.assert_allclose(p, [[0.3, -0.2, -1.0]], atol=3e-3)   # nearest-texel distances
    np.testing.assert_allclose(t, [[0, 0, -1.0]], atol=1e-6)
    # In through the top at 60° from the normal: it meets a side past the critical angle
    # (sin θ inside = 0.6, cos 0.8 > 1/1.45 on the side), reflects, and leaves by the bottom
    # along the direction it came in with, its x mirrored.
    v = np.array([[-np.sin(np.pi / 3), 0.0, np.cos(np.pi / 3)]])
    (p, t, w), _ = refraction.trace_through(sm, np.array([[0.9, 0.0, 1.0]]), np.array([[0, 0, 1.0]]), v,
                                            ETA, F0, TINT, TINT, 32, 6)
    assert p[0, 2] == pytest.approx(-1.0, abs=5e-3)
    np.testing.assert_allclose(t[0], [v[0, 0], 0.0, -v[0, 2]], atol=1e-2)
    assert np.all(w > 0.0) and w[0, 0] > w[0, 2]     # the tint three times, red kept most


@pytest.fixture(scope="module")
def glsl_trace():
    from gi_addon.gpu.passes.refraction import REFRACTION
    from gi_addon.gpu.resources import texture
    from gi_addon.gpu.shaders import library
    from glsl_evaluate import evaluate_glsl_in_context
    from gpu_context import run_in_gpu_context
    sm = sphere_self_map(64, CENTRE)
    x, n, v = entries(600, CENTRE)
    source = library("common.glsl", "fresnel.glsl", "brdf.glsl", "images.glsl", "materials.glsl",
                     "refraction_search.glsl")
    values = {"origin": (0, 0, 0, 0), "face_size": 64, "max_distance": 1.0, "object": 0, "search": (0, 0, 16, 4),
              "mirror_roughness": 0.0, "levels": 0, "self_size": 64, "self_max_distance": sm.max_distance}
    glass = ("Refraction r; r.weight = vec3(1.0); r.ior = 1.45; r.tint = vec3(1.0, 0.8, 0.6);"
             " r.roughness = 0.0; r.reflection_tint = vec3(1.0, 0.8, 0.6); r.f0 = vec3(%r); r.present = true;"
             " vec3 p, t, p2, t2, w2; vec3 w = refraction_trace(x, n, v, r, p, t, p2, t2, w2);" % float(F0[0]))

    def run():
        empty = texture(np.zeros((1, 1, 4), np.float32))
        tex = {"material_table": empty, "image_table": empty, "image_atlas": empty, "self_map": texture(sm.atlas)}
        return {what: evaluate_glsl_in_context(source, glass + f" return vec4({what}, 0.0);", {"x": x, "n": n, "v": v},
                                               textures=tex, blocks={"pass_params": (REFRACTION.params, values)})[:, :3]
                for what in ("p", "t", "w", "p2", "t2", "w2")}
    return sm, (x, n, v), run_in_gpu_context(run)


def test_refraction_trace_glsl_is_its_twin(glsl_trace):
    sm, (x, n, v), got = glsl_trace
    (p, t, w), (p2, t2, w2) = refraction.trace_through(sm, x, n, v, ETA, F0, TINT, TINT, 16, 4)
    for name, expect, tolerance in (("p", p, 1e-4), ("w", w, 1e-4), ("p2", p2, 1e-3), ("w2", w2, 1e-4)):
        close = np.abs(got[name] - expect).max(-1) <= tolerance
        assert close.mean() > 0.995, (name, close.mean())      # float32: a texel flips rarely
    lit, lit2 = w.max(-1) > 0, w2.max(-1) > 0
    assert lit.mean() > 0.95 and lit2.mean() > 0.9
    assert np.percentile(np.abs(got["t"] - t).max(-1)[lit], 99) < 1e-4
    assert np.percentile(np.abs(got["t2"] - t2).max(-1)[lit2], 99) < 1e-3


# --- the exporter -------------------------------------------------------------------------------

def _export(tree_edit):
    from gi_addon.export.depsgraph import export_scene
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add()
    obj = bpy.context.object
    material = bpy.data.materials.new("glass")
    obj.data.materials.append(material)
    tree_edit(material.node_tree)
    bpy.context.view_layer.update()
    scene = export_scene(bpy.context.evaluated_depsgraph_get())
    return next(m for m in scene.materials if m.name == "glass"), scene.warnings


def test_a_glass_bsdf_refracts_and_reflects_in_its_colour():
    def glass(tree):
        tree.nodes.remove(tree.nodes["Principled BSDF"])
        g = tree.nodes.new("ShaderNodeBsdfGlass")
        g.inputs["Color"].default_value = (1.0, 0.8, 0.6, 1.0)
        g.inputs["IOR"].default_value = 1.45
        g.inputs["Roughness"].default_value = 0.1
        tree.links.new(g.outputs[0], tree.nodes["Material Output"].inputs[0])
    m, warnings = _export(glass)
    r = m.refraction
    assert r.ior == pytest.approx(1.45) and r.roughness == pytest.approx(0.1)
    np.testing.assert_allclose(r.tint, TINT, atol=1e-6)
    np.testing.assert_allclose(r.reflection_tint, TINT, atol=1e-6)
    (lobe,) = m.lobes
    assert lobe.fresnel_mode == FRESNEL_DIELECTRIC and lobe.param_a[0] == pytest.approx(1.45)
    np.testing.assert_allclose(lobe.weight, TINT, atol=1e-6)
    np.testing.assert_allclose(m.diffuse_color, 0.0)
    assert not warnings


def test_principled_transmission_shares_the_base_as_cycles_does():
    """Transmission 0.75 of a half-metallic Principled BSDF: the glass takes 0.75 of the 0.5
    left by the metal, √(base colour) a refraction; the diffuse keeps the rest."""
    def principled(tree):
        b = tree.nodes["Principled BSDF"]
        b.inputs["Base Color"].default_value = (0.81, 0.64, 0.25, 1.0)
        b.inputs["Metallic"].default_value = 0.5
        b.inputs["Transmission Weight"].default_value = 0.75
    m, warnings = _export(principled)
    np.testing.assert_allclose(m.refraction.weight, 0.375, atol=1e-6)
    np.testing.assert_allclose(m.refraction.tint, [0.9, 0.8, 0.5], atol=1e-6)
    np.testing.assert_allclose(m.diffuse_color, np.array([0.81, 0.64, 0.25]) * 0.125, atol=1e-6)
    assert not any("Transmission" in w for w in warnings)


# --- against Cycles -----------------------------------------------------------------------------

FOREST = bpy.utils.system_resource('DATAFILES') + "/studiolights/world/forest.exr"


def glass_material(kind: str, roughness: float = 0.0):
    """A Glass BSDF of colour TINT and IOR 1.45 ('glass'), or a Principled BSDF of Transmission 1
    ('principled'), of the given roughness."""
    material = bpy.data.materials.new(f"{kind} {roughness}")
    nodes = material.node_tree
    if kind == "glass":
        nodes.nodes.remove(nodes.nodes["Principled BSDF"])
        g = nodes.nodes.new("ShaderNodeBsdfGlass")
        g.inputs["IOR"].default_value = ETA
        g.inputs["Roughness"].default_value = roughness
        g.inputs["Color"].default_value = (*TINT, 1.0)
        nodes.links.new(g.outputs[0], nodes.nodes["Material Output"].inputs[0])
    else:
        b = nodes.nodes["Principled BSDF"]
        b.inputs["Transmission Weight"].default_value = 1.0
        b.inputs["Roughness"].default_value = roughness
        b.inputs["Base Color"].default_value = (0.9, 0.95, 0.7, 1.0)
    return material


def forest_scene():
    """An empty scene lit by Blender's forest HDRI."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("forest")
    tree = scene.world.node_tree
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(FOREST)
    tree.links.new(env.outputs[0], tree.nodes["Background"].inputs[0])
    return scene


def glass_scene(kind: str, roughness: float = 0.0):
    """A glass sphere (pass index 1) on a checker floor under the forest HDRI, seen from above
    and to the side: the floor, the trees and the sky each show through it."""
    scene = forest_scene()
    bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, segments=64, ring_count=32, location=(0.0, 0.0, 1.0))
    sphere = bpy.context.object
    bpy.ops.object.shade_smooth()
    sphere.pass_index = 1
    sphere.data.materials.append(glass_material(kind, roughness))
    bpy.ops.mesh.primitive_plane_add(size=8)
    floor = bpy.data.materials.new("floor")
    bpy.context.object.data.materials.append(floor)
    checker = floor.node_tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 6.0
    floor.node_tree.links.new(checker.outputs[0], floor.node_tree.nodes["Principled BSDF"].inputs[0])
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.6, -4.5, 2.2), (1.3, 0.0, 0.12)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    return scene


# (shader, roughness) → (Combined bound over the sphere, classic's at least this many times worse).
# Measured (Cycles 256 samples, 8 bounces; preview preset): Glass BSDF 1.4e-2 (classic 2.2e-1),
# Principled Transmission 1.5e-2 (2.4e-1); Transmission Color 1.4e-5. Without the partial
# reflection inside, the sphere was 8.2e-2: the second path sees the sun. What is left: the
# floor under the sphere, lit in Cycles through the glass (caustics, issue 24), and the paths
# after the second.
GLASS_CASES = {("glass", 0.0): (3e-2, 8.0), ("principled", 0.0): (3e-2, 8.0)}


@pytest.fixture(scope="module")
def glass_renders(tmp_path_factory):
    from cycles_render import render_cycles
    from engine_render import render_passes
    from helpers import ensure_engine_registered
    ensure_engine_registered()
    out = {}
    for kind, roughness in GLASS_CASES:
        scene = glass_scene(kind, roughness)
        ref = render_cycles(scene, 256, str(tmp_path_factory.mktemp("glass") / "cycles.exr"),
                            passes=["Transmission Indirect", "Transmission Color", "Object Index"], max_bounces=8)
        ours = {method: render_passes(scene, preset='PREVIEW')
                for method in ("linear_secant", "classic")
                if not setattr(scene.gi_addon, "reflection_method", method)}
        out[kind, roughness] = ours, ref
    return out


@pytest.mark.cycles
@pytest.mark.parametrize("case", list(GLASS_CASES), ids=[f"{k}-r{r}" for k, r in GLASS_CASES])
def test_a_glass_sphere_shows_what_cycles_shows_through_it(glass_renders, case):
    from image_metrics import rel_mse
    ours, ref = glass_renders[case]
    mask = np.rint(ref["Object Index"][..., 0]) == 1
    assert mask.sum() > 2000
    bound, factor = GLASS_CASES[case]
    impostor = rel_mse(ours["linear_secant"]["Combined"][..., :3], ref["Combined"][..., :3], mask)
    classic = rel_mse(ours["classic"]["Combined"][..., :3], ref["Combined"][..., :3], mask)
    assert impostor < bound, impostor
    assert classic > factor * impostor, (classic, impostor)
    assert rel_mse(ours["linear_secant"]["Transmission Color"][..., :3], ref["Transmission Color"][..., :3], mask) < 1e-4
    light = ours["linear_secant"]["Transmission Indirect"][mask].mean()
    assert light == pytest.approx(ref["Transmission Indirect"][mask].mean(), rel=0.06)
    assert np.all(np.isfinite(ours["linear_secant"]["Combined"]))


def test_transmission_color_glsl_is_its_twin():
    """Cycles' Transmission Color of a glass (weight × tint × (1 − F) at the viewing angle), a
    tinted Principled one under a coat, and a material that lets nothing through."""
    from gi_addon.core.quality import Quality
    from gi_addon.gpu.resources import SceneResources
    from gi_addon.scene import CoatLayer, Material, RefractionLobe
    from test_layering import material_glsl
    coat = CoatLayer(0.8, 1.6, 0.1, np.array([0.9, 0.7, 0.5]))
    glasses = [RefractionLobe(np.full(3, 0.7), 1.45, 0.0, TINT, TINT, F0),
               RefractionLobe(np.ones(3), 1.9, 0.2, np.sqrt([0.9, 0.5, 0.3]), np.ones(3), F0 * [1.0, 0.5, 0.2], coated=True),
               None]
    materials = [Material("glass", refraction=glasses[0]), Material("coated", refraction=glasses[1], coat=coat),
                 Material("opaque")]

    class Stub:
        scene = type("S", (), {"materials": materials})()
        quality = Quality()
    m, mu, got = material_glsl(SceneResources.material_rows(Stub()),
                               "return vec4(material_transmission_color(int(m + 0.5), mu), 0.0);")
    expect = np.stack([refraction.transmission_color(glasses[k], np.clip(x, 0, 1), materials[k].coat)
                       if glasses[k] is not None else np.zeros(3) for k, x in zip(m, mu)])
    np.testing.assert_allclose(got[:, :3], expect, rtol=2e-5, atol=2e-6)
    assert np.all(got[m == 2] == 0.0) and np.ptp(expect[m == 1]) > 0.1


@pytest.mark.parametrize("eta", [1.0, 1.0 + 1e-6, 0.5, 1000.0])
def test_the_trace_is_finite_at_extreme_iors(eta):
    """IOR 1 sees straight through, undimmed; an IOR below 1 (a bubble) lets nothing in past its
    critical angle; IOR 1000 reflects almost all: no NaN or Inf anywhere."""
    sm = sphere_self_map(32, CENTRE)
    x, n, v = entries(400, CENTRE)
    f0 = np.full(3, closures.f0_from_ior(eta))
    (p, t, w), (p2, t2, w2) = refraction.trace_through(sm, x, n, v, eta, f0, np.ones(3), np.ones(3), 16, 4)
    for a in (p, t, w, p2, t2, w2):
        assert np.all(np.isfinite(a))
    assert np.all((w >= 0) & (w <= 1)) and np.all((w2 >= 0) & (w2 <= 1))
    if eta == 1.0:
        np.testing.assert_allclose(t, -v, atol=1e-9)
        np.testing.assert_allclose(w, 1.0)
    if eta == 1000.0:
        assert w.max() < 0.02
    if eta == 0.5:
        assert np.all(w[np.sum(n * v, -1) < np.sqrt(1 - 0.25)] == 0.0)
