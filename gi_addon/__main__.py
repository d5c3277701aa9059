"""Command line: render .blend files with Localized GI through the bpy module.

    python -m gi_addon render SCENE.blend -o OUT.exr [-o OUT.png] [--preset NAME]
                              [--frames A-B] [--resolution PERCENT] [--fresnel MODEL]

OUT.exr is a multilayer EXR with every pass in Blender's own layout for Cycles (one part per
pass, channels such as ViewLayer.Diffuse Direct.R); .png/.jpg write the Combined pass. With
several frames, '#' in OUT is replaced by the frame number (else the number is appended).
Prints what it did; exits non-zero on failure and then writes no file. The .blend is never
saved: pass and quality settings are changed in memory only.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

FORMATS = {".exr": "OPEN_EXR_MULTILAYER", ".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}


def parse_frames(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        if "-" in text.strip("-"):
            a, b = text.split("-", 1)
            first, last = int(a), int(b)
        else:
            first = last = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames takes A or A-B, got {text!r}") from None
    if last < first:
        raise argparse.ArgumentTypeError(f"--frames {text}: the last frame comes before the first")
    return list(range(first, last + 1))


def frame_path(out: Path, frame: int, many: bool) -> Path:
    if not many:
        return out
    name = out.name
    if "#" in name:
        digits = name.count("#")
        start = name.index("#")
        name = name[:start] + f"{frame:0{digits}d}" + name[start + digits:].replace("#", "")
        return out.with_name(name)
    return out.with_name(f"{out.stem}_{frame:04d}{out.suffix}")


def build_parser() -> argparse.ArgumentParser:
    from .core.quality import PRESETS, FRESNEL_MODELS, REFLECTION_METHODS
    parser = argparse.ArgumentParser(prog="python -m gi_addon", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a .blend file")
    r.add_argument("scene", type=Path, help="the .blend file")
    r.add_argument("-o", "--output", type=Path, required=True, action="append",
                   help="OUT.exr, OUT.png or OUT.jpg (repeat for several files of one render)")
    r.add_argument("--preset", choices=sorted(PRESETS), default=None, help="quality preset")
    r.add_argument("--frames", type=parse_frames, default=None, help="A or A-B (default: current frame)")
    r.add_argument("--resolution", type=int, default=None, metavar="PERCENT",
                   help="resolution percentage (default: the file's)")
    r.add_argument("--fresnel", choices=FRESNEL_MODELS, default=None, help="metal Fresnel model")
    r.add_argument("--mirror-search", choices=REFLECTION_METHODS, default=None,
                   help="how mirrors search their distance cube maps")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    for output in args.output:
        suffix = output.suffix.lower()
        if suffix not in FORMATS:
            print(f"error: unknown output format {suffix!r}; use .exr, .png or .jpg", file=sys.stderr)
            return 2
    if not args.scene.is_file():
        print(f"error: no such .blend file: {args.scene}", file=sys.stderr)
        return 2
    if args.resolution is not None and not 1 <= args.resolution <= 1000:
        print("error: --resolution is a percentage from 1 to 1000", file=sys.stderr)
        return 2
    return render(args)


def _ensure_registered():
    from . import engine
    # Registered RNA classes never show up as bpy.types attributes, and __subclasses__() holds
    # classes without a bl_idname (HydraRenderEngine): ask the class itself.
    if not engine.LocalizedGIEngine.is_registered:
        from . import register
        register()


def render(args) -> int:
    import bpy
    from . import engine
    try:
        bpy.ops.wm.open_mainfile(filepath=str(args.scene.resolve()), load_ui=False)
    except RuntimeError as exc:
        print(f"error: could not open {args.scene}: {exc}", file=sys.stderr)
        return 1
    _ensure_registered()
    scene = bpy.context.scene
    scene.render.engine = engine.ENGINE_ID
    if args.preset:
        scene.gi_addon.preset = args.preset.upper()
    if args.fresnel:
        scene.gi_addon.fresnel_model = args.fresnel
    if args.mirror_search:
        scene.gi_addon.reflection_method = args.mirror_search
    if args.resolution is not None:
        scene.render.resolution_percentage = args.resolution
    for layer in scene.view_layers:
        engine.enable_all_passes(layer)
    frames = args.frames or [scene.frame_current]
    for output in args.output:
        output.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for frame in frames:
        scene.frame_set(frame)
        start = time.perf_counter()
        try:
            bpy.ops.render.render(write_still=False, scene=scene.name)
        except RuntimeError as exc:
            engine.last_render = {"status": "FAILED", "message": str(exc)}
        status = engine.last_render.get("status")
        if status != "FINISHED":
            message = engine.last_render.get("message") or "the render did not finish"
            print(f"error: frame {frame} of {args.scene.name}: {message}", file=sys.stderr)
            print(f"wrote nothing for frame {frame}" + (f"; earlier frames: {', '.join(map(str, written))}" if written else ""),
                  file=sys.stderr)
            return 1
        targets = [frame_path(output, frame, len(frames) > 1) for output in args.output]
        timings = dict(engine.last_render.get("timings", {}))
        saving = time.perf_counter()
        for target in targets:
            _save(scene, target)
        timings["write"] = timings.get("write", 0.0) + time.perf_counter() - saving
        seconds = time.perf_counter() - start
        w = scene.render.resolution_x * scene.render.resolution_percentage // 100
        h = scene.render.resolution_y * scene.render.resolution_percentage // 100
        plan = engine.last_render.get("plan", {})
        print(f"frame {frame}: {w}×{h}, {plan.get('triangles', 0)} triangles, "
              f"{plan.get('lights', 0)} lights, {plan.get('shadow_maps', 0)} shadow maps, "
              f"world light {'on' if plan.get('world_light') else 'off'}, "
              f"{len(plan.get('reflections', []))} mirror cube maps"
              f"{' (reused)' if plan.get('captures_reused') else ''} → "
              f"{', '.join(map(str, targets))} ({seconds:.2f} s)")
        print(f"  stages: {engine.stage_summary(timings)}")
        for warning in engine.last_render.get("warnings", []):
            print(f"  warning: {warning}")
        written.extend(map(str, targets))
    return 0


def _save(scene, target: Path) -> None:
    """Write the Render Result to target in the format its extension names, atomically."""
    import bpy
    fmt = FORMATS[target.suffix.lower()]
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE' if fmt == "OPEN_EXR_MULTILAYER" else 'IMAGE'
    settings.file_format = fmt
    if fmt == "OPEN_EXR_MULTILAYER":
        settings.color_depth = '32'
    tmp = target.with_name(target.name + ".part" + target.suffix)
    try:
        bpy.data.images["Render Result"].save_render(filepath=str(tmp), scene=scene)
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


if __name__ == "__main__":
    sys.exit(main())
