"""Rough metals and glossy surfaces (method III, issue 9): the glossy methods against the Monte
Carlo reference over the same captures and against Cycles, with their time per frame.

On rough_metals (copper 0.2, silver 0.4 and gold 0.7 near red, blue and green walls under an
area light) and rough_metals_hdri (the same room open to the city HDRI), at the references' size
(192×144), one reflection bounce (the references: Cycles, 4096 samples, max bounces 1), every
other knob the preview preset's:
 - the clusters for K = 6 to 1536 (K as given: "More for Narrow Lobes" off), uniform and
   adaptive, point and disc solid angles, localized or not, oriented and normalized; then the
   default (96 uniform, disc, localized, oriented, normalized, more clusters for narrow lobes:
   the copper's 384), and the default with normalizing off;
 - the classic prefiltered lookup and the parallax-corrected one (a proxy box);
 - the Monte Carlo reference (MC_SAMPLES GGX samples a pixel, each solved by the mirror search
   in the full-resolution capture);
 - Cycles' Glossy Indirect.
Error is relMSE of Glossy Indirect on glossy pixels: the metals (Object Index 1–3) one pixel
inside their silhouettes, Glossy Color above 0.1 in both images, without lamp highlights
(tests/engine_render.py glossy_pixels). Time is the median wall time of pipeline.render_frame over
REPEATS frames (after one to compile the shaders), on Mesa llvmpipe here: read it as ratios, and
against Cycles' time for 16 samples of the same frame, measured in the same run.

    .venv/bin/python bench/glossy.py [--quick]

Writes bench/results/glossy.md, glossy.json (one file a scene set: {"scenes": [...]}, each in
the issue's schema) and glossy.svg. The pictures side by side: docs/make_images.py.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from image_metrics import rel_mse  # noqa: E402
from gi_addon.core.quality import preset  # noqa: E402
from gi_addon.export.depsgraph import export_scene  # noqa: E402
from exr_io import read_multilayer_exr  # noqa: E402
from engine_render import glossy_pixels, open_sample, render_exported  # noqa: E402

RESULTS = REPO / "bench" / "results"
SCENES = ("rough_metals", "rough_metals_hdri")
SIZE = (192, 144)
COUNTS = (6, 24, 96, 384, 1536)
MC_SAMPLES = 1024
REPEATS = 2
METALS = (1, 2, 3)


def open_scene(name: str):
    return open_sample(name, SIZE)


def render(exported, quality, repeats: int):
    """(passes with row 0 at the top, median seconds a frame)."""
    runs = [render_exported(exported, quality, SIZE) for _ in range(repeats)]
    return runs[-1][1], statistics.median(r[2] for r in runs)


def cycles_seconds(scene, samples: int = 16) -> float:
    from cycles_render import render_cycles
    with tempfile.TemporaryDirectory() as tmp:
        out = render_cycles(scene, samples, str(Path(tmp) / "c.exr"), passes=["Glossy Indirect"], seed=0,
                            max_bounces=1, resolution=SIZE, resolution_percentage=100)
    return float(out["_render_seconds"])


def measure_scene(name: str, quick: bool) -> dict:
    scene = open_scene(name)
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    ref = read_multilayer_exr(str(REPO / "tests" / "references" / f"passes_{name}.exr"))
    base = preset("preview").with_(reflection_bounces=1)
    repeats = 1 if quick else REPEATS
    render(exported, base, 1)   # compile the shaders, build the albedo table
    mc, mc_time = render(exported, base.with_(glossy_method="monte_carlo", monte_carlo_samples=MC_SAMPLES), 1)
    mask = glossy_pixels(mc, ref, METALS)
    gi_ref, gi_mc = ref["Glossy Indirect"][..., :3], mc["Glossy Indirect"]

    def scored(passes, seconds):
        gi = passes["Glossy Indirect"]
        return {"rel_mse_vs_mc": rel_mse(gi, gi_mc, mask), "rel_mse_vs_cycles": rel_mse(gi, gi_ref, mask),
                "ms_per_frame": 1000.0 * seconds}

    runs = []
    counts = (6, 96, 1536) if quick else COUNTS
    for count in counts:
        for clustering in ("uniform", "adaptive"):
            for form in ("point", "disc"):
                for localized in (True, False):
                    q = base.with_(glossy_method="clusters", clusters=count, clustering=clustering,
                                   cluster_solid_angle=form, cluster_localized=localized,
                                   clusters_from_roughness=False)
                    passes, seconds = render(exported, q, repeats)
                    row = {"clusters": count, "clustering": clustering, "solid_angle": form,
                           "localized": localized, "normalized": True, "from_roughness": False,
                           "default": False, **scored(passes, seconds)}
                    runs.append(row)
                    print(f"{name} K={count} {clustering} {form} localized={localized}: "
                          f"vs MC {row['rel_mse_vs_mc']:.4f}, vs Cycles {row['rel_mse_vs_cycles']:.4f}, "
                          f"{row['ms_per_frame']:.0f} ms", flush=True)
    passes, seconds = render(exported, base, repeats)
    runs.append({"clusters": base.clusters, "clustering": base.clustering, "solid_angle": base.cluster_solid_angle,
                 "localized": True, "normalized": True, "from_roughness": True, "default": True,
                 **scored(passes, seconds)})
    passes, seconds = render(exported, base.with_(cluster_normalized=False), repeats)
    runs.append({"clusters": base.clusters, "clustering": base.clustering, "solid_angle": base.cluster_solid_angle,
                 "localized": True, "normalized": False, "from_roughness": True, "default": False,
                 **scored(passes, seconds)})
    out = {"scene": name, "runs": runs}
    for method in ("prefiltered", "parallax"):
        passes, seconds = render(exported, base.with_(glossy_method=method), repeats)
        out[method] = scored(passes, seconds)
    passes, seconds = render(exported, base.with_(glossy_method="world"), repeats)
    out["world"] = scored(passes, seconds)
    out["monte_carlo"] = {"samples": MC_SAMPLES, "rel_mse_vs_cycles": rel_mse(gi_mc, gi_ref, mask),
                          "ms_per_frame": 1000.0 * mc_time}
    out["cycles_16_samples_ms"] = 1000.0 * cycles_seconds(scene)
    out["glossy_pixels"] = int(mask.sum())
    return out


def plot(results: list[dict]) -> str:
    """An SVG: relMSE against Cycles by K for each variant, per scene, with the comparison lines."""
    width, height, pad = 380, 260, 46
    panels = []
    colours = {("uniform", "disc", True): "#1f77b4", ("adaptive", "disc", True): "#ff7f0e",
               ("uniform", "point", True): "#2ca02c", ("uniform", "disc", False): "#9467bd"}
    for p, res in enumerate(results):
        x0 = p * (width + 20)
        errs = [r["rel_mse_vs_cycles"] for r in res["runs"]] + [res["prefiltered"]["rel_mse_vs_cycles"],
                                                             res["parallax"]["rel_mse_vs_cycles"]]
        lo, hi = np.log10(min(errs)) - 0.1, np.log10(max(errs)) + 0.1
        ys = lambda e: pad + (height - 2 * pad) * (hi - np.log10(e)) / (hi - lo)  # noqa: E731
        xs = lambda k: x0 + pad + (width - 2 * pad) * np.log(k / 6) / np.log(1536 / 6)  # noqa: E731
        parts = [f'<text x="{x0 + width / 2}" y="16" text-anchor="middle" font-size="13">{res["scene"]}</text>',
                 f'<rect x="{x0 + pad}" y="{pad}" width="{width - 2 * pad}" height="{height - 2 * pad}" '
                 'fill="none" stroke="#999"/>']
        for (clustering, form, localized), colour in colours.items():
            pts = sorted((r["clusters"], r["rel_mse_vs_cycles"]) for r in res["runs"]
                         if (r["clustering"], r["solid_angle"], r["localized"]) == (clustering, form, localized)
                         and r["normalized"] and not r["from_roughness"])
            if pts:
                path = " ".join(f"{xs(k):.1f},{ys(e):.1f}" for k, e in pts)
                parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"/>')
        for key, dash in (("prefiltered", "6,3"), ("parallax", "2,2")):
            y = ys(res[key]["rel_mse_vs_cycles"])
            parts.append(f'<line x1="{x0 + pad}" x2="{x0 + width - pad}" y1="{y:.1f}" y2="{y:.1f}" '
                         f'stroke="#000" stroke-dasharray="{dash}"/>')
            parts.append(f'<text x="{x0 + width - pad - 2}" y="{y - 3:.1f}" text-anchor="end" font-size="10">{key}</text>')
        for k in (6, 24, 96, 384, 1536):
            parts.append(f'<text x="{xs(k):.1f}" y="{height - pad + 14}" text-anchor="middle" font-size="10">{k}</text>')
        for e in (lo, hi):
            parts.append(f'<text x="{x0 + pad - 4}" y="{ys(10 ** e) + 4:.1f}" text-anchor="end" font-size="10">'
                         f'{10 ** e:.3g}</text>')
        parts.append(f'<text x="{x0 + width / 2}" y="{height - 8}" text-anchor="middle" font-size="11">'
                     'clusters K; relMSE vs Cycles (log)</text>')
        panels.append("\n".join(parts))
    legend = " ".join(f'<tspan fill="{c}">{cl} {f}{"" if loc else " not localized"}</tspan> ·'
                      for (cl, f, loc), c in colours.items())
    total = len(results) * (width + 20)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{total}" height="{height + 24}" '
            f'font-family="sans-serif">\n' + "\n".join(panels) +
            f'\n<text x="10" y="{height + 18}" font-size="11">{legend}</text>\n</svg>\n')


def markdown(results: list[dict]) -> str:
    lines = ["# Glossy indirect light: clusters against prefiltered, parallax, Monte Carlo and Cycles", "",
             "Written by `bench/glossy.py` (see its docstring for the method). relMSE of Glossy Indirect on",
             "glossy pixels; time per frame on Mesa llvmpipe (2 CPU cores), next to Cycles' time for 16 samples",
             "of the same frame in the same run.", ""]
    for res in results:
        default = next(r for r in res["runs"] if r["default"])
        pre, par = res["prefiltered"], res["parallax"]
        lines += [f"## {res['scene']} ({res['glossy_pixels']} glossy pixels)", "",
                  f"Default (96 uniform, disc, localized, normalized, more for narrow lobes): relMSE vs Cycles "
                  f"{default['rel_mse_vs_cycles']:.4f}, {default['ms_per_frame']:.0f} ms; prefiltered "
                  f"{pre['rel_mse_vs_cycles']:.4f} ({pre['rel_mse_vs_cycles'] / default['rel_mse_vs_cycles']:.2f}× the "
                  f"default's error), {pre['ms_per_frame']:.0f} ms; parallax {par['rel_mse_vs_cycles']:.4f} "
                  f"({par['rel_mse_vs_cycles'] / default['rel_mse_vs_cycles']:.2f}×), {par['ms_per_frame']:.0f} ms; "
                  f"world only {res['world']['rel_mse_vs_cycles']:.4f}; Monte Carlo ({res['monte_carlo']['samples']} "
                  f"samples) {res['monte_carlo']['rel_mse_vs_cycles']:.4f}, {res['monte_carlo']['ms_per_frame']:.0f} ms; "
                  f"Cycles 16 samples {res['cycles_16_samples_ms']:.0f} ms.", "",
                  "| K | clustering | solid angle | localized | normalized | more for narrow lobes | vs MC | vs Cycles | ms/frame |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in res["runs"]:
            mark = " **(default)**" if r["default"] else ""
            lines.append(f"| {r['clusters']} | {r['clustering']} | {r['solid_angle']} | {r['localized']} | "
                         f"{r['normalized']} | {r['from_roughness']} | {r['rel_mse_vs_mc']:.4f} | "
                         f"{r['rel_mse_vs_cycles']:.4f}{mark} | {r['ms_per_frame']:.0f} |")
        for key in ("prefiltered", "parallax", "world"):
            r = res[key]
            lines.append(f"| {key} | | | | | | {r['rel_mse_vs_mc']:.4f} | {r['rel_mse_vs_cycles']:.4f} | "
                         f"{r['ms_per_frame']:.0f} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="K = 6, 96, 1536 and one frame each")
    args = parser.parse_args(argv)
    import gi_addon
    gi_addon.register()
    RESULTS.mkdir(parents=True, exist_ok=True)
    results = []
    for name in SCENES:
        results.append(measure_scene(name, args.quick))
    (RESULTS / "glossy.json").write_text(json.dumps({"scenes": results}, indent=1) + "\n")
    (RESULTS / "glossy.md").write_text(markdown(results))
    (RESULTS / "glossy.svg").write_text(plot(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
