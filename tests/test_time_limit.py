"""The cost model and the time limit (gi_addon/cost.py, core/quality.py ladder): the fit, the
ladder a limit chooses from, the choice, what a process learns from its own frames, the knob,
and a render under a limit (what it reports; its seconds are measured in bench/time_limit.py,
not here)."""
from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import bpy
import numpy as np
import pytest

from gi_addon import cost
from gi_addon.core import quality as q
from gi_addon.plan import time_limit_words

ROOT = Path(__file__).resolve().parents[1]
from helpers import prepare_scene, render_in_process, run_python


# --- the fit ----------------------------------------------------------------------------------

def test_the_non_negative_fit_is_exact_where_the_truth_is_non_negative_and_clips_otherwise():
    rng = np.random.default_rng(3)
    a = rng.uniform(0.0, 1.0, (40, 4))
    truth = np.array([2.0, 0.0, 0.5, 3.0])
    np.testing.assert_allclose(cost.nonnegative_lstsq(a, a @ truth), truth, atol=1e-10)
    b = a @ np.array([1.0, -2.0, 0.5, 1.0])          # no non-negative x gives b
    x = cost.nonnegative_lstsq(a, b)
    assert np.all(x >= 0.0)
    clipped = np.clip(np.linalg.lstsq(a, b, rcond=None)[0], 0.0, None)
    assert np.sum((a @ x - b) ** 2) <= np.sum((a @ clipped - b) ** 2)


def _synthetic_frames(coefficients, count=60, seed=0):
    rng = np.random.default_rng(seed)
    names = sorted({n for names in cost.STAGE_FEATURES.values() for n in names})
    frames = []
    for _ in range(count):
        work = {n: float(rng.uniform(0.5, 2.0)) * (1.0 if n in ("frame", "indirect") else 10 ** rng.uniform(3, 7))
                for n in names}
        work["frame"] = 1.0
        stages = cost.CostModel(coefficients).stages(work)
        frames.append({"features": work, "stages": stages})
    return frames


def test_the_fit_recovers_the_coefficients_frames_were_made_with():
    truth = {stage: {n: 10.0 ** -(4 + k) for k, n in enumerate(names)}
             for stage, names in cost.STAGE_FEATURES.items()}
    truth["rest"] = {"frame": 0.05}                  # a feature a stage does not use is left out
    fitted = cost.fit(_synthetic_frames(truth))
    for stage, cs in truth.items():
        assert set(fitted.coefficients[stage]) == set(cs), stage
        for n, c in cs.items():
            assert fitted.coefficients[stage][n] == pytest.approx(c, rel=1e-6), (stage, n)


def test_compiling_comes_off_the_rest_then_the_shading():
    timings = {"upload": 0.1, "shadows": 0.2, "shading": 1.0, "film": 0.1, "total": 1.6, "compile": 0.5}
    stages = cost.measured_stages(timings)
    assert stages["rest"] == pytest.approx(0.0) and stages["shading"] == pytest.approx(0.7)
    assert sum(stages.values()) == pytest.approx(1.6 - 0.5)


def test_the_shipped_model_is_the_fit_of_the_frames_its_calibration_measured():
    """gi_addon/data/cost_model.json is what bench/cost_model.py fitted, not edited by hand: the
    recorded frames fit again to the same coefficients, and its margin is the 90th percentile
    of measured / predicted with each scene left out of the fit."""
    recorded = json.loads((ROOT / "bench" / "results" / "cost_model.json").read_text())
    frames = recorded["frames"]
    shipped = cost.model()
    again = cost.fit(frames)
    assert shipped.frames == len(frames) >= 60
    for stage in cost.STAGES:
        assert set(again.coefficients[stage]) == set(shipped.coefficients[stage]), stage
        for n, c in shipped.coefficients[stage].items():
            assert c > 0.0 and again.coefficients[stage][n] == pytest.approx(c, rel=1e-6), (stage, n)
    held = []
    for name in {f["scene"] for f in frames}:
        model = cost.fit([f for f in frames if f["scene"] != name])
        held += [f["seconds"] / model.seconds(f["features"]) for f in frames if f["scene"] == name]
    assert shipped.margin == pytest.approx(np.percentile(held, 90), abs=1e-3) and shipped.margin > 1.0
    inside = np.array([shipped.seconds(f["features"]) / f["seconds"] for f in frames])
    # Measured (bench/results/cost_model.md): in sample, half the frames within ×1.3.
    assert np.exp(np.median(np.abs(np.log(inside)))) < 1.3


