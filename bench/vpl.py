"""Indirect light from virtual point lights (method IV, issue 10): shadow rays, error and time of
the triage against brute force, the unshadowed sum and Cycles.

On the diffuse room (a closed room of coloured walls and boxes under a ceiling light) and the
Cornell room with its three metals, at the references' size (128×96), full global illumination
(the references: tests/references/gi_<scene>.exr, Cycles at 4096 samples with the scenes' own
bounces, 8; ours: the preview preset, whose light paths take the scenes' 8 diffuse bounces too),
for VPL counts 16 to 4096 (at least: whole paths), each seen by every point (interleave 1) and
interleaved 6 × 6 (each point of a 6 × 6 block sees a 36th; the default), one round of bias
compensation (the default) in all of them:
 - brute force: a shadow ray for every pair of positive potential;
 - the triage at several thresholds (the default rest: the other pairs sampled in proportion
   to their potential, a pair of the mean potential at rate 0.05, their visibility per channel
   shared over 7 × 7 points);
 - the unshadowed GPU sum, shadow-mapped VPLs (a 32² cube shadow map each, on the GPU), and the
   default's variants: bias compensation off and in two rounds, other interleavings, the
   previous default (1024 VPLs at 4 × 4, random starts, no compensation), the rest dropped, the
   light computed at every sample or one per 2 × 2 pixels, the clamp distance, the glossy VPLs,
   and what the cube maps see;
 - the default at seeds 0-3, its light paths starting at Halton points (the default) and at
   random ones;
 - Cycles' Diffuse Indirect at 16 to 1024 samples with its time, for the FLIP-matched speed
   (of the default at seed 0, and of its mean over seeds 0-3; and so for 4096 and 9216 light
   paths).
Error is relMSE (and FLIP) of Diffuse Indirect over the pixels with a diffuse colour in both
images. Time is pipeline.render_frame's wall time (after one frame to compile the shaders) and
the VPL pass's own: GPU seconds (draws, read-backs, uploads), CPU seconds (the shadow-ray
thread) and their overlap, on Mesa llvmpipe and the same 2 CPU cores Cycles runs on here: read
them as ratios. (Through bpy.ops.render.render, as Cycles' renders are timed, our default frame
takes the same: a median of 1.009 s against 1.009 s over 5 frames each.) The FLIP-matched
speed compares medians over rounds that render ours and Cycles' in a shuffled order, each
after a second idle (timed_rounds).

    .venv/bin/python bench/vpl.py [--quick]

Writes bench/results/vpl.md, vpl.json ({"scenes": [...]}, each in the issue's schema) and vpl.svg.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from gi_addon.core.color import LUMINANCE_WEIGHTS as LUMINANCE  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402
from gi_addon.core.quality import preset  # noqa: E402
from gi_addon.export.depsgraph import export_scene  # noqa: E402
from exr_io import read_multilayer_exr  # noqa: E402
from engine_render import open_sample, render_exported  # noqa: E402

RESULTS = REPO / "bench" / "results"
SCENES = ("diffuse_room", "cornell_metals")
SIZE = (128, 96)
COUNTS = (16, 64, 256, 1024, 2304, 4096)
INTERLEAVES = (1, 6)
THRESHOLDS = (0.02, 0.05, 0.1)
CYCLES_SAMPLES = (16, 24, 32, 48, 64, 96, 128, 256, 512, 1024)
THREADS = 2
SEEDS = (0, 1, 2, 3)
# VPL counts (light paths, at the default's 6 × 6) whose FLIP-matched speed is measured besides
# the default's: what more VPLs buy against Cycles' samples.
FLIP_COUNTS = (4096, 9216)
# Rounds of timing for the FLIP-matched speed: each round renders our frames (the default and
# FLIP_COUNTS) and Cycles' up to TIMED_SAMPLES once each, in an order shuffled anew each round and
# each after TIMING_PAUSE seconds idle, so that both sample the same states of these shared
# cores: one frame varies by up to a third, the machine's speed drifts over minutes, and a frame
# right after a long render runs up to 1.5x slower (measured: the default's 0.6 s became
# 0.8-1.2 s after a 19 s brute-force frame). The medians are compared.
TIMING_REPEATS = 5
TIMED_SAMPLES = 256
TIMING_PAUSE = 1.0


def open_scene(name: str):
    return open_sample(name, SIZE)


def render(exported, quality):
    """(passes, row 0 at the top; seconds; the plan's indirect entry)."""
    frame, passes, seconds = render_exported(exported, quality, SIZE)
    return passes, seconds, frame.plan["indirect"]


def cycles_render(scene, samples: int, path: str) -> dict:
    from cycles_render import render_cycles
    return render_cycles(scene, samples, path, passes=["Diffuse Indirect", "Diffuse Color"], seed=1,
                         resolution=SIZE, resolution_percentage=100)


def cycles_runs(scene, ref_di, mask) -> list[dict]:
    """Cycles' Diffuse Indirect at each of CYCLES_SAMPLES: its error, and the seconds of that
    render (timed_rounds times those up to TIMED_SAMPLES again)."""
    scene.render.threads_mode = "FIXED"
    scene.render.threads = THREADS
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for samples in CYCLES_SAMPLES:
            out = cycles_render(scene, samples, str(Path(tmp) / f"c{samples}.exr"))
            di = out["Diffuse Indirect"][..., :3]
            rows.append({"samples": samples, "seconds": float(out["_render_seconds"]),
                         "rel_mse": rel_mse(di, ref_di, mask), "flip": flip_ldr(di, ref_di, mask)})
            print(f"  Cycles {samples} spp: {rows[-1]['seconds']:.1f} s, relMSE {rows[-1]['rel_mse']:.4f}, "
                  f"FLIP {rows[-1]['flip']:.4f}", flush=True)
    return rows


def timed_rounds(scene, exported, qualities: dict, cycles: list[dict]) -> dict:
    """Median seconds of our frame at each of `qualities` (name -> Quality) over TIMING_REPEATS
    rounds, each rendering ours and Cycles' up to TIMED_SAMPLES once, in a shuffled order, each
    after TIMING_PAUSE idle seconds; Cycles' rows get their medians."""
    import time
    ours = {k: [] for k in qualities}
    theirs = {c["samples"]: [] for c in cycles if c["samples"] <= TIMED_SAMPLES}
    jobs = [("ours", k) for k in ours] + [("cycles", n) for n in theirs]
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(TIMING_REPEATS):
            for i in rng.permutation(len(jobs)):
                kind, key = jobs[i]
                time.sleep(TIMING_PAUSE)
                if kind == "ours":
                    ours[key].append(render(exported, qualities[key])[1])
                else:
                    theirs[key].append(float(cycles_render(scene, key, str(Path(tmp) / "c.exr"))["_render_seconds"]))
    for c in cycles:
        if c["samples"] in theirs:
            c["seconds"] = float(np.median(theirs[c["samples"]]))
    return {k: float(np.median(v)) for k, v in ours.items()}


def measure_scene(name: str, quick: bool) -> dict:
    scene = open_scene(name)
    exported = export_scene(bpy.context.evaluated_depsgraph_get())
    ref = read_multilayer_exr(str(REPO / "tests" / "references" / f"gi_{name}.exr"))
    ref_di = ref["Diffuse Indirect"][..., :3]
    base = preset("preview")
    render(exported, base.with_(vpl_count=16))          # compile the shaders
    passes, _, _ = render(exported, base.with_(indirect_light=False))
    mask = (ref["Diffuse Color"][..., :3].max(-1) > 0.02) & (passes["Diffuse Color"].max(-1) > 0.02)

    def score(passes, seconds, indirect):
        di = passes["Diffuse Indirect"]
        camera = indirect.get("camera", {})
        return {"rel_mse_vs_cycles": rel_mse(di, ref_di, mask), "flip_vs_cycles": flip_ldr(di, ref_di, mask),
                "seconds_frame": seconds, "seconds_gpu": camera.get("seconds_gpu", 0.0),
                "seconds_cpu": camera.get("seconds_cpu", 0.0), "seconds_total": camera.get("seconds_total", 0.0),
                "seconds_overlap": camera.get("seconds_overlap", 0.0),
                "shadow_rays": camera.get("shadow_rays", 0), "pairs": camera.get("pairs", 0),
                "clamped_share": camera.get("clamped_share", 0.0), "made": indirect.get("made", 0),
                "captures_seconds": indirect.get("captures", {}).get("seconds_total", 0.0)}

    runs = []
    counts = (16, 256, base.vpl_count) if quick else COUNTS
    for count, interleave in ((c, k) for k in INTERLEAVES for c in counts):
        q = base.with_(vpl_count=count, vpl_interleave=interleave)
        b_passes, b_seconds, b_ind = render(exported, q.with_(vpl_visibility="brute_force"))
        brute = score(b_passes, b_seconds, b_ind)
        print(f"{name} {count} VPLs interleaved {interleave}: brute force {brute['shadow_rays']} rays, vs Cycles "
              f"{brute['rel_mse_vs_cycles']:.4f}, {b_seconds:.1f} s", flush=True)
        for threshold in THRESHOLDS:
            passes, seconds, ind = render(exported, q.with_(vpl_threshold=threshold))
            s = score(passes, seconds, ind)
            row = {"vpls": s["made"], "vpl_count": count, "interleave": interleave, "threshold": threshold,
                   "default": (threshold == base.vpl_threshold and count == base.vpl_count
                               and interleave == base.vpl_interleave),
                   "shadow_rays": s["shadow_rays"], "shadow_rays_brute_force": brute["shadow_rays"],
                   "rel_mse_vs_brute_force": rel_mse(passes["Diffuse Indirect"], b_passes["Diffuse Indirect"], mask),
                   "rel_mse_vs_cycles": s["rel_mse_vs_cycles"],
                   "rel_mse_brute_force_vs_cycles": brute["rel_mse_vs_cycles"],
                   "flip_vs_cycles": s["flip_vs_cycles"], "flip_brute_force_vs_cycles": brute["flip_vs_cycles"],
                   "seconds_gpu": s["seconds_gpu"], "seconds_cpu": s["seconds_cpu"],
                   "seconds_total": s["seconds_total"], "seconds_overlap": s["seconds_overlap"],
                   "seconds_frame": seconds, "seconds_frame_brute_force": b_seconds,
                   "seconds_cpu_brute_force": brute["seconds_cpu"], "clamped_share": s["clamped_share"]}
            runs.append(row)
            print(f"  threshold {threshold}: {row['shadow_rays']} rays "
                  f"({row['shadow_rays_brute_force'] / max(row['shadow_rays'], 1):.1f}x fewer), vs brute "
                  f"{row['rel_mse_vs_brute_force']:.5f}, vs Cycles {row['rel_mse_vs_cycles']:.4f} "
                  f"(brute {brute['rel_mse_vs_cycles']:.4f}), gpu {row['seconds_gpu']:.2f} s cpu "
                  f"{row['seconds_cpu']:.2f} s overlap {row['seconds_overlap']:.2f} s of {row['seconds_total']:.2f} s",
                  flush=True)
    out = {"scene": name, "pixels": int(mask.sum()), "runs": runs}
    passes, seconds, ind = render(exported, base.with_(vpl_visibility="unshadowed"))
    out["unshadowed"] = score(passes, seconds, ind)
    # The default at other seeds, its light paths starting at Halton points and at random ones.
    out["seeds"] = []
    for sampling in ("halton", "random"):
        for seed in SEEDS:
            passes, seconds, ind = render(exported, base.with_(vpl_sampling=sampling, vpl_seed=seed))
            di = passes["Diffuse Indirect"]
            out["seeds"].append({"sampling": sampling, "seed": seed, "rel_mse_vs_cycles": rel_mse(di, ref_di, mask),
                                 "flip_vs_cycles": flip_ldr(di, ref_di, mask), "seconds_frame": seconds,
                                 "level": float((di[mask] @ LUMINANCE).mean() / (ref_di[mask] @ LUMINANCE).mean()),
                                 "shadow_rays": ind.get("camera", {}).get("shadow_rays", 0)})
            if sampling == "halton":       # the target 1 at each seed
                passes, _, bind = render(exported, base.with_(vpl_seed=seed, vpl_visibility="brute_force"))
                out["seeds"][-1].update(
                    rel_mse_brute_force_vs_cycles=rel_mse(passes["Diffuse Indirect"], ref_di, mask),
                    shadow_rays_brute_force=bind.get("camera", {}).get("shadow_rays", 0))
            print(f"  {sampling} seed {seed}: {out['seeds'][-1]}", flush=True)
    variants = {"compensation_0": dict(vpl_compensation=0), "compensation_2": dict(vpl_compensation=2),
                "previous_default": dict(vpl_count=1024, vpl_interleave=4, vpl_sampling="random",
                                         vpl_compensation=0),
                "1024_vpls_interleave_4": dict(vpl_count=1024, vpl_interleave=4),
                "4096_vpls_interleave_8": dict(vpl_count=4096, vpl_interleave=8),
                "interleave_1": dict(vpl_interleave=1),
                "256_vpls_interleave_1": dict(vpl_count=256, vpl_interleave=1),
                "rest_dropped": dict(vpl_rest="dropped"), "rest_rate_0.025": dict(vpl_rest_rate=0.025),
                "rest_rate_0.1": dict(vpl_rest_rate=0.1), "stride_1": dict(vpl_stride=1),
                "stride_6": dict(vpl_stride=6), "rest_radius_0": dict(vpl_rest_radius=0),
                "clamp_0.02": dict(vpl_clamp=0.02), "clamp_0.2": dict(vpl_clamp=0.2),
                "no_glossy_vpls": dict(vpl_glossy_roughness=2.0), "glossy_widen_0": dict(vpl_glossy_widen=0.0),
                "glossy_widen_0.8": dict(vpl_glossy_widen=0.8)}
    out["variants"] = {}
    for key, knobs in variants.items():
        passes, seconds, ind = render(exported, base.with_(**knobs))
        out["variants"][key] = score(passes, seconds, ind)
        print(f"  {key}: vs Cycles {out['variants'][key]['rel_mse_vs_cycles']:.4f}, {seconds:.1f} s", flush=True)
    passes, seconds, ind = render(exported, base.with_(vpl_visibility="shadow_maps"))
    out["shadow_mapped"] = {**score(passes, seconds, ind), "resolution": base.vpl_shadow_resolution}
    print(f"  shadow maps: vs Cycles {out['shadow_mapped']['rel_mse_vs_cycles']:.4f}, {seconds:.1f} s", flush=True)
    # Combined at full global illumination, before (no indirect light) and after.
    combined = {}
    for key, q in (("before", base.with_(indirect_light=False)), ("after", base)):
        passes, seconds, ind = render(exported, q)
        combined[key] = {"rel_mse": rel_mse(passes["Combined"], ref["Combined"][..., :3]),
                         "flip": flip_ldr(passes["Combined"], ref["Combined"][..., :3]), "seconds": seconds}
    out["combined"] = combined
    if name == "cornell_metals":
        # What the mirrors and the rough copper see of the indirect light.
        metals = np.isin(np.rint(ref["Object Index"][..., 0]), (1, 2, 3))
        out["captures"] = {}
        for visibility in ("triage", "unshadowed", "none"):
            passes, seconds, ind = render(exported, base.with_(vpl_capture_visibility=visibility))
            out["captures"][visibility] = {
                "glossy_indirect_rel_mse": rel_mse(passes["Glossy Indirect"], ref["Glossy Indirect"][..., :3], metals),
                "combined_rel_mse": rel_mse(passes["Combined"], ref["Combined"][..., :3]),
                "seconds_frame": seconds,
                "seconds_captures_vpl": ind.get("captures", {}).get("seconds_total", 0.0)}
            print(f"  captures {visibility}: {out['captures'][visibility]}", flush=True)
    out["cycles"] = cycles_runs(scene, ref_di, mask)
    default = next((r for r in runs if r["default"]), None)
    if default is not None:
        flips = {base.vpl_count: [r["flip_vs_cycles"] for r in out["seeds"] if r["sampling"] == base.vpl_sampling]}
        made = {base.vpl_count: default["vpls"]}
        for count in FLIP_COUNTS:
            flips[count] = []
            for seed in SEEDS:
                passes, _, ind = render(exported, base.with_(vpl_count=count, vpl_seed=seed))
                flips[count].append(flip_ldr(passes["Diffuse Indirect"], ref_di, mask))
                made[count] = made.get(count) or ind.get("made", 0)
        # Every seed's frame does the same work: seed 0's is timed.
        seconds = timed_rounds(scene, exported, {c: base.with_(vpl_count=c) for c in flips}, out["cycles"])
        out["seconds_default_median"] = seconds[base.vpl_count]
        out["flip_match"] = flip_match(out["cycles"], default["flip_vs_cycles"], seconds[base.vpl_count])
        out["flip_match_seeds"] = flip_match(out["cycles"], float(np.mean(flips[base.vpl_count])),
                                             seconds[base.vpl_count])
        out["flip_by_count"] = [{"vpl_count": c, "vpls": made[c],
                                 "match": flip_match(out["cycles"], f[0], seconds[c]),
                                 "match_seeds": flip_match(out["cycles"], float(np.mean(f)), seconds[c])}
                                for c, f in flips.items()]
        for r in out["flip_by_count"]:
            print(f"  FLIP match at {r['vpl_count']} light paths: {r}", flush=True)
    return out


def flip_match(cycles: list[dict], ours_flip: float, ours_seconds: float) -> dict:
    """The most samples N at which Cycles' FLIP is still at least ours, and whether ours took
    less time than Cycles' N samples (the issue's target 2)."""
    matched = [c for c in cycles if c["flip"] >= ours_flip]
    best = max(matched, key=lambda c: c["samples"]) if matched else None
    return {"ours_flip": ours_flip, "ours_seconds": ours_seconds,
            "cycles_samples": best["samples"] if best else None,
            "cycles_seconds": best["seconds"] if best else None,
            "faster": bool(best and ours_seconds < best["seconds"])}


def plot(results: list[dict]) -> str:
    """An SVG per scene: relMSE against Cycles by VPL count for brute force and each threshold,
    and the shadow rays (dashed, right axis)."""
    width, height, pad = 400, 270, 50
    colours = {None: "#000000", 0.02: "#1f77b4", 0.05: "#d62728", 0.1: "#2ca02c"}
    panels = []
    for p, res in enumerate(results):
        x0 = p * (width + 20)
        counts = sorted({r["vpl_count"] for r in res["runs"]})
        errs = [r["rel_mse_vs_cycles"] for r in res["runs"]] + [r["rel_mse_brute_force_vs_cycles"] for r in res["runs"]]
        lo, hi = np.log10(min(errs)) - 0.1, np.log10(max(errs)) + 0.1
        ys = lambda e: pad + (height - 2 * pad) * (hi - np.log10(e)) / (hi - lo)  # noqa: E731
        xs = lambda k: x0 + pad + (width - 2 * pad) * np.log(k / counts[0]) / np.log(max(counts[-1] / counts[0], 2))  # noqa: E731
        parts = [f'<text x="{x0 + width / 2}" y="16" text-anchor="middle" font-size="13">{res["scene"]}</text>',
                 f'<rect x="{x0 + pad}" y="{pad}" width="{width - 2 * pad}" height="{height - 2 * pad}" fill="none" stroke="#999"/>']
        for (threshold, colour), k in ((tc, k) for tc in colours.items() for k in INTERLEAVES):
            mine = [r for r in res["runs"] if r.get("interleave", 1) == k]
            if threshold is None:
                pts = sorted({(r["vpl_count"], r["rel_mse_brute_force_vs_cycles"]) for r in mine})
            else:
                pts = sorted((r["vpl_count"], r["rel_mse_vs_cycles"]) for r in mine if r["threshold"] == threshold)
            if pts:
                path = " ".join(f"{xs(c):.1f},{ys(e):.1f}" for c, e in pts)
                dash = ' stroke-dasharray="5,3"' if k > 1 else ""
                parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"{dash}/>')
        for k in counts:
            parts.append(f'<text x="{xs(k):.1f}" y="{height - pad + 14}" text-anchor="middle" font-size="10">{k}</text>')
        for e in (lo, hi):
            parts.append(f'<text x="{x0 + pad - 4}" y="{ys(10 ** e) + 4:.1f}" text-anchor="end" font-size="10">{10 ** e:.3g}</text>')
        parts.append(f'<text x="{x0 + width / 2}" y="{height - 10}" text-anchor="middle" font-size="11">'
                     'VPLs; Diffuse Indirect relMSE vs Cycles (log)</text>')
        panels.append("\n".join(parts))
    legend = " · ".join(f'<tspan fill="{c}">{"brute force" if t is None else f"threshold {t}"}</tspan>'
                        for t, c in colours.items()) + " · solid: every point sees all; dashed: interleaved 6 × 6"
    total = len(results) * (width + 20)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{total}" height="{height + 24}" font-family="sans-serif">\n'
            + "\n".join(panels) + f'\n<text x="10" y="{height + 18}" font-size="11">{legend}</text>\n</svg>\n')


