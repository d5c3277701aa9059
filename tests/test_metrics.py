"""The comparison metrics and the EXR reader/writer hold known answers on synthetic images."""
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import image_metrics as metrics  # noqa: E402
from exr_io import read_multilayer_exr, write_small_exr  # noqa: E402


def _const(value, h=8, w=10):
    return np.full((h, w, 3), value, dtype=np.float32)


# -- relMSE, sRGB -------------------------------------------------------------------------------

def test_rel_mse_is_zero_for_identical_images():
    ref = np.random.default_rng(0).random((6, 7, 3))
    assert metrics.rel_mse(ref, ref) == 0.0


def test_rel_mse_against_black_is_squared_error_over_one_hundredth():
    # (0.1 - 0)² / (0 + 0.01) = 1
    assert metrics.rel_mse(_const(0.1), _const(0.0)) == pytest.approx(1.0)


def test_rel_mse_divides_by_reference_squared_plus_one_hundredth():
    # (2 - 1)² / (1 + 0.01)
    assert metrics.rel_mse(_const(2.0), _const(1.0)) == pytest.approx(1 / 1.01)


def test_rel_mse_ignores_alpha_and_counts_only_masked_pixels():
    ref = np.zeros((4, 4, 4))
    x = np.zeros((4, 4, 4))
    x[0, 0, :3] = 0.1            # error 1.0 in one pixel
    x[:, :, 3] = 5.0             # alpha differs everywhere: ignored
    assert metrics.rel_mse(x, ref) == pytest.approx(1.0 / 16)
    mask = np.zeros((4, 4), bool)
    mask[0, :2] = True
    assert metrics.rel_mse(x, ref, mask) == pytest.approx(0.5)


def test_srgb_encode_matches_the_standard_curve():
    linear = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0])
    expected = np.array([0.0, 0.04045, 0.46135, 0.73536, 1.0])
    np.testing.assert_allclose(metrics.srgb_encode(linear), expected, atol=2e-5)


# -- FLIP ----------------------------------------------------------------------------------------

def test_flip_is_zero_for_identical_images():
    ref = np.random.default_rng(1).random((32, 32, 3)).astype(np.float32)
    assert metrics.flip_ldr(ref, ref) == pytest.approx(0.0, abs=1e-6)


def test_flip_clips_before_comparing():
    # Both clip to white: no visible difference.
    assert metrics.flip_ldr(_const(3.0, 32, 32), _const(1.0, 32, 32)) == pytest.approx(0.0,
                                                                                      abs=1e-6)


def test_flip_grows_with_the_difference():
    ref = _const(0.2, 32, 32)
    small = metrics.flip_ldr(_const(0.22, 32, 32), ref)
    large = metrics.flip_ldr(_const(0.6, 32, 32), ref)
    black_white = metrics.flip_ldr(_const(0.0, 32, 32), _const(1.0, 32, 32))
    assert 0.0 < small < large < black_white <= 1.0
    assert black_white > 0.9


# -- Combined from passes ------------------------------------------------------------------------

def test_combined_from_passes_follows_cycles_formula():
    passes = {
        "Diffuse Direct": _const(0.5), "Diffuse Indirect": _const(0.25),
        "Diffuse Color": _const(0.8),
        "Glossy Direct": _const(1.0), "Glossy Indirect": _const(0.5),
        "Glossy Color": _const(0.2),
        "Emission": _const(0.05), "Environment": _const(0.01),
    }
    # (0.5 + 0.25)·0.8 + (1 + 0.5)·0.2 + 0.05 + 0.01 = 0.96
    np.testing.assert_allclose(metrics.combined_from_passes(passes), 0.96, rtol=1e-6)


def test_combined_from_passes_counts_missing_passes_as_zero():
    passes = {"Diffuse Direct": _const(0.5), "Diffuse Color": _const(0.8),
              "Glossy Color": _const(1.0)}
    np.testing.assert_allclose(metrics.combined_from_passes(passes), 0.4, rtol=1e-6)


# -- EXR -----------------------------------------------------------------------------------------