# --- the ladder -------------------------------------------------------------------------------

def test_the_ladder_climbs_from_draft_through_the_presets_to_the_one_chosen():
    points = q.ladder(q.PRESETS["final"], "final")
    labels = [label for label, _ in points]
    assert labels[0] == "draft" and labels[-1] == "final" and "preview" in labels
    assert len(points) == 3 + 2 * q.LADDER_BETWEEN
    for name in q.PRESETS:
        assert dict(points)[name] == q.PRESETS[name]
    for knob in ("supersampling", "vpl_count", "shadow_resolution", "light_samples", "clusters",
                 "reflection_bounces", "cube_resolution", "world_samples"):
        values = [getattr(p, knob) for _, p in points]
        assert values == sorted(values), (knob, values)
    for _, p in points:
        assert p.clusters in q.UNIFORM_CLUSTER_COUNTS
        for name, k in q.KNOBS.items():
            if k.subtype == 'PIXEL':
                v = getattr(p, name)
                assert v & (v - 1) == 0, (name, v)
    assert [label for label, _ in q.ladder(q.PRESETS["preview"], "preview")][-1] == "preview"
    assert [label for label, _ in q.ladder(q.PRESETS["draft"], "draft")] == ["draft"]


def test_a_ladder_keeps_the_settings_methods_and_switches_at_every_point():
    top = q.PRESETS["final"].with_(fresnel_model="schlick", glossy_method="prefiltered", shadows=False,
                                   indirect_light=False, time_limit=3.0)
    for _, p in q.ladder(top, "final"):
        assert (p.fresnel_model, p.glossy_method, p.shadows, p.indirect_light, p.time_limit) == \
            ("schlick", "prefiltered", False, False, 3.0)


def test_custom_settings_are_the_top_of_a_ladder_from_draft():
    custom = q.Quality(vpl_count=64, supersampling=2, shadow_resolution=2048)
    points = q.ladder(custom, None)
    assert points[0][0] == "draft" and points[-1] == ("custom", custom)
    assert [p.vpl_count for _, p in points] == sorted((p.vpl_count for _, p in points), reverse=True)


def test_the_former_preset_names_are_the_presets_they_became():
    assert q.preset("default") == q.PRESETS["preview"] == q.Quality()
    assert q.preset("high") == q.PRESETS["final"]
    assert [label for label, _ in q.ladder(q.PRESETS["final"], "high")][-1] == "final"


# --- the choice -------------------------------------------------------------------------------

class _Scene:
    """What `choose` needs of a scene, with features a known function of the quality."""


@pytest.fixture
def priced(monkeypatch):
    """cost.features: the samples a frame shades (ss² · vpl_count / 1000 per million pixels),
    priced at one second per 1e6 of them."""
    cost.forget()
    monkeypatch.setattr(cost, "features", lambda scene, quality, w, h: {
        "samples": w * h * quality.supersampling ** 2 * quality.vpl_count / 1000.0})
    monkeypatch.setattr(cost, "model", lambda: cost.CostModel({"shading": {"samples": 1e-6}}))
    yield
    cost.forget()


def test_a_time_limit_takes_the_best_point_predicted_to_fit(priced):
    top = q.PRESETS["final"].with_(time_limit=1.0)
    seconds = [c[1] for c in cost.choose(_Scene(), top, 100, 100, "final")[1]["candidates"]]
    assert seconds == sorted(seconds)
    for limit in (1e-3, seconds[2] * 1.01, seconds[4] * 0.99, 1e4):
        chosen, record = cost.choose(_Scene(), top.with_(time_limit=limit), 100, 100, "final")
        fitting = [s for s in seconds if s <= limit]
        assert record["fits"] == bool(fitting)
        assert record["predicted"] == pytest.approx(fitting[-1] if fitting else seconds[0], rel=1e-3)
        assert chosen.time_limit == limit
    assert cost.choose(_Scene(), top.with_(time_limit=1e4), 100, 100, "final")[1]["chose"] == "final"
    tiny = cost.choose(_Scene(), top.with_(time_limit=1e-3), 100, 100, "final")[1]
    assert tiny["chose"] == "draft" and "even the fastest" in time_limit_words(tiny)


