"""Pixel alignment with Cycles: our Depth pass and silhouettes against Cycles' for perspective,
orthographic, shifted and non-square cameras (references: 1 sample through pixel centres)."""
from __future__ import annotations

import numpy as np
import pytest

from engine_render import open_sample, reference, render_passes
from image_metrics import edge_mismatch

CAMERAS = ("perspective", "orthographic", "shifted", "nonsquare")


@pytest.mark.parametrize("kind", CAMERAS)
def test_depth_and_silhouettes_match_cycles_within_one_pixel(kind):
    ref = reference(f"camera_{kind}")["Depth"][..., 0]
    h, w = ref.shape
    scene = open_sample(f"camera_{kind}")
    ours = render_passes(scene, w, h, preset='DRAFT')["Depth"][..., 0]
    assert ours.shape == ref.shape
    result = edge_mismatch(ours, ref, rel_tol=0.01)
    assert result.within(1), f"{result.count} pixels off, up to {result.max_distance_px} px"
    # Away from edges the depths agree tightly (same rays through the same pixel centres).
    both = (ours < 1e9) & (ref < 1e9) & ~result.mismatch
    assert both.sum() > 0.9 * (ref < 1e9).sum()
    assert np.max(np.abs(ours[both] - ref[both]) / ref[both]) < 1e-3


@pytest.mark.parametrize("kind", CAMERAS)
def test_object_index_matches_cycles_away_from_edges(kind):
    ref = reference(f"camera_{kind}")
    h, w = ref["Depth"].shape[:2]
    ours = render_passes(open_sample(f"camera_{kind}"), w, h, preset='DRAFT')
    index, ref_index = ours["Object Index"][..., 0], ref["Object Index"][..., 0]
    assert set(np.unique(ref_index)) >= {0.0, 1.0, 2.0}
    # Same rays through the same pixel centres: the same object, except where a silhouette
    # passes within a pixel (the Depth test bounds those).
    edges = edge_mismatch(ours["Depth"][..., 0], ref["Depth"][..., 0], rel_tol=0.01).mismatch
    agree = (index == ref_index) | edges
    assert agree.mean() > 0.995, agree.mean()
