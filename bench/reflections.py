"""Mirror reflections on cornell_metals: the four cube-map searches against exact rays and Cycles (issue #4).

For every search setting (classic; parallax, one guess; iteration with 1, 2, 4, 8, 16 steps;
linear + secant with (MAX linear, secant) = (6, 1), (12, 2), (24, 4) the default, (48, 8)) at
160×120:

* against exact: `tests/mirror_measure.measure` shades the camera's samples once (one sample
  a pixel) and runs each search's mirror pass on the same cube maps (captured with the default
  search), next to the exact mirror term (BVHTree rays, hits shaded by the same GPU shading).
  relMSE and FLIP (the FLIP map averaged over the reflective samples, images zero elsewhere)
  of the mirror term reflectance × radiance on the reflective samples. A second measurement
  per setting captures the cube maps with that setting (so the second round sees the first
  round's mirrors through it): ms per capture, and the same relMSE against its own exact;
* against Cycles: our full Combined (preview preset with that search: preset CUSTOM) against
  Cycles' Combined at CYCLES_SAMPLES spp, relMSE and FLIP over the pixels whose Cycles Object
  Index is 1 or 2 (gold and silver spheres; the copper cube is rough and gets no cube map);
* cost: the engine's frame time (timings["total"], best of FRAME_REPEATS after a warm-up, the
  capture cache cleared before each) and the mirror pass alone.

Also the same figures with the mirror bounces at 0 (no cube maps: metals reflect only the black
world), as context. Our GPU passes run on whatever machine runs this (llvmpipe on CPU-only
machines): read the timings as ratios to Cycles measured in the same run. The script checks the
issue's claims (linear + secant at its default at least 5× more accurate than classic; error
falling with steps within 20 % noise) and writes bench/results/reflections.md, .json and .svg.

Run: .venv/bin/python bench/reflections.py
"""
from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402,F401
import numpy as np  # noqa: E402

from cycles_render import render_cycles  # noqa: E402
from engine_render import open_sample, render_passes  # noqa: E402
from gi_addon import engine  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402
from gi_addon.core import reflections as refl  # noqa: E402
from gi_addon.core.quality import Quality  # noqa: E402
from helpers import ensure_engine_registered  # noqa: E402
from mirror_measure import (HIGHLIGHT, Setting, export_sample, measure,  # noqa: E402
                            rel_mse_without_highlights)

SCENE = "cornell_metals"
SIZE = (160, 120)
CYCLES_SAMPLES = 4096            # the reference; CYCLES_CHECK_SAMPLES only gauges its noise
CYCLES_CHECK_SAMPLES = 1024
REFLECTIVE_INDICES = (1, 2)      # GoldSphere, SilverSphere; CopperCube (3) is rough
FRAME_REPEATS = 3
MEASURE_ROUNDS = 3               # mirror-pass timing: min over rounds × repeats
RESULTS = ROOT / "bench" / "results"

SETTINGS = ([Setting("classic"), Setting("parallax")]
            + [Setting("iteration", n) for n in (1, 2, 4, 8, 16)]
            + [Setting("linear_secant", n, s) for n, s in ((6, 1), (12, 2), (24, 4), (48, 8))])
DEFAULT = Setting("linear_secant", Quality().search_steps, Quality().secant_steps)
GROWTH_TOLERANCE = 1.2           # "falls with steps within noise": next ≤ 1.2 × previous
CLAIM_FACTOR = 5.0               # default linear + secant vs classic


def _renderer_name() -> str:
    from gpu_context import run_in_gpu_context

    def name():
        import gpu
        return f"{gpu.platform.renderer_get()} / {gpu.platform.version_get()}"
    return run_in_gpu_context(name)


def _masked(image, mask):
    out = np.zeros(mask.shape + (3,))
    out[mask] = np.asarray(image, dtype=np.float64)[..., :3][mask]
    return out


def vs_exact(m, image) -> tuple[float, float]:
    """relMSE and FLIP of a mirror term against the exact one, on the reflective samples."""
    a, b = _masked(image, m.mask), _masked(m.exact, m.mask)
    return rel_mse(a, b, m.mask), flip_ldr(a, b, mask=m.mask)


