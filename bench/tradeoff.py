"""The trade, measured: every preset and the knobs that matter against Cycles and EEVEE on the
same scenes, in one run, and each scene's Pareto front of time against error.

For each scene (default: the sample scenes with full global illumination, --scenes for others
or `all`), at --size (default 200×150):
- truth: Cycles at --truth samples (default 1024), the scene's own bounces, no denoising;
- ours: each preset, and the preview preset with one knob moved at a time (KNOBS), each timed
  as a frame with nothing kept from the one before (programs compiled, the frame cache
  cleared), the time the front is drawn by, and again (the same frame once more in the same
  process, which keeps what did not change: pipeline.FrameCache);
- Cycles at 1, 4, 16, 64 and 256 samples, and with OpenImageDenoise at 1, 4, 16 and 64;
- EEVEE at 16 and 64 samples;
each compared with the truth by FLIP and relMSE of Combined. A point is on the front when no
other point of that scene is both faster and closer.

    .venv/bin/python bench/tradeoff.py [--size 200x150] [--truth 1024] [--scenes a,b|all]

Writes bench/results/tradeoff.md, .json and .svg. Timings are Mesa llvmpipe and Cycles on this
machine's CPU cores in the same run: read them as ratios.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import gi_addon  # noqa: E402
from cycles_render import render_cycles  # noqa: E402
from engine_render import open_sample, render_passes  # noqa: E402
from exr_io import read_multilayer_exr  # noqa: E402
from gi_addon import engine  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402

RESULTS = ROOT / "bench" / "results"
SCENES = ("cornell_metals", "diffuse_room", "world_hdri", "rough_metals_hdri", "mirror_box_open",
          "metal_sun_sky")
# The preview preset with one knob moved: (label, {knob: value}).
KNOBS = (
    ("supersampling 2", {"supersampling": 2}),
    ("supersampling 4", {"supersampling": 4}),
    ("adaptive shading off", {"adaptive_shading": False}),
    ("shadow resolution 1024", {"shadow_resolution": 1024}),
    ("light samples 36", {"light_samples": 36}),
    ("cube resolution 256", {"cube_resolution": 256}),
    ("clusters 384", {"clusters": 384}),
    ("VPLs 9216", {"vpl_count": 9216}),
    ("VPL interleave 1", {"vpl_interleave": 1}),
)
CYCLES = (1, 4, 16, 64, 256)
DENOISED = (1, 4, 16, 64)
EEVEE = (16, 64)


def _ours(name, size, preset, knobs):
    """(Combined of the warm frame, first-frame seconds, warm seconds)."""
    seconds = []
    for k in range(3):       # a warm-up (compiles), a first frame, the same frame again
        scene = open_sample(name, size)
        if knobs:              # Custom starts from the preset it leaves
            scene.gi_addon.preset = preset.upper()
            scene.gi_addon.preset = 'CUSTOM'
            for key, value in knobs.items():
                setattr(scene.gi_addon, key, value)
        if k < 2:
            engine._FRAME_CACHE.clear()
        start = time.perf_counter()
        passes = render_passes(scene, preset=None if knobs else preset.upper())
        seconds.append(time.perf_counter() - start)
    return passes["Combined"][..., :3], seconds[1], seconds[2]


def _eevee(name, size, samples, path):
    scene = open_sample(name, size)
    ids = [e.identifier for e in scene.render.bl_rna.properties["engine"].enum_items]
    scene.render.engine = next(i for i in ("BLENDER_EEVEE", "BLENDER_EEVEE_NEXT") if i in ids)
    scene.eevee.taa_render_samples = samples
    start = time.perf_counter()
    bpy.ops.render.render(write_still=False, scene=scene.name)
    seconds = time.perf_counter() - start
    settings = scene.render.image_settings
    settings.media_type = 'MULTI_LAYER_IMAGE'
    settings.file_format = 'OPEN_EXR_MULTILAYER'
    settings.color_depth = '32'
    bpy.data.images["Render Result"].save_render(filepath=path, scene=scene)
    return read_multilayer_exr(path)["Combined"][..., :3], seconds


def front(points: list[dict], key: str = "flip") -> set[int]:
    """Indices of the points no other point beats in both time and error."""
    on = set()
    for i, p in enumerate(points):
        if not any(q["seconds"] <= p["seconds"] and q[key] <= p[key] and
                   (q["seconds"] < p["seconds"] or q[key] < p[key]) for q in points):
            on.add(i)
    return on


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="200x150")
    ap.add_argument("--truth", type=int, default=1024)
    ap.add_argument("--scenes", default="")
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    gi_addon.register()
    names = (sorted(p.stem for p in (ROOT / "sample_scenes").glob("*.blend")) if args.scenes == "all"
             else [n for n in args.scenes.split(",") if n] or list(SCENES))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            truth = render_cycles(open_sample(name, size), args.truth, f"{tmp}/{name}_truth.exr")["Combined"][..., :3]
            points = []

            def add(engine_name, label, image, seconds, warm=None):
                points.append({"engine": engine_name, "label": label, "seconds": seconds, "warm": warm,
                               "flip": flip_ldr(image, truth), "rel_mse": rel_mse(image, truth)})
                print(name, json.dumps(points[-1]), flush=True)

            for preset in ("draft", "preview", "final"):
                image, first, warm = _ours(name, size, preset, None)
                add("ours", preset, image, first, warm)
            for label, knobs in KNOBS:
                image, first, warm = _ours(name, size, "preview", knobs)
                add("ours", label, image, first, warm)
            for spp in CYCLES:
                out = render_cycles(open_sample(name, size), spp, f"{tmp}/{name}_{spp}.exr")
                add("cycles", f"{spp} spp", out["Combined"][..., :3], out["_render_seconds"])
            for spp in DENOISED:
                out = render_cycles(open_sample(name, size), spp, f"{tmp}/{name}_d{spp}.exr", denoise=True)
                add("cycles+oidn", f"{spp} spp", out["Combined"][..., :3], out["_render_seconds"])
            for spp in EEVEE:
                image, seconds = _eevee(name, size, spp, f"{tmp}/{name}_e{spp}.exr")
                add("eevee", f"{spp} spp", image, seconds)
            on = front(points)
            for i, p in enumerate(points):
                p["front"] = i in on
            results[name] = points
    write(results, size, args.truth)
    return 0


COLOURS = {"ours": "#d62728", "cycles": "#1f77b4", "cycles+oidn": "#2ca02c", "eevee": "#9467bd"}


def plot(results: dict) -> str:
    """Each scene's points, warm seconds (log) against FLIP, the front joined, as SVG."""
    w, h, pad = 380, 260, 46
    cols = 2
    rows = -(-len(results) // cols)
    parts = []
    for k, (name, points) in enumerate(results.items()):
        ox, oy = (k % cols) * (w + 20), (k // cols) * (h + 30)
        t = np.log10([max(p["seconds"], 1e-3) for p in points])
        f = np.array([p["flip"] for p in points])
        t0, t1 = t.min() - 0.1, t.max() + 0.1
        f1 = f.max() * 1.1
        x = lambda v: ox + pad + (v - t0) / (t1 - t0) * (w - pad - 10)
        y = lambda v: oy + 30 + (1.0 - v / f1) * (h - 70)
        parts.append(f'<text x="{ox + w / 2:.0f}" y="{oy + 18}" text-anchor="middle" font-size="13">{name}</text>')
        parts.append(f'<rect x="{ox + pad}" y="{oy + 30}" width="{w - pad - 10}" height="{h - 70}" fill="none" stroke="#999"/>')
        on = sorted((p for p in points if p["front"]), key=lambda p: p["seconds"])
        line = " ".join(f"{x(np.log10(max(p['seconds'], 1e-3))):.1f},{y(p['flip']):.1f}" for p in on)
        parts.append(f'<polyline points="{line}" fill="none" stroke="#000" stroke-dasharray="4,3"/>')
        for p, tv, fv in zip(points, t, f):
            c = COLOURS[p["engine"]]
            parts.append(f'<circle cx="{x(tv):.1f}" cy="{y(fv):.1f}" r="{4 if p["front"] else 2.5}" fill="{c}">'
                         f'<title>{p["engine"]} {p["label"]}: {p["seconds"]:.2f} s, FLIP {p["flip"]:.4f}</title></circle>')
            if p["engine"] == "ours" and p["label"] in ("draft", "preview", "final"):
                parts.append(f'<text x="{x(tv) + 5:.1f}" y="{y(fv) - 4:.1f}" font-size="9">{p["label"]}</text>')
        for v in range(int(np.floor(t0)), int(np.ceil(t1)) + 1):
            if t0 <= v <= t1:
                parts.append(f'<text x="{x(v):.1f}" y="{oy + h - 26}" text-anchor="middle" font-size="10">{10.0 ** v:g} s</text>')
        parts.append(f'<text x="{ox + pad - 4}" y="{y(f1 / 1.1):.1f}" text-anchor="end" font-size="10">{f1 / 1.1:.3f}</text>')
        parts.append(f'<text x="{ox + pad - 4}" y="{y(0):.1f}" text-anchor="end" font-size="10">0</text>')
    legend = " · ".join(f'<tspan fill="{c}">● {e}</tspan>' for e, c in COLOURS.items())
    total_h = rows * (h + 30) + 30
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{cols * (w + 20)}" height="{total_h}" '
            f'font-family="sans-serif">\n' + "\n".join(parts) +
            f'\n<text x="10" y="{total_h - 10}" font-size="11">{legend} — seconds a frame (log) '
            f'against FLIP to Cycles converged; large dots and the dashed line: the front</text>\n</svg>\n')


def write(results, size, truth):
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {"size": list(size), "truth_samples": truth, "machine": f"{platform.machine()}, Mesa llvmpipe"}
    (RESULTS / "tradeoff.json").write_text(json.dumps({"meta": meta, "scenes": results}, indent=1) + "\n")
    (RESULTS / "tradeoff.svg").write_text(plot(results))
    lines = [f"# The trade: our presets and knobs, Cycles and EEVEE ({size[0]}×{size[1]}; {meta['machine']})", "",
             f"Error: Combined against Cycles {truth} spp (the scenes' own bounces). Time: a frame with "
             "nothing kept from the one before (ours: programs compiled, the frame cache cleared; "
             "Cycles and EEVEE: bpy.ops.render.render); ours again: the same frame once more in the "
             "process, which keeps what did not change (an animation's still frame). ★: on the "
             "scene's front (nothing both faster and closer, by the first column).", ""]
    for name, points in results.items():
        lines += [f"## {name}", "", "| engine | setting | frame (s) | again (s) | FLIP | relMSE | front |",
                  "|---|---|---|---|---|---|---|"]
        for p in points:
            warm = f"{p['warm']:.2f}" if p["warm"] is not None else "–"
            lines.append(f"| {p['engine']} | {p['label']} | {p['seconds']:.2f} | {warm} | {p['flip']:.4f} | "
                         f"{p['rel_mse']:.4f} | {'★' if p['front'] else ''} |")
        lines.append("")
    (RESULTS / "tradeoff.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
