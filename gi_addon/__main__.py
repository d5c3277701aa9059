"""Command line: render .blend files with Localized GI through the bpy module.

    python -m gi_addon render SCENE.blend -o OUT.exr [-o OUT.png] [--preset NAME]
                              [--frames A-B] [--resolution PERCENT] [--overwrite on|off]
                              [--placeholders on|off] [--fresnel MODEL]
                              [--set NAME=VALUE ...]
    python -m gi_addon settings      # every quality setting, as --set names it

OUT.exr is a multilayer EXR with every pass in Blender's own layout for Cycles (one part per
pass, channels such as ViewLayer.Diffuse Direct.R); .png/.jpg write the Combined pass. As in
Blender, '#'s in OUT become the zero-padded frame number (with several frames and no '#', the
number is appended), and OUT starting with '//' is relative to the .blend's folder. Frames may
be negative (--frames -10--1). Every output is checked before anything renders, and a frame's
files are written all or none. Prints what it did, each message once; exits non-zero on failure
and then writes no file for that frame. The .blend is never saved: pass and quality settings
are changed in memory only.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

FORMATS = {".exr": "OPEN_EXR_MULTILAYER", ".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}


_FRAMES = re.compile(r"^\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*)?$")


def parse_frames(text: str | None) -> range | None:
    """'A' or 'A-B' as a range of frames, kept lazy (a range of 10¹⁰ frames costs nothing until
    rendered); frames may be negative, as in Blender ('-5--1', '-2-3')."""
    if text is None:
        return None
    match = _FRAMES.match(text)
    if match is None:
        raise argparse.ArgumentTypeError(f"--frames takes A or A-B (integers, may be negative), got {text!r}")
    first = int(match.group(1))
    last = int(match.group(2)) if match.group(2) is not None else first
    if last < first:
        raise argparse.ArgumentTypeError(f"--frames {text}: the last frame comes before the first")
    return range(first, last + 1)


def frame_path(out: Path, frame: int, many: bool) -> Path:
    """OUT for one frame: its first run of '#'s becomes the frame number, zero-padded to their
    count (later '#'s are dropped), as Blender does; several frames and no '#': _NNNN appended."""
    name = out.name
    if "#" in name:
        start = name.index("#")
        digits = len(name[start:]) - len(name[start:].lstrip("#"))
        number = f"{frame:0{digits}d}" if frame >= 0 else f"-{-frame:0{digits}d}"
        return out.with_name(name[:start] + number + name[start + digits:].replace("#", ""))
    if many:
        return out.with_name(f"{out.stem}_{frame:04d}{out.suffix}")
    return out


def resolve_output(output: Path, blend: Path) -> Path:
    """An output path as Blender resolves it: '//' is the .blend's own folder."""
    text = str(output)
    if text.startswith("//"):
        return blend.resolve().parent / text[2:]
    return output


def unwritable(target: Path) -> str | None:
    """Why `target` cannot be written, or None."""
    if target.is_dir():
        return f"{target} is a folder"
    folder = target.parent
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        return f"{existing} is not a folder"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"no permission to write in {existing}"
    if target.exists() and not os.access(target, os.W_OK):
        return f"{target} is read-only"
    return None


def same_targets(outputs: list[Path]) -> str | None:
    """Why two outputs would write one file (the same name twice, or one file by two paths: './',
    '..', a link), or None: the second would overwrite the first."""
    seen = {}
    for output in outputs:
        key = os.path.realpath(output)
        if key in seen:
            same = (f"-o {seen[key]} and -o {output} are the same file" if str(seen[key]) != str(output)
                    else f"-o {output} is given twice")
            return f"{same} ({key}): give each output its own name"
        seen[key] = output
    return None


