"""An animation rendered in one process (issue 22): what each frame keeps of the one before, what
that saves, and whether the image holds still, against Cycles' converged frames.

The animation is cornell_metals animated by sample_scenes/build.animate_cornell_metals: frames
1-8, the gold sphere moving 0.1 m a frame over 1-4, then the area light 0.1 m a frame over 4-7;
frame 8 is frame 7 again. At 128 × 96, all on this machine, in one process:
- ours, each preset: frames 1-8 through the engine in turn (F12's path, the frame cache warm:
  pipeline.FrameCache), each frame's seconds and what it kept (plan["reuse"]); then each frame
  alone (the cache emptied first), for what the cache saves;
- Cycles at REFERENCE_SAMPLES samples (fixed seed) as the converged frames;
- Cycles with OpenImageDenoise at each of DENOISED_SAMPLES samples a pixel (fixed seed), and
  for each preset the one whose frame time is nearest its warm frames' mean ("equal time").

Temporal error of a pair of consecutive frames k, k + 1: mean |Δ − Δ_ref| / mean(I_ref), with
Δ = I(k + 1) − I(k) of Combined RGB and the reference's frames (Cycles converged), averaged
over the pairs of each part (the sphere moving, the light moving, the frame repeated) and over
all 7. A renderer whose image changes where and as much as the converged one's has 0 (up to the
reference's own noise, whose fixed seed keeps most of it out of Δ). Also each frame's error
(relMSE against the converged frame), averaged.

Writes bench/results/animation.{md,json}. Run: .venv/bin/python bench/animation.py [--quick]
(--quick: 256 reference samples and the Preview preset alone, for a look).
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

SIZE = (128, 96)
FRAMES = range(1, 9)
PARTS = {"sphere moving": (1, 2, 3), "light moving": (4, 5, 6), "repeated": (7,)}   # pair k: k → k + 1
PRESETS = ("DRAFT", "PREVIEW", "FINAL")
REFERENCE_SAMPLES = 2048
DENOISED_SAMPLES = (1, 2, 4, 8, 16, 32, 64, 128, 256)


def open_animation():
    from engine_render import open_sample
    from sample_scenes import build
    scene = open_sample("cornell_metals", SIZE)
    build.animate_cornell_metals(scene)
    return scene


def combined(scene) -> np.ndarray:
    """The Render Result's Combined RGB (row 0 at the top), read through a multilayer EXR."""
    from helpers import render_result_passes
    return render_result_passes(scene=scene)["Combined"][..., :3].astype(np.float64)


def ours(preset: str, alone: bool) -> list[dict]:
    from gi_addon import engine
    scene = open_animation()
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = preset
    engine._FRAME_CACHE.clear()
    out = []
    for frame in FRAMES:
        if alone:
            engine._FRAME_CACHE.clear()
        scene.frame_set(frame)
        start = time.perf_counter()
        bpy.ops.render.render(write_still=False, scene=scene.name)
        seconds = time.perf_counter() - start
        assert engine.last_render["status"] == "FINISHED", engine.last_render["message"]
        plan = engine.last_render["plan"]
        out.append({"frame": frame, "seconds": seconds, "image": combined(scene),
                    "reuse": dict(plan["reuse"], captures=bool(plan.get("captures_reused")))})
    engine._FRAME_CACHE.clear()
    return out


def cycles(samples: int, denoise: bool) -> list[dict]:
    from cycles_render import render_cycles
    scene = open_animation()
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for frame in FRAMES:
            scene.frame_set(frame)
            passes = render_cycles(scene, samples, f"{tmp}/f{frame}.exr", [], seed=0, denoise=denoise)
            out.append({"frame": frame, "seconds": passes["_render_seconds"],
                        "image": passes["Combined"][..., :3].astype(np.float64)})
    return out


def temporal(frames: list[dict], reference: list[dict]) -> dict:
    """The temporal error of each part and of all pairs, and the mean relMSE of the frames."""
    from image_metrics import rel_mse
    level = np.mean([r["image"].mean() for r in reference])
    pair = []
    for k in range(len(frames) - 1):
        ours_d = frames[k + 1]["image"] - frames[k]["image"]
        ref_d = reference[k + 1]["image"] - reference[k]["image"]
        pair.append(float(np.abs(ours_d - ref_d).mean() / level))
    out = {part: float(np.mean([pair[k - 1] for k in ks])) for part, ks in PARTS.items()}
    out["all pairs"] = float(np.mean(pair))
    out["frame relMSE"] = float(np.mean([rel_mse(f["image"], r["image"]) for f, r in zip(frames, reference)]))
    return out


def kept_words(reuse: dict) -> str:
    kept = [w for w, on in (("upload", not reuse["upload"]), ("light paths", not reuse["light_paths"]),
                            ("cube maps", reuse["captures"])) if on]
    redid = ("shadow maps of " + ", ".join(reuse["shadow_maps"])) if reuse["shadow_maps"] else "no shadow map"
    return f"kept {', '.join(kept) or 'nothing'}; redid {redid}"


