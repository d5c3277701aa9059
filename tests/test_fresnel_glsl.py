"""shaders/fresnel.glsl against its numpy twin gi_addon.core.fresnel, evaluated on the GPU (llvmpipe
here) through tests/glsl_evaluate.py: within 1e-5 on a (cos theta, n, k) grid with the extremes, and
finite and in [0, 1] in float32 at the extremes."""
import numpy as np
import pytest

from gi_addon.core import fresnel
from gpu_context import run_in_gpu_context
from glsl_evaluate import evaluate_glsl, evaluate_glsl_in_context
from gi_addon.gpu.shaders import load_glsl

COS = np.array([-0.1, -1e-9, 0.0, 1e-8, 1e-4, 0.01, 0.1, 1 / 7, 0.3, 0.5, 0.7, 0.9, 0.99,
                1.0 - 1e-7, 1.0, 1.0 + 1e-9, 1.1])
N = np.array([1e-9, 0.05, 0.3, 1.0, 1.5, 3.0, 10.0, 1e3])
K = np.array([0.0, 1e-3, 0.5, 3.0, 10.0, 100.0])
TOLERANCE = 1e-5

# Grid points as float32, as the GPU sees them; numpy is fed the same rounded values.
c_grid, n_grid, k_grid = (a.ravel().astype(np.float32).astype(np.float64) for a in np.meshgrid(COS, N, K, indexing="ij"))
f0_grid = fresnel.f0_from_nk(n_grid, k_grid).astype(np.float32).astype(np.float64)
tint_grid = np.resize(np.array([0.0, 0.3, 0.8, 1.0], np.float32), c_grid.size).astype(np.float64)

SCALAR_CASES = {
    "exact": ("fresnel_exact(c, n, k)", lambda: fresnel.exact(c_grid, n_grid, k_grid)),
    "schlick": ("fresnel_schlick(c, f0)", lambda: fresnel.schlick(c_grid, f0_grid)),
    "lazanyi": ("fresnel_lazanyi(c, n, k)", lambda: fresnel.lazanyi(c_grid, n_grid, k_grid)),
    "lazanyi_compensated": ("fresnel_lazanyi_compensated(c, n, k, 6.0)",
                            lambda: fresnel.lazanyi_compensated(c_grid, n_grid, k_grid, 6.0)),
    "lazanyi_compensated_alpha_4": ("fresnel_lazanyi_compensated(c, n, k, 4.0)",
                                    lambda: fresnel.lazanyi_compensated(c_grid, n_grid, k_grid, 4.0)),
    "f82_tint": ("fresnel_f82_tint(c, f0, tint)", lambda: fresnel.f82_tint(c_grid, f0_grid, tint_grid)),
}


