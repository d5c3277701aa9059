"""The error on the user's own scene: the same view rendered by Localized GI and by Cycles at a
reduced size, compared pass by pass (relMSE and FLIP), with FLIP's error image.

`compare_with_cycles` renders both with `bpy.ops.render.render` at `percent` of the scene's
size, each Render Result saved as an uncompressed multilayer EXR in a temporary folder and read
back (gi_addon/exr.py); every setting it touches (engine, size, Cycles' samples and seed, the
view layer's passes, the output format) is put back as it was, so the .blend is unchanged.
The numbers are the project's own (docs/design.md, "How results are compared"):
- relMSE: mean over pixels and channels of (x − r)² / (r² + 0.01), on linear values;
- FLIP: NVIDIA's LDR-FLIP (the flip-evaluator package) of both images clipped to [0, 1] and
  sRGB-encoded, at its default 67 pixels a degree; left out, with the reason, where the package
  is not installed (Blender's own Python).
Used by the Compare with Cycles operator (operators.py) and the CLI's --compare-cycles.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from .render_passes import RENDER_PASSES

# The passes compared: the colour and light passes both engines write, Combined first.
COMPARED = tuple(p.name for p in RENDER_PASSES if p.kind == 'COLOR')


def rel_mse(x: np.ndarray, ref: np.ndarray) -> float:
    """Relative MSE of two (h, w, ≥3) linear images over their RGB channels."""
    x, ref = np.asarray(x, np.float64)[..., :3], np.asarray(ref, np.float64)[..., :3]
    return float(((x - ref) ** 2 / (ref ** 2 + 0.01)).mean())


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer of linear values (negative values clamp to 0)."""
    linear = np.maximum(np.asarray(linear, np.float64), 0.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1.0 / 2.4) - 0.055)


def flip_available() -> str | None:
    """None if FLIP can be computed, else why not."""
    try:
        import flip_evaluator  # noqa: F401
    except ImportError:
        return "FLIP needs the flip-evaluator package (pip install flip-evaluator), not installed here"
    return None