class _BlenderOutput:
    """What Blender prints (file descriptors 1 and 2) while inside, kept. Blender reports a
    failed file open itself; the CLI says it once, in its own words, or, when all went well,
    replays what Blender printed."""

    def __enter__(self):
        import tempfile
        self._kept = []
        for fd, stream in ((1, sys.stdout), (2, sys.stderr)):
            stream.flush()
            file = tempfile.TemporaryFile()
            self._kept.append((fd, stream, file, os.dup(fd)))
            os.dup2(file.fileno(), fd)
        return self

    def __exit__(self, *exc):
        self.text = {}
        for fd, stream, file, saved in self._kept:
            stream.flush()
            os.dup2(saved, fd)
            os.close(saved)
            file.seek(0)
            self.text[fd] = file.read().decode("utf-8", "replace")
            file.close()

    def replay(self) -> None:
        for fd, stream in ((1, sys.stdout), (2, sys.stderr)):
            stream.write(self.text[fd])
            stream.flush()


def build_parser() -> argparse.ArgumentParser:
    from .core import quality as q
    parser = argparse.ArgumentParser(prog="python -m gi_addon", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a .blend file")
    r.add_argument("scene", type=Path, help="the .blend file")
    r.add_argument("-o", "--output", type=Path, required=True, action="append",
                   help="OUT.exr, OUT.png or OUT.jpg (repeat for several files of one render)")
    r.add_argument("--preset", choices=[*q.PRESETS, *q.FORMER_PRESETS], default=None, metavar="NAME",
                   help=f"quality preset: {', '.join(q.PRESETS)} (default: the file's; "
                        + ", ".join(f"'{old}' is now '{new}'" for old, new in q.FORMER_PRESETS.items()) + ")")
    r.add_argument("--frames", type=parse_frames, default=None, help="A or A-B, negative frames as --frames=-10--1 (default: the current frame)")
    r.add_argument("--resolution", type=int, default=None, metavar="PERCENT",
                   help="resolution percentage (default: the file's)")
    r.add_argument("--overwrite", choices=("on", "off"), default=None,
                   help="Blender's Output › Overwrite (default: the file's): off skips a frame "
                        "whose files all exist, a placeholder among them")
    r.add_argument("--placeholders", choices=("on", "off"), default=None,
                   help="Blender's Output › Placeholders (default: the file's): on writes an empty "
                        "file for each of a frame's files while it renders, so other processes "
                        "with Overwrite off skip it; removed if the frame fails")
    for name, k in q.KNOBS.items():
        if k.cli:
            choices = k.ids + ((q.CLI_OFF,) if k.cli_off else ())
            off = f"; {q.CLI_OFF}: {q.KNOBS[k.cli_off].label} off" if k.cli_off else ""
            unit = f" ({k.unit})" if k.unit else ""
            r.add_argument(f"--{k.cli}", choices=choices or None, default=None, dest=f"knob_{name}",
                           metavar=None if choices else "VALUE",
                           help=f"{k.label}{unit}: {k.description[0].lower()}{k.description[1:]}{off} "
                                f"(--set {name}=…)")
    r.add_argument("--compare-cycles", type=int, default=None, metavar="SAMPLES",
                   help="after each frame, render it with Cycles at SAMPLES a pixel (and ours "
                        "again) at --compare-size and write their relMSE and FLIP per pass "
                        "beside the output (<output>.cycles.json, <output>.flip.png)")
    r.add_argument("--compare-size", type=int, default=50, metavar="PERCENT",
                   help="the size of --compare-cycles' renders, in percent of the frame's (default 50)")
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                   help="any quality setting (repeat for several); one that is not a method "
                        "switches the file to Custom, starting from its preset (or --preset's). "
                        "'python -m gi_addon settings' lists them")
    sub.add_parser("settings", help="list every quality setting: its name, default, what it allows")
    return parser


