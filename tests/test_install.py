"""The zip a user installs is the one tested: built and validated with Blender's own extension
CLI (plain Python, no Blender binary), then installed into a throw-away user folder by a separate
Python process, which renders a sample scene with the installed engine and reports back as JSON."""
from __future__ import annotations

import fnmatch
import glob
import importlib.util
import json
import os
import zipfile

import pytest

from helpers import ROOT, SAMPLE_SCENES, run_python, without_egl_noise

pytestmark = pytest.mark.subprocess   # every test runs the CLI or Blender in a process of its own


def _blender_ext_cli() -> str:
    # importlib finds the bpy package without importing it (an imported bpy's __file__ points
    # into its scripts/modules folder instead).
    bpy_dir = importlib.util.find_spec("bpy").submodule_search_locations[0]
    path = os.path.join(bpy_dir, "5.0", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")
    assert os.path.isfile(path), f"Blender's extension CLI is not at {path}"
    return path


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory) -> str:
    out_dir = tmp_path_factory.mktemp("dist")
    proc, _ = run_python([_blender_ext_cli(), "build", "--source-dir", ROOT,
                          "--output-dir", str(out_dir)], cwd=str(out_dir))
    assert proc.returncode == 0, f"build failed:\n{proc.stdout}\n{proc.stderr}"
    zips = glob.glob(os.path.join(out_dir, "*.zip"))
    assert len(zips) == 1, f"expected one zip, got {zips}"
    return zips[0]


@pytest.fixture(scope="module")
def zip_names(extension_zip) -> list[str]:
    with zipfile.ZipFile(extension_zip) as archive:
        return archive.namelist()


def test_build_writes_one_zip_named_by_the_manifest(extension_zip):
    assert os.path.basename(extension_zip) == "gi_addon-0.1.0.zip"
    assert os.path.getsize(extension_zip) > 10_000


def test_built_zip_validates(extension_zip):
    proc, _ = run_python([_blender_ext_cli(), "validate", extension_zip])
    assert proc.returncode == 0, f"validate failed:\n{proc.stdout}\n{proc.stderr}"
    assert "Success" in proc.stdout


def test_zip_holds_manifest_entry_point_engine_and_every_shader(zip_names):
    names = set(zip_names)
    for required in ("blender_manifest.toml", "__init__.py", "gi_addon/__init__.py",
                     "gi_addon/engine.py", "gi_addon/__main__.py"):
        assert required in names, f"{required} missing from the zip"
    shaders = sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "shaders", "*.glsl")))
    assert shaders, "the source tree has no shaders/*.glsl"
    missing = [s for s in shaders if s not in names]
    assert not missing, f"shaders missing from the zip: {missing}"
    metal_data = glob.glob(os.path.join(ROOT, "gi_addon", "data", "metals", "*.yml"))
    assert all(os.path.relpath(p, ROOT) in names for p in metal_data)


@pytest.mark.parametrize("pattern", ["tests/*", "bench/*", "sample_scenes/*", "farm/*", ".venv/*",
                                     "*__pycache__*", "*.pyc", ".git/*", "*.blend", "*.blend1"])
def test_zip_leaves_out_development_files(zip_names, pattern):
    offending = [n for n in zip_names if fnmatch.fnmatch(n, pattern)]
    assert not offending, f"{pattern}: {offending[:5]}"


_INSTALL_AND_RENDER = r'''
import json, os, sys
import bpy
zip_path, blend_path, png_path = sys.argv[1:4]
report = {"install": list(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True))}
report["modules"] = sorted(m for m in sys.modules if m.startswith("bl_ext.user_default.gi_addon"))
report["source_tree_loaded"] = "gi_addon" in sys.modules
engine = sys.modules.get("bl_ext.user_default.gi_addon.gi_addon.engine")
report["engine_file"] = engine.__file__ if engine else None
bpy.ops.wm.open_mainfile(filepath=blend_path, load_ui=False)
scene = bpy.context.scene
scene.render.engine = "LOCALIZED_GI"
scene.gi_addon.preset = "DRAFT"
scene.render.resolution_x, scene.render.resolution_y = 32, 24
scene.render.resolution_percentage = 100
settings = scene.render.image_settings
settings.media_type = "IMAGE"
settings.file_format = "PNG"
settings.color_mode = "RGB"
try:
    bpy.ops.render.render()
except RuntimeError as exc:
    report["render_error"] = str(exc)
report["last_render"] = {k: v for k, v in engine.last_render.items() if k in ("status", "message", "warnings")}
bpy.data.images["Render Result"].save_render(filepath=png_path)
image = bpy.data.images.load(png_path)
width, height = image.size[:]
pixels = [0.0] * (width * height * 4)
image.pixels.foreach_get(pixels)
rgb = [max(pixels[i:i + 3]) for i in range(0, len(pixels), 4)]
report["size"] = [width, height]
report["max"] = max(rgb)
report["lit_fraction"] = sum(v > 0.05 for v in rgb) / len(rgb)
print("REPORT " + json.dumps(report))
'''


@pytest.fixture(scope="module")
def installed_render(extension_zip, tmp_path_factory) -> dict:
    work = tmp_path_factory.mktemp("installed")
    user_resources = work / "user"
    user_resources.mkdir()
    script = work / "install_and_render.py"
    script.write_text(_INSTALL_AND_RENDER)
    png = work / "lights_point.png"
    # cwd outside the repository, so only the installed copy of gi_addon can be imported.
    proc, _ = run_python([str(script), extension_zip, os.path.join(SAMPLE_SCENES, "lights_point.blend"),
                          str(png)], cwd=str(work), env={"BLENDER_USER_RESOURCES": str(user_resources)})
    lines = [l for l in proc.stdout.splitlines() if l.startswith("REPORT ")]
    assert proc.returncode == 0 and lines, \
        f"install subprocess failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{without_egl_noise(proc.stderr)[-3000:]}"
    report = json.loads(lines[-1][len("REPORT "):])
    report["user_resources"] = str(user_resources)
    report["png"] = str(png)
    return report


@pytest.mark.slow
def test_installed_zip_loads_as_bl_ext_user_default_module(installed_render):
    assert installed_render["install"] == ["FINISHED"]
    assert "bl_ext.user_default.gi_addon" in installed_render["modules"]
    assert "bl_ext.user_default.gi_addon.gi_addon.engine" in installed_render["modules"]
    assert installed_render["source_tree_loaded"] is False
    engine_file = os.path.realpath(installed_render["engine_file"])
    assert engine_file.startswith(os.path.realpath(installed_render["user_resources"]) + os.sep)


def test_installed_engine_renders_sample_scene_to_lit_png(installed_render):
    assert "render_error" not in installed_render
    assert installed_render["last_render"]["status"] == "FINISHED", installed_render["last_render"]
    assert installed_render["size"] == [32, 24]
    assert os.path.getsize(installed_render["png"]) > 100
    # The point light lights the floor and wall: most of the frame is lit, some of it brightly.
    assert installed_render["max"] > 0.3
    assert installed_render["lit_fraction"] > 0.5