def by_object(scene, m, image) -> dict:
    ids = np.rint(m.samples["g_geometric"][..., 3]).astype(int) - 1
    out = {}
    for i, obj in enumerate(scene.objects):
        sel = m.mask & (ids == i)
        if sel.any():
            out[obj.name] = rel_mse(image, m.exact, sel)
    return out


def cycles_reference():
    """{samples: passes} at CYCLES_CHECK_SAMPLES and CYCLES_SAMPLES, and under "direct_diffuse"
    Cycles at CYCLES_CHECK_SAMPLES without diffuse bounces (what the walls look like to us)."""
    refs = {}
    for key, samples, diffuse_bounces in ((CYCLES_CHECK_SAMPLES, CYCLES_CHECK_SAMPLES, None),
                                          (CYCLES_SAMPLES, CYCLES_SAMPLES, None),
                                          ("direct_diffuse", CYCLES_CHECK_SAMPLES, 0)):
        scene = open_sample(SCENE)
        if diffuse_bounces is not None:
            scene.cycles.diffuse_bounces = diffuse_bounces
        ref = render_cycles(scene, samples, os.path.join(tempfile.gettempdir(), f"bench_reflections_{key}.exr"),
                            passes=["Object Index"], resolution=SIZE, resolution_percentage=100)
        print(f"Cycles {key}, {samples} spp: {ref['_render_seconds']:.1f} s", flush=True)
        refs[key] = ref
    return refs


def _configure(scene, setting: Setting | None):
    """Preset CUSTOM (its knobs default to the preview preset's) with one search setting;
    None: no mirror bounces (no cube maps)."""
    g = scene.gi_addon
    g.preset = 'CUSTOM'
    g.reflection_bounces = Quality().reflection_bounces
    g.reflection_method, g.search_steps, g.secant_steps = (
        DEFAULT.method, DEFAULT.steps, DEFAULT.secant_steps)
    if setting is None:
        g.reflection_bounces = 0
        return
    g.reflection_method = setting.method
    g.search_steps, g.secant_steps = setting.steps, setting.secant_steps


def render_frames(reference, direct_diffuse, mask):
    """Full frames per setting: frame ms (best of FRAME_REPEATS rounds over all settings, so a
    busy spell on the shared machine does not hit one setting only) and error against Cycles."""
    scene = open_sample(SCENE)
    _configure(scene, DEFAULT)
    custom = scene.gi_addon.quality()
    # mirror_roughness comes back through a float32 property (0.1 → 0.10000000149).
    assert custom.with_(mirror_roughness=round(custom.mirror_roughness, 6)) == Quality(), \
        f"preset CUSTOM with the default search should equal the preview preset: {custom}"
    render_passes(scene, *SIZE)                     # warm-up: shader compilation
    ref = reference["Combined"][..., :3]
    ref_direct = direct_diffuse["Combined"][..., :3]
    best, combined = {}, {}
    for _ in range(FRAME_REPEATS):
        for setting in SETTINGS + [None]:
            label = setting.label if setting else "no cube maps"
            _configure(scene, setting)
            engine._FRAME_CACHE.clear()
            combined[label] = render_passes(scene, *SIZE)["Combined"][..., :3]
            best[label] = min(best.get(label, math.inf), engine.last_render["timings"]["total"])
    frames = {}
    for label, ours in combined.items():
        frames[label] = {
            "ms_per_frame": 1e3 * best[label],
            "flip_vs_cycles": flip_ldr(ours, ref, mask=mask),
            "rel_mse_vs_cycles": rel_mse(ours, ref, mask),
            "flip_vs_cycles_whole_image": flip_ldr(ours, ref),
            "flip_vs_cycles_no_indirect_diffuse": flip_ldr(ours, ref_direct, mask=mask),
            "rel_mse_vs_cycles_no_indirect_diffuse": rel_mse(ours, ref_direct, mask),
        }
        print(label, frames[label], flush=True)
    return frames


CUBE_RESOLUTIONS = (32, 64, 128, 256, 512)
BOUNCES = (1, 2, 3, 4)