def knob_values(args) -> dict:
    """The quality settings the command line asks for, by knob name, parsed and checked
    (SettingError naming the knob and what it allows)."""
    from .core import quality as q
    values = {}
    for name, k in q.KNOBS.items():
        chosen = getattr(args, f"knob_{name}", None) if k.cli else None
        if chosen is None:
            continue
        if k.cli_off:
            values[k.cli_off] = chosen != q.CLI_OFF
            if chosen == q.CLI_OFF:
                continue
        values[name] = chosen if k.choices else q.parse_value(name, chosen)
    for setting in args.settings:
        name, sep, text = setting.partition("=")
        if not sep:
            raise q.SettingError(f"--set takes NAME=VALUE, not {setting!r}")
        values[name.strip()] = q.parse_value(name.strip(), text)
    return values


def apply_settings(settings, preset: str | None, values: dict) -> str | None:
    """The preset and knob values onto the scene's settings (in memory); a knob that does not
    apply on top of every preset switches to Custom, starting from the preset. Returns a note
    of that switch, or None."""
    from .core import quality as q
    from .properties import CUSTOM
    if preset:
        settings.preset = q.FORMER_PRESETS.get(preset, preset).upper()
    custom = sorted(name for name in values if name not in q.EVERY_PRESET)
    note = None
    if custom and settings.preset != CUSTOM:
        note = (f"{', '.join(custom)}: Custom settings, starting from the "
                f"'{settings.preset.lower()}' preset")
        settings.preset = CUSTOM
    for name, value in values.items():
        setattr(settings, name, value)
    settings.quality()      # a combination no knob allows (SettingError), before rendering
    return note


def print_settings() -> None:
    from .core import quality as q
    for group in q.GROUPS:
        print(f"{group.label}:")
        for name in q.knobs_of(group.id):
            k = q.KNOBS[name]
            flag = f", --{k.cli}" if k.cli else ""
            print(f"  {name}{flag} = {q.FIELDS[name].default!r} ({q.allowed(name)}): {k.label}. "
                  f"{k.description}")


def _cube_maps(reflections: list[dict]) -> str:
    """'3 cube maps (1 mirror, 1 glass, 1 glossy with 96 clusters)' from the plan's reflections."""
    reasons = [r.get("reasons", ("mirror",)) for r in reflections]
    glass = sum("refraction" in why for why in reasons)
    mirrors = sum("mirror" in why and "refraction" not in why for why in reasons)
    glossy = [r for r, why in zip(reflections, reasons) if "mirror" not in why and "refraction" not in why]
    parts = [f"{mirrors} mirror"] if mirrors else []
    parts += [f"{glass} glass"] if glass else []
    if glossy:
        counts = sorted({r.get("clusters", 0) for r in glossy})
        clusters = f" with {'/'.join(map(str, counts))} clusters" if any(counts) else ""
        parts.append(f"{len(glossy)} glossy{clusters}")
    return f"{len(reflections)} cube maps" + (f" ({', '.join(parts)})" if parts else "")


def _indirect(indirect: dict) -> str:
    """'256 VPLs (triage at 0.02, 1 a pixel, 89 505 shadow rays)' or why there are none."""
    if not indirect:
        return "no indirect light"
    if not indirect.get("enabled"):
        return f"no indirect light ({indirect.get('reason', '')})"
    camera = indirect.get("camera", {})
    stride = indirect.get("stride", 1)
    how = (f"{indirect['visibility']} at {indirect['threshold']:g}" if indirect["visibility"] == "triage"
           else indirect["visibility"])
    k = indirect.get("interleave", 1)
    if k > 1:
        how += f", interleaved {k}×{k}"
    rounds = indirect.get("compensation", 0)
    if rounds:
        how += f", bias compensated ×{rounds}"
    return (f"{indirect.get('made', 0)} VPLs ({how}, 1 per {stride}×{stride} samples, "
            f"{camera.get('shadow_rays', 0) + indirect.get('captures', {}).get('shadow_rays', 0)} shadow rays)")


def _shading_rate(plan: dict) -> str:
    """', lit adaptively (10.9 % of pixels edges, 3.1 % refined, 22 % of the samples lit)' or
    nothing."""
    r = plan.get("shading_rate")
    if not r:
        return ""
    pixels = max(r['pixels'], 1)
    return (f", lit adaptively ({100 * r['edge'] / pixels:.1f} % of pixels edges, "
            f"{100 * r.get('refined', 0) / pixels:.1f} % refined, "
            f"{100 * r['slots'] / max(r['samples'], 1):.0f} % of the samples lit)")


