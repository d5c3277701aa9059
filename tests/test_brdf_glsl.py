"""brdf.glsl held to its numpy twin (core/brdf.py), and the GGX distribution to its definition."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import brdf
from glsl_evaluate import evaluate_glsl
from gi_addon.gpu.shaders import library

RNG = np.random.default_rng(3)
LIBRARY = library("common.glsl", "fresnel.glsl", "brdf.glsl", defines={"FRESNEL_MODEL": 0})


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_ggx_eval_cos_glsl_matches_numpy():
    count = 2000
    n = unit(RNG.normal(size=(count, 3)))
    v = unit(n + 0.9 * RNG.normal(size=(count, 3)))
    l = unit(n + 0.9 * RNG.normal(size=(count, 3)))
    alpha = RNG.uniform(0.02, 1.0, count)
    n_ior, k_ior = np.array([0.16, 0.42, 1.38]), np.array([3.6, 2.47, 1.92])  # gold
    body = """
      Lobe lobe;
      lobe.weight = vec3(1.0); lobe.param_a = vec3(0.16, 0.42, 1.38); lobe.param_b = vec3(3.6, 2.47, 1.92);
      lobe.mode = FRESNEL_CONDUCTOR; lobe.roughness = sqrt(alpha); lobe.texture = -1;
      return vec4(ggx_eval_cos(lobe, alpha, n, v, l), 0.0);
    """
    got = evaluate_glsl(LIBRARY, body, {"n": n, "v": v, "l": l, "alpha": alpha})[:, :3]
    expect = brdf.ggx_eval_cos(1.0, n_ior, k_ior, alpha, n, v, l)
    assert (expect > 0).any(axis=1).mean() > 0.3
    np.testing.assert_allclose(got, expect, rtol=2e-3, atol=1e-5 * max(expect.max(), 1.0))


@pytest.mark.parametrize("alpha", [0.05, 0.3, 1.0])
def test_ggx_distribution_projects_to_one(alpha):
    """∫ D(h) (n·h) dω_h = 1 over the hemisphere."""
    cos_t = np.linspace(0.0, 1.0, 200001)
    integrand = brdf.ggx_d(cos_t, alpha) * cos_t * 2.0 * np.pi  # dω = 2π d(cos θ)
    assert np.trapz(integrand, cos_t) == pytest.approx(1.0, rel=2e-3)


def test_smith_lambda_vanishes_at_normal_incidence_and_grows_to_grazing():
    assert brdf.ggx_lambda(1.0, 0.5) == pytest.approx(0.0, abs=1e-12)
    assert brdf.ggx_lambda(0.1, 0.5) > brdf.ggx_lambda(0.5, 0.5) > 0.0
