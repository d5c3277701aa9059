"""Numpy Fresnel models (gi_addon.core.fresnel): exact against closed forms, each approximation's
error bound over the preset metals, and stability at the extremes."""
import numpy as np
import pytest

from gi_addon.core import fresnel, metals

THETA = np.linspace(0.0, 0.5 * np.pi, 4001)
COS_THETA = np.cos(THETA)


def _cycles_conductor(c, n, k):
    """Independent real-valued form (Cycles fresnel_conductor_polarized, ambient IOR 1)."""
    t1 = n * n - k * k - (1.0 - c * c)
    t2 = np.sqrt(t1 * t1 + (2.0 * n * k) ** 2)
    u2, v2 = 0.5 * (t2 + t1), np.maximum(0.5 * (t2 - t1), 0.0)
    u, v = np.sqrt(u2), np.sqrt(v2)
    rs = ((c - u) ** 2 + v2) / ((c + u) ** 2 + v2)
    t3, t4 = (n * n - k * k) * c, 2.0 * n * k * c
    rp = ((t3 - u) ** 2 + (t4 - v) ** 2) / ((t3 + u) ** 2 + (t4 + v) ** 2)
    return 0.5 * (rs + rp)


def _dielectric(c, eta):
    """Textbook dielectric Fresnel (Hecht, Optics, 4.34/4.40), outside IOR 1, no TIR (eta > 1)."""
    cos_t = np.sqrt(1.0 - (1.0 - c * c) / eta ** 2)
    rs = (c - eta * cos_t) / (c + eta * cos_t)
    rp = (eta * c - cos_t) / (eta * c + cos_t)
    return 0.5 * (rs * rs + rp * rp)


@pytest.mark.parametrize("n,k", [(0.05, 3.6), (0.16, 3.6), (1.5, 7.7), (2.9, 3.1), (1.0, 0.5), (4.0, 0.2)])
def test_exact_at_normal_incidence_is_the_closed_form(n, k):
    assert fresnel.exact(1.0, n, k) == pytest.approx(((n - 1) ** 2 + k * k) / ((n + 1) ** 2 + k * k), abs=1e-14)


@pytest.mark.parametrize("n,k", [(0.05, 3.6), (1.5, 7.7), (2.9, 3.1), (1.5, 0.0), (0.5, 0.0)])
def test_exact_reaches_one_at_grazing(n, k):
    assert fresnel.exact(0.0, n, k) == pytest.approx(1.0, abs=1e-12)
    assert fresnel.exact(1e-8, n, k) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("eta", [1.01, 1.33, 1.5, 2.4, 4.0])
def test_exact_with_zero_k_is_the_textbook_dielectric(eta):
    np.testing.assert_allclose(fresnel.exact(COS_THETA, eta, 0.0), _dielectric(COS_THETA, eta), atol=1e-12)


def test_exact_with_n_below_one_and_no_k_totally_reflects_past_the_critical_angle():
    eta = 0.5  # critical angle asin(0.5) = 30 degrees
    c = np.cos(np.radians([31.0, 45.0, 89.0]))
    np.testing.assert_allclose(fresnel.exact(c, eta, 0.0), 1.0, atol=1e-12)


@pytest.mark.parametrize("n,k", [(0.05, 3.6), (0.3, 2.5), (1.5, 7.7), (2.9, 3.1), (1.2, 0.01), (30.0, 50.0)])
def test_exact_matches_the_independent_real_valued_form(n, k):
    np.testing.assert_allclose(fresnel.exact(COS_THETA, n, k), _cycles_conductor(COS_THETA, n, k), atol=1e-12)


def test_exact_stays_in_unit_range_for_every_preset_metal():
    for name in metals.PRESET_NAMES:
        n, k = metals.preset(name)
        f = fresnel.exact(COS_THETA[:, None], n, k)
        assert f.min() >= 0.0 and f.max() <= 1.0


def test_schlick_equals_lazanyi_when_fed_the_exact_f0():
    n, k = metals.preset("iron")
    np.testing.assert_allclose(fresnel.schlick(COS_THETA[:, None], fresnel.f0_from_nk(n, k)),
                               fresnel.lazanyi(COS_THETA[:, None], n, k), atol=1e-14)


def test_lazanyi_is_exact_at_normal_and_grazing_incidence():
    n, k = metals.preset("chromium")
    np.testing.assert_allclose(fresnel.lazanyi(1.0, n, k), fresnel.exact(1.0, n, k), atol=1e-14)
    np.testing.assert_allclose(fresnel.lazanyi(0.0, n, k), 1.0, atol=1e-14)


@pytest.mark.parametrize("alpha", [4.0, 6.0, 9.0])
def test_lazanyi_compensated_is_exact_at_0_90_degrees_and_at_its_pin_angle(alpha):
    n, k = metals.preset("titanium")
    c_bar = 1.0 / (1.0 + alpha)
    for c in (0.0, c_bar, 1.0):
        np.testing.assert_allclose(fresnel.lazanyi_compensated(c, n, k, alpha), fresnel.exact(c, n, k), atol=1e-12)


def test_f82_tint_matches_cycles_at_the_f82_angle_and_reduces_to_schlick_for_white_tint():
    f0, tint = np.array([0.9, 0.6, 0.3]), np.array([0.8, 0.95, 0.5])
    schlick_82 = fresnel.schlick(fresnel.F82_COS, f0)
    np.testing.assert_allclose(fresnel.f82_tint(fresnel.F82_COS, f0, tint), tint * schlick_82, atol=1e-12)
    np.testing.assert_allclose(fresnel.f82_tint(COS_THETA[:, None], f0, 1.0),
                               fresnel.schlick(COS_THETA[:, None], f0), atol=1e-14)
    # Cycles' B, by hand: F_Schlick(1/7) * 7 / (6/7)^6 * (1 - tint).
    b = (f0 + (1 - f0) * (6 / 7) ** 5) * 7 / (6 / 7) ** 6 * (1 - tint)
    np.testing.assert_allclose(fresnel.f82_tint_b(f0, tint), b, rtol=1e-14)