def main(argv=None) -> int:
    from .core.quality import SettingError
    args = build_parser().parse_args(argv)
    if args.command == "settings":
        print_settings()
        return 0
    try:
        args.knob_values = knob_values(args)
    except SettingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for output in args.output:
        suffix = output.suffix.lower()
        if suffix not in FORMATS:
            print(f"error: unknown output format {suffix!r}; use .exr, .png or .jpg", file=sys.stderr)
            return 2
    if not args.scene.is_file():
        print(f"error: no such .blend file: {args.scene}", file=sys.stderr)
        return 2
    twice = same_targets([resolve_output(o, args.scene) for o in args.output])
    if twice:
        print(f"error: {twice}; nothing rendered", file=sys.stderr)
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


INTERRUPTED = 130     # the shell's exit status for a process ended by Ctrl-C (128 + SIGINT)


def render(args) -> int:
    """Render the frames; Ctrl-C says so and exits INTERRUPTED, the frame it came in written to
    no file (its files go to temporary names first, removed). The first Ctrl-C asks the engine to
    stop at the frame's next stage (engine.request_interrupt); a second one stops at once."""
    import signal
    from . import engine
    written: list[str] = []

    def on_ctrl_c(signum, frame):
        if engine.interrupt_requested:
            raise KeyboardInterrupt
        engine.request_interrupt()

    previous = signal.signal(signal.SIGINT, on_ctrl_c)
    try:
        return _render(args, written)
    except KeyboardInterrupt:
        return _interrupted(None, written)
    finally:
        signal.signal(signal.SIGINT, previous)


def _interrupted(frame, written: list[str]) -> int:
    during = f" during frame {frame}, which was not written" if frame is not None else ""
    print(f"interrupted{during}" + (f"; written before: {', '.join(written)}" if written else "; nothing written"),
          file=sys.stderr)
    return INTERRUPTED


def _render(args, written: list[str]) -> int:
    import bpy
    from . import engine
    with _BlenderOutput() as blender:
        try:
            bpy.ops.wm.open_mainfile(filepath=str(args.scene.resolve()), load_ui=False)
            failed = None
        except RuntimeError as exc:
            failed = str(exc)
    if failed is not None:
        reason = failed.removeprefix("Error: ").strip()
        print(f"error: could not open {args.scene}: {reason}", file=sys.stderr)
        return 1
    blender.replay()
    _ensure_registered()
    engine.caller_prints_reports = True
    scene = bpy.context.scene
    scene.render.engine = engine.ENGINE_ID
    from .core.quality import SettingError
    try:
        note = apply_settings(scene.gi_addon, args.preset, args.knob_values)
    except SettingError as exc:
        print(f"error: {exc}; nothing rendered", file=sys.stderr)
        return 2
    if note:
        print(f"note: {note}")
    if args.compare_cycles is not None and args.compare_cycles < 1:
        print(f"error: --compare-cycles takes Cycles' samples a pixel, at least 1 (not {args.compare_cycles}); "
              "nothing rendered", file=sys.stderr)
        return 2
    if not 1 <= args.compare_size <= 100:
        print(f"error: --compare-size takes a percentage from 1 to 100 (not {args.compare_size}); "
              "nothing rendered", file=sys.stderr)
        return 2
    if args.resolution is not None:
        scene.render.resolution_percentage = args.resolution
    if args.overwrite is not None:
        scene.render.use_overwrite = args.overwrite == "on"
    if args.placeholders is not None:
        scene.render.use_placeholder = args.placeholders == "on"
    for layer in scene.view_layers:
        engine.enable_all_passes(layer)
    if not any(layer.use for layer in scene.view_layers):
        print(f"error: every view layer of {args.scene.name} is turned off (View Layer Properties "
              "› Use for Rendering): nothing to render", file=sys.stderr)
        return 1
    frames = args.frames or range(scene.frame_current, scene.frame_current + 1)
    many = len(frames) > 1
    outputs = [resolve_output(o, args.scene) for o in args.output]
    # The folder and name of every frame's files, checked before anything renders (the first
    # frame's stand for all: only the number differs).
    for output in outputs:
        problem = unwritable(frame_path(output, frames[0], many))
        if problem:
            print(f"error: cannot write {output}: {problem}; nothing rendered", file=sys.stderr)
            return 1
    for output in outputs:
        output.parent.mkdir(parents=True, exist_ok=True)
    overwrite, placeholders = scene.render.use_overwrite, scene.render.use_placeholder
    for frame in frames:
        if engine.interrupt_requested:
            return _interrupted(None, written)
        targets = [frame_path(output, frame, many) for output in outputs]
        if not overwrite and all(t.exists() for t in targets):
            print(f"frame {frame}: skipped, its files exist (Overwrite is off): {', '.join(map(str, targets))}")
            continue
        with _placeholders(targets if placeholders else []):
            status = _render_frame(args, scene, frame, many, targets, written)
        if status is not None:
            return status
    return 0


