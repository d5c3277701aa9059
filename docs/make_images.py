"""The README's pictures: sample scenes rendered with the CLI's engine path, the mirror
comparison (classic environment mapping, our default search, Cycles) on the mirror box, the rough
metals (the classic prefiltered lookup, our localized clusters, Cycles), the indirect light (none,
the VPLs, Cycles) on the Cornell and diffuse rooms, the frame's passes beside Cycles' on the
HDRI-lit scene, depth of field and motion blur beside Cycles', and glass (classic refraction,
the impostors, Cycles).
Run: .venv/bin/python docs/make_images.py [camera_effects | glass]  (writes docs/images/*.png;
with camera_effects or glass, that picture alone)"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

from helpers import ensure_engine_registered  # noqa: E402

ensure_engine_registered()

from engine_render import open_sample, reference, render_passes  # noqa: E402
from image_metrics import srgb_encode  # noqa: E402

IMAGES = ROOT / "docs" / "images"


def save_png(rgb: np.ndarray, path: Path) -> None:
    """Linear RGB (h, w, 3), row 0 at the top, as an sRGB PNG (the Standard view transform)."""
    import OpenImageIO as oiio
    pixels = np.ascontiguousarray(np.round(255 * srgb_encode(np.clip(rgb, 0, 1))), np.uint8)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, "uint8"))
    out.write_image(pixels)
    out.close()
    print(path)


def ours(name: str, size=None, **settings) -> np.ndarray:
    scene = open_sample(name)
    for key, value in settings.items():
        setattr(scene.gi_addon, key, value)
    width, height = size or (scene.render.resolution_x, scene.render.resolution_y)
    return render_passes(scene, width, height)["Combined"][..., :3]


FRAME_PASSES = ("Diffuse Direct", "Diffuse Indirect", "Diffuse Color", "Glossy Direct", "Glossy Indirect",
                "Glossy Color", "Environment", "Combined")


def labelled(rgb: np.ndarray, text: str) -> np.ndarray:
    """rgb (h, w, 3) linear with a caption strip above it (white text on black)."""
    import OpenImageIO as oiio
    h, w = rgb.shape[:2]
    strip = oiio.ImageBuf(oiio.ImageSpec(w, 18, 3, oiio.FLOAT))
    oiio.ImageBufAlgo.render_text(strip, 3, 13, text, 10)
    return np.concatenate([strip.get_pixels(oiio.FLOAT)[..., :3], rgb], axis=0)


def frame_passes() -> np.ndarray:
    """Each light and colour pass of world_hdri, ours above Cycles' (1024 spp, one bounce)."""
    from exr_io import read_multilayer_exr
    mine = render_passes(_with("world_hdri", **ONE_BOUNCE), 128, 96)
    theirs = read_multilayer_exr(str(ROOT / "tests" / "references" / "passes_world_hdri.exr"))
    rows = []
    for who, passes in (("Localized GI", mine), ("Cycles", theirs)):
        tiles = []
        for name in FRAME_PASSES:
            image = passes[name][..., :3]
            if name in ("Diffuse Direct", "Diffuse Indirect", "Glossy Direct", "Glossy Indirect"):
                image = image * 0.4   # light passes run above 1: shown scaled
            tiles.append(labelled(image, name if who == "Localized GI" else f"Cycles, {name.lower()}"))
        rows.append(np.concatenate(tiles, axis=1))
    return np.concatenate(rows, axis=0)


def rough_metals(name: str) -> np.ndarray:
    """Combined and Glossy Indirect of a rough_metals scene at its reference's size: the
    prefiltered lookup, the default (clusters), Cycles (4096 samples, one bounce)."""
    from exr_io import read_multilayer_exr
    cycles = read_multilayer_exr(str(ROOT / "tests" / "references" / f"passes_{name}.exr"))
    h, w = cycles["Combined"].shape[:2]
    columns = []
    for label, passes in (("prefiltered", render_passes(_with(name, glossy_method="prefiltered", **ONE_BOUNCE), w, h)),
                          ("localized clusters (default)", render_passes(_with(name, **ONE_BOUNCE), w, h)),
                          ("Cycles", cycles)):
        columns.append(np.concatenate([labelled(passes["Combined"][..., :3], label),
                                       labelled(passes["Glossy Indirect"][..., :3], "Glossy Indirect")], axis=0))
    return np.concatenate(columns, axis=1)


def indirect(name: str) -> np.ndarray:
    """Combined and Diffuse Indirect at full global illumination, 128×96: without indirect light
    (before the VPLs), the default (VPLs, triage), Cycles (4096 samples, the scene's bounces)."""
    from exr_io import read_multilayer_exr
    cycles = read_multilayer_exr(str(ROOT / "tests" / "references" / f"gi_{name}.exr"))
    h, w = cycles["Combined"].shape[:2]
    columns = []
    for label, passes in (("no indirect light", render_passes(_with(name, indirect_light=False), w, h)),
                          ("VPLs (default)", render_passes(_with(name), w, h)),
                          ("Cycles", cycles)):
        columns.append(np.concatenate([labelled(passes["Combined"][..., :3], label),
                                       labelled(passes["Diffuse Indirect"][..., :3], "Diffuse Indirect")], axis=0))
    return np.concatenate(columns, axis=1)