def test_small_exr_round_trip_keeps_passes_orientation_and_background_depth(tmp_path):
    h, w = 12, 16
    rng = np.random.default_rng(2)
    colour = rng.random((h, w, 3)).astype(np.float32)
    colour[0, 0] = (1.0, 0.0, 0.0)         # top-left marker: row 0 is the top
    depth = np.linspace(0.5, 7.0, h * w, dtype=np.float32).reshape(h, w, 1)
    depth[-1, -1] = 1e10                   # Cycles' background depth overflows half floats
    index = rng.integers(0, 6, (h, w, 1)).astype(np.float32)
    normal = rng.standard_normal((h, w, 3)).astype(np.float32)
    path = str(tmp_path / "ref.exr")
    write_small_exr(path, {"Combined": colour, "Depth": depth, "Object Index": index,
                           "Normal": normal, "Diffuse Direct": colour[:, :, 0]})
    back = read_multilayer_exr(path)
    assert set(back) == {"Combined", "Depth", "Object Index", "Normal", "Diffuse Direct"}
    np.testing.assert_allclose(back["Combined"], colour, rtol=1e-3, atol=1e-4)   # half
    np.testing.assert_array_equal(back["Combined"][0, 0], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(back["Depth"], depth)                        # float32
    np.testing.assert_array_equal(back["Object Index"], index)
    np.testing.assert_allclose(back["Normal"], normal, rtol=1e-3, atol=1e-3)
    assert back["Diffuse Direct"].shape == (h, w, 1)
    assert all(a.dtype == np.float32 for a in back.values())


def test_small_exr_rejects_passes_of_different_sizes(tmp_path):
    with pytest.raises(ValueError):
        write_small_exr(str(tmp_path / "x.exr"), {"Combined": _const(0.1, 4, 4),
                                                 "Depth": np.ones((5, 4))})


# -- edge_mismatch -------------------------------------------------------------------------------

def _disc_depth(h=48, w=64, cx=30.0, cy=22.0, radius=10.0, background=1e10):
    """A disc at depth 2 in front of a tilted plane (depth 5..7) that covers the left part;
    background elsewhere."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    depth = np.where(x < 45, 5.0 + 2.0 * x / w, background)
    depth[(x - cx) ** 2 + (y - cy) ** 2 <= radius ** 2] = 2.0
    return depth


def test_edge_mismatch_is_empty_for_identical_depth():
    ref = _disc_depth()
    result = metrics.edge_mismatch(ref, ref)
    assert result.count == 0 and result.max_distance_px == 0.0 and result.within(1)


def test_edge_mismatch_accepts_a_one_pixel_shift_and_rejects_three():
    ref = _disc_depth()
    one = metrics.edge_mismatch(_disc_depth(cx=31.0), ref)
    assert one.count > 0
    assert one.max_distance_px == 1.0 and one.within(1)
    three = metrics.edge_mismatch(_disc_depth(cx=33.0), ref)
    assert three.max_distance_px == 3.0 and not three.within(1)
    assert three.count > one.count


def test_edge_mismatch_sees_background_silhouette_shift():
    ref = _disc_depth()
    shifted = np.roll(ref, 2, axis=1)       # moves the plane/background edge by 2 px too
    shifted[:, :2] = ref[:, :2]
    result = metrics.edge_mismatch(shifted, ref)
    assert result.max_distance_px == 2.0
    # A 2-px shift changes the plane's depth ramp by ~1 %, within the 2 % tolerance: the
    # mismatches lie only along the disc and the plane's right edge.
    far_from_disc = np.abs(np.arange(48) - 22) > 12
    assert not result.mismatch[far_from_disc, 2:40].any()
    assert result.mismatch[far_from_disc, 45:47].all()


def test_edge_mismatch_compares_label_maps_exactly():
    labels = np.zeros((20, 20))
    labels[5:15, 5:15] = 3.0
    moved = np.zeros((20, 20))
    moved[5:15, 6:16] = 3.0
    result = metrics.edge_mismatch(moved, labels, rel_tol=0.0, background=np.inf)
    assert result.count == 20 and result.max_distance_px == 1.0


def test_edge_mismatch_reports_unexplained_pixels_as_infinitely_far():
    ref = np.full((10, 10), 1e10)
    test = ref.copy()
    test[5, 5] = 3.0                        # an object the reference has nowhere
    result = metrics.edge_mismatch(test, ref, max_radius=4)
    assert result.count == 1 and np.isinf(result.max_distance_px)


def test_flip_mask_averages_the_error_map_over_the_masked_pixels():
    ref = _const(0.5, 32, 32)
    test = ref.copy()
    test[:, 16:] = 0.0                      # the right half differs
    mask = np.zeros((32, 32), dtype=bool)
    assert metrics.flip_ldr(test, ref, mask=np.ones((32, 32), bool)) == pytest.approx(
        metrics.flip_ldr(test, ref), abs=1e-5)   # float32 vs float64 sums
    mask[:, :8] = True                      # far from the difference: no error there
    assert metrics.flip_ldr(test, ref, mask=mask) == pytest.approx(0.0, abs=1e-6)
    mask[:] = False
    mask[:, 24:] = True                     # inside it: more than the whole image's mean
    assert metrics.flip_ldr(test, ref, mask=mask) > metrics.flip_ldr(test, ref) > 0.0
    assert np.isnan(metrics.flip_ldr(test, ref, mask=np.zeros((32, 32), bool)))
    with pytest.raises(ValueError):
        metrics.flip_ldr(test, ref, mask=np.ones((8, 8), bool))