class _placeholders:
    """Empty files standing for a frame's files while it renders (Blender's Placeholders): made
    for the targets that do not exist yet, removed again unless the frame replaced them."""

    def __init__(self, targets):
        self.made = [t for t in targets if not t.exists()]

    def __enter__(self):
        for t in self.made:
            t.touch()
        return self

    def __exit__(self, *exc):
        for t in self.made:
            try:
                if t.stat().st_size == 0:
                    t.unlink()
            except OSError:
                pass


def _render_frame(args, scene, frame, many, targets, written) -> int | None:
    """One frame rendered and saved to `targets`: None when written, else the exit status."""
    import bpy
    from . import engine
    scene.frame_set(frame)
    if scene.camera is None:      # Blender would refuse and print it, then so would we
        print(f"error: frame {frame} of {args.scene.name}: the scene has no camera: set one as "
              "the scene's active camera", file=sys.stderr)
        print(f"wrote nothing for frame {frame}" + (f"; earlier frames: {', '.join(written)}" if written else ""),
              file=sys.stderr)
        return 1
    start = time.perf_counter()
    try:
        bpy.ops.render.render(write_still=False, scene=scene.name)
    except RuntimeError as exc:
        if engine.last_render.get("status") != "FAILED":
            engine.last_render = {"status": "FAILED", "message": str(exc)}
    status = engine.last_render.get("status")
    if status == "INTERRUPTED":
        return _interrupted(frame, written)
    if status != "FINISHED":
        message = engine.last_render.get("message") or "the render did not finish"
        print(f"error: frame {frame} of {args.scene.name}: {message}", file=sys.stderr)
        print(f"wrote nothing for frame {frame}" + (f"; earlier frames: {', '.join(map(str, written))}" if written else ""),
              file=sys.stderr)
        return 1
    timings = dict(engine.last_render.get("timings", {}))
    saving = time.perf_counter()
    try:
        _save_all(scene, targets)
    except KeyboardInterrupt:
        return _interrupted(frame, written)
    except (OSError, RuntimeError) as exc:
        print(f"error: frame {frame}: could not write its files ({exc}); wrote none of them",
              file=sys.stderr)
        return 1
    timings["write"] = timings.get("write", 0.0) + time.perf_counter() - saving
    seconds = time.perf_counter() - start
    w = scene.render.resolution_x * scene.render.resolution_percentage // 100
    h = scene.render.resolution_y * scene.render.resolution_percentage // 100
    plan = engine.last_render.get("plan", {})
    print(f"frame {frame}: {w}×{h}, {plan.get('triangles', 0)} triangles, "
          f"{plan.get('lights', 0)} lights, {plan.get('shadow_maps', 0)} shadow maps, "
          f"world light {'on' if plan.get('world_light') else 'off'}, "
          f"{_cube_maps(plan.get('reflections', []))}"
          f"{' (reused)' if plan.get('captures_reused') else ''}, "
          f"{_indirect(plan.get('indirect', {}))}{_shading_rate(plan)} → "
          f"{', '.join(map(str, targets))} ({seconds:.2f} s)")
    print(f"  stages: {engine.stage_summary(timings)}")
    if plan.get("time_limit"):
        from .cost import measured_stages
        spent = sum(measured_stages(timings).values())
        print(f"  time limit: took {spent:.2f} s (export, writing and compiling programs not counted)")
    from .plan import plan_lines
    for line in plan_lines(plan):
        print(f"  plan: {line}")
    if plan.get("reuse"):
        print(f"  {reuse_summary(plan)}")
    for warning in engine.last_render.get("warnings", []):
        print(f"  warning: {warning}")
    written.extend(map(str, targets))
    if args.compare_cycles is not None:
        return _compare(args, scene, frame, targets, written)
    return None