def main(argv) -> int:
    import gi_addon
    gi_addon.register()
    quick = "--quick" in argv
    presets = ("PREVIEW",) if quick else PRESETS
    started = time.perf_counter()
    reference = cycles(256 if quick else REFERENCE_SAMPLES, False)
    result = {"size": SIZE, "frames": list(FRAMES), "reference_samples": 256 if quick else REFERENCE_SAMPLES,
              "reference_seconds": [r["seconds"] for r in reference], "ours": {}, "cycles_denoised": {}}
    denoised = {}
    for samples in ((4,) if quick else DENOISED_SAMPLES):
        denoised[samples] = cycles(samples, True)
        result["cycles_denoised"][samples] = {
            "seconds": [f["seconds"] for f in denoised[samples]], **temporal(denoised[samples], reference)}
        print("cycles denoised", samples, result["cycles_denoised"][samples], flush=True)
    for preset in presets:
        warm, alone = ours(preset, False), ours(preset, True)
        # Equal time: the denoised Cycles whose mean frame is nearest our warm frames' mean.
        mean_warm = float(np.mean([f["seconds"] for f in warm]))
        peer = min(denoised, key=lambda s: abs(np.mean(result["cycles_denoised"][s]["seconds"]) - mean_warm))
        result["ours"][preset] = {
            "warm_seconds": [f["seconds"] for f in warm], "alone_seconds": [f["seconds"] for f in alone],
            "reuse": [f["reuse"] for f in warm], "equal_time_cycles_samples": peer,
            "identical_to_alone": all(np.array_equal(a["image"], b["image"]) for a, b in zip(warm, alone)),
            **temporal(warm, reference)}
        print(preset, {k: v for k, v in result["ours"][preset].items() if k != "reuse"}, flush=True)
    result["bench_seconds"] = time.perf_counter() - started
    text = markdown(result)
    print(text)
    if not quick:
        out = ROOT / "bench" / "results"
        (out / "animation.json").write_text(json.dumps(result, indent=1))
        (out / "animation.md").write_text(text)
    return 0


def markdown(r: dict) -> str:
    lines = [
        "# An animation in one process: reuse, time and temporal error",
        "",
        f"cornell_metals animated (`sample_scenes/build.animate_cornell_metals`: the gold sphere moves "
        f"over frames 1-4, the area light over 4-7, frame 8 repeats 7), {r['size'][0]} × {r['size'][1]}, "
        f"this machine (2 cores, Mesa llvmpipe), `bench/animation.py`. Reference: Cycles at "
        f"{r['reference_samples']} samples, fixed seed ({np.mean(r['reference_seconds']):.1f} s a frame). "
        "Temporal error: mean |Δ − Δ_ref| / mean(I_ref) over consecutive frames (Δ: the change of "
        "Combined from one frame to the next).",
        "",
        "| renderer | frame 1 (s) | frames 2-8 (s, mean) | alone (s, mean) | sphere moving | light moving | "
        "repeated frame | all pairs | frame relMSE |",
        "|---|---|---|---|---|---|---|---|---|"]
    for preset, o in r["ours"].items():
        lines.append(f"| Localized GI {preset.lower()} | {o['warm_seconds'][0]:.2f} | "
                     f"{np.mean(o['warm_seconds'][1:]):.2f} | {np.mean(o['alone_seconds']):.2f} | "
                     f"{o['sphere moving']:.4f} | {o['light moving']:.4f} | {o['repeated']:.4f} | "
                     f"{o['all pairs']:.4f} | {o['frame relMSE']:.4f} |")
    for samples, c in r["cycles_denoised"].items():
        lines.append(f"| Cycles + denoiser, {samples} samples | {c['seconds'][0]:.2f} | "
                     f"{np.mean(c['seconds'][1:]):.2f} | – | {c['sphere moving']:.4f} | "
                     f"{c['light moving']:.4f} | {c['repeated']:.4f} | {c['all pairs']:.4f} | "
                     f"{c['frame relMSE']:.4f} |")
    lines += ["", "At equal time (the denoised Cycles whose frame time is nearest each preset's warm frames):", ""]
    for preset, o in r["ours"].items():
        c = r["cycles_denoised"][o["equal_time_cycles_samples"]]
        lines.append(f"- {preset.lower()}: {np.mean(o['warm_seconds']):.2f} s a frame against Cycles at "
                     f"{o['equal_time_cycles_samples']} samples ({np.mean(c['seconds']):.2f} s): temporal error "
                     f"{o['all pairs']:.4f} against {c['all pairs']:.4f}; frames bit-identical to each "
                     f"rendered alone: {'yes' if o['identical_to_alone'] else 'NO'}.")
    lines += ["", "What each frame kept of the one before (Default):", ""]
    reuse = r["ours"].get("PREVIEW", next(iter(r["ours"].values())))["reuse"]
    for frame, u in zip(r["frames"], reuse):
        lines.append(f"- frame {frame} ({u['why']}): {kept_words(u)}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
