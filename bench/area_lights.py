"""An area light's glossy highlight (core/glossy_lights.py emitter_glossy, the twin of
direct.glsl's) against its exact value, over random rectangles and ellipses, places, lobes and
views.

300 cases drawn with a fixed seed: rectangles and ellipses (one in two) 0.1 to 6.3 m across at
0.2 to 5 m above a floor point, 4 m around it, facing it at random tilts; roughness 0.1 to 1;
views from n·v 0.05 to 1 at any azimuth. The exact value, L ∫ D G2 / (4 n·v) dl over the light, is estimated from 300 000
lobe samples (half vectors drawn from D(h)(n·h), each direction looked up on the light: B where
it hits), 1e-3 of the albedo or better. Per engine: the error's median and 90th percentile
relative to the exact value (cases whose value is above 0.01), and its largest share of the lobe's
albedo; for all cases, those at n·v < 0.3, and the others.

    .venv/bin/python bench/rectangle_lights.py [--before PATH]

`--before PATH`: the same cases with an older checkout's twins (its gi_addon, in a second process).
Writes bench/results/area_lights.{md,json}.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = 300
SEED = 11


def errors(engine_root: Path) -> list[dict]:
    """Each case's error with the twins of the checkout at engine_root (imported in this process)."""
    sys.path.insert(0, str(engine_root))
    import numpy as np
    from gi_addon.core import brdf, glossy_lights, lights
    z = np.array([0.0, 0.0, 1.0])
    xi = np.random.default_rng(0).uniform(size=(300_000, 2))
    rng = np.random.default_rng(SEED)
    out = []
    while len(out) < CASES:
        size_u, size_v = 10 ** rng.uniform(-1.0, 0.8, 2)
        height = 10 ** rng.uniform(-0.7, 0.7)
        position = np.array([rng.uniform(-2.0, 2.0), rng.uniform(-1.0, 4.0), height])
        towards = -position / np.linalg.norm(position)
        facing = towards + rng.normal(0.0, 0.5, 3)
        facing[2] = -abs(facing[2])
        facing /= np.linalg.norm(facing)
        u = np.cross(facing, [0.3, 0.8, 0.1])
        u /= np.linalg.norm(u)
        w = np.cross(facing, u)
        roughness = float(rng.choice([0.1, 0.2, 0.3, 0.5, 0.7, 1.0]))
        ellipse = bool(rng.integers(2))
        cos_v, phi = rng.uniform(0.05, 1.0), rng.uniform(0.0, 2.0 * np.pi)
        if float(-position @ facing) <= 0.0:
            continue                          # the floor point behind the light: nothing to see
        e = lights.Emitter("area", lights.KIND_POLYGON, np.ones(3), position, facing,
                           axis_u=0.5 * size_u * u, axis_v=0.5 * size_v * w, ellipse=ellipse)
        alpha = roughness ** 2
        sin_v = np.sqrt(1.0 - cos_v ** 2)
        v = np.array([sin_v * np.cos(phi), sin_v * np.sin(phi), cos_v])
        h = brdf.ggx_sample_half(alpha, xi)
        l = 2.0 * (h @ v)[:, None] * h - v
        radiance = lights.emitter_radiance_along(e, np.zeros_like(l), l)[:, 0]
        exact = float((brdf.ggx_bracket(alpha, z, v, l) * radiance * (l[:, 2] > 0)).mean())
        ours = float(glossy_lights.emitter_glossy(e, np.zeros((1, 3)), z[None], v[None], np.array([alpha]))[0][0, 0])
        out.append({"ellipse": ellipse, "roughness": roughness, "cos_v": float(cos_v), "exact": exact, "ours": ours,
                    "albedo": float(brdf.ggx_albedo(alpha, cos_v))})
    return out


def summary(cases: list[dict]) -> dict:
    import numpy as np
    out = {}
    for label, keep in (("all", lambda c: True), ("rectangles", lambda c: not c["ellipse"]),
                        ("ellipses", lambda c: c["ellipse"]), ("n·v < 0.3", lambda c: c["cos_v"] < 0.3),
                        ("n·v ≥ 0.3", lambda c: c["cos_v"] >= 0.3)):
        chosen = [c for c in cases if keep(c)]
        rel = [abs(c["ours"] - c["exact"]) / c["exact"] for c in chosen if c["exact"] > 0.01]
        share = [abs(c["ours"] - c["exact"]) / max(c["albedo"], 1e-3) for c in chosen]
        out[label] = {"cases": len(chosen), "median": float(np.median(rel)), "p90": float(np.quantile(rel, 0.9)),
                      "worst_of_albedo": float(max(share))}
    return out


def main(argv) -> None:
    if "--errors-of" in argv:             # the second process: one checkout's errors as JSON
        print("RESULT " + json.dumps(errors(Path(argv[argv.index("--errors-of") + 1]))))
        return
    result = {}
    if "--before" in argv:
        path = argv[argv.index("--before") + 1]
        proc = subprocess.run([sys.executable, __file__, "--errors-of", path], capture_output=True,
                              text=True, timeout=3000, cwd=path, env=dict(os.environ))
        line = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
        if not line:
            raise SystemExit(f"the twins at {path} gave nothing:\n{proc.stderr[-3000:]}")
        result["before"] = summary(json.loads(line[0][len("RESULT "):]))
    result["after"] = summary(errors(ROOT))
    out = ROOT / "bench" / "results"
    (out / "area_lights.json").write_text(json.dumps(result, indent=1))
    lines = ["# An area light's glossy highlight against its exact value", "",
             f"{CASES} random rectangles and ellipses, places, lobes and views (seed {SEED}); the error relative to the "
             "exact value (cases above 0.01) and its largest share of the lobe's albedo. "
             "Written by bench/area_lights.py" + (", `before` an older checkout." if "before" in result else "."),
             "", "| engine | cases of | count | median | 90th percentile | worst ÷ albedo |", "|---|---|---|---|---|---|"]
    for engine, rows in result.items():
        for label, r in rows.items():
            lines.append(f"| {engine} | {label} | {r['cases']} | {100 * r['median']:.1f} % | "
                         f"{100 * r['p90']:.1f} % | {r['worst_of_albedo']:.3f} |")
    (out / "area_lights.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1:])
