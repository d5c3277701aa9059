"""Material, world and light previews (bl_use_preview) through Blender's own preview API:
`bpy.ops.ed.lib_id_generate_preview` renders the data-block's preview in Blender's preview scene
(preview.blend: the sphere, the floor, its lights) with the scene's engine, on a job thread,
and the engine is told it renders a preview (is_preview): it then renders at its own cheap
setting (core/quality.MATERIAL_PREVIEW) whatever the scene's preset.

The job thread needs Python's lock: the test waits for it by sleeping (a busy main thread would
hold the lock, and killing the job then, as unregistering an engine does, would wait forever).
"""
from __future__ import annotations

import time

import bpy
import numpy as np
import pytest

from helpers import ensure_engine_registered
from gi_addon import engine
from gi_addon.core.quality import MATERIAL_PREVIEW, preset

STUDIO = bpy.utils.system_resource('DATAFILES') + "/studiolights/world/forest.exr"


def _preview(idb, limit_s=120.0):
    """The data-block's preview rendered by the scene's engine: (pixels (h, w, 4) in display
    space, row 0 at the bottom, what the engine said of its render). The job is waited for by
    what it leaves: the engine's outcome, then the preview's pixels (in the bpy module no event
    loop marks Blender's job as ended)."""
    engine.last_render = {}
    with bpy.context.temp_override(id=idb):
        assert bpy.ops.ed.lib_id_generate_preview() == {'FINISHED'}
    start = time.perf_counter()

    def outcome():
        r = engine.last_render
        return r.get("status") in ("FINISHED", "CANCELLED", "INTERRUPTED") or bool(r.get("message"))

    while not outcome() and time.perf_counter() - start < limit_s:
        time.sleep(0.05)
    p = idb.preview
    while not any(p.image_pixels_float[:64]) and time.perf_counter() - start < limit_s:
        time.sleep(0.05)
    time.sleep(0.3)            # the job thread's last steps after it wrote the pixels
    w, h = p.image_size
    return np.array(p.image_pixels_float[:], np.float32).reshape(h, w, 4), dict(engine.last_render)


@pytest.fixture(scope="module")
def previewed():
    ensure_engine_registered()
    scene = bpy.context.scene
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = 'FINAL'            # a preview keeps to its own quality, whatever this says
    material = bpy.data.materials.new("Previewed Red")
    bsdf = material.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.8, 0.1, 0.05, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.35
    world = bpy.data.worlds.new("Previewed Forest")
    nodes = world.node_tree.nodes
    texture = nodes.new("ShaderNodeTexEnvironment")
    texture.image = bpy.data.images.load(STUDIO, check_existing=True)
    world.node_tree.links.new(texture.outputs["Color"], nodes["Background"].inputs["Color"])
    light = bpy.data.lights.new("Previewed Spot", 'SPOT')
    light.energy = 500.0
    out = {kind: _preview(idb) for kind, idb in (("material", material), ("world", world), ("light", light))}
    yield out
    # Blender's preview jobs stay on its job list (no event loop here ends them): another engine
    # kills them now, their threads long done, before their data-blocks go (a job left there
    # was freed with them when the next test read the factory settings: a segmentation fault).
    scene.render.engine = 'BLENDER_WORKBENCH'
    assert not bpy.app.is_job_running('RENDER_PREVIEW')
    for idb, remove in ((material, bpy.data.materials.remove), (world, bpy.data.worlds.remove),
                        (light, bpy.data.lights.remove)):
        remove(idb)


@pytest.mark.parametrize("kind", ["material", "world", "light"])
def test_a_preview_renders_with_the_engine_at_its_own_cheap_quality(previewed, kind):
    pixels, result = previewed[kind]
    assert result.get("status") == "FINISHED", result.get("message")
    assert result["preview"] and result["quality"] == MATERIAL_PREVIEW    # not FINAL
    assert pixels.shape[:2] == (128, 128) and np.isfinite(pixels).all()
    centre = pixels[54:74, 54:74, :3].reshape(-1, 3).mean(axis=0)
    assert centre.mean() > 0.3, f"the {kind} preview's centre is dark: {centre}"
    if kind == "material":            # the sphere in the material's red (measured: 0.84, 0.49, 0.42)
        r, g, b = centre
        assert r > 1.4 * g and r > 1.6 * b, centre
    if kind == "world":
        assert result["plan"]["world_light"]


def test_the_preview_setting_is_cheaper_than_the_cheapest_preset():
    cheap, low = MATERIAL_PREVIEW, preset('draft')
    assert cheap.supersampling <= low.supersampling
    assert cheap.vpl_count < low.vpl_count and cheap.shadow_resolution < low.shadow_resolution
    assert cheap.world_samples < low.world_samples and cheap.cube_resolution < low.cube_resolution
