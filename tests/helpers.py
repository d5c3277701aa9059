"""Shared by the install, CLI and bad-input tests: paths, the sample-scene builder, subprocesses
of this same Python (the one with the bpy module), and in-process renders read back as passes."""
from __future__ import annotations

import hashlib
import importlib.util
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

PYTHON = sys.executable
SAMPLE_SCENES = os.path.join(ROOT, "sample_scenes")
ENGINE_ID = "LOCALIZED_GI"


def load_build_module():
    """sample_scenes/build.py, loaded by path (it is a script, not a package)."""
    spec = importlib.util.spec_from_file_location(
        "sample_scenes_build", os.path.join(SAMPLE_SCENES, "build.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def file_state(path) -> tuple[float, str]:
    """(mtime, sha256) of a file, to show it was never written."""
    with open(path, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    return os.stat(path).st_mtime_ns, digest


def run_python(args, cwd=ROOT, env=None, timeout=240) -> tuple[subprocess.CompletedProcess, float]:
    """Run this Python with `args`; returns the completed process and its wall time in seconds."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    start = time.perf_counter()
    proc = subprocess.run([PYTHON, *args], cwd=cwd, env=full_env, capture_output=True,
                          text=True, timeout=timeout)
    return proc, time.perf_counter() - start


def without_egl_noise(text: str) -> str:
    """Blender's log minus the harmless EGL_BAD_MATCH lines of llvmpipe."""
    return "\n".join(line for line in text.splitlines() if "EGL" not in line)


# --- in-process ---------------------------------------------------------------------------------

def ensure_engine_registered() -> bool:
    """Register the add-on from source unless it already is; True if this call registered it."""
    from gi_addon import engine
    if engine.LocalizedGIEngine.is_registered:
        return False
    import gi_addon
    gi_addon.register()
    return True


def prepare_scene(scene, width=32, height=24, percentage=100, preset='DRAFT'):
    """Render `scene` with Localized GI at a small size, every pass it writes enabled."""
    from gi_addon import engine
    scene.render.engine = ENGINE_ID
    scene.gi_addon.preset = preset
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = percentage
    for layer in scene.view_layers:
        engine.enable_all_passes(layer)
    return scene


def render_in_process() -> tuple[dict, str | None, float]:
    """bpy.ops.render.render(); (engine.last_render, the operator's error or None, seconds)."""
    import bpy
    from gi_addon import engine
    engine.last_render = {"status": "NOT RUN"}
    error = None
    start = time.perf_counter()
    try:
        bpy.ops.render.render()
    except RuntimeError as exc:
        error = str(exc)
    return engine.last_render, error, time.perf_counter() - start


def render_result_passes(path=None, scene=None) -> dict:
    """Save the Render Result of `scene` (default the context's) as a 32-bit multilayer EXR at
    `path` (default a temporary file) and read it back."""
    import bpy
    import tempfile
    from exr_io import read_multilayer_exr
    scene = scene or bpy.context.scene
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE'   # before file_format, or the EXR is single-layer
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    if path is None:
        with tempfile.TemporaryDirectory() as tmp:
            return render_result_passes(os.path.join(tmp, "render.exr"), scene)
    bpy.data.images['Render Result'].save_render(filepath=os.fspath(path), scene=scene)
    return read_multilayer_exr(os.fspath(path))
