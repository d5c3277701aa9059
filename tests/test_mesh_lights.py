"""Emissive surfaces as lights (core/mesh_lights.py): how triangles become rectangles, and the
direct light of an emissive panel, a closed lamp and a hundred small emitters against Cycles."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

from emitter_glsl import box, emissive_scene, quad
from engine_render import direct_light_pair
from gi_addon.core import lights, mesh_lights
from helpers import ensure_engine_registered, load_build_module
from image_metrics import interior, rel_mse

build = load_build_module()
RNG = np.random.default_rng(21)


def emitted_power(emitters) -> np.ndarray:
    """π × radiance × area × sides: what the rectangles emit (W)."""
    return sum(e.emission * np.pi * 4 * np.linalg.norm(e.axis_u) * np.linalg.norm(e.axis_v)
               * (2 if e.two_sided else 1) for e in emitters)


def triangle_power(triangles, radiance, sides) -> np.ndarray:
    t = np.asarray(triangles, np.float64)
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    return np.asarray(radiance) * np.pi * area * sides


# --- grouping (numpy) ---------------------------------------------------------------------------

def test_a_quad_of_any_triangulation_becomes_its_own_rectangle_lighting_both_sides():
    u, v = np.array([0.6, 0.2, 0.1]), np.array([-0.1, 0.4, -0.2])
    v = v - u * (u @ v) / (u @ u)                      # a rectangle, tilted
    centre = np.array([0.3, -0.2, 1.5])
    corners = [centre + a * u + b * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    fan = np.array([[centre, corners[i], corners[(i + 1) % 4]] for i in range(4)])   # 4 triangles
    for triangles in (quad(centre, u, v), fan):
        (e,) = mesh_lights.mesh_emitters(emissive_scene(triangles), 16)
        assert e.kind == lights.KIND_POLYGON and e.two_sided and e.mesh
        np.testing.assert_allclose(e.position, centre, atol=1e-6)
        np.testing.assert_allclose(abs(e.direction @ np.cross(u, v)) / np.linalg.norm(np.cross(u, v)), 1.0,
                                   atol=1e-6)
        half = sorted([np.linalg.norm(e.axis_u), np.linalg.norm(e.axis_v)])
        np.testing.assert_allclose(half, sorted([np.linalg.norm(u), np.linalg.norm(v)]), rtol=1e-5)
        np.testing.assert_allclose(e.emission, [6.0, 5.0, 4.0], rtol=1e-5)
        assert e.sample_share == 1.0


def test_a_closed_lamp_emits_outwards_only_whichever_way_it_is_wound():
    cube = box((0.0, 0.0, 1.0), (0.3, 0.2, 0.1))
    for triangles, name in ((cube, "outward"), (cube[:, ::-1], "inward")):
        emitters = mesh_lights.mesh_emitters(emissive_scene(triangles), 16)
        assert len(emitters) == 6, name                   # one per face, each exact
        for e in emitters:
            assert not e.two_sided
            outward = e.position - np.array([0.0, 0.0, 1.0])
            assert e.direction @ outward > 0, name
        np.testing.assert_allclose(emitted_power(emitters), triangle_power(cube, [6.0, 5.0, 4.0], 1),
                                   rtol=1e-6)
    # Outside, a face lights what it faces; inside the closed box nothing is lit.
    e = max(emitters, key=lambda e: e.direction[2])      # the top face
    above = lights.unoccluded_irradiance(e, np.array([[0.0, 0.0, 2.0]]), np.array([[0.0, 0.0, -1.0]]))
    inside = lights.unoccluded_irradiance(e, np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, 1.0]]))
    assert above[0, 0] > 0 and inside[0, 0] == 0.0


def test_a_sphere_becomes_the_budget_of_rectangles_with_its_power():
    import bmesh
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=24, v_segments=12, radius=0.5)
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    sphere = np.array([[v.co[:] for v in f.verts] for f in bm.faces])
    bm.free()
    for budget in (1, 6, 16, 40):
        emitters = mesh_lights.mesh_emitters(emissive_scene(sphere), budget)
        assert len(emitters) == budget
        np.testing.assert_allclose(emitted_power(emitters), triangle_power(sphere, [6.0, 5.0, 4.0], 1),
                                   rtol=1e-6)
        assert sum(e.sample_share for e in emitters) == pytest.approx(1.0)
        for e in emitters:                                    # each faces out from the centre
            assert e.direction @ e.position > 0.5 * np.linalg.norm(e.position) or budget == 1


def test_many_small_emitters_share_the_budget_and_their_power():
    tiles, objects = [], []
    for k, (i, j) in enumerate(np.ndindex(10, 10)):
        tiles += list(quad((i * 0.4, j * 0.3, 2.0 + 0.01 * i), (0.05, 0, 0), (0, 0.05, 0)))
        objects += [k, k]
    radiance = RNG.uniform(1.0, 3.0, (1, 3))
    scene = emissive_scene(np.array(tiles), radiance[0], objects)
    emitters = mesh_lights.mesh_emitters(scene, 16)
    assert len(emitters) == 16
    np.testing.assert_allclose(emitted_power(emitters), triangle_power(tiles, radiance[0], 2), rtol=1e-6)
    assert all("(emission)" in e.name for e in emitters)
    # Left alone, no group spans the whole grid: they split where the tiles are.
    assert max(np.linalg.norm(e.axis_u) for e in emitters) < 1.2


def test_no_budget_no_emission_or_broken_triangles_give_no_lights():
    panel = quad((0, 0, 1), (0.5, 0, 0), (0, 0.5, 0))
    assert mesh_lights.mesh_emitters(emissive_scene(panel), 0) == []
    assert mesh_lights.mesh_emitters(emissive_scene(panel, (0.0, 0.0, 0.0)), 16) == []
    broken = np.concatenate([panel, [[[0, 0, 0], [1, 0, 0], [2, 0, 0]]],    # no area
                             [[[np.nan, 0, 0], [1, 0, 0], [0, 1, 0]]]])     # NaN corner
    (e,) = mesh_lights.mesh_emitters(emissive_scene(broken), 16)
    assert np.all(np.isfinite(e.emission)) and np.all(np.isfinite(e.position))
    np.testing.assert_allclose(e.emission, [6.0, 5.0, 4.0], rtol=1e-6)


def test_an_emissive_surface_does_not_light_itself_but_lights_what_touches_it():
    (e,) = mesh_lights.mesh_emitters(emissive_scene(quad((0, 0, 1), (0.5, 0, 0), (0, 0.5, 0))), 16)
    on = np.array([[0.1, 0.2, 1.0], [-0.3, 0.1, 1.0]])
    for n in ([0, 0, 1.0], [0, 0, -1.0]):
        assert not np.any(lights.unoccluded_irradiance(e, on, np.array([n, n])))
    # A floor 1 mm below the panel gets nearly all of a half space of its radiance.
    below = lights.unoccluded_irradiance(e, np.array([[0.0, 0.0, 0.999]]), np.array([[0, 0, 1.0]]))
    assert below[0, 0] == pytest.approx(np.pi * 6.0, rel=0.01)


def test_a_million_emissive_triangles_group_with_finite_values():
    triangles = RNG.random((1_000_000, 3, 3)).astype(np.float32)
    emitters = mesh_lights.mesh_emitters(emissive_scene(triangles), 16)
    assert len(emitters) == 16
    for e in emitters:
        assert all(np.all(np.isfinite(v)) for v in (e.position, e.direction, e.axis_u, e.axis_v, e.emission))
    np.testing.assert_allclose(emitted_power(emitters), triangle_power(triangles, [6.0, 5.0, 4.0], 2),
                               rtol=1e-6)


# --- against Cycles -----------------------------------------------------------------------------

SIZE = (96, 72)
CYCLES_SAMPLES = 256


def emission_material(name, color, strength):
    mat = bpy.data.materials.new(name)
    nodes = mat.node_tree.nodes
    nodes.clear()
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (*color, 1.0)
    emission.inputs["Strength"].default_value = strength
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])
    return mat


def emitter_room(kind: str):
    """A corner of a room (floor, back and left walls of different colours), a box, and light only
    from emissive surfaces on the left: a tilted panel, a closed globe, or 100 small tiles."""
    scene = build.reset()
    build.set_world_color((0.0, 0.0, 0.0))
    room = {"Floor": build.diffuse_material("Floor", (0.7, 0.7, 0.65)),
            "BackWall": build.diffuse_material("Back", (0.3, 0.5, 0.7)),
            "LeftWall": build.diffuse_material("Left", (0.7, 0.35, 0.25))}
    x0, y1 = -2.0, 2.0
    build.add_quad("Floor", [(x0, -3, 0), (3, -3, 0), (3, y1, 0), (x0, y1, 0)], room["Floor"], pass_index=1)
    build.add_quad("BackWall", [(x0, y1, 0), (3, y1, 0), (3, y1, 3), (x0, y1, 3)], room["BackWall"], pass_index=2)
    build.add_quad("LeftWall", [(x0, -3, 0), (x0, y1, 0), (x0, y1, 3), (x0, -3, 3)], room["LeftWall"], pass_index=3)
    build.add_box("Box", (0.8, 0.6, 0.7), build.diffuse_material("Box", (0.8, 0.8, 0.8)), (0.5, 0.3, 0.35),
                  rotation=(0, 0, 0.4), pass_index=4)
    glow = emission_material("Glow", (1.0, 0.85, 0.6), 12.0)
    if kind in ("panel", "screen"):
        lamp = build.add_quad("Panel", [(-1.6, -0.4, 0.9), (-1.1, -0.9, 1.3), (-0.9, -0.3, 1.9), (-1.4, 0.2, 1.5)],
                              glow, pass_index=5)
    elif kind == "globe":
        lamp = build.add_sphere("Globe", 0.3, glow, (-1.2, -0.6, 1.2), pass_index=5)
    else:
        for k, (i, j) in enumerate(np.ndindex(10, 10)):
            x, y = -1.8 + 0.09 * i, -1.2 + 0.16 * j
            build.add_quad(f"Tile{k}", [(x, y, 2.2), (x, y + 0.06, 2.2), (x + 0.06, y + 0.06, 2.2), (x + 0.06, y, 2.2)],
                           emission_material(f"Tile{k}", (1.0, 0.5 + 0.05 * i, 0.3 + 0.07 * j), 60.0),
                           pass_index=5)
        lamp = None
    if lamp is not None:
        lamp.data.materials[0] = glow
    if kind == "screen":                      # the panel shows an image: red to blue, dark to light
        image = bpy.data.images.new("Screen", 32, 16, float_buffer=True)
        x, y = np.meshgrid(np.linspace(0, 1, 32), np.linspace(0, 1, 16))
        image.pixels.foreach_set(np.stack([x, 0.3 + 0.5 * y, 1 - x, np.ones_like(x)], -1).astype(np.float32).ravel())
        image.pack()
        uv = lamp.data.uv_layers.new(name="UVMap")
        for loop, corner in zip(uv.data, [(0, 0), (1, 0), (1, 1), (0, 1)]):
            loop.uv = corner
        texture = glow.node_tree.nodes.new("ShaderNodeTexImage")
        texture.image = image
        glow.node_tree.links.new(texture.outputs["Color"], glow.node_tree.nodes["Emission"].inputs["Color"])
    build.add_camera((2.6, -3.0, 1.9), (-0.4, 0.4, 0.7), lens=24.0)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    return scene


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    ensure_engine_registered()
    return {kind: direct_light_pair(emitter_room(kind), tmp_path_factory.mktemp(kind) / "cycles.exr",
                                    ["Combined", "Diffuse Direct", "Emission", "Object Index"], CYCLES_SAMPLES)
            for kind in ("panel", "globe", "tiles", "screen")}


# Measured (preview preset, 96×72, Cycles 256 samples, two pixels off every silhouette, where a
# light pass is a ratio of filtered sums in both): Combined relMSE 3e-5 / 5.8e-4 / 2.3e-3 and
# Diffuse Direct 5e-5 / 9.8e-4 / 1.7e-4 (panel / globe / tiles), the means within 0.6 %, in
# 0.6-0.9 s against Cycles' 1.6-3.4 s. Before, emissive surfaces lit nothing directly.
# The screen (the panel showing an image, red on the left, blue on the right) splits into
# rectangles of its colours: Combined 2e-5, Diffuse Direct 4e-5, every surface's mean channel
# within 0.5 % of Cycles'. As one rectangle of its average colour it was at 2.8e-3, the floor and
# the left wall, nearer its red half, 6 % less red and 6-7 % more blue than in Cycles.
BOUNDS = {"panel": (0.001, 0.001), "globe": (0.003, 0.005), "tiles": (0.008, 0.002),
          "screen": (0.0005, 0.0005)}


@pytest.mark.cycles
@pytest.mark.parametrize("kind", ["panel", "globe", "tiles", "screen"])
def test_emissive_surfaces_light_the_room_as_in_cycles(renders, kind):
    ours, ref = renders[kind]
    index = np.rint(ref["Object Index"][..., 0])
    keep = interior(index, 2) & (index > 0) & (index < 5)   # the lit surfaces, off their edges
    assert keep.mean() > 0.6
    combined_bound, direct_bound = BOUNDS[kind]
    assert rel_mse(ours["Combined"][..., :3], ref["Combined"][..., :3], keep) < combined_bound
    assert rel_mse(ours["Diffuse Direct"][..., :3], ref["Diffuse Direct"][..., :3], keep) < direct_bound
    mean, ref_mean = ours["Diffuse Direct"][keep][:, :3].mean(), ref["Diffuse Direct"][keep][:, :3].mean()
    assert ref_mean > 0.05
    assert mean == pytest.approx(ref_mean, rel=0.015)


@pytest.mark.cycles
def test_a_textured_emission_shows_its_image_as_in_cycles(renders):
    """The screen's pixels show its image (Emission against Cycles' within relMSE 1e-5, measured
    1.0e-6), not its average colour: its red runs from 0 to the strength across it."""
    ours, ref = renders["screen"]
    index = np.rint(ref["Object Index"][..., 0])
    screen = interior(index, 1) & (index == 5)
    assert screen.sum() >= 10
    assert rel_mse(ours["Emission"][..., :3], ref["Emission"][..., :3], screen) < 1e-5
    red = ours["Emission"][screen][:, 0]
    assert red.max() - red.min() > 3.0


def test_a_textured_screen_splits_where_its_colours_change():
    """A quad whose emission is an image, red on the left and blue on the right: its mesh lights
    are rectangles side by side, the left ones redder, with the screen's power; an image of one
    colour stays one rectangle."""
    from gi_addon.scene import Image
    x = np.linspace(0.0, 1.0, 32)[None, :].repeat(8, 0)
    gradient = np.stack([x, np.full_like(x, 0.2), 1.0 - x, np.ones_like(x)], -1).astype(np.float32)
    for pixels, expected in ((gradient, None), (np.full((8, 32, 4), 0.5, np.float32), 1)):
        scene = emissive_scene(quad((0, 0, 1), (1.0, 0, 0), (0, 0.5, 0)))
        scene.uvs[:] = [[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]]
        scene.images = [Image("Screen", pixels)]
        m = scene.materials[0]
        m.emission_texture, m.emission_factor = 0, np.full(3, 4.0)
        m.emission = m.emission_factor * pixels[..., :3].reshape(-1, 3).mean(axis=0)
        emitters = mesh_lights.mesh_emitters(scene, 16)
        if expected is not None:
            assert len(emitters) == expected
            continue
        assert len(emitters) >= 4
        x_of = np.array([e.position[0] for e in emitters])
        red = np.array([e.emission[0] / e.emission.sum() for e in emitters])
        assert np.corrcoef(x_of, red)[0, 1] > 0.9
        power = emitted_power(emitters)
        np.testing.assert_allclose(power, 4.0 * np.pi * 2 * 1.0 * 2 * gradient[..., :3].reshape(-1, 3).mean(axis=0),
                                   rtol=0.03)