def test_a_longer_limit_never_chooses_a_cheaper_point(priced):
    top = q.PRESETS["final"]
    predicted = [cost.choose(_Scene(), top.with_(time_limit=t), 200, 150, "final")[1]["predicted"]
                 for t in np.geomspace(0.01, 100.0, 40)]
    assert predicted == sorted(predicted) and len(set(predicted)) == 3 + 2 * q.LADDER_BETWEEN


def test_the_next_frame_keeps_its_point_unless_a_better_one_fits_with_room_to_spare(priced):
    top = q.PRESETS["final"]
    seconds = dict(cost.choose(_Scene(), top.with_(time_limit=1.0), 100, 100, "final")[1]["candidates"])
    labels = list(seconds)
    low, high = labels[3], labels[4]
    choose = lambda limit, previous: cost.choose(_Scene(), top.with_(time_limit=limit), 100, 100, "final",
                                                 previous=previous)[1]
    just = seconds[high] * 1.1               # the better point fits, without STICK to spare
    assert choose(just, None)["chose"] == high
    kept = choose(just, low)
    assert kept["chose"] == low and kept["kept"]
    assert choose(seconds[high] * cost.STICK * 1.01, low)["chose"] == high
    assert choose(seconds[low] * 0.9, high)["chose"] == labels[2]     # it no longer fits: down
    assert choose(just, labels[0])["chose"] == low    # far below: up to the best with room to spare


def test_custom_points_dearer_than_the_custom_settings_are_left_out(priced):
    cheap = q.Quality(vpl_count=16, supersampling=1, time_limit=1e4)
    chosen, record = cost.choose(_Scene(), cheap, 100, 100, None)
    assert record["chose"] == "custom" and chosen == cheap
    assert all(s <= record["predicted"] for _, s in record["candidates"])


def test_a_process_learns_each_stage_from_its_own_frames(priced):
    work = {"samples": 1e6}
    assert cost.predict(work)["shading"] == pytest.approx(1.0)
    for _ in range(cost.OBSERVED_FRAMES + 2):    # a machine twice as slow at shading
        cost.observe(work, {"shading": 2.0, "total": 2.0})
    assert cost.predict(work)["shading"] == pytest.approx(2.0)
    cost.observe(work, {"shading": 8.0, "total": 8.0}, redone={"film"})   # shading was kept
    assert cost.predict(work)["shading"] == pytest.approx(2.0)
    cost.forget()
    assert cost.predict(work)["shading"] == pytest.approx(1.0)


def test_the_stages_a_frame_really_ran():
    assert cost.redone_stages({"reuse": {"kept": False}}) == set(cost.STAGES)
    assert cost.redone_stages({"reuse": {"kept": True}, "reflections": [1], "captures_reused": True}) == \
        {"shading", "film", "rest"}
    assert "captures" in cost.redone_stages({"reuse": {"kept": True}, "reflections": [1],
                                             "captures_reused": False})


# --- the knob and the render ------------------------------------------------------------------

def test_the_time_limit_is_a_knob_on_top_of_every_preset_with_its_cli_flag():
    k = q.KNOBS["time_limit"]
    assert k.every_preset and k.cli == "time-limit" and k.min == 0.0
    assert q.Quality().time_limit == 0.0 and all(p.time_limit == 0.0 for p in q.PRESETS.values())
    with pytest.raises(q.SettingError, match=r"Time Limit \(time_limit\)"):
        q.Quality(time_limit=-1.0)
    assert "time_limit" in {f.name for f in fields(q.Quality)}


def test_a_blend_saved_with_the_former_preset_names_renders_what_it_did():
    """The preset is stored as its place in the list: the former preview, default and high were
    0, 1 and 2, now draft, preview and final with the same values; the viewport's quality too."""
    scene = bpy.data.scenes.new("former presets")
    try:
        settings = scene.gi_addon
        settings["preset"] = 1
        assert settings.preset == 'PREVIEW' and settings.quality() == q.Quality()
        settings["preset"] = 2
        assert settings.preset == 'FINAL'
        settings["viewport_quality"] = 0
        assert settings.viewport_quality == 'draft'
        assert q.VIEWPORT_KNOBS["viewport_quality"].ids[:3] == tuple(q.PRESETS)
    finally:
        bpy.data.scenes.remove(scene)


