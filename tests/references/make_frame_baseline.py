"""Renders every sample scene at every quality preset with Localized GI, small, and keeps all
passes as the baseline that tests/test_frame_baseline.py holds later renders to.

    .venv/bin/python tests/references/make_frame_baseline.py [--source DIR]

--source: a checkout of gi_addon to render with (default: this repository), so a baseline can be
made from an older commit (`git worktree add DIR COMMIT`). Writes
tests/references/frame_baseline/<scene>-<preset>.npz: every pass of the render, float32, rows top
to bottom, plus the commit it was made with. 32×24 pixels: small enough to commit, large enough
to hold every object, edge and mirror of the scenes.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
OUT = os.path.join(HERE, "frame_baseline")
SIZE = (32, 24)
PRESETS = ("DRAFT", "PREVIEW", "FINAL")


def main(argv):
    parser = argparse.ArgumentParser()
    parser.add_argument("--source", default=ROOT)
    parser.add_argument("scenes", nargs="*")
    args = parser.parse_args(argv)
    source = os.path.abspath(args.source)
    sys.path.insert(0, source)
    import bpy
    import gi_addon
    from gi_addon import engine
    from exr_io import read_multilayer_exr
    sys.path.insert(0, os.path.join(ROOT, "sample_scenes"))
    import build
    gi_addon.register()
    commit = subprocess.run(["git", "-C", source, "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    os.makedirs(OUT, exist_ok=True)
    names = args.scenes or build.SCENES
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            for preset in PRESETS:
                bpy.ops.wm.open_mainfile(filepath=build.blend_path(name), load_ui=False)
                scene = bpy.context.scene
                scene.render.engine = engine.ENGINE_ID
                scene.gi_addon.preset = preset
                scene.render.resolution_x, scene.render.resolution_y = SIZE
                scene.render.resolution_percentage = 100
                engine.enable_all_passes(scene.view_layers[0])
                bpy.ops.render.render(write_still=False, scene=scene.name)
                assert engine.last_render["status"] == "FINISHED", engine.last_render
                settings = scene.render.image_settings
                settings.media_type = 'MULTI_LAYER_IMAGE'
                settings.file_format = 'OPEN_EXR_MULTILAYER'
                settings.color_depth = '32'
                path = os.path.join(tmp, "render.exr")
                bpy.data.images["Render Result"].save_render(filepath=path, scene=scene)
                passes = read_multilayer_exr(path)
                target = os.path.join(OUT, f"{name}-{preset.lower()}.npz")
                np.savez_compressed(target, commit=np.array(commit),
                                    **{k: v.astype(np.float32) for k, v in passes.items()})
                print(f"{name} {preset}: {sorted(passes)} -> {target}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
