"""The error on the user's own scene (gi_addon/compare.py): the EXR reader the add-on uses
inside Blender, the comparison's numbers against the project's metrics computed from the two
images, the scene left as it was, and the CLI's --compare-cycles."""
from __future__ import annotations

import json
import os

import bpy
import numpy as np
import pytest

from engine_render import open_sample
from exr_io import read_multilayer_exr
from helpers import SAMPLE_SCENES, run_python, without_egl_noise
from image_metrics import flip_ldr, rel_mse

from gi_addon import compare, engine, exr


def _render_to(scene, path, codec):
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    settings.exr_codec = codec
    bpy.ops.render.render(write_still=False, scene=scene.name)
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)


def test_the_exr_reader_reads_what_openimageio_reads(tmp_path):
    scene = open_sample("lights_point", (40, 30))
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = 'DRAFT'
    engine.enable_all_passes(scene.view_layers[0])
    _render_to(scene, tmp_path / "none.exr", 'NONE')
    ours = exr.read_passes(tmp_path / "none.exr")
    theirs = read_multilayer_exr(str(tmp_path / "none.exr"))
    assert set(ours) == set(theirs) and "Combined" in ours and "Depth" in ours
    for name in theirs:
        assert ours[name].shape[:2] == (30, 40), name
        assert np.array_equal(ours[name], theirs[name][..., :ours[name].shape[-1]]), name
    assert ours["Combined"].shape[-1] == 4 and ours["Combined"][..., :3].max() > 0.1


def test_a_compressed_exr_is_refused_with_the_reason(tmp_path):
    scene = open_sample("lights_point", (16, 12))
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = 'DRAFT'
    _render_to(scene, tmp_path / "zip.exr", 'ZIP')
    with pytest.raises(exr.ExrError, match="compressed"):
        exr.read_passes(tmp_path / "zip.exr")
    (tmp_path / "not.exr").write_bytes(b"hello")
    with pytest.raises(exr.ExrError, match="not an OpenEXR"):
        exr.read_passes(tmp_path / "not.exr")


def _state(scene):
    layer = scene.view_layers[0]
    s = scene.render.image_settings
    return (scene.render.engine, scene.render.resolution_percentage, scene.cycles.samples,
            scene.cycles.seed, s.file_format, s.color_depth, s.exr_codec,
            layer.use_pass_diffuse_direct, layer.use_pass_glossy_color, layer.use_pass_emit)


@pytest.mark.cycles
def test_the_comparison_reports_the_metrics_of_its_two_images():
    """The Cornell room at 20 % (64 × 48) against Cycles at 16 samples: every number the
    comparison reports is the project's metric (tests/image_metrics.py) of the two images it
    rendered, and the scene's settings are those it had."""
    scene = open_sample("cornell_metals")
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = 'DRAFT'
    scene.render.resolution_percentage = 40
    scene.view_layers[0].use_pass_glossy_color = False
    scene.cycles.samples = 333
    before = _state(scene)
    c = compare.compare_with_cycles(scene, samples=16, percent=50)
    assert _state(scene) == before
    assert c.size == (64, 48) and c.ours["Combined"].shape[:2] == (48, 64)
    assert c.cycles["Combined"].shape == c.ours["Combined"].shape
    assert set(c.rel_mse) >= {"Combined", "Diffuse Direct", "Glossy Direct", "Glossy Color"}
    for name, error in c.rel_mse.items():
        assert error == pytest.approx(rel_mse(c.ours[name], c.cycles[name]), rel=1e-9), name
        assert c.flip[name] == pytest.approx(flip_ldr(c.ours[name], c.cycles[name]), rel=1e-6), name
    # Cycles at 16 samples against ours on this room: a real difference, not a copy.
    assert 0.02 < c.flip["Combined"] < 0.5
    assert c.flip_map.shape == (48, 64) and c.flip_map.mean() == pytest.approx(c.flip["Combined"], rel=1e-5)
    image = compare.error_image(c)
    assert tuple(image.size) == (64, 48) and image.users == 0    # not kept when the .blend is saved
    bpy.data.images.remove(image)


def test_a_failed_render_is_said_and_changes_nothing():
    scene = open_sample("lights_point", (32, 24))
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = 'CUSTOM'
    scene.gi_addon.supersampling = 3
    scene.render.resolution_x = scene.render.resolution_y = 16000     # refused by the memory check
    before = _state(scene)
    with pytest.raises(RuntimeError, match="Localized GI did not render"):
        compare.compare_with_cycles(scene, samples=4, percent=100)
    assert _state(scene) == before
    with pytest.raises(ValueError, match="at least one sample"):
        compare.compare_with_cycles(scene, samples=0)


@pytest.mark.subprocess
@pytest.mark.cycles
def test_the_cli_writes_the_comparison_beside_the_output(tmp_path):
    out = tmp_path / "frame.png"
    blend = os.path.join(SAMPLE_SCENES, "lights_point.blend")
    proc, _ = run_python(["-m", "gi_addon", "render", blend, "-o", str(out), "--preset", "draft",
                          "--resolution", "20", "--compare-cycles", "8", "--compare-size", "50"])
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    report = json.loads((tmp_path / "frame.cycles.json").read_text())
    assert report["size"] == [32, 24] and report["cycles_samples"] == 8
    assert 0.0 < report["flip"]["Combined"] < 0.6 and report["rel_mse"]["Combined"] > 0.0
    assert (tmp_path / "frame.flip.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "against Cycles (8 spp, 32×24" in proc.stdout and "Combined: FLIP" in proc.stdout
    proc, _ = run_python(["-m", "gi_addon", "render", blend, "-o", str(tmp_path / "b.png"),
                          "--compare-cycles", "0"])
    assert proc.returncode == 2 and "--compare-cycles takes" in proc.stderr
    assert not (tmp_path / "b.png").exists()
