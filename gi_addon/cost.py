"""What a frame will cost, predicted before it renders, and the quality a time limit affords
(no bpy here).

The cost model: each stage of a frame (pipeline.py: upload, light paths, shadow maps, captures,
shading, film, and the rest of the frame's time) costs a sum of coefficients × the work the plan
gives it (`features`: shading samples, shadow-map lookups, VPL gathers, capture texels, ...).
The coefficients are fitted by bench/cost_model.py to frames of the sample scenes rendered on
one machine, each stage to its own measured seconds, less the seconds spent compiling programs
(which only a process's first frames pay); they ship in gi_addon/data/cost_model.json with the
machine they were measured on. A process then corrects them by what its own frames measure
(`observe`): each stage's measured over predicted seconds, so a faster machine (a real GPU
where the model was fitted on a software one) is learned from its first frame on.

A time limit (Quality.time_limit, seconds; Cycles has one too) picks the point of the quality
ladder (core/quality.py `ladder`: draft, preview, final and the points between them, up to the
settings chosen) that is predicted to fit: the last one whose predicted frame time is within the
limit, never above the settings chosen. Like Cycles' it leaves out what comes before rendering
(exporting the scene from Blender) and compiling programs.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .core.quality import Quality, ladder
from .scene import Scene

MODEL_FILE = Path(__file__).resolve().parent / "data" / "cost_model.json"

# The work each stage's seconds are modelled by (see `features`); "rest" is the frame's time
# outside the named stages (planning, tiles, reading back).
STAGE_FEATURES = {
    "upload": ("frame", "triangles", "image_texels"),
    "light paths": ("indirect", "path_rays", "traced_triangles"),
    "shadows": ("shadow_texels", "shadow_layer_triangles"),
    "captures": ("capture_texels", "capture_lookups", "recapture_texels", "capture_vpl",
                 "capture_face_triangles"),
    "shading": ("samples", "shadow_lookups", "vpl_gathers", "vpl_points", "cluster_lookups",
                "mirror_steps"),
    "film": ("pixels", "samples"),
    "rest": ("frame", "pixels"),
}
STAGES = tuple(STAGE_FEATURES)


def features(scene: Scene, quality: Quality, width: int, height: int) -> dict[str, float]:
    """The work a frame of `scene` at `quality` and width × height pixels gives each stage, from
    its plan (what plan.plan_frame counts), before anything renders."""
    from .core import lights as lightmath, mesh_lights, world as worldmath
    from .core.planner import screen_box, plan_captures, world_shadow_samples
    from .core.vpl import light_bounces
    from .pipeline import camera_samples, view_quality
    from .plan import indirect_plan
    q = quality
    triangles = float(scene.triangle_count)
    views = len(camera_samples(scene, q)) if scene.camera is not None else 1
    seen = view_quality(q, views)
    ss = seen.supersampling
    pixels = float(width * height * views)
    samples = pixels * ss * ss

    def layers(light_samples, sun_samples, world_samples, res):
        """(shadow-map texels, layers) a set of shadow maps renders."""
        if not q.shadows or scene.triangle_count == 0:
            return 0.0, 0.0
        count = 0.0
        for e in mesh_lights.scene_emitters(scene, q.mesh_lights):
            if not e.cast_shadow:
                continue
            if e.kind == lightmath.KIND_DISTANT:
                count += lightmath.sun_shadow_samples(e, sun_samples, world_samples) * max(q.shadow_cascades, 1)
            else:
                count += 6 * lightmath.shadow_sample_count(e, light_samples)
        if not worldmath.is_black(scene.world):
            count += world_samples * max(q.world_cascades, 1)
        return count * res * res, count

    world = world_shadow_samples(scene, q)
    camera_texels, camera_layers = layers(q.light_samples, q.sun_samples, world, q.shadow_resolution)
    targets = plan_captures(scene, q)
    cap_light = min(q.capture_light_samples or q.light_samples, q.light_samples)
    cap_texels, cap_layers = layers(cap_light, min(q.capture_light_samples or q.sun_samples, q.sun_samples),
                                    min(q.capture_world_samples or world, world),
                                    min(q.capture_shadow_resolution or q.shadow_resolution, q.shadow_resolution))
    if not targets:
        cap_texels = cap_layers = 0.0
    indirect = indirect_plan(scene, q)
    vpls = float(q.vpl_count) if indirect["enabled"] else 0.0
    bounces = light_bounces(scene, q) if indirect["enabled"] else 0
    stride = max(seen.vpl_stride or ss, 1)
    vpl_points = samples / (stride * stride) if vpls else 0.0
    # The capture rounds: one when no capture can show another; the first shades every face,
    # the later ones redo only their mirror pass.
    rounds = q.reflection_bounces if len(targets) > 1 else min(q.reflection_bounces, 1)
    capture_texels = sum(6.0 * t.resolution ** 2 for t in targets) if rounds else 0.0
    recapture_texels = capture_texels * max(rounds - 1, 0)
    capture_vpls = min(q.vpl_capture_count, vpls) if q.vpl_capture_visibility != "none" else 0.0
    cluster_lookups = mirror_steps = 0.0
    for t in targets:
        if scene.camera is None:
            break
        info = scene.objects[t.object_index]
        (w, h), in_view = screen_box(scene, np.asarray(info.bbox_min, float), np.asarray(info.bbox_max, float))
        share = min(1.0, w * h / max(scene.camera.width * scene.camera.height, 1)) if in_view else 0.0
        cluster_lookups += samples * share * t.clusters
        if "mirror" in t.reasons or "refraction" in t.reasons:
            mirror_steps += samples * share * (q.search_steps + q.secant_steps)
    return {
        "frame": 1.0, "triangles": triangles, "pixels": pixels, "samples": samples,
        "image_texels": float(sum(image.pixels.size // 4 for image in scene.images)),
        "indirect": 1.0 if vpls else 0.0, "path_rays": vpls * (bounces + 1),
        "traced_triangles": triangles if vpls else 0.0,
        "shadow_texels": camera_texels + cap_texels,
        "shadow_layer_triangles": (camera_layers + cap_layers) * triangles,
        "capture_texels": capture_texels, "recapture_texels": recapture_texels,
        "capture_lookups": capture_texels * (cap_layers / 6.0 + (1.0 if world else 0.0)),
        "capture_vpl": capture_texels / q.vpl_capture_stride ** 2 * capture_vpls,
        "capture_face_triangles": 6.0 * len(targets) * triangles if rounds else 0.0,
        "shadow_lookups": pixels * camera_layers / 6.0,
        "vpl_gathers": vpl_points * vpls / max(q.vpl_interleave, 1) ** 2,
        "vpl_points": vpl_points,
        "cluster_lookups": cluster_lookups,
        "mirror_steps": mirror_steps,
    }


@dataclass(frozen=True)
class CostModel:
    """Seconds a stage = Σ coefficients[stage][feature] × features[feature]. margin: how much
    slower than predicted a frame of a scene the fit has not seen may be (the 90th percentile
    of measured / predicted, each scene left out of the fit in turn, bench/cost_model.py); a
    time limit counts a frame as fitting when its prediction × the margin does."""
    coefficients: dict
    machine: str = ""
    frames: int = 0          # frames it was fitted to
    margin: float = 1.0

    def stages(self, work: dict) -> dict[str, float]:
        return {stage: sum(c * work.get(name, 0.0) for name, c in self.coefficients.get(stage, {}).items())
                for stage in STAGES}

    def seconds(self, work: dict) -> float:
        return sum(self.stages(work).values())

    def as_dict(self) -> dict:
        return {"machine": self.machine, "frames": self.frames, "margin": self.margin,
                "coefficients": self.coefficients}


def nonnegative_lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x ≥ 0 minimising |a x − b|: the best least-squares solution over every subset of the
    columns whose own solution is non-negative (the columns are few: a stage has at most six)."""
    n = a.shape[1]
    best, best_error = np.zeros(n), float(np.sum(b * b))
    for mask in range(1, 1 << n):
        cols = [j for j in range(n) if mask >> j & 1]
        x, *_ = np.linalg.lstsq(a[:, cols], b, rcond=None)
        if np.any(x < 0.0):
            continue
        error = float(np.sum((a[:, cols] @ x - b) ** 2))
        if error < best_error * (1.0 - 1e-12):
            best, best_error = np.zeros(n), error
            best[cols] = x
    return best


