"""An F12 frame says where it is (issue 22): the light paths bounce by bounce, the shadow maps
light by light, the captures one by one, the tiles with the time left; and it can be stopped at
each of those steps, leaving nothing behind."""
from __future__ import annotations

import pytest

from gi_addon import pipeline
from gi_addon.core.quality import preset
from gi_addon.frame import RenderSettings
from gpu_context import run_in_gpu_context
from mirror_measure import export_sample


@pytest.fixture(scope="module")
def cornell():
    return export_sample("cornell_metals", 40, 30)


def test_every_step_reports_itself_in_order(cornell):
    said = []
    frame = run_in_gpu_context(pipeline.render_frame, cornell, preset("draft"), RenderSettings(40, 30),
                               None, lambda fraction, words: said.append((fraction, words)))
    assert frame is not None
    fractions = [f for f, _ in said]
    assert fractions == sorted(fractions) and 0.0 < fractions[0] and fractions[-1] < 1.0
    words = [w for _, w in said]
    bounces = frame.plan["indirect"]["bounces"]
    assert bounces >= 2
    for k in (1, bounces):
        assert any(w.startswith(f"Light paths: bounce {k} of {bounces}, ") for w in words), words
    assert "Shadow maps: AreaLight (1 of 1)" in words
    assert any(w.startswith("Reflection capture 1 of 3") for w in words)
    first = [i for i, w in enumerate(words) if w.startswith("Light paths: bounce")][0]
    shadows = words.index("Shadow maps: AreaLight (1 of 1)")
    capture = [i for i, w in enumerate(words) if w.startswith("Reflection capture 1")][0]
    tile = [i for i, w in enumerate(words) if w.startswith("Shading tile 1 of")][0]
    assert first < shadows < capture < tile


def test_the_time_left_is_the_tiles_rate_times_the_tiles_left():
    assert pipeline.time_left(6.0, 0, 4) == ""
    assert pipeline.time_left(6.0, 2, 4) == ", about 6 s left"
    assert pipeline.time_left(0.3, 3, 4) == ", under a second left"
    assert pipeline.time_left(6.0, 4, 4) == ""


@pytest.mark.parametrize("step", ["Light paths: bounce 1", "Shadow maps", "Reflection capture 1"])
def test_a_frame_stopped_at_any_step_returns_nothing_and_keeps_nothing(cornell, step):
    """Esc as soon as a step reports itself: no frame, nothing kept in the frame cache, and the
    ray tracer's workers closed (a frame rendered after it with the same cache is whole)."""
    said = []
    cache = pipeline.FrameCache()

    def progress(fraction, words):
        said.append(words)

    def stopped():
        return any(w.startswith(step) for w in said)

    frame = run_in_gpu_context(pipeline.render_frame, cornell, preset("draft"), RenderSettings(40, 30),
                               stopped, progress, cache)
    assert frame is None and cache.renderer is None and cache.captures.key is None
    assert not any(w.startswith("Shading tile") for w in said)
    frame = run_in_gpu_context(pipeline.render_frame, cornell, preset("draft"), RenderSettings(40, 30),
                               None, None, cache)
    assert frame is not None and frame.plan["reuse"]["why"] == "a first frame"
    cache.clear()