def _compare(args, scene, frame, targets, written) -> int | None:
    """--compare-cycles: the frame again with ours and with Cycles at --compare-size, the
    numbers printed and written beside the first output."""
    from . import compare
    try:
        comparison = compare.compare_with_cycles(scene, args.compare_cycles, args.compare_size)
    except (RuntimeError, ValueError) as exc:
        print(f"error: frame {frame}: the comparison with Cycles failed: {exc}", file=sys.stderr)
        return 1
    files = compare.write_beside(targets[0], comparison)
    w, h = comparison.size
    print(f"  against Cycles ({comparison.samples} spp, {w}×{h}; ours {comparison.seconds['ours']:.2f} s, "
          f"Cycles {comparison.seconds['cycles']:.2f} s): {comparison.summary()} → {', '.join(files)}")
    if comparison.note:
        print(f"  note: {comparison.note}")
    written.extend(files)
    return None


def reuse_summary(plan: dict) -> str:
    """'kept: upload, light paths, cube maps · redid: shadow maps of AreaLight (AreaLight changed)':
    what a frame kept of the frame before (pipeline.FrameCache), what it redid, and why."""
    reuse = plan["reuse"]
    parts = {"upload": not reuse["upload"], "light paths": not reuse["light_paths"],
             "cube maps": bool(plan.get("captures_reused")) if plan.get("reflections") else None}
    kept = [name for name, on in parts.items() if on]
    redid = [name for name, on in parts.items() if on is False]
    if reuse["shadow_maps"]:
        redid.append("shadow maps of " + ", ".join(reuse["shadow_maps"]))
    elif plan.get("shadow_maps"):
        kept.append("shadow maps")
    return (f"kept: {', '.join(kept) or 'nothing'} · redid: {', '.join(redid) or 'nothing'} "
            f"({reuse['why']})")


def _save_all(scene, targets: list[Path]) -> None:
    """Write the Render Result to every target in the format its extension names: all of them,
    or none (each goes to a temporary file first; they replace the targets only when all are
    written)."""
    import bpy
    parts = []
    try:
        for target in targets:
            fmt = FORMATS[target.suffix.lower()]
            settings = scene.render.image_settings
            settings.media_type = 'MULTI_LAYER_IMAGE' if fmt == "OPEN_EXR_MULTILAYER" else 'IMAGE'
            settings.file_format = fmt
            if fmt == "OPEN_EXR_MULTILAYER":
                settings.color_depth = '32'
            part = target.with_name(target.name + ".part" + target.suffix)
            parts.append(part)
            bpy.data.images["Render Result"].save_render(filepath=str(part), scene=scene)
            if not part.is_file():
                raise OSError(f"Blender wrote no {part.name}")
        for part, target in zip(parts, targets):
            os.replace(part, target)
    finally:
        for part in parts:
            if part.exists():
                part.unlink()


if __name__ == "__main__":
    sys.exit(main())
