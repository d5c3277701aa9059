"""Mirrors in the engine: distance cube maps captured on the GPU, searched by mirror.glsl.

- The GLSL search against its numpy twin on the same cube-map data, for every method.
- A mirror sphere at the centre of a box room of planar walls (mirror_box): each method against
  the exact reflection (BVHTree rays, hits shaded the same way) and against Cycles.
- Stability: a reference point 1e-3 from a wall, an object touching a wall, rays to the sky, a
  cube map that sees only sky, the scene scaled by 0.01 and 100; no NaN or Inf anywhere.
- Rounds of captures, and captures reused between frames only while nothing they see changed.
"""
import bpy
import numpy as np
import pytest
from mathutils import Matrix

from engine_render import open_sample, reference, render_passes
from gi_addon import engine
from image_metrics import rel_mse
from gi_addon.core.quality import Quality
from gi_addon.export.depsgraph import export_scene
from mirror_measure import HIGHLIGHT, Setting, export_sample, measure, rel_mse_without_highlights

DEFAULT = Setting("linear_secant", Quality.search_steps, Quality.secant_steps)
ALL = [Setting("classic"), Setting("parallax"), Setting("iteration", 2), Setting("iteration", 8),
       Setting("linear_secant", 6, 1), DEFAULT]


def mirror_error(m, label):
    """relMSE of a method's mirror term against the exact one on reflective samples, less the
    few where either shows a light's highlight (a lone sub-texel feature, found or missed)."""
    error, left_out = rel_mse_without_highlights(m, m.gpu[label])
    assert left_out < 0.02 * m.mask.sum()
    return error


def _exported():
    bpy.context.view_layer.update()
    return export_scene(bpy.context.evaluated_depsgraph_get())


@pytest.fixture(scope="module")
def mirror_box():
    return measure(export_sample("mirror_box", 120, 90), Quality(), ALL)


@pytest.fixture(scope="module")
def cornell():
    return measure(export_sample("cornell_metals", 96, 72), Quality(), ALL)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["mirror_box", "cornell"])
def test_glsl_search_matches_its_numpy_twin(which, request):
    m = request.getfixturevalue(which)
    assert m.mask.sum() > 500
    for s in ALL:
        gpu, twin = m.gpu[s.label][m.mask], m.twin[s.label][m.mask]
        assert np.all(np.isfinite(gpu)), s.label
        close = np.abs(gpu - twin).max(axis=-1) <= 1e-4 * (1.0 + np.abs(twin).max(axis=-1))
        # float32 against float64 may flip a texel at an edge, rarely.
        assert close.mean() > 0.999, (s.label, close.mean())


def test_mirror_sphere_in_a_box_room_against_the_exact_reflection(mirror_box):
    m = mirror_box
    err = {s.label: mirror_error(m, s.label) for s in ALL}
    assert err["classic"] > 0.3                    # the walls are near: classic is far off
    assert err["parallax"] < 0.05                  # exact for walls facing the ray
    assert err[DEFAULT.label] < 2e-3 and err["iteration 8"] < 2e-3, err
    assert err[DEFAULT.label] * 100 < err["classic"]


def test_cornell_linear_secant_is_five_times_better_than_classic(cornell):
    err = {s.label: mirror_error(cornell, s.label) for s in ALL}
    assert err[DEFAULT.label] * 5 <= err["classic"], err
    assert err[DEFAULT.label] < 0.03 and err["iteration 8"] < err["parallax"] < err["classic"]
    assert cornell.rounds == 2                     # gold and silver see each other


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mirror_box", "mirror_box_open"])
def test_mirror_sphere_against_cycles(name):
    """Cycles at 4096 samples, max bounces 1 (walls seen in the mirror have direct light only,
    as in our captures): the sphere's pixels, less the sun's sub-pixel highlight."""
    ref = reference(name)
    mask = np.rint(ref["Object Index"][..., 0]) == 1
    errors = {}
    for method in ("classic", "linear_secant"):
        scene = open_sample(name)
        scene.gi_addon.reflection_method = method
        scene.gi_addon.indirect_light = False     # one bounce: the walls' direct light only
        ours = render_passes(scene, 160, 120)
        c, c_ref = ours["Combined"][..., :3], ref["Combined"][..., :3]
        assert np.all(np.isfinite(c))
        keep = mask & (c.max(axis=-1) < HIGHLIGHT) & (c_ref.max(axis=-1) < HIGHLIGHT)
        assert keep.sum() > 0.9 * mask.sum() > 1000
        errors[method] = rel_mse(c, c_ref, keep)
        if method == "linear_secant":
            assert abs(c[keep].mean() / c_ref[keep].mean() - 1.0) < 0.03
    assert errors["linear_secant"] < 5e-3, errors
    assert errors["linear_secant"] * 10 < errors["classic"], errors