def knob_sweep(exported, direct_diffuse, mask) -> dict:
    """The default search's other knobs: the cube resolution (against exact: what the map's
    texels cost) and the mirror bounces (against Cycles without diffuse bounces, whose glossy
    paths go on: what a round adds), with their capture and frame times."""
    resolutions = []
    for size in CUBE_RESOLUTIONS:
        q = Quality(cube_resolution=size)
        runs = [measure(exported, q, [DEFAULT], exact=(i == 0)) for i in range(2)]
        rel, flip = vs_exact(runs[0], runs[0].gpu[DEFAULT.label])
        robust, left_out = rel_mse_without_highlights(runs[0], runs[0].gpu[DEFAULT.label])
        resolutions.append({"cube_resolution": size, "rel_mse_vs_exact": rel, "flip_vs_exact": flip,
                            "rel_mse_vs_exact_without_highlights": robust,
                            "highlight_samples_left_out": left_out,
                            "ms_per_capture": min(r.capture_ms for r in runs)})
        print("cube", resolutions[-1], flush=True)
    scene = open_sample(SCENE)
    _configure(scene, DEFAULT)
    ref = direct_diffuse["Combined"][..., :3]
    bounces = []
    for b in BOUNCES:
        scene.gi_addon.reflection_bounces = b
        best = math.inf
        for _ in range(2):
            engine._FRAME_CACHE.clear()
            ours = render_passes(scene, *SIZE)["Combined"][..., :3]
            best = min(best, engine.last_render["timings"]["total"])
        bounces.append({"reflection_bounces": b, "capture_rounds": engine.last_render["plan"]["capture_rounds"],
                        "rel_mse_vs_cycles_no_indirect_diffuse": rel_mse(ours, ref, mask),
                        "flip_vs_cycles_no_indirect_diffuse": flip_ldr(ours, ref, mask=mask),
                        "ms_per_frame": 1e3 * best})
        print("bounces", bounces[-1], flush=True)
    return {"cube_resolution": resolutions, "reflection_bounces": bounces}


