"""Accuracy and cost of the metal Fresnel models against the exact conductor Fresnel (docs/design.md, Method I).

For every preset metal (RGB n, k from `gi_addon.core.metals`) and every model in
`gi_addon.core.fresnel` it measures max and mean |F - F_exact| over theta in [0, 90] degrees
(9001 angles, uniform in theta), worst RGB channel, and the angle of the max; the cost of each model
relative to Schlick's, in the shader (`time_glsl`: the RGB vec3 functions evaluated 128 times a
pixel over a 1024^2 frame, best of interleaved rounds, the loop-and-fetch overhead of a trivial
expression subtracted) and in numpy; and how far per-channel exact Fresnel is from the spectrally integrated reflectance. Each
model is fed what a renderer would precompute once per material: Schlick F0 = exact(1, n, k);
F82-tint F0 = exact(1, n, k) and the tint that makes it exact at cos = 1/7 (so its B is that of
an exact match at 81.8 degrees; with that F0 it is the compensated Lazanyi model with alpha = 6,
and plain Schlick is plain Lazanyi: the table shows the identities); compensated Lazanyi its
coefficient a; fitted its `fit(n, k)` parameters. Run: `.venv/bin/python bench/fresnel.py`; writes
bench/results/fresnel.md and bench/results/fresnel.json.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from gi_addon.core import fresnel, metals  # noqa: E402

MODELS = ("exact", "schlick", "lazanyi", "lazanyi_compensated", "f82_tint", "fitted")
THETA_DEG = np.linspace(0.0, 90.0, 9001)
COS_THETA = np.cos(np.radians(THETA_DEG))
RESULTS = REPO / "bench" / "results"


def material_inputs(n, k):
    """What each model is given once per material, for RGB n, k of shape (3,)."""
    f0 = fresnel.f0_from_nk(n, k)
    tint = fresnel.exact(fresnel.F82_COS, n, k) / fresnel.schlick(fresnel.F82_COS, f0)
    return {
        "f0": f0,
        "tint": tint,
        "b": fresnel.f82_tint_b(f0, tint),
        "a": fresnel.lazanyi_compensation(n, k, 6.0),
        "params": fresnel.fit(n, k),
    }


def evaluate(model, cos_theta, n, k, m):
    if model == "exact":
        return fresnel.exact(cos_theta, n, k)
    if model == "schlick":
        return fresnel.schlick(cos_theta, m["f0"])
    if model == "lazanyi":
        return fresnel.lazanyi(cos_theta, n, k)
    if model == "lazanyi_compensated":
        return fresnel.lazanyi_compensated(cos_theta, n, k, 6.0, m["a"])
    if model == "f82_tint":
        return fresnel.f82_tint(cos_theta, m["f0"], m["tint"])
    if model == "fitted":
        return fresnel.fitted(cos_theta, m["params"])
    raise KeyError(model)


def accuracy():
    table = {model: {} for model in MODELS}
    inputs = {}
    for name in metals.PRESET_NAMES:
        n, k = metals.preset(name)
        m = material_inputs(n, k)
        inputs[name] = (n, k, m)
        reference = fresnel.exact(COS_THETA[:, None], n, k)
        for model in MODELS:
            error = np.abs(evaluate(model, COS_THETA[:, None], n, k, m) - reference)  # (angles, 3)
            worst_channel = int(np.argmax(error.max(axis=0)))
            at = int(np.argmax(error[:, worst_channel]))
            table[model][name] = {
                "max": float(error.max()),
                "mean": float(error.mean(axis=0).max()),
                "channel": "RGB"[worst_channel],
                "theta_deg": float(THETA_DEG[at]),
            }
    return table, inputs


# GLSL expressions over per-pixel inputs c (float) and vec3 material inputs, as a renderer calls them.
SHADER_EXPRESSIONS = {
    "exact": "fresnel_exact(c, n, k)",
    "schlick": "fresnel_schlick(c, f0)",
    "lazanyi": "fresnel_lazanyi(c, n, k)",
    "lazanyi_compensated": "fresnel_lazanyi_compensated(c, n, k, 6.0, a)",
    "f82_tint": "fresnel_f82(c, f0, b)",
    "fitted": "fresnel_fitted(c, f0, q1, q2, q3)",
}
OVERHEAD_EXPRESSION = "vec3(c)"


def shader_costs(inputs, iterations=128, size=(1024, 1024), repeats=3, rounds=5):
    from gpu_context import run_in_gpu_context
    from glsl_evaluate import time_glsl_in_context
    from gi_addon.gpu.shaders import load_glsl

    library = load_glsl("fresnel.glsl")
    rng = np.random.default_rng(1)
    count = 4096
    names = list(inputs)
    pick = rng.integers(0, len(names), count)

    def column(get):
        return np.stack([get(inputs[names[i]]) for i in pick]).astype(np.float32)

    arrays = {
        "c": rng.uniform(0.0, 1.0, count),
        "n": column(lambda x: x[0]), "k": column(lambda x: x[1]),
        "f0": column(lambda x: x[2]["f0"]), "a": column(lambda x: x[2]["a"]),
        "b": column(lambda x: x[2]["b"]),
        "q1": column(lambda x: x[2]["params"][:, 1]), "q2": column(lambda x: x[2]["params"][:, 2]),
        "q3": column(lambda x: x[2]["params"][:, 3]),
    }
    # fitted's own f0 is params[:, 0], not exact(1, n, k); the cost is the same either way.

    expressions = {"overhead": OVERHEAD_EXPRESSION, **SHADER_EXPRESSIONS}

    def run_all():
        # Interleaved rounds, best round kept: the CPU that llvmpipe runs on is shared with other
        # work, and slow outliers come from that, not from the shader. Only c varies per
        # evaluation: per-material inputs are constant, as uniforms are.
        seconds = {name: np.inf for name in expressions}
        for _ in range(rounds):
            for name, expression in expressions.items():
                seconds[name] = min(seconds[name], time_glsl_in_context(
                    library, expression, arrays, iterations, size, repeats, ("c",)))
        return seconds

    return run_in_gpu_context(run_all)


def numpy_costs(inputs, count=1_000_000, repeats=5):
    n, k, m = inputs["iron"]
    c = np.random.default_rng(2).uniform(0.0, 1.0, count)
    seconds = {}
    for model in MODELS:
        channel = {key: (v[0] if key != "params" else v[0]) for key, v in m.items()}
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            evaluate(model, c, n[0], k[0], channel)
            best = min(best, time.perf_counter() - start)
        seconds[model] = best
    return seconds


def main():
    started = time.perf_counter()
    table, inputs = accuracy()
    gpu_seconds = shader_costs(inputs)
    np_seconds = numpy_costs(inputs)
    overhead = gpu_seconds["overhead"]
    schlick_gpu = gpu_seconds["schlick"] - overhead
    spectral_error = {name: metals.rgb_model_error(name) for name in metals.PRESET_NAMES}

    result = {
        "models": {
            model: {
                "max_abs_error": {name: table[model][name]["max"] for name in metals.PRESET_NAMES},
                "mean_abs_error": {name: table[model][name]["mean"] for name in metals.PRESET_NAMES},
                "shader_cost_vs_schlick": (gpu_seconds[model] - overhead) / schlick_gpu,
                "numpy_cost_vs_schlick": np_seconds[model] / np_seconds["schlick"],
            }
            for model in MODELS
        },
        "spectral_vs_rgb_max_abs_error": spectral_error,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "fresnel.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")

    import gpu  # noqa: F401  (bpy is loaded by now; name the renderer the timings come from)
    renderer = _renderer()
    lines = [
        "# Fresnel models for metals: error against exact conductor Fresnel, and cost",
        "",
        "Written by `bench/fresnel.py`. Error: |F - F_exact| over theta in [0, 90] deg (9001 angles,",
        "uniform in theta), per-channel RGB n, k of the presets (`gi_addon.core.metals`); the cell is",
        "the worst channel's max, then (channel, angle of that max); mean is the worst channel's mean.",
        "Inputs per material: Schlick and F82 get F0 = exact(1, n, k); F82's edge tint is the one that",
        "makes it exact at cos = 1/7 (81.8 deg), so with that F0 it is compensated Lazanyi with",
        "alpha = 6, and Schlick with that F0 is Lazanyi: equal rows are identities, not copies.",
        "",
        "## Max |F - F_exact| (worst channel, angle of the max)",
        "",
        "| metal | " + " | ".join(MODELS) + " |",
        "|---|" + "---|" * len(MODELS),
    ]
    for name in metals.PRESET_NAMES:
        cells = [f"{table[m][name]['max']:.4f} ({table[m][name]['channel']}, {table[m][name]['theta_deg']:.1f}°)"
                 for m in MODELS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("| **worst** | " + " | ".join(
        f"**{max(table[m][x]['max'] for x in metals.PRESET_NAMES):.4f}**" for m in MODELS) + " |")
    lines += ["", "## Mean |F - F_exact| (worst channel)", "",
              "| metal | " + " | ".join(MODELS) + " |", "|---|" + "---|" * len(MODELS)]
    for name in metals.PRESET_NAMES:
        lines.append(f"| {name} | " + " | ".join(f"{table[m][name]['mean']:.5f}" for m in MODELS) + " |")
    lines += [
        "", "## Cost relative to Schlick", "",
        f"Shader: {renderer}; RGB (vec3) functions, 128 evaluations a pixel over 1024², best of 5",
        "interleaved rounds (median of 3 frames each), only cos theta varying (material inputs constant);",
        f"the loop/fetch overhead ({overhead * 1e3:.1f} ms, expression `{OVERHEAD_EXPRESSION}`) is",
        "subtracted before the ratio (the raw ratio includes it). Numpy: one channel, 10⁶ angles, best",
        "of 5, material constants precomputed.",
        "",
        "| model | shader ms | shader vs Schlick | raw shader vs Schlick | numpy ms | numpy vs Schlick |",
        "|---|---|---|---|---|---|",
    ]
    for model in MODELS:
        lines.append(
            f"| {model} | {gpu_seconds[model] * 1e3:.1f} | "
            f"{(gpu_seconds[model] - overhead) / schlick_gpu:.2f} | "
            f"{gpu_seconds[model] / gpu_seconds['schlick']:.2f} | {np_seconds[model] * 1e3:.1f} | "
            f"{np_seconds[model] / np_seconds['schlick']:.2f} |")
    lines += [
        "", "## Per-channel RGB Fresnel against the spectral result", "",
        "Max over theta and channels of |F_spectral - exact(theta, n_rgb, k_rgb)|, F_spectral the",
        "CIE 1931 integral of spectral F (`gi_addon.core.spectral`).", "",
        "| metal | max abs error |", "|---|---|",
    ]
    for name in metals.PRESET_NAMES:
        lines.append(f"| {name} | {spectral_error[name]:.4f} |")
    lines += ["", "## Per-material inputs", "",
              "| metal | n (RGB) | k (RGB) | F0 | F82 tint (exact at 81.8°) | fitted (f0, q1, q2, q3) per channel |",
              "|---|---|---|---|---|---|"]
    for name in metals.PRESET_NAMES:
        n, k, m = inputs[name]
        fmt = lambda v: ", ".join(f"{x:.4f}" for x in v)  # noqa: E731
        params = "; ".join("(" + ", ".join(f"{x:.4g}" for x in p) + ")" for p in m["params"])
        lines.append(f"| {name} | {fmt(n)} | {fmt(k)} | {fmt(m['f0'])} | {fmt(m['tint'])} | {params} |")
    lines += ["", f"Benchmark wall time {time.perf_counter() - started:.1f} s.", ""]
    (RESULTS / "fresnel.md").write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))


def _renderer():
    from gpu_context import run_in_gpu_context
    import gpu

    return run_in_gpu_context(lambda: f"{gpu.platform.renderer_get()} / {gpu.platform.version_get()}")


if __name__ == "__main__":
    main()