# Our settings for Cycles' max bounces 1 (the mirror references): one diffuse bounce, walls in
# the mirror with direct light only.
ONE_BOUNCE = dict(preset='CUSTOM', reflection_bounces=1, vpl_bounces=1, vpl_capture_visibility='none')


def _with(name: str, **settings):
    scene = open_sample(name)
    for key, value in settings.items():
        setattr(scene.gi_addon, key, value)
    return scene


def camera_effects() -> np.ndarray:
    """Depth of field (f/0.03 focused on the sphere) and motion blur (a shutter of one frame, the
    sphere crossing, the box turning) on the camera scene, 160×120: ours above Cycles' (256
    samples), both with direct light only."""
    import bpy
    from cycles_render import render_cycles
    from gi_addon import engine
    from helpers import load_build_module
    import tempfile
    build = load_build_module()
    size = (160, 120)
    columns = []
    for effect in ("depth of field", "motion blur"):
        scene = build._build_camera("perspective")
        if effect == "depth of field":
            dof = scene.camera.data.dof
            dof.use_dof, dof.focus_object, dof.aperture_fstop = True, bpy.data.objects["MidSphere"], 0.03
        else:
            build.animate_camera_scene(scene, "object")
            scene.render.use_motion_blur, scene.render.motion_blur_shutter = True, 1.0
        scene.gi_addon.preset, scene.gi_addon.indirect_light = 'CUSTOM', False
        mine = render_passes(scene, *size)["Combined"][..., :3]
        with tempfile.TemporaryDirectory() as tmp:
            theirs = render_cycles(scene, 256, f"{tmp}/cycles.exr", passes=[], max_bounces=0,
                                   resolution=size, resolution_percentage=100)["Combined"][..., :3]
        scene.render.engine = engine.ENGINE_ID
        columns.append(np.concatenate([labelled(mine, f"Localized GI, {effect}"),
                                       labelled(theirs, f"Cycles, {effect}")], axis=0))
    return np.concatenate(columns, axis=1)


def glass() -> np.ndarray:
    """The glass sphere under the forest HDRI and the glass block in a room (bench/refraction.py's
    scenes), 240×180: classic refraction, the impostor search, Cycles (512 samples, 8 bounces)."""
    import tempfile
    sys.path.insert(0, str(ROOT / "bench"))
    from cycles_render import render_cycles
    from refraction import block_room
    from test_glass import glass_scene
    rows = []
    for make in (glass_scene, block_room):
        scene = make("glass", 0.0)
        scene.render.resolution_x, scene.render.resolution_y = 240, 180
        images = []
        for method, caption in (("classic", "classic refraction"), ("linear_secant", "distance impostors")):
            scene.gi_addon.reflection_method = method
            images.append(labelled(render_passes(scene, preset='PREVIEW')["Combined"][..., :3], caption))
        with tempfile.TemporaryDirectory() as tmp:
            ref = render_cycles(scene, 512, str(Path(tmp) / "glass.exr"), passes=[], max_bounces=8)
        images.append(labelled(ref["Combined"][..., :3], "Cycles, 512 samples"))
        rows.append(np.concatenate(images, axis=1))
    return np.concatenate(rows, axis=0)


def main(argv=()):
    IMAGES.mkdir(parents=True, exist_ok=True)
    if "camera_effects" in argv:         # just this one
        save_png(camera_effects(), IMAGES / "camera_effects.png")
        return
    if "glass" in argv:                  # just this one
        save_png(glass(), IMAGES / "glass.png")
        return
    save_png(glass(), IMAGES / "glass.png")
    save_png(camera_effects(), IMAGES / "camera_effects.png")
    for name in ("cornell_metals", "metal_sun_sky", "diffuse_room"):
        save_png(ours(name), IMAGES / f"{name}.png")
    for name in ("mirror_box", "mirror_box_open"):
        save_png(ours(name, (160, 120), reflection_method="classic", **ONE_BOUNCE), IMAGES / f"{name}_classic.png")
        save_png(ours(name, (160, 120), **ONE_BOUNCE), IMAGES / f"{name}_linear_secant.png")
        save_png(reference(name)["Combined"][..., :3], IMAGES / f"{name}_cycles.png")
    for name in ("rough_metals", "rough_metals_hdri"):
        save_png(rough_metals(name), IMAGES / f"{name}.png")
    for name in ("cornell_metals", "diffuse_room"):
        save_png(indirect(name), IMAGES / f"{name}_indirect.png")
    save_png(frame_passes(), IMAGES / "frame_passes.png")


if __name__ == "__main__":
    main(sys.argv[1:])
