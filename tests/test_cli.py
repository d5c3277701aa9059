"""`python -m gi_addon render`, run as a user runs it (a subprocess in the repository root): what
it writes on success (Cycles' multilayer EXR layout, PNG, frame ranges, resolution percentage),
and that every failure exits non-zero, says why, and writes no file. The .blend is never saved."""
from __future__ import annotations

import os
import re

import numpy as np
import pytest

from helpers import ROOT, SAMPLE_SCENES, file_state, run_python, without_egl_noise

pytestmark = pytest.mark.subprocess   # every test runs the CLI or Blender in a process of its own

PASSES = ["Combined", "Depth", "Normal", "Object Index", "Diffuse Direct", "Diffuse Indirect", "Diffuse Color",
          "Glossy Direct", "Glossy Indirect", "Glossy Color", "Transmission Indirect", "Transmission Color",
          "Emission", "Environment"]
CHANNELS = {"Combined": "RGBA", "Depth": "Z", "Normal": "XYZ", "Object Index": "X"}
LIGHTS_POINT = os.path.join(SAMPLE_SCENES, "lights_point.blend")   # 320×240: 10 % is 32×24

# Scenes made for the failure cases and the size checks, from the lights_point sample scene.
_MAKE_BLENDS = r'''
import importlib.util, sys
import bpy
spec = importlib.util.spec_from_file_location("build", sys.argv[1])
build = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build)
out = sys.argv[2]

def save(name, edit):
    scene = build.build_lights_point()
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    edit(scene)
    bpy.ops.wm.save_as_mainfile(filepath=f"{out}/{name}.blend", compress=True)

save("small", lambda s: None)
save("no_camera", lambda s: setattr(s, "camera", None))
save("panoramic", lambda s: setattr(s.camera.data, "type", "PANO"))
def huge(s):
    s.render.resolution_x = s.render.resolution_y = 16000
save("huge", huge)
save("no_filter", lambda s: setattr(s.render, "filter_size", 0.0))
'''

# Cycles' own multilayer EXR of the same file with the same passes, to compare layouts with.
_CYCLES_EXR = r'''
import sys
import bpy
sys.path.insert(0, sys.argv[3])
from gi_addon import engine
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=False)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 1
scene.cycles.use_denoising = False
scene.render.resolution_percentage = 10
for layer in scene.view_layers:
    engine.enable_all_passes(layer)
settings = scene.render.image_settings
settings.media_type = "MULTI_LAYER_IMAGE"
settings.file_format = "OPEN_EXR_MULTILAYER"
settings.color_depth = "32"
bpy.ops.render.render()
bpy.data.images["Render Result"].save_render(filepath=sys.argv[2], scene=scene)
'''


