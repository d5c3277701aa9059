"""The Principled BSDF swept against Cycles: roughness 0…1 × Metallic 0 / 0.5 / 1 × Specular IOR
Level 0 / 0.5 / 1, and a coat sweep (Coat Weight × Coat Roughness over a dielectric and a metal
base), on the Principled plane of tests/test_layering.py (seen from grazing to steep, a point
light from the side, no world; 96×72; Cycles at 256 samples and no bounces, ours with the
indirect light off). relMSE of Combined, Diffuse Color and Glossy Color over the plane two pixels
inside its edges.
Writes bench/results/principled.md and .json. Run: .venv/bin/python bench/principled.py
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

import gi_addon  # noqa: E402
from engine_render import direct_light_pair  # noqa: E402
from image_metrics import interior, rel_mse  # noqa: E402
from test_layering import coated_plane, principled_plane  # noqa: E402

ROUGHNESS = (0.0, 0.25, 0.5, 0.75, 1.0)
METALLIC = (0.0, 0.5, 1.0)
LEVEL = (0.0, 0.5, 1.0)
COATS = [(w, r) for w in (0.5, 1.0) for r in (0.05, 0.3, 1.0)]
COAT_BASES = ((0.5, 0.5, 0.0), (0.4, 0.5, 1.0))
PASSES = ("Combined", "Diffuse Color", "Glossy Color")


def errors(scene, tmp: Path) -> dict:
    ours, ref = direct_light_pair(scene, tmp / "cycles.exr", [*PASSES, "Object Index"])
    index = np.rint(ref["Object Index"][..., 0])
    keep = interior(index, 2) & (index == 1)
    return {p: rel_mse(ours[p][..., :3], ref[p][..., :3], keep) for p in PASSES}


def main():
    gi_addon.register()
    sweep, coats = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for metallic in METALLIC:
            for level in LEVEL:
                for roughness in ROUGHNESS:
                    key = f"{roughness} {metallic} {level}"
                    sweep[key] = errors(principled_plane(roughness, level, metallic), Path(tmp))
                    print(key, sweep[key], flush=True)
        for base in COAT_BASES:
            for weight, roughness in COATS:
                key = f"{base} {weight} {roughness}"
                coats[key] = errors(coated_plane(base, (weight, roughness, 1.5, (1.0, 1.0, 1.0)))[0], Path(tmp))
                print(key, coats[key], flush=True)
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "principled.json").write_text(json.dumps({"sweep": sweep, "coats": coats}, indent=1))
    worst = {p: max(v[p] for v in sweep.values()) for p in PASSES}
    lines = ["# The Principled BSDF against Cycles, 96×72, a point light from the side", "",
             "Cycles at 256 samples, no bounces; ours with the indirect light off. relMSE over the plane.", "",
             "## Roughness × Metallic × Specular IOR Level", "",
             "| Metallic | IOR Level | " + " | ".join(f"roughness {r}: Combined / Diffuse / Glossy Color"
                                                    for r in ROUGHNESS) + " |",
             "|---|---|" + "---|" * len(ROUGHNESS)]
    for metallic in METALLIC:
        for level in LEVEL:
            cells = [sweep[f"{r} {metallic} {level}"] for r in ROUGHNESS]
            lines.append(f"| {metallic} | {level} | " + " | ".join(
                " / ".join(f"{c[p]:.1e}" for p in PASSES) for c in cells) + " |")
    lines += ["", "Worst over the sweep: " + ", ".join(f"{p} {worst[p]:.1e}" for p in PASSES) + ".", "",
              "## Coat (IOR 1.5, untinted) over a dielectric (roughness 0.5) and a metal (roughness 0.4)", "",
              "| base | coat weight | coat roughness | Combined | Diffuse Color | Glossy Color |",
              "|---|---|---|---|---|---|"]
    for key, c in coats.items():
        base, weight, roughness = key.rsplit(" ", 2)
        name = "metal" if base.endswith("1.0)") else "dielectric"
        lines.append(f"| {name} | {weight} | {roughness} | " + " | ".join(f"{c[p]:.1e}" for p in PASSES) + " |")
    (out / "principled.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