@pytest.fixture(scope="module")
def gpu_results():
    """Every GLSL case, evaluated in one GPU context render (one start-up for the module)."""
    library = load_glsl("fresnel.glsl")
    params = fresnel.fit(n_grid, k_grid, iterations=5).astype(np.float32)
    inputs = {"c": c_grid, "n": n_grid, "k": k_grid, "f0": f0_grid, "tint": tint_grid, "p": params}
    rgb = {"c": c_grid, "n3": np.stack([n_grid, np.roll(n_grid, 1), np.roll(n_grid, 2)], 1),
           "k3": np.stack([k_grid, np.roll(k_grid, 1), np.roll(k_grid, 2)], 1)}
    rgb["f03"] = fresnel.f0_from_nk(rgb["n3"], rgb["k3"])
    rgb["t3"] = np.stack([tint_grid, np.roll(tint_grid, 1), np.roll(tint_grid, 3)], 1)
    rgb_params = fresnel.fit(rgb["n3"], rgb["k3"], iterations=5).astype(np.float32)  # (M, 3, 4)
    for j, name in enumerate(("p0", "p1", "p2", "p3")):
        rgb[name] = rgb_params[:, :, j]
    rgb_cases = {
        "exact": "fresnel_exact(c, n3, k3)",
        "schlick": "fresnel_schlick(c, f03)",
        "lazanyi": "fresnel_lazanyi(c, n3, k3)",
        "lazanyi_compensated": "fresnel_lazanyi_compensated(c, n3, k3, 6.0)",
        "f82_tint": "fresnel_f82_tint(c, f03, t3)",
        "fitted": "fresnel_fitted(c, p0, p1, p2, p3)",
    }

    def run():
        out = {name: evaluate_glsl_in_context(library, expr, inputs)[:, 0] for name, (expr, _) in SCALAR_CASES.items()}
        out["fitted"] = evaluate_glsl_in_context(library, "fresnel_fitted(c, p)", inputs)[:, 0]
        out["rgb"] = {name: evaluate_glsl_in_context(library, expr, rgb)[:, :3] for name, expr in rgb_cases.items()}
        return out

    results = run_in_gpu_context(run)
    results["params"] = params.astype(np.float64)
    results["rgb_inputs"] = rgb
    results["rgb_params"] = rgb_params.astype(np.float64)
    return results


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SCALAR_CASES))
def test_glsl_matches_numpy_within_1e_5_on_the_grid(gpu_results, name):
    expected = SCALAR_CASES[name][1]()
    error = np.abs(gpu_results[name] - expected)
    worst = int(np.argmax(error))
    assert error[worst] <= TOLERANCE, (c_grid[worst], n_grid[worst], k_grid[worst], gpu_results[name][worst], expected[worst])


def test_glsl_fitted_matches_numpy_within_1e_5_on_the_grid(gpu_results):
    np.testing.assert_allclose(gpu_results["fitted"], fresnel.fitted(c_grid, gpu_results["params"]), atol=TOLERANCE)


def test_glsl_rgb_versions_match_numpy_per_channel(gpu_results):
    rgb = gpu_results["rgb_inputs"]
    c = rgb["c"][:, None]
    expected = {
        "exact": fresnel.exact(c, rgb["n3"], rgb["k3"]),
        "schlick": fresnel.schlick(c, rgb["f03"]),
        "lazanyi": fresnel.lazanyi(c, rgb["n3"], rgb["k3"]),
        "lazanyi_compensated": fresnel.lazanyi_compensated(c, rgb["n3"], rgb["k3"], 6.0),
        "f82_tint": fresnel.f82_tint(c, rgb["f03"], rgb["t3"]),
        "fitted": fresnel.fitted(c, gpu_results["rgb_params"]),
    }
    for name, value in expected.items():
        np.testing.assert_allclose(gpu_results["rgb"][name], value, atol=TOLERANCE, err_msg=name)


def test_glsl_models_are_finite_and_in_unit_range_in_float32_at_the_extremes(gpu_results):
    for name in list(SCALAR_CASES) + ["fitted"]:
        value = gpu_results[name]
        assert np.all(np.isfinite(value)), name
        assert value.min() >= 0.0 and value.max() <= 1.0, name


def test_glsl_exact_is_zero_without_an_interface_even_at_grazing():
    c = np.array([0.0, 1e-8, 1e-4, 0.5, 1.0])
    out = evaluate_glsl(load_glsl("fresnel.glsl"), "fresnel_exact(c, 1.0, 0.0)", {"c": c})
    np.testing.assert_array_equal(out[:, 0], 0.0)


def test_evaluate_glsl_passes_vector_inputs_and_function_bodies():
    x = np.arange(12, dtype=np.float64).reshape(6, 2)
    y = np.linspace(0.0, 1.0, 6)
    body = "vec2 s = x * 2.0; return vec4(s, y, s.x + y);"
    out = evaluate_glsl("", body, {"x": x, "y": y})
    np.testing.assert_allclose(out, np.column_stack([2 * x, y, 2 * x[:, 0] + y]), atol=1e-6)