def fit(frames: list[dict], machine: str = "") -> CostModel:
    """The model fitted to measured frames, each {"features": {...}, "stages": {stage: s}}: each
    stage's coefficients by non-negative least squares, every frame's residual weighted by
    1 / its measured total (the errors that matter are relative to the frame)."""
    coefficients = {}
    weights = np.array([1.0 / max(sum(f["stages"].values()), 1e-6) for f in frames])
    for stage, names in STAGE_FEATURES.items():
        a = np.array([[f["features"][n] for n in names] for f in frames], float)
        b = np.array([f["stages"].get(stage, 0.0) for f in frames], float)
        scale = np.maximum(np.abs(a).max(axis=0), 1e-30)      # columns of one size
        x = nonnegative_lstsq(a / scale * weights[:, None], b * weights) / scale
        coefficients[stage] = {n: float(c) for n, c in zip(names, x) if c > 0.0}
    return CostModel(coefficients, machine, len(frames))


def measured_stages(timings: dict) -> dict[str, float]:
    """A frame's seconds by the model's stages, from pipeline.render_frame's timings: compiling
    programs taken out (it falls inside the stages; its share of each is not known, so it comes
    off the rest and then the shading, where programs are first used)."""
    named = {s: float(timings.get(s, 0.0)) for s in STAGES if s != "rest"}
    named["rest"] = max(0.0, float(timings.get("total", 0.0)) - sum(named.values()))
    compiling = float(timings.get("compile", 0.0))
    for stage in ("rest", "shading", "captures", "shadows", "film"):
        taken = min(compiling, named[stage])
        named[stage] -= taken
        compiling -= taken
    return named