def main():
    started = time.perf_counter()
    ensure_engine_registered()
    renderer = _renderer_name()

    refs = cycles_reference()
    reference = refs[CYCLES_SAMPLES]
    cycles_s = reference["_render_seconds"]
    index = np.rint(reference["Object Index"][..., 0]).astype(int)
    cycles_mask = np.isin(index, REFLECTIVE_INDICES)
    noise = {"rel_mse": rel_mse(refs[CYCLES_CHECK_SAMPLES]["Combined"], reference["Combined"], cycles_mask),
             "flip": flip_ldr(refs[CYCLES_CHECK_SAMPLES]["Combined"], reference["Combined"], mask=cycles_mask)}

    # Against exact, all searches on the same cube maps (captured with the default search).
    exported = export_sample(SCENE, *SIZE)
    shared, pass_ms = None, {}
    for r in range(MEASURE_ROUNDS):
        m = measure(exported, Quality(), SETTINGS, exact=(r == 0), repeats=3)
        if shared is None:
            shared = m
        for label, ms in m.pass_ms.items():
            pass_ms[label] = min(pass_ms.get(label, math.inf), ms)
    assert shared.mask.any(), "no reflective samples"

    # Per setting, captures made with that setting: capture cost and its own exact.
    own = {}
    for s in SETTINGS:
        runs = [measure(exported, Quality(), [s], exact=(i == 0), capture_settings=s) for i in range(2)]
        own[s.label] = {"ms_per_capture": min(x.capture_ms for x in runs),
                        "rounds": runs[0].rounds,
                        "rel_mse": vs_exact(runs[0], runs[0].gpu[s.label])[0]}

    frames = render_frames(reference, refs["direct_diffuse"], cycles_mask)
    knobs = knob_sweep(exported, refs["direct_diffuse"], cycles_mask)

    methods = []
    for s in SETTINGS:
        rel, flip = vs_exact(shared, shared.gpu[s.label])
        robust, left_out = rel_mse_without_highlights(shared, shared.gpu[s.label])
        f = frames[s.label]
        entry = {
            "method": s.method, "steps": s.steps, "default": s == DEFAULT,
            "rel_mse_vs_exact": rel, "flip_vs_exact": flip,
            "flip_vs_cycles": f["flip_vs_cycles"],
            "ms_per_frame": f["ms_per_frame"], "ms_per_capture": own[s.label]["ms_per_capture"],
            "label": s.label,
            "rel_mse_vs_cycles": f["rel_mse_vs_cycles"],
            "flip_vs_cycles_whole_image": f["flip_vs_cycles_whole_image"],
            "rel_mse_vs_cycles_no_indirect_diffuse": f["rel_mse_vs_cycles_no_indirect_diffuse"],
            "flip_vs_cycles_no_indirect_diffuse": f["flip_vs_cycles_no_indirect_diffuse"],
            "mirror_pass_ms": pass_ms[s.label],
            "speedup_vs_cycles": cycles_s / (f["ms_per_frame"] / 1e3),
            "rel_mse_vs_exact_own_captures": own[s.label]["rel_mse"],
            "rel_mse_vs_exact_by_object": by_object(exported, shared, shared.gpu[s.label]),
            "rel_mse_gpu_vs_numpy_twin": rel_mse(shared.gpu[s.label], shared.twin[s.label], shared.mask),
            "rel_mse_vs_exact_without_highlights": robust,
            "highlight_samples_left_out": left_out,
        }
        if s.method == "linear_secant":
            entry["secant_steps"] = s.secant_steps
            entry["min_steps"] = refl.min_linear_steps(s.steps)
        if s.method == "parallax":
            entry["note"] = "one guess (steps not used)"
        methods.append(entry)

    none_rel, none_flip = vs_exact(shared, np.zeros_like(shared.exact))
    f = frames["no cube maps"]
    no_cube_maps = {"reflection_bounces": 0, "rel_mse_vs_exact": none_rel, "flip_vs_exact": none_flip,
                    "flip_vs_cycles": f["flip_vs_cycles"], "rel_mse_vs_cycles": f["rel_mse_vs_cycles"],
                    "flip_vs_cycles_whole_image": f["flip_vs_cycles_whole_image"],
                    "rel_mse_vs_cycles_no_indirect_diffuse": f["rel_mse_vs_cycles_no_indirect_diffuse"],
                    "flip_vs_cycles_no_indirect_diffuse": f["flip_vs_cycles_no_indirect_diffuse"],
                    "ms_per_frame": f["ms_per_frame"],
                    "speedup_vs_cycles": cycles_s / (f["ms_per_frame"] / 1e3),
                    "note": "mirror term = the black world: 0; vs exact computed as zero"}

    claims = check_claims(methods)
    result = {
        "scene": SCENE,
        "methods": methods,
        "no_cube_maps": no_cube_maps,
        "knobs": knobs,
        "resolution": list(SIZE),
        "shading_samples_per_pixel_vs_exact": 1,
        "reflective_samples": int(shared.mask.sum()),
        "reflective_pixels_cycles": int(cycles_mask.sum()),
        "capture_rounds": shared.rounds,
        "cycles_samples": CYCLES_SAMPLES,
        "cycles_seconds": cycles_s,
        "cycles_check_samples": CYCLES_CHECK_SAMPLES,
        "cycles_check_seconds": refs[CYCLES_CHECK_SAMPLES]["_render_seconds"],
        "cycles_check_vs_reference": noise,
        "cycles_no_indirect_diffuse": {"samples": CYCLES_CHECK_SAMPLES, "diffuse_bounces": 0,
                                       "seconds": refs["direct_diffuse"]["_render_seconds"]},
        "gpu_renderer": renderer,
        "machine": "llvmpipe on 2 CPU cores (shared); timings are ratios against Cycles in the same run",
        "claims": claims,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    result["wall_seconds"] = time.perf_counter() - started
    (RESULTS / "reflections.json").write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    svg = plot(methods, no_cube_maps)
    ET.fromstring(svg)                               # valid XML, or this raises
    (RESULTS / "reflections.svg").write_text(svg, encoding="utf-8")
    md = markdown(result, result["wall_seconds"])
    (RESULTS / "reflections.md").write_text(md, encoding="utf-8")
    print(md)
    failed = [c for c in claims if not c["holds"]]
    assert not failed, "claims do not hold: " + "; ".join(c["claim"] + ": " + c["detail"] for c in failed)


def check_claims(methods) -> list[dict]:
    by_label = {m["label"]: m for m in methods}
    classic = by_label["classic"]["rel_mse_vs_exact"]
    default = by_label[DEFAULT.label]["rel_mse_vs_exact"]
    claims = [{"claim": f"linear_secant {DEFAULT.steps}/{DEFAULT.secant_steps} at least "
                        f"{CLAIM_FACTOR:g}× more accurate (relMSE vs exact) than classic",
               "holds": classic >= CLAIM_FACTOR * default,
               "detail": f"classic {classic:.4g} / default {default:.4g} = {classic / default:.1f}×"}]
    for method in ("iteration", "linear_secant"):
        seq = [m for m in methods if m["method"] == method]
        values = [m["rel_mse_vs_exact"] for m in seq]
        worst = max(b / a for a, b in zip(values, values[1:]))
        claims.append({
            "claim": f"{method}: error falls with steps within noise "
                     f"(each next relMSE ≤ {GROWTH_TOLERANCE:g} × the previous)",
            "holds": worst <= GROWTH_TOLERANCE,
            "detail": " → ".join(f"{m['label'].split()[-1]}: {m['rel_mse_vs_exact']:.4g}" for m in seq)
                      + f" (largest next/previous {worst:.2f})"})
    for c in claims:
        print(("HOLDS  " if c["holds"] else "FAILS  ") + c["claim"] + " — " + c["detail"], flush=True)
    return claims


# -- the plot --------------------------------------------------------------------------------------

COLOURS = {"classic": "#d62728", "parallax": "#ff7f0e", "iteration": "#1f77b4",
           "linear_secant": "#2ca02c"}


def _esc(text) -> str:
    return str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def plot(methods, no_cube_maps, width=720, height=420) -> str:
    """relMSE vs exact (log y) per setting (x: the settings in order, frame ms under each)."""
    left, right, top, bottom = 70, 20, 40, 100
    pw, ph = width - left - right, height - top - bottom
    values = [m["rel_mse_vs_exact"] for m in methods]
    extra = no_cube_maps["rel_mse_vs_exact"]
    everything = values + ([extra] if extra > 0 else [])
    lo = 10 ** math.floor(math.log10(min(everything)))
    hi = 10 ** math.ceil(math.log10(max(everything)))
    n = len(methods)

    def x(i):
        return left + (i + 0.5) * pw / n

    def y(v):
        return top + ph * (math.log10(hi) - math.log10(v)) / (math.log10(hi) - math.log10(lo))

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">',
           f'<rect x="0" y="0" width="{width}" height="{height}" fill="white"/>',
           f'<text x="{width / 2}" y="20" text-anchor="middle" font-size="14">'
           f'{_esc(SCENE)}: mirror term vs exact rays, {SIZE[0]}×{SIZE[1]}</text>']
    decade = lo
    while decade <= hi * 1.0001:
        yy = y(decade)
        out.append(f'<line x1="{left}" y1="{yy:.1f}" x2="{left + pw}" y2="{yy:.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{left - 6}" y="{yy + 4:.1f}" text-anchor="end">{decade:g}</text>')
        for k in range(2, 10):
            v = decade * k
            if v < hi:
                out.append(f'<line x1="{left}" y1="{y(v):.1f}" x2="{left + 4}" y2="{y(v):.1f}" stroke="#888"/>')
        decade *= 10
    out.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="black"/>')
    if extra > 0:
        ye = y(extra)
        out.append(f'<line x1="{left}" y1="{ye:.1f}" x2="{left + pw}" y2="{ye:.1f}" stroke="#555" '
                   f'stroke-dasharray="5,4"/>')
        out.append(f'<text x="{left + pw - 4}" y="{ye - 4:.1f}" text-anchor="end" fill="#555">'
                   f'no cube maps (black world only)</text>')
    for i, m in enumerate(methods):
        xx = x(i)
        if m["method"] in ("classic", "parallax"):
            tick = m["method"]
        else:
            tick = m["label"].split()[-1]           # "4", "24/4"
        out.append(f'<line x1="{xx:.1f}" y1="{top + ph}" x2="{xx:.1f}" y2="{top + ph + 4}" stroke="black"/>')
        out.append(f'<text x="{xx:.1f}" y="{top + ph + 16}" text-anchor="middle" '
                   f'fill="{COLOURS[m["method"]]}">{_esc(tick)}</text>')
        out.append(f'<text x="{xx:.1f}" y="{top + ph + 30}" text-anchor="middle" fill="#555">'
                   f'{m["ms_per_frame"]:.0f} ms</text>')
    for method, title in (("iteration", "iteration steps"), ("linear_secant", "linear/secant steps")):
        idx = [i for i, m in enumerate(methods) if m["method"] == method]
        if idx:
            out.append(f'<text x="{(x(idx[0]) + x(idx[-1])) / 2:.1f}" y="{top + ph + 44}" '
                       f'text-anchor="middle" fill="{COLOURS[method]}">{title}</text>')
    for method, colour in COLOURS.items():
        pts = [(x(i), y(m["rel_mse_vs_exact"]), m) for i, m in enumerate(methods) if m["method"] == method]
        if len(pts) > 1:
            path = " ".join(f"{px:.1f},{py:.1f}" for px, py, _ in pts)
            out.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"/>')
        for px, py, m in pts:
            shape = (f'<rect x="{px - 5:.1f}" y="{py - 5:.1f}" width="10" height="10" fill="{colour}"/>'
                     if m["default"] else f'<circle cx="{px:.1f}" cy="{py:.1f}" r="4" fill="{colour}"/>')
            out.append(shape)
            out.append(f'<text x="{px:.1f}" y="{py - 9:.1f}" text-anchor="middle">'
                       f'{m["rel_mse_vs_exact"]:.3g}</text>')
    out.append(f'<text x="{left + pw / 2}" y="{height - 32}" text-anchor="middle">'
               'search setting (full engine frame time below each, llvmpipe: compare as ratios)</text>')
    out.append(f'<text x="18" y="{top + ph / 2}" text-anchor="middle" '
               f'transform="rotate(-90 18 {top + ph / 2})">relMSE vs exact (log)</text>')
    lx, ly = left + 10, height - 14
    for method, colour in COLOURS.items():
        out.append(f'<circle cx="{lx}" cy="{ly - 4}" r="4" fill="{colour}"/>')
        out.append(f'<text x="{lx + 8}" y="{ly}">{_esc(method)}</text>')
        lx += 30 + 7 * len(method)
    out.append(f'<rect x="{lx - 5}" y="{ly - 9}" width="10" height="10" fill="#2ca02c"/>')
    out.append(f'<text x="{lx + 8}" y="{ly}">default</text>')
    out.append('</svg>')
    return "\n".join(out) + "\n"