# --- stability at the extremes -------------------------------------------------------------------

def _sphere_measure(edit):
    open_sample("mirror_box")
    sphere = bpy.data.objects["MirrorSphere"]
    edit(sphere)
    return measure(_exported(), Quality(), [Setting("classic"), DEFAULT])


def test_reference_point_within_a_thousandth_of_a_wall():
    def edit(sphere):
        sphere.gi_addon.use_reference_point = True
        sphere.gi_addon.reference_point = (0.0, 1.0 - 1e-3, 0.0)   # back wall at y = 1
    m = _sphere_measure(edit)
    np.testing.assert_allclose(m.captures[0].origin, [0.0, 0.999, 1.0], atol=1e-6)
    for image in m.gpu.values():
        assert np.all(np.isfinite(image))
    err = {k: mirror_error(m, k) for k in m.gpu}
    assert err[DEFAULT.label] < 0.05 and err[DEFAULT.label] * 5 < err["classic"], err


def test_object_touching_a_wall():
    def edit(sphere):
        sphere.location = (0.6, 0.0, 1.0)          # radius 0.4: touches the wall at x = 1
    m = _sphere_measure(edit)
    for image in m.gpu.values():
        assert np.all(np.isfinite(image))
    err = {k: mirror_error(m, k) for k in m.gpu}
    assert err[DEFAULT.label] < 0.01 and err[DEFAULT.label] * 20 < err["classic"], err


def test_rays_to_the_sky_in_the_open_room():
    m = measure(export_sample("mirror_box_open", 120, 90), Quality(), [Setting("classic"), DEFAULT])
    sky = (m.captures[0].atlas[..., 3] >= 1e29).mean()
    assert 0.2 < sky < 0.8                         # the map sees the open top and front
    err = mirror_error(m, DEFAULT.label)
    assert err < 0.01 and err * 20 < mirror_error(m, "classic")