_MODEL: list = []


def model() -> CostModel:
    """The shipped model (gi_addon/data/cost_model.json), read once."""
    if not _MODEL:
        data = json.loads(MODEL_FILE.read_text(encoding="utf-8"))
        _MODEL.append(CostModel(data["coefficients"], data.get("machine", ""), data.get("frames", 0),
                                data.get("margin", 1.0)))
    return _MODEL[0]


# This process's measured over predicted seconds, per stage (`observe`), as log-ratios.
_OBSERVED: dict[str, list] = {}
OBSERVED_FRAMES = 4       # the frames a stage's correction averages over
MIN_OBSERVED = 0.005      # seconds a stage must be predicted to be worth learning from


def margin() -> float:
    """The margin a prediction is held to: the model's for a process that has measured nothing
    yet, shrinking towards 1 as its own frames correct the prediction (the margin's
    1 / (1 + frames) power)."""
    frames = max((len(v) for v in _OBSERVED.values()), default=0)
    return float(model().margin ** (1.0 / (1.0 + frames)))


def correction(stage: str) -> float:
    logs = _OBSERVED.get(stage)
    return float(math.exp(np.mean(logs))) if logs else 1.0


def predict(work: dict, base: CostModel | None = None) -> dict[str, float]:
    """Seconds each stage is predicted to take, this process's corrections applied."""
    raw = (base or model()).stages(work)
    return {stage: seconds * correction(stage) for stage, seconds in raw.items()}


def observe(work: dict, timings: dict, redone: set[str] | None = None) -> None:
    """Learn from a rendered frame: each stage's measured seconds over the model's (`redone`:
    the stages the frame really ran; one whose work a frame kept from the one before, such as
    reused captures, tells nothing)."""
    raw = model().stages(work)
    measured = measured_stages(timings)
    for stage in STAGES:
        if redone is not None and stage not in redone:
            continue
        if raw[stage] < MIN_OBSERVED or measured[stage] <= 0.0:
            continue
        logs = _OBSERVED.setdefault(stage, [])
        logs.append(math.log(measured[stage] / raw[stage]))
        del logs[:-OBSERVED_FRAMES]


def forget() -> None:
    """Drop this process's corrections (tests; a new machine)."""
    _OBSERVED.clear()


@dataclass(frozen=True)
class Candidate:
    label: str
    quality: Quality
    seconds: float          # predicted


# A frame that follows one chosen under the same limit keeps its point unless a better one fits
# with this much to spare (or its own no longer fits): an animation's frames do not switch
# between points, and so between images, on a prediction's noise.
STICK = 1.25


def choose(scene: Scene, quality: Quality, width: int, height: int, top_name: str | None = None,
           previous: str | None = None):
    """The quality a frame renders at under quality.time_limit, and what was chosen: (Quality,
    {"limit", "chose", "predicted", "margin", "fits", "kept", "candidates": [[label, seconds],
    ...]}). The candidates are the ladder's points up to the settings chosen (`top_name`, the
    preset's name, or None for custom settings); those predicted to cost more than the chosen
    settings are left out; the last one predicted to fit, its prediction × `margin()` within
    the limit, is taken, else the cheapest. `previous`: the point the frame before chose under
    the same limit, kept while it fits, unless a better one fits with STICK to spare (then the
    best such)."""
    limit = quality.time_limit
    candidates = [Candidate(label, q, sum(predict(features(scene, q, width, height)).values()))
                  for label, q in ladder(quality, top_name)]
    top = candidates[-1]
    candidates = [c for c in candidates if c.seconds <= top.seconds] or [top]
    held = margin()
    fitting = [c for c in candidates if c.seconds * held <= limit]
    chosen = fitting[-1] if fitting else min(candidates, key=lambda c: c.seconds)
    kept = next((c for c in fitting if c.label == previous), None)
    if kept is not None:
        # The best point with room to spare if it is above the previous one, else the previous.
        spare = [c for c in fitting if c.seconds * held * STICK <= limit]
        above = spare and candidates.index(spare[-1]) > candidates.index(kept)
        chosen = spare[-1] if above else kept
    record = {"limit": limit, "chose": chosen.label, "predicted": round(chosen.seconds, 3),
              "margin": round(held, 3), "fits": bool(fitting), "kept": chosen is kept,
              "candidates": [[c.label, round(c.seconds, 3)] for c in candidates]}
    return replace(chosen.quality, time_limit=limit), record


def redone_stages(plan: dict) -> set[str]:
    """The stages a rendered frame really ran (plan["reuse"], pipeline.prepare_frame): all of
    them unless it kept what the frame before made; then the shading, the film, the rest, and
    the captures unless they were reused."""
    reuse = plan.get("reuse") or {}
    if not reuse.get("kept"):
        return set(STAGES)
    done = {"shading", "film", "rest"}
    if plan.get("reflections") and not plan.get("captures_reused"):
        done.add("captures")
    return done