def test_f82_tint_fitted_at_82_degrees_equals_lazanyi_compensated_with_alpha_6():
    n, k = metals.preset("nickel")
    f0 = fresnel.f0_from_nk(n, k)
    tint = fresnel.exact(fresnel.F82_COS, n, k) / fresnel.schlick(fresnel.F82_COS, f0)
    np.testing.assert_allclose(fresnel.f82_tint(COS_THETA[:, None], f0, tint),
                               fresnel.lazanyi_compensated(COS_THETA[:, None], n, k, 6.0), atol=1e-12)


def _worst_error(model):
    worst = 0.0
    for name in metals.PRESET_NAMES:
        n, k = metals.preset(name)
        worst = max(worst, float(np.max(np.abs(model(COS_THETA[:, None], n, k) - fresnel.exact(COS_THETA[:, None], n, k)))))
    return worst


def test_schlick_worst_error_over_presets_is_about_0_2():
    # bench/results/fresnel.md: 0.199 (chromium R, 83 degrees).
    worst = _worst_error(lambda c, n, k: fresnel.schlick(c, fresnel.f0_from_nk(n, k)))
    assert 0.19 < worst < 0.21


def test_lazanyi_compensated_worst_error_over_presets_is_below_0_025():
    # bench/results/fresnel.md: 0.0243 (chromium R).
    assert 0.015 < _worst_error(fresnel.lazanyi_compensated) < 0.025


@pytest.fixture(scope="module")
def preset_fits():
    n = np.array([metals.preset(name)[0] for name in metals.PRESET_NAMES])
    k = np.array([metals.preset(name)[1] for name in metals.PRESET_NAMES])
    return n, k, fresnel.fit(n, k)


def test_fitted_model_stays_within_0_003_of_exact_for_all_ten_presets(preset_fits):
    n, k, params = preset_fits
    assert params.shape == (10, 3, fresnel.FIT_PARAMS)
    dense = np.cos(np.linspace(0.0, 0.5 * np.pi, 18001))[:, None, None]
    error = np.abs(fresnel.fitted(dense, params) - fresnel.exact(dense, n, k))
    assert error.max() <= 0.003
    assert error.max() < 0.0025  # measured 0.0022 (aluminium G): keep the margin visible


def test_fitted_model_reaches_one_at_grazing_and_near_f0_at_normal_incidence(preset_fits):
    n, k, params = preset_fits
    np.testing.assert_allclose(fresnel.fitted(0.0, params), 1.0, atol=1e-14)
    assert np.max(np.abs(fresnel.fitted(1.0, params) - fresnel.f0_from_nk(n, k))) < 0.003


def test_fit_broadcasts_over_scalars_and_channels():
    assert fresnel.fit(2.9, 3.1).shape == (fresnel.FIT_PARAMS,)
    single = fresnel.fit(np.array([2.9, 0.05]), np.array([3.1, 3.6]))
    assert single.shape == (2, fresnel.FIT_PARAMS)
    np.testing.assert_allclose(single[0], fresnel.fit(2.9, 3.1), atol=1e-12)


EXTREME_COS = np.array([-0.1, -1e-9, 0.0, 1e-8, 0.5, 1.0 - 1e-7, 1.0, 1.0 + 1e-9, 1.1])
EXTREME_NK = [(1e-9, 0.0), (1e-9, 3.0), (0.05, 3.6), (1.0, 0.0), (1.5, 0.0), (2.0, 100.0),
              (1e3, 0.0), (1e3, 100.0), (0.05, 0.0)]


def _all_models(c, n, k):
    f0 = fresnel.f0_from_nk(n, k)
    return {
        "exact": fresnel.exact(c, n, k),
        "schlick": fresnel.schlick(c, f0),
        "lazanyi": fresnel.lazanyi(c, n, k),
        "lazanyi_compensated": fresnel.lazanyi_compensated(c, n, k),
        "f82_tint": fresnel.f82_tint(c, f0, 0.9),
        "fitted": fresnel.fitted(c, fresnel.fit(n, k, iterations=30)),
    }


@pytest.mark.parametrize("n,k", EXTREME_NK)
def test_every_model_is_finite_and_in_unit_range_at_the_extremes(n, k):
    for name, f in _all_models(EXTREME_COS, n, k).items():
        assert np.all(np.isfinite(f)), name
        assert f.min() >= 0.0 and f.max() <= 1.0, name


def test_exact_is_zero_everywhere_without_an_interface():
    np.testing.assert_array_equal(fresnel.exact(EXTREME_COS, 1.0, 0.0), 0.0)


def test_cos_theta_outside_unit_range_is_clamped():
    n, k = 0.05, 3.6
    assert fresnel.exact(-0.1, n, k) == fresnel.exact(0.0, n, k)
    assert fresnel.exact(1.1, n, k) == fresnel.exact(1.0, n, k)


def test_vanishing_n_is_a_perfect_mirror_within_1e_5():
    for k in (0.0, 3.0):
        np.testing.assert_allclose(fresnel.exact(EXTREME_COS, 1e-9, k), 1.0, atol=1e-5)


def test_huge_n_or_k_reflects_almost_everything_at_normal_incidence():
    assert fresnel.exact(1.0, 1e3, 0.0) == pytest.approx((999 / 1001) ** 2, abs=1e-12)
    assert fresnel.exact(1.0, 2.0, 100.0) == pytest.approx((1 + 1e4) / (9 + 1e4), abs=1e-12)