@pytest.fixture(scope="module")
def blends(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("blends")
    script = folder / "make_blends.py"
    script.write_text(_MAKE_BLENDS)
    proc, _ = run_python([str(script), os.path.join(SAMPLE_SCENES, "build.py"), str(folder)],
                         cwd=str(folder))
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    names = ("small", "no_camera", "panoramic", "huge", "no_filter")
    paths = {n: str(folder / f"{n}.blend") for n in names}
    assert all(os.path.isfile(p) for p in paths.values())
    return paths


def cli_render(blend, output, *options):
    """Run the CLI; assert the .blend was not touched; (process, seconds)."""
    before = file_state(blend) if os.path.isfile(blend) else None
    proc, seconds = run_python(["-m", "gi_addon", "render", str(blend), "-o", str(output), *options])
    if before is not None:
        assert file_state(blend) == before, f"{blend} was modified by the CLI"
    return proc, seconds


def exr_parts(path) -> list[tuple[str, tuple[str, ...], str, int, int]]:
    """(part name, channel names, pixel type, width, height) of every part of an EXR."""
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    parts = []
    try:
        index = 0
        while inp.seek_subimage(index, 0):
            spec = inp.spec()
            parts.append((spec.getattribute("name"), tuple(spec.channelnames), str(spec.format),
                          spec.width, spec.height))
            index += 1
    finally:
        inp.close()
    return parts


def image_size(path) -> tuple[int, int]:
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        return inp.spec().width, inp.spec().height
    finally:
        inp.close()


@pytest.fixture(scope="module")
def exr_render(tmp_path_factory):
    out = tmp_path_factory.mktemp("exr") / "lights_point.exr"
    proc, seconds = cli_render(LIGHTS_POINT, out, "--preset", "draft", "--resolution", "10")
    return proc, out


# --- success --------------------------------------------------------------------------------

@pytest.mark.slow
def test_exr_render_exits_zero_and_prints_output_path_and_seconds(exr_render):
    proc, out = exr_render
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    lines = [l for l in proc.stdout.splitlines() if str(out) in l]
    assert len(lines) == 1, proc.stdout
    assert re.search(r"\((\d+\.\d+) s\)", lines[0]), lines[0]
    assert "32×24" in lines[0]
    assert out.is_file()
    assert sorted(os.listdir(out.parent)) == [out.name], "a temporary file was left behind"


def test_exr_holds_every_pass_with_cycles_names_and_channels(exr_render):
    from exr_io import read_multilayer_exr
    _, out = exr_render
    passes = read_multilayer_exr(str(out))
    assert sorted(passes) == sorted(PASSES)
    for name, image in passes.items():
        assert image.shape == (24, 32, len(CHANNELS.get(name, "RGB"))), name
        assert np.all(np.isfinite(image)), name
    # lights_point: white (0.8) diffuse everywhere the camera looks, lit by the point light.
    assert np.allclose(passes["Diffuse Color"], 0.8, atol=1e-4)
    assert passes["Diffuse Direct"].max() > 0.3
    assert np.allclose(passes["Combined"][..., 3], 1.0)
    # Unit normals, except where the pixel filter blends the floor's and the wall's.
    normal_length = np.linalg.norm(passes["Normal"], axis=-1)
    assert np.all(normal_length <= 1.0 + 1e-4)
    assert np.mean(np.abs(normal_length - 1.0) < 1e-3) > 0.8
    assert 1.0 < passes["Depth"].min() < passes["Depth"].max() < 20.0


def test_exr_channel_names_are_viewlayer_pass_channel(exr_render):
    _, out = exr_render
    parts = exr_parts(out)
    channels = [c for _, names, _, _, _ in parts for c in names]
    assert "ViewLayer.Diffuse Direct.R" in channels
    assert "ViewLayer.Combined.A" in channels
    assert "ViewLayer.Depth.Z" in channels
    assert "ViewLayer.Normal.X" in channels
    assert all(re.fullmatch(r"ViewLayer\.[A-Z][A-Za-z ]+\.[RGBAXYZ]", c) for c in channels), channels


def test_exr_layout_matches_what_blender_writes_for_cycles(exr_render, tmp_path):
    _, out = exr_render
    script = tmp_path / "cycles_exr.py"
    script.write_text(_CYCLES_EXR)
    cycles_exr = tmp_path / "cycles.exr"
    proc, _ = run_python([str(script), LIGHTS_POINT, str(cycles_exr), ROOT], cwd=str(tmp_path))
    assert proc.returncode == 0 and cycles_exr.is_file(), without_egl_noise(proc.stderr)[-3000:]
    ours, theirs = exr_parts(out), exr_parts(cycles_exr)
    assert [p[0] for p in theirs] == ["ViewLayer." + name for name in PASSES]
    assert ours == theirs


def test_a_render_with_mirrors_leaves_nothing_unfreed_at_exit(tmp_path):
    """The cube maps kept for the next frame are GPU textures: held to the end, Blender's exit
    reported 'Error: Not freed memory blocks: 24, total unfreed memory 0.011169 MB'."""
    proc, _ = cli_render(os.path.join(SAMPLE_SCENES, "cornell_metals.blend"), tmp_path / "cm.png",
                         "--preset", "draft", "--resolution", "5")
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    assert "cube maps (2 mirror" in proc.stdout, proc.stdout
    assert "Not freed memory" not in proc.stdout + proc.stderr, without_egl_noise(proc.stderr)[-3000:]


@pytest.mark.slow
def test_png_output_is_32_by_24_and_lit(tmp_path):
    out = tmp_path / "frame.png"
    proc, _ = cli_render(LIGHTS_POINT, out, "--preset", "draft", "--resolution", "10")
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    with open(out, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert image_size(out) == (32, 24)
    import OpenImageIO as oiio
    pixels = oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT)
    assert pixels.max() > 0.3


@pytest.mark.slow
def test_frame_range_writes_one_numbered_file_per_frame(tmp_path):
    out = tmp_path / "frame_####.png"
    proc, _ = cli_render(LIGHTS_POINT, out, "--preset", "draft", "--resolution", "10",
                         "--frames", "1-2")
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    assert sorted(os.listdir(tmp_path)) == ["frame_0001.png", "frame_0002.png"]
    assert proc.stdout.count("(") >= 2 and "frame 1" in proc.stdout and "frame 2" in proc.stdout
    # The second frame is the first again (nothing is animated): it keeps all it can.
    assert "kept: nothing · redid: upload, light paths, shadow maps of Light (a first frame)" in proc.stdout
    assert "kept: upload, light paths, shadow maps · redid: nothing (nothing changed)" in proc.stdout
    for name in ("frame_0001.png", "frame_0002.png"):
        assert image_size(tmp_path / name) == (32, 24)


@pytest.mark.slow
def test_resolution_50_percent_halves_the_image(blends, tmp_path):
    full, half = tmp_path / "full.png", tmp_path / "half.png"
    proc_full, _ = cli_render(blends["small"], full, "--preset", "draft")
    proc_half, _ = cli_render(blends["small"], half, "--preset", "draft", "--resolution", "50")
    assert proc_full.returncode == 0 and proc_half.returncode == 0, \
        without_egl_noise(proc_full.stderr + proc_half.stderr)[-3000:]
    assert image_size(full) == (64, 48)
    assert image_size(half) == (32, 24)


# --- failures: non-zero exit, a reason, no file ---------------------------------------------

def assert_failed_without_output(proc, folder, *words):
    assert proc.returncode != 0
    assert os.listdir(folder) == [], f"files written on failure: {os.listdir(folder)}"
    message = proc.stderr.lower()
    for word in words:
        assert word.lower() in message, f"{word!r} not in:\n{without_egl_noise(proc.stderr)[-2000:]}"


def test_missing_blend_file_fails_with_no_such_file(tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    proc, _ = cli_render(tmp_path / "nowhere.blend", out_dir / "x.exr")
    assert_failed_without_output(proc, out_dir, "no such", "nowhere.blend")


def test_unknown_output_extension_fails_before_rendering(tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    proc, seconds = cli_render(LIGHTS_POINT, out_dir / "x.tif")
    assert_failed_without_output(proc, out_dir, "unknown output format", ".tif")


def test_scene_without_camera_fails_naming_the_camera(blends, tmp_path):
    proc, _ = cli_render(blends["no_camera"], tmp_path / "x.exr", "--preset", "draft")
    assert_failed_without_output(proc, tmp_path, "camera", "wrote nothing")


def test_each_error_is_printed_once(blends, tmp_path):
    """Blender reported the missing camera and the unreadable file itself, and the CLI again."""
    proc, _ = cli_render(blends["no_camera"], tmp_path / "x.exr", "--preset", "draft")
    said = (proc.stdout + proc.stderr).lower()
    assert proc.returncode == 1 and said.count("no camera") == 1, said
    broken = tmp_path / "broken.blend"
    broken.write_bytes(b"not a blend file")
    proc, _ = cli_render(broken, tmp_path / "y.exr")
    said = proc.stdout + proc.stderr
    assert proc.returncode == 1 and said.count("not supported") == 1, said
    assert "could not open" in proc.stderr and not list(tmp_path.glob("*.exr"))


@pytest.mark.parametrize("second", ["same", "linked folder"])
def test_the_same_output_twice_is_refused_before_rendering(blends, tmp_path, second):
    """`-o a.exr -o a.exr`, or one file by two paths, was found only after rendering and said
    'wrote none of them' although the file was written."""
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    other = real / "a.png" if second == "same" else tmp_path / "link" / "a.png"
    proc, _ = cli_render(blends["small"], real / "a.png", "-o", str(other), "--preset", "draft")
    assert proc.returncode == 2, proc.stderr
    assert "same file" in proc.stderr or "given twice" in proc.stderr
    assert "nothing rendered" in proc.stderr and "frame" not in proc.stdout
    assert not list(real.iterdir())


def test_a_filter_size_of_0_renders_without_a_numpy_warning(blends, tmp_path):
    """Blender allows a pixel filter of 0 px: it is the nearest sample; the film's weights were
    0/0 and numpy's RuntimeWarnings reached the console."""
    out = tmp_path / "f.exr"
    proc, _ = cli_render(blends["no_filter"], out, "--preset", "draft")
    assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    assert "Warning" not in proc.stderr, proc.stderr
    from exr_io import read_multilayer_exr
    combined = read_multilayer_exr(str(out))["Combined"]
    assert np.all(np.isfinite(combined)) and combined[..., :3].max() > 0.1


def test_ctrl_c_says_interrupted_exits_130_and_leaves_only_whole_frames(tmp_path):
    """Ctrl-C printed a Python traceback and 'the render did not finish'. Sent while the second of
    40 frames renders: exit 130, 'interrupted', the first frame's file and nothing else (no
    half-written or temporary file)."""
    import signal
    import subprocess
    import sys
    proc = subprocess.Popen([sys.executable, "-m", "gi_addon", "render", LIGHTS_POINT, "-o",
                             str(tmp_path / "f_####.png"), "--frames", "1-40", "--preset", "draft",
                             "--resolution", "25"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        for line in proc.stdout:
            if line.startswith("frame 1:"):
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err[-3000:]
    assert "interrupted" in err and "Traceback" not in err, err[-3000:]
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files[0] == "f_0001.png" and all(re.fullmatch(r"f_\d{4}\.png", f) for f in files), files
    assert len(files) < 40


def test_panoramic_camera_refused_by_exporter_fails_without_output(blends, tmp_path):
    proc, _ = cli_render(blends["panoramic"], tmp_path / "x.exr", "--preset", "draft")
    assert_failed_without_output(proc, tmp_path, "panoramic", "wrote nothing")


def test_render_too_large_for_memory_fails_fast_with_gib_message(blends, tmp_path):
    from gi_addon import engine
    from gi_addon.frame import RenderSettings
    from gi_addon.memory import memory_estimate
    from gi_addon.core.quality import preset
    need = memory_estimate(RenderSettings(16000, 16000), preset("preview"))
    if need <= engine.memory_limit():
        pytest.skip("this machine has memory enough for a 16000×16000 frame")
    proc, seconds = cli_render(blends["huge"], tmp_path / "x.exr")
    assert_failed_without_output(proc, tmp_path, "16000×16000", "GiB", "lower the resolution")
    # The process starts bpy and opens the file (about a second); nothing of the frame is
    # allocated, so it never gets near the minutes a 16000² frame would take.
    assert seconds < 15.0


def test_cli_registration_check_leaves_an_already_registered_engine_alone():
    # In-process use (a test or script that registered the add-on first, then calls main()):
    # registering a second time would raise "already registered".
    import gi_addon
    from gi_addon import __main__ as cli, engine
    from helpers import ensure_engine_registered
    registered_here = ensure_engine_registered()
    try:
        cli._ensure_registered()
        assert engine.LocalizedGIEngine.is_registered
    finally:
        if registered_here:
            gi_addon.unregister()