def flip(x: np.ndarray, ref: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean LDR-FLIP of `x` against `ref` (linear, (h, w, ≥3)) and its error map (h, w)."""
    import flip_evaluator
    test = np.ascontiguousarray(srgb_encode(np.clip(np.asarray(x)[..., :3], 0.0, 1.0)), np.float32)
    reference = np.ascontiguousarray(srgb_encode(np.clip(np.asarray(ref)[..., :3], 0.0, 1.0)), np.float32)
    error_map, mean, _ = flip_evaluator.evaluate(reference, test, "LDR", inputsRGB=True,
                                                 applyMagma=False, computeMeanError=True)
    error_map = np.asarray(error_map, np.float64)
    return float(mean), (error_map[..., 0] if error_map.ndim == 3 else error_map)


def magma(values: np.ndarray) -> np.ndarray:
    """An error map (h, w) in [0, 1] as RGB (h, w, 3) through a magma-like ramp (black, purple,
    orange, pale yellow), for showing it."""
    stops = np.array([[0.0, 0.0, 0.02], [0.23, 0.06, 0.44], [0.55, 0.16, 0.51], [0.87, 0.32, 0.39],
                      [0.99, 0.64, 0.36], [0.99, 0.99, 0.75]])
    t = np.clip(values, 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(t.astype(int), len(stops) - 2)
    f = (t - i)[..., None]
    return stops[i] * (1.0 - f) + stops[i + 1] * f


@dataclass
class Comparison:
    """Both renders and their differences."""
    samples: int
    size: tuple                           # (width, height) both were rendered at
    ours: dict                            # {pass: (h, w, c) float32}, row 0 at the top
    cycles: dict
    rel_mse: dict = field(default_factory=dict)        # pass -> relMSE
    flip: dict = field(default_factory=dict)           # pass -> mean FLIP (empty without FLIP)
    flip_map: np.ndarray | None = None    # Combined's FLIP error (h, w)
    seconds: dict = field(default_factory=dict)        # 'ours', 'cycles'
    note: str | None = None               # why FLIP is missing

    def summary(self) -> str:
        """'Combined: FLIP 0.083, relMSE 0.0121 · Diffuse Direct: …' of the passes compared."""
        parts = []
        for name in self.rel_mse:
            f = self.flip.get(name)
            parts.append(f"{name}: " + (f"FLIP {f:.4f}, " if f is not None else "") +
                         f"relMSE {self.rel_mse[name]:.4g}")
        return " · ".join(parts)

    def as_dict(self) -> dict:
        return {"cycles_samples": self.samples, "size": list(self.size), "seconds": self.seconds,
                "rel_mse": self.rel_mse, "flip": self.flip, "note": self.note}


def measure(ours: dict, cycles: dict) -> tuple[dict, dict, np.ndarray | None, str | None]:
    """(relMSE by pass, FLIP by pass, Combined's FLIP map, note) of two renders' passes."""
    names = [n for n in COMPARED if n in ours and n in cycles]
    errors = {n: rel_mse(ours[n], cycles[n]) for n in names}
    note = flip_available()
    flips, flip_map = {}, None
    if note is None:
        for n in names:
            flips[n], error = flip(ours[n], cycles[n])
            if n == "Combined":
                flip_map = error
    return errors, flips, flip_map, note


class _Saved:
    """Attributes of Blender structs put back as they were on leaving (the user's .blend is
    left unchanged)."""

    def __init__(self):
        self.saved = []

    def keep(self, struct, *names: str) -> None:
        """Remember these as they are now (before a change elsewhere changes them too)."""
        self.saved.extend((struct, name, getattr(struct, name)) for name in names)

    def set(self, struct, name: str, value) -> None:
        self.saved.append((struct, name, getattr(struct, name)))
        setattr(struct, name, value)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        # Until all are back: a value may be allowed only once another is (a PNG file format
        # only once the media type is an image again, an 8-bit depth only once it is PNG).
        for _ in range(len(self.saved)):
            for struct, name, value in reversed(self.saved):
                try:
                    if getattr(struct, name) != value:
                        setattr(struct, name, value)
                except (AttributeError, TypeError, ValueError):
                    pass


def _render_passes(scene, path: str) -> tuple[dict, float]:
    """Render the scene with its engine and read its Render Result back: (passes, seconds)."""
    import bpy
    from . import exr
    start = time.perf_counter()
    bpy.ops.render.render(write_still=False, scene=scene.name)
    seconds = time.perf_counter() - start
    bpy.data.images["Render Result"].save_render(filepath=path, scene=scene)
    return exr.read_passes(path, scene.view_layers[0].name), seconds


def compare_with_cycles(scene, samples: int = 64, percent: int = 50) -> Comparison:
    """Render `scene` with Localized GI and with Cycles (`samples` a pixel, CPU, no denoising)
    at `percent` of its render size, and compare them. Raises RuntimeError with the reason if
    either render fails."""
    from . import engine
    from .render_passes import PASSES
    if samples < 1:
        raise ValueError("Cycles needs at least one sample")
    render = scene.render
    layer = scene.view_layers[0]
    scale = max(1, min(100, int(round(render.resolution_percentage * percent / 100))))
    with tempfile.TemporaryDirectory() as tmp, _Saved() as saved:
        saved.set(render, "resolution_percentage", scale)
        saved.set(render, "use_border", False)
        saved.set(render, "use_compositing", False)
        saved.set(render, "use_sequencer", False)
        settings = render.image_settings
        saved.keep(settings, "media_type", "file_format", "color_depth", "exr_codec")
        saved.set(settings, "media_type", 'MULTI_LAYER_IMAGE')
        saved.set(settings, "file_format", 'OPEN_EXR_MULTILAYER')
        saved.set(settings, "color_depth", '32')
        saved.set(settings, "exr_codec", 'NONE')
        for name in COMPARED:
            prop = PASSES[name].view_layer_property
            if prop is not None:
                saved.set(layer, prop, True)
        saved.set(render, "engine", engine.ENGINE_ID)
        try:
            ours, ours_s = _render_passes(scene, os.path.join(tmp, "ours.exr"))
        except RuntimeError as exc:
            ours = exc
        if isinstance(ours, Exception) or engine.last_render.get("status") != "FINISHED":
            why = engine.last_render.get("message") or str(ours) or "cancelled"
            raise RuntimeError(f"Localized GI did not render: {why}")
        cycles = scene.cycles
        saved.set(render, "engine", 'CYCLES')
        for name, value in (("device", 'CPU'), ("samples", int(samples)), ("use_adaptive_sampling", False),
                            ("use_denoising", False), ("seed", 0), ("use_animated_seed", False)):
            saved.set(cycles, name, value)
        try:
            theirs, cycles_s = _render_passes(scene, os.path.join(tmp, "cycles.exr"))
        except RuntimeError as exc:
            raise RuntimeError(f"Cycles did not render: {exc}") from None
    if "Combined" not in theirs:
        raise RuntimeError("Cycles wrote no Combined pass")
    h, w = ours["Combined"].shape[:2]
    errors, flips, flip_map, note = measure(ours, theirs)
    return Comparison(int(samples), (w, h), ours, theirs, errors, flips, flip_map,
                      {"ours": ours_s, "cycles": cycles_s}, note)


def write_beside(output, comparison: Comparison) -> list[str]:
    """<output stem>.cycles.json (the numbers) and, with FLIP, <output stem>.flip.png (Combined's
    error map, magma) beside `output`; the paths written."""
    from pathlib import Path
    output = Path(output)
    stem = output.with_suffix("")
    written = []
    report = stem.with_name(stem.name + ".cycles.json")
    report.write_text(json.dumps(comparison.as_dict(), indent=1) + "\n")
    written.append(str(report))
    if comparison.flip_map is not None:
        png = stem.with_name(stem.name + ".flip.png")
        save_png(magma(comparison.flip_map), png)
        written.append(str(png))
    return written


def error_image(comparison: Comparison, name: str = "Localized GI vs Cycles (FLIP)"):
    """Combined's FLIP error map as a Blender image (new or the one of that name, replaced),
    for the image editor; None without FLIP. It has no users, so saving the .blend drops it."""
    import bpy
    if comparison.flip_map is None:
        return None
    rgb = magma(comparison.flip_map)
    h, w = rgb.shape[:2]
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (w, h):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, w, h, alpha=False, float_buffer=True)
    rgba = np.concatenate([rgb, np.ones((h, w, 1))], -1)[::-1].astype(np.float32)   # row 0 at the bottom
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image


def save_png(rgb: np.ndarray, path) -> None:
    """An RGB image (h, w, 3) in [0, 1] (display values, row 0 at the top) as an 8-bit PNG,
    through a Blender image removed again afterwards."""
    import bpy
    h, w = rgb.shape[:2]
    image = bpy.data.images.new("gi_addon compare (temporary)", w, h, alpha=False)
    try:
        image.colorspace_settings.name = 'Non-Color'    # the values are written as they are
        rgba = np.concatenate([rgb, np.ones((h, w, 1))], -1)[::-1].astype(np.float32)
        image.pixels.foreach_set(rgba.ravel())
        image.filepath_raw = os.fspath(path)
        image.file_format = 'PNG'
        image.save()
    finally:
        bpy.data.images.remove(image)
