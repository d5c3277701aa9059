"""Farm renders: the Flamenco job type (farm/flamenco/localized_gi_render.js) compiled by Node.js
against Flamenco's documented job-type API, and what a farm needs of the CLI: the same frame
bit-identical from two processes, Blender's Overwrite and Placeholders honoured so that an
interrupted range, given again, renders only the frames it is missing.

Not run here: Flamenco Manager and Worker themselves, and a Blender binary running the tasks'
command lines (there is none on these machines); the command line each task runs is checked
against Blender's documented arguments instead.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from helpers import ROOT, SAMPLE_SCENES, without_egl_noise
from exr_io import read_multilayer_exr

JOB_TYPE = os.path.join(ROOT, "farm", "flamenco", "localized_gi_render.js")
HARNESS = os.path.join(ROOT, "tests", "flamenco_harness.js")
LIGHTS_POINT = os.path.join(SAMPLE_SCENES, "lights_point.blend")


def compile_job(tmp_path, **settings):
    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        pytest.skip("Node.js is not installed: the job compiler cannot run")
    path = tmp_path / "settings.json"
    path.write_text(json.dumps(settings))
    proc = subprocess.run([node, str(HARNESS), str(JOB_TYPE), str(path)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_the_job_type_renders_each_chunk_of_frames_with_the_engine(tmp_path):
    blend, root = str(tmp_path / "shot.blend"), str(tmp_path / "out")
    output = os.path.join(root, "shot", "######")
    out = compile_job(tmp_path, frames="1-10", chunk_size=4, blendfile=blend,
                      render_output_root=root, render_output_path=output, format="OPEN_EXR_MULTILAYER")
    job_type = out["job_type"]
    assert job_type["label"] == "Localized GI Render"
    keys = {s["key"]: s for s in job_type["settings"]}
    assert {"frames", "chunk_size", "render_output_root", "blendfile", "format"} <= keys.keys()
    assert all(s["type"] in ("string", "int32", "float", "bool") for s in job_type["settings"])
    tasks = out["tasks"]
    assert [t["name"] for t in tasks] == ["render-1-4", "render-5-8", "render-9-10"]
    for task, frames in zip(tasks, ("1..4", "5..8", "9..10")):
        assert task["type"] == "blender" and len(task["commands"]) == 1
        command = task["commands"][0]
        assert command["name"] == "blender-render"
        p = command["parameters"]
        assert p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}" and p["blendfile"] == blend
        assert p["argsBefore"] == ["--addons", "bl_ext.user_default.gi_addon"]
        args = p["args"]
        # Blender reads its arguments in order: the engine before the frames it renders.
        assert args.index("-E") < args.index("--render-frame") and args[args.index("-E") + 1] == "LOCALIZED_GI"
        assert args[args.index("--render-frame") + 1] == frames
        assert args[args.index("--render-output") + 1] == output
        assert args[args.index("--render-format") + 1] == "OPEN_EXR_MULTILAYER"


def test_a_frame_list_is_chunked_in_order_and_a_missing_output_path_is_refused(tmp_path):
    root = str(tmp_path / "o")
    out = compile_job(tmp_path, frames="3, 5-10, 47", chunk_size=3, blendfile=str(tmp_path / "a.blend"),
                      render_output_root=root, render_output_path=os.path.join(root, "a", "######"), format="PNG")
    frames = [t["commands"][0]["parameters"]["args"][-1] for t in out["tasks"]]
    assert frames == ["3,5..6", "7..9", "10,47"]
    node = shutil.which("node") or shutil.which("nodejs")
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"frames": "1", "blendfile": str(tmp_path / "a.blend"), "format": "PNG",
                                "render_output_root": root, "render_output_path": ""}))
    proc = subprocess.run([node, str(HARNESS), str(JOB_TYPE), str(path)], capture_output=True, text=True)
    assert proc.returncode != 0 and "no render output path" in proc.stderr


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "gi_addon", "render", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=600, **kw)


@pytest.mark.subprocess
def test_the_same_frame_from_two_processes_is_bit_identical(tmp_path):
    """Light paths, ray tracing in worker processes and the GPU's passes: no pixel may depend on
    timing (a farm's frames of one shot come from many processes)."""
    for name in ("a", "b"):
        proc = _cli(os.path.join(SAMPLE_SCENES, "cornell_metals.blend"), "-o", str(tmp_path / f"{name}.exr"),
                    "--preset", "draft", "--resolution", "20")
        assert proc.returncode == 0, without_egl_noise(proc.stderr)[-3000:]
    a, b = read_multilayer_exr(str(tmp_path / "a.exr")), read_multilayer_exr(str(tmp_path / "b.exr"))
    assert a.keys() == b.keys() and len(a) >= 10
    for name in a:
        assert np.array_equal(a[name], b[name]), f"{name} differs between the processes"


@pytest.mark.subprocess
def test_an_interrupted_range_given_again_renders_only_what_it_is_missing(tmp_path):
    """Overwrite off and Placeholders on, as a farm sets them: Ctrl-C during the second of six
    frames leaves the first frame and no placeholder; the same command again skips the first
    and renders the other five; a third run renders nothing."""
    out = tmp_path / "f_####.png"
    args = [LIGHTS_POINT, "-o", str(out), "--frames", "1-6", "--preset", "draft", "--resolution", "10",
            "--overwrite", "off", "--placeholders", "on"]
    proc = subprocess.Popen([sys.executable, "-m", "gi_addon", "render", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        for line in proc.stdout:
            if line.startswith("frame 1:"):
                break
        proc.send_signal(signal.SIGINT)     # while frame 2 renders (or just after)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err[-3000:]
    done = sorted(p.name for p in tmp_path.iterdir())
    assert "f_0001.png" in done and all((tmp_path / n).stat().st_size > 0 for n in done), done
    first = (tmp_path / "f_0001.png").stat().st_mtime_ns
    again = _cli(*args)
    assert again.returncode == 0, without_egl_noise(again.stderr)[-3000:]
    skipped = [line for line in again.stdout.splitlines() if "skipped" in line]
    assert [line.split(":")[0] for line in skipped] == [f"frame {n}" for n in range(1, len(done) + 1)], again.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"f_{n:04d}.png" for n in range(1, 7)]
    assert (tmp_path / "f_0001.png").stat().st_mtime_ns == first
    third = _cli(*args)
    assert third.returncode == 0 and third.stdout.count("skipped") == 6, third.stdout