def test_a_cube_map_that_sees_only_sky():
    """A lone mirror sphere under a uniform world: its map is all sky, its mirror the world."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5)
    mat = bpy.data.materials.new("Mirror")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Metallic"].default_value = 1.0
    bsdf.inputs["Roughness"].default_value = 0.0
    bpy.context.object.data.materials.append(mat)
    world = bpy.data.worlds.new("World")
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.3, 0.5, 0.9, 1.0)
    scene.world = world
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.0, -3.0, 0.0)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    m = measure(_exported(), Quality(), ALL)
    capture = m.captures[0]
    assert capture.max_distance == 0.0 and np.all(capture.atlas[..., 3] >= 1e29)
    assert not capture.seen
    world_mirror = m.reflectance * np.array([0.3, 0.5, 0.9])
    for s in ALL:
        np.testing.assert_allclose(m.gpu[s.label][m.mask], world_mirror[m.mask], rtol=1e-5, atol=1e-7)


def _scaled_render(scale):
    scene = open_sample("mirror_box_open")
    for obj in scene.objects:
        if obj.type == 'CAMERA':
            obj.location = obj.location * scale
            obj.data.clip_start *= scale
            obj.data.clip_end *= scale
        else:
            obj.matrix_world = Matrix.Scale(scale, 4) @ obj.matrix_world
    return render_passes(scene, 96, 72)


@pytest.mark.slow
def test_the_same_scene_scaled_by_a_hundredth_and_a_hundred_renders_the_same():
    base = _scaled_render(1.0)
    for scale in (0.01, 100.0):
        other = _scaled_render(scale)
        for name in ("Combined", "Glossy Direct", "Diffuse Direct"):
            assert np.all(np.isfinite(other[name]))
            # Nothing in the search or the captures is in world units: the images agree to
            # float rounding, which at texel edges may pick a neighbouring texel.
            assert rel_mse(other[name], base[name]) < 1e-4, (scale, name)


# --- rounds and reuse ---------------------------------------------------------------------------

def _render(scene):
    render_passes(scene, 64, 48)
    return engine.last_render["plan"]


@pytest.mark.slow
def test_bounces_decide_the_rounds():
    scene = open_sample("cornell_metals")
    scene.gi_addon.preset = 'CUSTOM'
    engine._FRAME_CACHE.clear()
    scene.gi_addon.reflection_bounces = 0
    plan = _render(scene)
    assert plan["reflections"] == [] and "capture_rounds" not in plan
    scene.gi_addon.reflection_bounces = 1
    plan = _render(scene)
    # Gold and silver get maps as mirrors; the copper cube (roughness 0.4) for its glossy lobe,
    # clustered, at the glossy resolution.
    assert [(r["object"], r["reasons"], r["clusters"]) for r in plan["reflections"]] == [
        ("GoldSphere", ["mirror"], 0), ("SilverSphere", ["mirror"], 0), ("CopperCube", ["glossy"], 96)]
    assert [r["resolution"] for r in plan["reflections"]] == [128, 128, 64]
    assert plan["capture_rounds"] == 1 and plan["no_reflections"] == []
    scene.gi_addon.glossy_method = 'world'
    plan = _render(scene)
    assert [r["object"] for r in plan["reflections"]] == ["GoldSphere", "SilverSphere"]
    assert [r["object"] for r in plan["no_reflections"]] == ["CopperCube"]
    assert "world only" in plan["no_reflections"][0]["why"]
    scene.gi_addon.glossy_method = 'clusters'
    scene.gi_addon.reflection_bounces = 5
    assert _render(scene)["capture_rounds"] == 5   # they keep seeing each other
    box = open_sample("mirror_box")
    box.gi_addon.preset = 'CUSTOM'
    box.gi_addon.reflection_bounces = 5
    assert _render(box)["capture_rounds"] == 1     # one mirror: a second round changes nothing


def test_second_round_shows_mirrors_in_mirrors():
    scene = export_sample("cornell_metals", 96, 72)
    one = measure(scene, Quality(reflection_bounces=1), [DEFAULT], exact=False)
    two = measure(scene, Quality(reflection_bounces=2), [DEFAULT], exact=False)
    a, b = one.gpu[DEFAULT.label], two.gpu[DEFAULT.label]
    changed = np.abs(a - b).max(axis=-1) > 0.01
    # Where gold shows silver (and silver gold), round 2 adds what those mirrors reflect.
    assert 5 < changed[one.mask].sum() < 0.2 * one.mask.sum()


@pytest.mark.slow
def test_captures_are_reused_until_something_they_see_changes():
    scene = open_sample("cornell_metals")
    engine._FRAME_CACHE.clear()
    cam = scene.camera
    plan = _render(scene)
    assert plan["captures_reused"] is False
    cam.location.x += 0.2                           # the camera is not in any cube map
    assert _render(scene)["captures_reused"] is True
    bpy.data.objects["BackWall"].location.y += 0.05  # a wall they see moved
    assert _render(scene)["captures_reused"] is False
    assert _render(scene)["captures_reused"] is True
    bpy.data.materials["Red"].node_tree.nodes["Diffuse BSDF"].inputs["Color"].default_value = (0.1, 0.1, 0.9, 1)
    assert _render(scene)["captures_reused"] is False
    bpy.data.objects["GoldSphere"].location.z += 0.01   # its own object moved
    assert _render(scene)["captures_reused"] is False


def test_animation_frames_recapture_only_when_something_moves():
    scene = open_sample("mirror_box")
    engine._FRAME_CACHE.clear()
    cam = scene.camera
    for frame, x in ((1, 0.35), (2, 0.3)):
        cam.location.x = x
        cam.keyframe_insert("location", frame=frame)
    sphere = bpy.data.objects["MirrorSphere"]
    for frame, z in ((2, 1.0), (3, 1.1)):
        sphere.location.z = z
        sphere.keyframe_insert("location", frame=frame)
    reused = []
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        reused.append(_render(scene)["captures_reused"])
    assert reused == [False, True, False]


@pytest.mark.slow
def test_small_mirrors_get_smaller_maps_when_sized_from_the_screen():
    scene = open_sample("cornell_metals")
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.cube_resolution = 256
    scene.gi_addon.cube_resolution_from_screen = True
    plan = _render(scene)              # 64×48: the spheres are about 12 px wide
    sizes = {r["object"]: r["resolution"] for r in plan["reflections"] if "mirror" in r["reasons"]}
    assert set(sizes) == {"GoldSphere", "SilverSphere"}
    assert all(16 <= s <= 32 for s in sizes.values()), sizes
    # The rough copper's map is what its clusters need, whatever the screen.
    glossy = {r["object"]: r["resolution"] for r in plan["reflections"] if "glossy" in r["reasons"]}
    assert glossy == {"CopperCube": scene.gi_addon.glossy_cube_resolution}
    scene.gi_addon.cube_resolution_from_screen = False
    plan = _render(scene)
    assert {r["resolution"] for r in plan["reflections"] if "mirror" in r["reasons"]} == {256}


def test_a_render_cancelled_during_captures_returns_nothing_and_caches_nothing():
    from gi_addon import pipeline
    from gi_addon.frame import RenderSettings
    from gpu_context import run_in_gpu_context
    scene = export_sample("cornell_metals", 64, 48)
    stage = {"all": []}

    def progress(fraction, name):
        stage["name"] = name
        stage["all"].append((fraction, name))

    def capturing():
        return stage.get("name", "").startswith("Reflection capture")

    def test_break():               # Esc pressed as soon as the captures begin
        stage["breaks"] = stage.get("breaks", 0) + capturing()
        return capturing()

    cache = pipeline.FrameCache()
    settings = RenderSettings(64, 48)
    result = run_in_gpu_context(pipeline.render_frame, scene, Quality(), settings, test_break,
                                progress, cache)
    assert stage["breaks"] >= 1
    assert result is None and cache.captures.key is None and cache.captures.rounds == []
    assert cache.renderer is None                # nothing of a cancelled frame is kept
    # Each capture reports itself (there was one stage for all of them), then the break.
    assert [n for _, n in stage["all"]][-2:] == ["Reflection captures",
                                                "Reflection capture 1 of 3, round 1 of at most 2"]
    fractions = [f for f, _ in stage["all"]]
    assert fractions == sorted(fractions) and 0.3 < fractions[-1] < 0.4
    # The same cache then fills on a render that is not cancelled.
    result = run_in_gpu_context(pipeline.render_frame, scene, Quality(), settings, None, None, cache)
    assert result is not None and cache.captures.key is not None and len(cache.captures.rounds) == 2
    cache.clear()
    assert all(np.all(np.isfinite(v)) for v in result.passes.values())


def test_a_huge_cube_resolution_is_refused_before_anything_is_allocated(monkeypatch):
    from gi_addon import memory
    from gi_addon.frame import RenderError, RenderSettings
    from gi_addon.memory import check_renderable
    from gi_addon.core.quality import SettingError
    settings = RenderSettings(64, 48)
    with pytest.raises(SettingError, match=r"Cube Resolution \(cube_resolution\) must be a whole number from 8 to 2048"):
        Quality(cube_resolution=40000)
    # A GPU whose textures are narrower than six faces of the largest the setting allows.
    monkeypatch.setattr(memory, "MAX_TEXTURE_SIZE", 8192)
    with pytest.raises(RenderError, match="more than the 1365"):
        check_renderable(None, settings, Quality(cube_resolution=2048), 64 * 2**30)
    check_renderable(None, settings, Quality(cube_resolution=2048, reflection_bounces=0), 8 * 2**30)