@pytest.fixture
def room():
    from engine_render import open_sample
    cost.forget()
    scene = open_sample("cornell_metals")
    prepare_scene(scene, 48, 36, preset='FINAL')
    yield scene
    cost.forget()


@pytest.mark.parametrize("limit", [1e-3, 1e4])
def test_a_render_under_a_time_limit_says_what_it_chose(room, limit):
    room.gi_addon.time_limit = limit
    result, error, _ = render_in_process()
    assert error is None and result["status"] == "FINISHED", (error, result)
    chosen = result["plan"]["time_limit"]
    labels = [label for label, _ in chosen["candidates"]]
    assert labels[0] == "draft" and chosen["chose"] in labels and chosen["limit"] == limit
    if limit < 1.0:
        assert chosen["chose"] == "draft" and not chosen["fits"]
    else:
        assert chosen["chose"] == "final" and chosen["fits"] and chosen["predicted"] <= limit
    assert result["plan"]["quality"]["supersampling"] == (1 if limit < 1.0 else 4)


@pytest.mark.subprocess
def test_the_cli_renders_under_a_time_limit_and_prints_its_choice(tmp_path):
    blend = ROOT / "sample_scenes" / "cornell_metals.blend"
    proc, _ = run_python(["-m", "gi_addon", "render", str(blend), "-o", str(tmp_path / "out.exr"),
                          "--preset", "final", "--time-limit", "0.001", "--resolution", "10"])
    assert proc.returncode == 0, proc.stderr
    assert "Time limit 0.001 s: even the fastest settings ('draft')" in proc.stdout
    assert "took" in proc.stdout and (tmp_path / "out.exr").is_file()


def test_the_plan_is_told_object_by_object():
    from gi_addon.plan import object_plan, plan_lines
    plan = {"time_limit": {"limit": 2.0, "chose": "preview", "predicted": 1.7, "fits": True, "candidates": []},
            "reflections": [{"object": "Sphere", "resolution": 128, "reasons": ["mirror", "glossy"], "clusters": 96}],
            "no_reflections": [{"object": f"Ball{i}", "why": "not in the camera's view"} for i in range(14)],
            "lights": 2, "shadow_maps": 17, "world_light": True, "world_shadow_maps": 40,
            "indirect": {"enabled": True, "made": 2310, "bounces": 3}}
    lines = plan_lines(plan, limit=12)
    assert lines[0] == "Time limit 2 s: rendering at 'preview' (predicted 1.7 s)"
    assert lines[1] == "Sphere: cube map 128² for mirror, glossy, 96 clusters"
    assert lines[2] == "Ball0: no cube map (not in the camera's view)"
    assert "… and 3 more objects" in lines
    assert lines[-2:] == ["lights: 2, 17 shadow maps, world: 40 shadow directions",
                          "indirect light: 2310 VPLs, 3 bounces"]
    assert object_plan(plan, "Sphere") == "cube map 128² for mirror, glossy, 96 clusters"
    assert object_plan(plan, "Ball3") == "no cube map: not in the camera's view"
    assert object_plan(plan, "Floor") is None
    assert plan_lines({"indirect": {"enabled": False, "reason": "Indirect Light is off"}}) == \
        ["indirect light: none (Indirect Light is off)"]


def test_the_cli_flag_takes_seconds_and_refuses_what_the_knob_does_not_allow():
    from gi_addon.__main__ import build_parser, knob_values
    parse = lambda *a: knob_values(build_parser().parse_args(["render", "x.blend", "-o", "x.exr", *a]))
    assert parse("--time-limit", "2.5") == {"time_limit": 2.5}
    with pytest.raises(q.SettingError, match=r"Time Limit \(time_limit\) must be a number from 0 to 86400"):
        parse("--time-limit", "soon")
    with pytest.raises(q.SettingError, match="not -3"):
        parse("--time-limit", "-3")