def markdown(results: list[dict]) -> str:
    lines = ["# Indirect light: virtual point lights, triage against brute force and Cycles", "",
             "Written by `bench/vpl.py` (see its docstring for the method). Diffuse Indirect against Cycles at",
             "4096 samples, full global illumination, 128×96; seconds on Mesa llvmpipe and 2 CPU cores.", ""]
    for res in results:
        lines += [f"## {res['scene']} ({res['pixels']} pixels)", "",
                  "| VPLs | interleave | threshold | shadow rays | brute force | fewer | relMSE vs brute | vs Cycles "
                  "| brute vs Cycles | FLIP | GPU s | CPU s | overlap s | VPL pass s | frame s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in res["runs"]:
            k = r.get("interleave", 1)
            lines.append(f"| {r['vpls']} | {f'{k}×{k}' if k > 1 else '1'} | "
                         f"{r['threshold']}{' (default)' if r['default'] else ''} | {r['shadow_rays']} | "
                         f"{r['shadow_rays_brute_force']} | {r['shadow_rays_brute_force'] / max(r['shadow_rays'], 1):.1f}× | "
                         f"{r['rel_mse_vs_brute_force']:.5f} | {r['rel_mse_vs_cycles']:.4f} | "
                         f"{r['rel_mse_brute_force_vs_cycles']:.4f} | {r['flip_vs_cycles']:.3f} | "
                         f"{r['seconds_gpu']:.2f} | {r['seconds_cpu']:.2f} | "
                         f"{r['seconds_overlap']:.2f} | {r['seconds_total']:.2f} | {r['seconds_frame']:.1f} |")
        u, sm = res["unshadowed"], res["shadow_mapped"]
        lines += ["", f"Shadow-mapped (the default's VPLs, a {sm['resolution']}² cube shadow map each): relMSE vs Cycles "
                  f"{sm['rel_mse_vs_cycles']:.4f}, FLIP {sm['flip_vs_cycles']:.4f}, frame {sm['seconds_frame']:.1f} s "
                  f"(its VPL pass {sm['seconds_total']:.2f} s).",
                  "", f"Unshadowed (the default's VPLs): relMSE vs Cycles {u['rel_mse_vs_cycles']:.4f}, frame {u['seconds_frame']:.1f} s. "
                  f"The clamp removes {100 * next(r for r in res['runs'] if r['default'])['clamped_share']:.1f} % of the "
                  "default's potential.", "", "| variant of the default | relMSE vs Cycles | FLIP | shadow rays | frame s |",
                  "|---|---|---|---|---|"]
        for key, v in res["variants"].items():
            lines.append(f"| {key} | {v['rel_mse_vs_cycles']:.4f} | {v['flip_vs_cycles']:.4f} | {v['shadow_rays']} | "
                         f"{v['seconds_frame']:.1f} |")
        halton = [r for r in res["seeds"] if r["sampling"] == "halton"]
        lines += ["", "Target 1 at each seed (the default, Halton starts): the triage's relMSE vs Cycles against brute "
                  "force's at the same VPLs, and the shadow rays.", "",
                  "| seed | triage | brute force | above brute force | rays: triage / brute force | fewer |",
                  "|---|---|---|---|---|---|"]
        for r in halton:
            lines.append(f"| {r['seed']} | {r['rel_mse_vs_cycles']:.5f} | {r['rel_mse_brute_force_vs_cycles']:.5f} | "
                         f"{100 * (r['rel_mse_vs_cycles'] / r['rel_mse_brute_force_vs_cycles'] - 1):+.1f} % | "
                         f"{r['shadow_rays']} / {r['shadow_rays_brute_force']} | "
                         f"{r['shadow_rays_brute_force'] / max(r['shadow_rays'], 1):.1f}× |")
        lines += ["", "The default at other seeds (light paths from Halton points, and from random ones):", "",
                  "| starts | relMSE vs Cycles by seed | mean | FLIP mean | level (ours / Cycles) by seed |",
                  "|---|---|---|---|---|"]
        for sampling in ("halton", "random"):
            rows = [r for r in res["seeds"] if r["sampling"] == sampling]
            errors = " / ".join(f"{r['rel_mse_vs_cycles']:.4f}" for r in rows)
            levels = " / ".join(f"{r['level']:.3f}" for r in rows)
            lines.append(f"| {sampling} | {errors} | {np.mean([r['rel_mse_vs_cycles'] for r in rows]):.4f} | "
                         f"{np.mean([r['flip_vs_cycles'] for r in rows]):.3f} | {levels} |")
        c = res["combined"]
        lines += ["", f"Combined, full GI: before (no indirect light) relMSE {c['before']['rel_mse']:.4f}, FLIP "
                  f"{c['before']['flip']:.4f}; after {c['after']['rel_mse']:.4f}, FLIP {c['after']['flip']:.4f}.", ""]
        if "captures" in res:
            lines += ["| cube maps see | metals' Glossy Indirect relMSE | Combined relMSE | frame s | their VPL pass s |",
                      "|---|---|---|---|---|"]
            for key, v in res["captures"].items():
                lines.append(f"| {key} | {v['glossy_indirect_rel_mse']:.4f} | {v['combined_rel_mse']:.4f} | "
                             f"{v['seconds_frame']:.1f} | {v['seconds_captures_vpl']:.2f} |")
            lines.append("")
        lines += [f"Cycles (seconds up to {TIMED_SAMPLES} samples: the median of {TIMING_REPEATS} rounds, each "
                  f"rendering our frames and Cycles' once in a shuffled order, each after {TIMING_PAUSE:.0f} s idle; "
                  "ours for the FLIP match: the median of the same rounds):", "",
                  "| Cycles samples | seconds | relMSE | FLIP |", "|---|---|---|---|"]
        for row in res["cycles"]:
            lines.append(f"| {row['samples']} | {row['seconds']:.2f} | {row['rel_mse']:.4f} | {row['flip']:.4f} |")
        for key, what in (("flip_match", "the default (seed 0)"), ("flip_match_seeds", "the default's mean over seeds 0-3")):
            m = res.get(key)
            if m and m["cycles_samples"] is not None:
                lines += ["", f"FLIP match, {what}: FLIP {m['ours_flip']:.4f} in {m['ours_seconds']:.2f} s, at most "
                          f"Cycles' at {m['cycles_samples']} samples, which take {m['cycles_seconds']:.2f} s "
                          f"({'ours is faster' if m['faster'] else 'Cycles is faster'})."]
            elif m:
                first = res["cycles"][0]
                lines += ["", f"FLIP match, {what}: FLIP {m['ours_flip']:.4f} in {m['ours_seconds']:.2f} s; Cycles at "
                          f"{first['samples']} samples already has less ({first['flip']:.4f}, {first['seconds']:.2f} s): "
                          "no sample count matched."]
        if res.get("flip_by_count"):
            lines += ["", "FLIP match by VPL count (light paths, interleaved 6 × 6; frame: the median of the "
                      f"{TIMING_REPEATS} rounds): the most Cycles samples N whose FLIP is still at least ours, and "
                      "their seconds.", "",
                      "| light paths (VPLs) | FLIP, seed 0 | frame s | N | Cycles s | faster | FLIP, mean of "
                      "seeds 0-3 | N | Cycles s | faster |", "|---|---|---|---|---|---|---|---|---|---|"]
            cell = lambda m: (f"{m['cycles_samples']} | {m['cycles_seconds']:.2f} | {'yes' if m['faster'] else 'no'}"
                              if m["cycles_samples"] is not None else "— | — | no")
            for r in res["flip_by_count"]:
                m, ms = r["match"], r["match_seeds"]
                lines.append(f"| {r['vpl_count']} ({r['vpls']}){' (default)' if r is res['flip_by_count'][0] else ''} | "
                             f"{m['ours_flip']:.4f} | {m['ours_seconds']:.2f} | {cell(m)} | {ms['ours_flip']:.4f} | {cell(ms)} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer VPL counts")
    parser.add_argument("--scenes", nargs="*", default=list(SCENES))
    args = parser.parse_args(argv)
    results = [measure_scene(name, args.quick) for name in args.scenes]
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "vpl.json").write_text(json.dumps({"scenes": results}, indent=1))
    (RESULTS / "vpl.md").write_text(markdown(results))
    (RESULTS / "vpl.svg").write_text(plot(results))
    print(markdown(results))


if __name__ == "__main__":
    main()