# -- the report ------------------------------------------------------------------------------------

def markdown(result, wall_s) -> str:
    w, h = result["resolution"]
    cs = result["cycles_samples"]
    lines = [
        "# Mirror reflections: cube-map searches against exact rays and Cycles",
        "",
        f"Written by `bench/reflections.py` for `{result['scene']}` (2 m Cornell box, open front, black",
        "world, one 30 W area light; gold sphere roughness 0.02, silver sphere 0, copper cube 0.4 — rough,",
        f"no cube map). {w}×{h}. GPU: {result['gpu_renderer']} — llvmpipe on 2 CPU cores, shared with other",
        "work: timings are CPU timings, read them as ratios against Cycles measured in the same run.",
        "",
        f"* **vs exact**: the mirror term (reflectance × radiance found by the search) on the "
        f"{result['reflective_samples']} reflective samples",
        "  (one shading sample a pixel), against the same term with exact BVHTree rays whose hits are",
        "  shaded by the same GPU shading; every search on the same cube maps (captured with the default",
        "  search, "
        f"{result['capture_rounds']} rounds). FLIP: images zero off the mirrors, FLIP map averaged over them.",
        f"* **vs Cycles**: our full Combined (preview preset with that search) against Cycles CPU at {cs} spp",
        f"  ({result['cycles_seconds']:.1f} s), over the {result['reflective_pixels_cycles']} pixels whose "
        "Object Index is 1 or 2 (gold, silver).",
        f"  Cycles' own noise there: {result['cycles_check_samples']} spp against {cs} spp gives relMSE "
        f"{result['cycles_check_vs_reference']['rel_mse']:.2g}, FLIP {result['cycles_check_vs_reference']['flip']:.3f}.",
        "* **cost**: engine frame time (stage timings' total, best of 2, capture cache cleared), cube-map",
        "  capture time (six faces, captured with that search), the mirror pass alone as timed by",
        "  `measure` (it includes the G-buffer raster and read-back at this size, so it hides the search).",
        "",
        "| setting | relMSE vs exact | relMSE vs exact, no highlights | FLIP vs exact | relMSE vs Cycles | "
        "FLIP vs Cycles | frame ms | capture ms | mirror pass ms | speed-up vs Cycles |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in result["methods"]:
        name = f"**{m['label']}** (default)" if m["default"] else m["label"]
        if m["method"] == "parallax":
            name += " (one guess)"
        lines.append(
            f"| {name} | {m['rel_mse_vs_exact']:.4f} | {m['rel_mse_vs_exact_without_highlights']:.4f} | "
            f"{m['flip_vs_exact']:.4f} | "
            f"{m['rel_mse_vs_cycles']:.4f} | {m['flip_vs_cycles']:.4f} | {m['ms_per_frame']:.0f} | "
            f"{m['ms_per_capture']:.0f} | {m['mirror_pass_ms']:.1f} | {m['speedup_vs_cycles']:.0f}× |")
    n = result["no_cube_maps"]
    lines.append(f"| no cube maps (bounces 0) | {n['rel_mse_vs_exact']:.4f} | – | {n['flip_vs_exact']:.4f} | "
                 f"{n['rel_mse_vs_cycles']:.4f} | {n['flip_vs_cycles']:.4f} | {n['ms_per_frame']:.0f} | – | – | "
                 f"{n['speedup_vs_cycles']:.0f}× |")
    objects = list(result["methods"][0]["rel_mse_vs_exact_by_object"])
    lines += ["", "More: relMSE vs exact per object; vs exact with the cube maps captured by the setting "
              "itself (against its own exact); the GLSL mirror pass against its numpy twin (relMSE);",
              f"and against Cycles at {result['cycles_no_indirect_diffuse']['samples']} spp with no "
              "diffuse bounces (the light our engine has: walls lit directly only), on gold and silver.", "",
              "| setting | " + " | ".join(f"vs exact, {o}" for o in objects) +
              " | vs own exact | GLSL vs twin | relMSE vs Cycles, no ind. diffuse | "
              "FLIP vs Cycles, no ind. diffuse |",
              "|---|" + "---|" * (len(objects) + 4)]
    for m in result["methods"]:
        lines.append(f"| {m['label']} | " + " | ".join(f"{v:.4f}" for v in m["rel_mse_vs_exact_by_object"].values())
                     + f" | {m['rel_mse_vs_exact_own_captures']:.4f} | {m['rel_mse_gpu_vs_numpy_twin']:.1e} | "
                     f"{m['rel_mse_vs_cycles_no_indirect_diffuse']:.4f} | {m['flip_vs_cycles_no_indirect_diffuse']:.4f} |")
    lines.append(f"| no cube maps | " + " | ".join("–" for _ in objects) + " | – | – | "
                 f"{n['rel_mse_vs_cycles_no_indirect_diffuse']:.4f} | {n['flip_vs_cycles_no_indirect_diffuse']:.4f} |")
    k = result["knobs"]
    lines += ["", "## The other knobs, with the default search", "",
              "Cube resolution (texels per face side), against exact; capture time per cube map:", "",
              "| cube resolution | relMSE vs exact | relMSE, highlights left out (samples) | FLIP vs exact | capture ms |",
              "|---|---|---|---|---|"]
    lines += [f"| {r['cube_resolution']} | {r['rel_mse_vs_exact']:.4f} | "
              f"{r['rel_mse_vs_exact_without_highlights']:.4f} ({r['highlight_samples_left_out']}) | "
              f"{r['flip_vs_exact']:.4f} | {r['ms_per_capture']:.0f} |" for r in k["cube_resolution"]]
    lines += ["", "A light's highlight seen in a mirror seen in a mirror (the area light in silver, in gold)",
              "covers a texel or two: whether a search lands on it swings relMSE by orders of magnitude",
              "(radiance 38 against 0.5), so relMSE is also given without the samples where either side",
              f"exceeds {HIGHLIGHT:g}; FLIP, which clips at 1, needs no such care. From 128 texels on, relMSE",
              "is set by a handful of silhouette samples (one ray, exactly at the edge of a sphere's reflection",
              "or of the open front, against a texel's worth of surface: the six worst samples hold 60–80 % of",
              "the sum), so it no longer falls; FLIP goes on falling with the resolution."]
    lines += ["", "Mirror bounces (capture rounds), against Cycles without diffuse bounces (its glossy",
              "paths continue, so mirrors in mirrors are there), on gold and silver; frame time:", "",
              "| bounces | rounds | relMSE vs Cycles, no ind. diffuse | FLIP | frame ms |", "|---|---|---|---|---|"]
    lines += [f"| {b['reflection_bounces']} | {b['capture_rounds']} | "
              f"{b['rel_mse_vs_cycles_no_indirect_diffuse']:.4f} | {b['flip_vs_cycles_no_indirect_diffuse']:.4f} | "
              f"{b['ms_per_frame']:.0f} |" for b in k["reflection_bounces"]]
    default = next(m for m in result["methods"] if m["default"])
    frame_ms = [m["ms_per_frame"] for m in result["methods"]]
    lines += ["", "## Claims (issue #4)", ""]
    for c in result["claims"]:
        lines.append(f"* {'holds' if c['holds'] else '**FAILS**'}: {c['claim']} — {c['detail']}")
    lines += [
        "", "## Notes", "",
        "* Against Cycles the error is dominated by light we do not have yet: the engine has no indirect",
        "  diffuse light, so the walls seen in the mirrors are darker than in Cycles, whatever the search.",
        f"  The default's relMSE on the mirrors is {default['rel_mse_vs_cycles']:.3f} against full Cycles but "
        f"{default['rel_mse_vs_cycles_no_indirect_diffuse']:.3f} against",
        "  Cycles without diffuse bounces. The searches differ far less against Cycles than against",
        "  exact rays, which isolate the search.",
        "* Gold's roughness 0.02 is under the mirror threshold (0.1) and is reflected as a sharp mirror;",
        "  Cycles blurs it slightly.",
        f"* Frame times ({min(frame_ms):.0f}–{max(frame_ms):.0f} ms over the searches, best of "
        f"{FRAME_REPEATS} interleaved rounds) differ by no more",
        "  than this shared machine's noise: the frame is shadows, four cube-map captures (2 mirrors × 2",
        f"  rounds), shading and film; without cube maps it takes {n['ms_per_frame']:.0f} ms. The mirror pass "
        "timings are flat for",
        f"  the same reason (the search runs on {100 * result['reflective_samples'] / (w * h):.0f} % "
        "of the pixels, under the G-buffer and read-back).",
        "* Plot: `reflections.svg` (relMSE vs exact per setting, log axis).",
        "",
        f"Benchmark wall time {wall_s:.0f} s.", "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    if "--markdown" in sys.argv:     # rewrite the .md from the .json, no measuring
        saved = json.loads((RESULTS / "reflections.json").read_text(encoding="utf-8"))
        (RESULTS / "reflections.md").write_text(markdown(saved, saved.get("wall_seconds", 0.0)),
                                                encoding="utf-8")
    else:
        main()
