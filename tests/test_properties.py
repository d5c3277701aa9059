"""Stability at the extremes, as properties: the numpy twins and the planner under generated
inputs far outside what the sample scenes hold (roughness 0 and 1, n and k from 0 to 10³,
distances from 0 to 10⁶, degenerate triangles, tiny and huge lights), with what must hold
whatever the input: no NaN or Inf, values in their range, energy ≤ 1 in a white furnace,
reciprocity, and errors that do not grow where a knob buys more.

Hypothesis draws the inputs. The draw is derandomized (the same examples every run, nothing
kept between runs): a failure here is the same failure on every machine, never one at random.
Every shader formula is held to its twin elsewhere (test_*_glsl.py), so what holds for a twin
here holds for the GLSL.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st
from hypothesis.internal.conjecture import providers

from gi_addon.core import (brdf, clusters, cubemap, film, fresnel, layering, lights, planner,
                           quality as q, refraction, vpl, vpl_triage)
from gi_addon.scene import CoatLayer, SpecularLayer

# Hypothesis also draws, now and then, constants it finds in the source of whatever local modules
# are imported at the time: which those are differs between this file alone and the whole suite,
# so the examples would too. Without them the examples depend on this file only (the version is
# pinned in requirements.txt; a rename there fails here, loudly).
providers._get_local_constants = lambda: providers.Constants()

settings.register_profile("gi_addon", derandomize=True, database=None, deadline=None,
                          max_examples=150, print_blob=False,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("gi_addon")


def finite(a) -> bool:
    return bool(np.all(np.isfinite(np.asarray(a, np.float64))))


def spread(lo: float, hi: float):
    """Floats from lo to hi, log-uniform with their ends, for quantities spanning decades."""
    return st.one_of(st.sampled_from([lo, hi]),
                     st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e))


unit_interval = st.one_of(st.sampled_from([0.0, 1.0, 1e-9, 1.0 - 1e-9]), st.floats(0.0, 1.0))
ior_n = st.one_of(st.just(0.0), spread(1e-3, 1e3))
ior_k = st.one_of(st.just(0.0), spread(1e-3, 1e2))
roughness = st.one_of(st.sampled_from([0.0, 1e-4, 1.0]), st.floats(0.0, 1.0))


@st.composite
def unit_vectors(draw, upper: bool = False):
    """Unit vectors, axis-aligned and near-axis ones included; upper: z ≥ 0 (the hemisphere of
    a normal (0, 0, 1))."""
    axis = draw(st.booleans())
    if axis:
        v = np.zeros(3)
        v[draw(st.integers(0, 2))] = draw(st.sampled_from([-1.0, 1.0]))
        v = v + draw(st.sampled_from([0.0, 1e-9, 1e-4])) * np.array([0.3, -0.7, 0.2])
    else:
        v = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(3)])
    assume(np.linalg.norm(v) > 1e-6)
    v = v / np.linalg.norm(v)
    if upper:
        v[2] = abs(v[2])
    return v


# --- Fresnel ----------------------------------------------------------------------------------

@given(cos=st.one_of(unit_interval, st.floats(-2.0, 3.0)), n=ior_n, k=ior_k)
def test_every_fresnel_model_is_a_reflectance_for_any_metal(cos, n, k):
    """F ∈ [0, 1] and finite for every model, n ∈ [0, 10³], k ∈ [0, 10²], any cosine (clamped
    into [0, 1]), as core/fresnel.py promises."""
    values = [fresnel.exact(cos, n, k), fresnel.schlick(cos, fresnel.f0_from_nk(n, k)),
              fresnel.lazanyi(cos, n, k), fresnel.lazanyi_compensated(cos, n, k)]
    for value in values:
        assert finite(value) and 0.0 <= float(value) <= 1.0


@given(n=ior_n, k=ior_k)
def test_exact_fresnel_ends_at_f0_and_at_one(n, k):
    """Normal incidence gives F0 = ((n − 1)² + k²) / ((n + 1)² + k²); grazing gives 1 (an
    interface: not n = 1, k = 0); Lazányi's form is exact at both ends, compensated or not."""
    f0 = float(fresnel.f0_from_nk(n, k))
    assert float(fresnel.exact(1.0, n, k)) == pytest.approx(f0, rel=1e-9, abs=1e-12)
    for model in (fresnel.lazanyi, fresnel.lazanyi_compensated):
        assert float(model(1.0, n, k)) == pytest.approx(f0, rel=1e-9, abs=1e-12)
        assert float(model(0.0, n, k)) == pytest.approx(1.0, abs=1e-9)
    if abs(max(n, fresnel.N_MIN) - 1.0) > 1e-3 or k > 1e-3:
        assert float(fresnel.exact(0.0, n, k)) == pytest.approx(1.0, abs=1e-6)


@given(cos=unit_interval, eta=spread(1.0 + 1e-6, 1e3))
def test_the_two_dielectric_fresnels_agree(cos, eta):
    """The conductor formula at k = 0 and layering's dielectric formula are one Fresnel."""
    assert float(fresnel.exact(cos, eta, 0.0)) == pytest.approx(
        float(layering.fresnel_dielectric(cos, eta)), abs=1e-9)


@given(cos=unit_interval, eta=spread(1e-3, 1.0 - 1e-6))
def test_total_internal_reflection_beyond_the_critical_angle(cos, eta):
    """From a denser medium (η < 1): F = 1 where sin θ > η, and below it a reflectance."""
    f = float(layering.fresnel_dielectric(cos, eta))
    assert 0.0 <= f <= 1.0
    if 1.0 - cos * cos > eta * eta * (1.0 + 1e-9):
        assert f == 1.0
    d = np.array([math.sqrt(max(1.0 - cos * cos, 0.0)), 0.0, -cos])
    t, total = refraction.refract(d, np.array([0.0, 0.0, 1.0]), 1.0 / eta)
    assert bool(total) == (f == 1.0 and 1.0 - cos * cos > eta * eta)


@given(cos=unit_interval, f0=unit_interval, tint=unit_interval)
def test_f82_tint_is_a_reflectance_and_schlick_when_untinted(cos, f0, tint):
    value = float(fresnel.f82_tint(cos, f0, tint))
    assert finite(value) and 0.0 <= value <= 1.0
    assert float(fresnel.f82_tint(1.0, f0, tint)) == pytest.approx(f0, abs=1e-12)
    assert float(fresnel.f82_tint(cos, f0, 1.0)) == pytest.approx(float(fresnel.schlick(cos, f0)), abs=1e-12)


@settings(max_examples=25)
@given(n=spread(0.05, 50.0), k=spread(1.0, 50.0))
def test_the_fitted_fresnel_is_no_worse_than_the_models_it_contains(n, k):
    """Our minimax fit's family holds Lazányi's form and its compensated one, so over all angles
    its worst error is at most theirs (a knob that buys more never costs accuracy), for any
    metal (k ≥ 1)."""
    c = np.cos(np.linspace(0.0, 0.5 * np.pi, 1025))
    truth = fresnel.exact(c, n, k)
    fit_error = np.abs(fresnel.fitted(c, fresnel.fit(n, k)) - truth).max()
    for model in (fresnel.lazanyi, fresnel.lazanyi_compensated):
        assert fit_error <= np.abs(model(c, n, k) - truth).max() + 2e-4


# --- GGX --------------------------------------------------------------------------------------

@given(alpha=spread(brdf.MIN_ALPHA, 1.0), cos=unit_interval)
def test_ggx_terms_are_finite_and_non_negative(alpha, cos):
    for value in (brdf.ggx_d(cos, alpha), brdf.ggx_lambda(cos, alpha)):
        assert finite(value) and float(value) >= 0.0


@given(alpha=spread(brdf.MIN_ALPHA, 1.0), v=unit_vectors(upper=True), l=unit_vectors(upper=True),
       n_ior=spread(0.1, 10.0), k_ior=st.one_of(st.just(0.0), spread(0.01, 10.0)))
def test_the_conductor_lobe_is_reciprocal(alpha, v, l, n_ior, k_ior):
    """f(v, l) = f(l, v): BRDF × cos l over cos l, both ways round (Helmholtz)."""
    z = np.array([0.0, 0.0, 1.0])
    assume(v[2] > 1e-3 and l[2] > 1e-3)
    there = brdf.ggx_eval_cos(1.0, n_ior, k_ior, alpha, z, v, l) / l[2]
    back = brdf.ggx_eval_cos(1.0, n_ior, k_ior, alpha, z, l, v) / v[2]
    assert finite(there) and np.all(there >= 0.0)
    np.testing.assert_allclose(there, back, rtol=1e-9, atol=1e-300)


def test_the_lobe_albedo_is_at_most_one_everywhere():
    """The white furnace of one GGX lobe (no Fresnel): every entry of the albedo table."""
    table = brdf.albedo_table()
    assert finite(table) and table.min() >= 0.0 and table.max() <= 1.0 + 1e-6


@given(alpha=spread(brdf.MIN_ALPHA, 1.0), cos=unit_interval, fss=unit_interval)
def test_multiscatter_gives_back_at_most_what_single_scattering_lost(alpha, cos, fss):
    """E + Fms (1 − E) ≤ 1: Multiscatter GGX's compensation never makes a lobe reflect more
    than it receives (Fss ≤ 1)."""
    e = float(brdf.ggx_albedo(alpha, cos))
    fms = layering.multiscatter_fms(np.full(3, fss), alpha)
    total = e + fms * (1.0 - e)
    assert finite(total) and np.all(total <= 1.0 + 1e-12) and np.all(fms >= 0.0)


@settings(max_examples=60)
@given(alpha=spread(0.01, 1.0), v=unit_vectors(upper=True), c=unit_vectors(upper=True),
       small=st.floats(0.0, 1.0), grow=st.floats(0.0, 1.0))
def test_a_larger_cap_holds_at_least_as_much_of_the_lobe(alpha, v, c, small, grow):
    """∫ over a cap grows with the cap (the clusters' lobe integral), and the whole hemisphere
    holds the lobe's albedo, for views at least 30° above the horizon, within 0.18: the cap
    integral's own error on the largest cap there is (at most 0.16 over 3000 random α 0.01–1
    and views; clusters' caps are small and normalized, a light's can be this large). Nearer
    grazing, where a narrow lobe's cap once lost its whole mass (its half vectors turn faster
    than the edge's pieces followed; they are halved there now), tests/test_clusters.py holds
    random caps within 0.35 of the albedo against Monte Carlo."""
    z = np.array([0.0, 0.0, 1.0])
    assume(v[2] > 0.05)
    s2_small, s2_large = small * small, small * small + grow * (1.0 - small * small)
    samples = brdf.lobe_samples(alpha, z, v)
    inner, _ = brdf.ggx_cap_integral(alpha, z, v, c, s2_small, samples=samples)
    outer, _ = brdf.ggx_cap_integral(alpha, z, v, c, s2_large, samples=samples)
    assert finite([inner, outer]) and 0.0 <= float(inner) <= float(outer) * (1.0 + 1e-3) + 1e-9
    if v[2] < 0.5:
        return
    whole, _ = brdf.ggx_cap_integral(alpha, z, v, z, 1.0, samples=samples)
    assert float(whole) == pytest.approx(float(brdf.ggx_albedo(alpha, v[2])), abs=0.18)


# --- the Principled layering ------------------------------------------------------------------

@given(f0=unit_interval, ior=spread(1.0, 1e3), r=roughness, ms=st.booleans(), cos=unit_interval)
def test_a_white_furnace_under_the_specular_layer_reflects_at_most_one(f0, ior, r, ms, cos):
    """Specular albedo + the diffuse it leaves (a white base) ≤ 1, per channel, for any F0, IOR
    and roughness; both in [0, 1]."""
    layer = SpecularLayer(np.array([f0, 0.5 * f0, 0.0]), ior, r, ms)
    albedo = layering.layer_albedo(layer.f0, layer.ior, layer.roughness, layer.multiscatter, cos)
    kept = layering.attenuation(layer, cos)
    assert finite(albedo) and finite(kept)
    assert np.all(albedo >= 0.0) and 0.0 <= float(kept) <= 1.0
    assert np.all(albedo + kept <= 1.0 + 1e-9)


@given(weight=unit_interval, ior=st.one_of(st.just(1.0), spread(1.0, 1e3)), r=roughness,
       tint=unit_interval, cos=unit_interval)
def test_a_white_furnace_under_the_coat_reflects_at_most_one(weight, ior, r, tint, cos):
    """The coat's reflection + what it leaves of a white mirror under it ≤ 1 (the attenuation as
    the shader reads it, from its curve: its interpolation must not add light), and its factor
    and transmittance lie in [0, 1]."""
    coat = CoatLayer(weight, ior, r, np.array([tint, 1.0, 0.0]))
    factor = layering.coat_factor(coat, cos)
    through = layering.coat_transmittance(coat, cos)
    assert finite(factor) and finite(through)
    assert np.all((0.0 <= factor) & (factor <= 1.0)) and np.all((0.0 <= through) & (through <= 1.0))
    reflected = 0.0 if ior <= 1.0 else weight * float(layering.coat_lobe_albedo(coat, cos))
    assert reflected + float(factor.max()) <= 1.0 + 0.01


@given(d=unit_vectors(), eta=spread(1e-3, 1e3), f0=unit_interval)
def test_refraction_keeps_snells_law_and_transmits_a_fraction(d, eta, f0):
    """A ray into a surface (any direction, flipped to go in), any relative IOR: the refracted
    ray is a unit vector with sin θ_t = η sin θ_i, or total internal reflection mirrors it;
    what the interface lets through lies in [0, 1]."""
    n = np.array([0.0, 0.0, 1.0])
    d = d.copy()
    d[2] = -abs(d[2])
    assume(d[2] < -1e-6)
    t, total = refraction.refract(d, n, eta)
    assert finite(t) and abs(np.linalg.norm(t) - 1.0) < 1e-9
    sin_i = math.sqrt(max(1.0 - d[2] * d[2], 0.0))
    if bool(total):
        np.testing.assert_allclose(t, d * np.array([1.0, 1.0, -1.0]), atol=1e-12)
    else:
        assert math.sqrt(max(1.0 - t[2] * t[2], 0.0)) == pytest.approx(eta * sin_i, abs=1e-9)
        assert t[2] <= 0.0
    through = refraction.transmission(-d[2], 1.0 / eta, np.full(3, f0))
    assert finite(through) and np.all((0.0 <= through) & (through <= 1.0))


# --- lights -----------------------------------------------------------------------------------

@given(cos=st.floats(-1.0, 1.0), small=unit_interval, grow=unit_interval)
def test_cap_irradiance_lies_between_none_and_the_whole_cap_and_grows_with_it(cos, small, grow):
    s2_small = small
    s2_large = small + grow * (1.0 - small)
    e_small, e_large = (float(lights.cap_irradiance(cos, s2)) for s2 in (s2_small, s2_large))
    assert finite([e_small, e_large])
    assert 0.0 <= e_small <= math.pi * max(s2_small, 1e-12) * (1.0 + 1e-9) + 1e-12
    assert e_small <= e_large + 1e-9 * max(e_large, 1.0)


@st.composite
def points(draw, scale=st.one_of(st.just(0.0), spread(1e-6, 1e6))):
    return np.array([draw(st.floats(-1.0, 1.0)) for _ in range(3)]) * draw(scale)


@given(x=points(), n=unit_vectors(), a=points(), b=points(), c=points(), collapse=st.integers(0, 3))
def test_polygon_irradiance_is_bounded_for_any_triangle(x, n, a, b, c, collapse):
    """A unit-radiance triangle, degenerate ones included (two corners or all three on one
    point, or the receiver on a corner), gives irradiance in [0, π] at any receiver."""
    if collapse == 1:
        b = a.copy()
    elif collapse == 2:
        b, c = a.copy(), a.copy()
    elif collapse == 3:
        x = a.copy()
    e = lights.polygon_irradiance(x[None], n[None], np.stack([a, b, c])[None])
    assert finite(e) and 0.0 <= float(e[0]) <= math.pi * (1.0 + 1e-9)
    if collapse in (1, 2):   # no area: nothing, to rounding
        assert float(e[0]) <= 1e-12


@settings(max_examples=40)
@given(distance=spread(1e-3, 1e3), radius=spread(1e-3, 1e2))
def test_a_disc_light_as_a_polygon_converges_to_the_disc(distance, radius):
    """A disc of unit radiance seen face-on: the equal-area polygon's irradiance approaches the
    disc's closed form π r² / (r² + d²) as its segments grow, never further from it with more."""
    exact = math.pi * radius * radius / (radius * radius + distance * distance)
    emitter = lights.Emitter(name="disc", kind=lights.KIND_POLYGON, position=np.array([0.0, 0.0, distance]),
                             emission=np.ones(3), radius=radius, ellipse=True,
                             axis_u=np.array([radius, 0.0, 0.0]), axis_v=np.array([0.0, radius, 0.0]),
                             direction=np.array([0.0, 0.0, -1.0]))
    x, n = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    errors = [abs(float(lights.polygon_irradiance(x, n, lights.emitter_polygon(emitter, x, s))[0]) - exact)
              for s in (4, 8, 16, 32, 64)]
    assert all(later <= earlier * (1.0 + 1e-6) + 1e-12 for earlier, later in zip(errors, errors[1:]))
    assert errors[-1] <= 0.01 * exact


# --- mirrors ----------------------------------------------------------------------------------

@settings(max_examples=40)
@given(scale=spread(1e-3, 1e3), aspect=st.lists(spread(0.1, 1.0), min_size=3, max_size=3),
       where=st.lists(st.floats(0.02, 0.98), min_size=3, max_size=3), seed=st.integers(0, 2**16))
def test_the_mirror_search_finds_what_a_ray_hits_in_any_box(scale, aspect, where, seed):
    """Linear + secant search (the default, 24 and 4 steps) in the distance cube map of a box
    room of any size and proportions (sides 10:1 at most), seen from anywhere inside it: rays
    from points inside the room find the wall they hit within 2 texels for 95 % of them (the
    worst drawn, a reference point 2 % from two walls of a cube, 96.9 %; 98 % the worst of 60
    random rooms), and every lookup is a finite direction."""
    from test_reflections import angle, box_capture, box_hit
    size = 64
    hi = np.asarray(aspect) * scale
    lo = np.zeros(3)
    origin = lo + (hi - lo) * np.asarray(where)
    capture = box_capture(lo, hi, origin, size=size)
    rng = np.random.default_rng(seed)
    p = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=(256, 3))
    r = rng.normal(size=(256, 3))
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    dist, _ = box_hit(lo, hi, p, r)
    want = p + r * dist[:, None] - origin
    got, sky = refl_search(capture, p - origin, r)
    assert finite(got) and not sky.any()
    assert np.mean(angle(got, want) < 2.0 * 2.0 / size) >= 0.95


def refl_search(capture, x, r):
    from gi_addon.core import reflections
    default = q.Quality()
    return reflections.search(capture, x, r, default.reflection_method, default.search_steps,
                              default.secant_steps)


@settings(max_examples=80)
@given(centre=points(), size_u=spread(1e-3, 1e3), size_v=spread(1e-3, 1e3), facing=unit_vectors(),
       alpha=spread(brdf.MIN_ALPHA, 1.0), v=unit_vectors(upper=True), corner=st.booleans(),
       ellipse=st.booleans())
def test_an_area_lights_highlight_is_finite_and_at_most_the_lobes_albedo(centre, size_u, size_v, facing,
                                                                        alpha, v, corner, ellipse):
    """Any rectangle or ellipse light anywhere that reaches the receiver (in front of it, as the
    shader asks before it integrates; the receiver a hair in front of its bounding corner too),
    any lobe and view: its glossy highlight of unit radiance is finite, not negative and at most
    what the whole lobe reflects (its albedo, 5 % over it allowed for the integral's estimate)."""
    from gi_addon.core import glossy_lights
    assume(v[2] > 1e-3)
    if not corner and float(-centre @ facing) < 0.0:
        facing = -facing                                   # towards the receiver at the origin
    u = np.cross(facing, [0.3, 0.8, 0.1])
    assume(np.linalg.norm(u) > 1e-3)
    u = u / np.linalg.norm(u)
    e = lights.Emitter("r", lights.KIND_POLYGON, np.ones(3), centre, facing, ellipse=ellipse,
                       axis_u=0.5 * size_u * u, axis_v=0.5 * size_v * np.cross(facing, u))
    reach = lights.IN_PLANE * (np.linalg.norm(e.axis_u) + np.linalg.norm(e.axis_v))
    x = (centre + e.axis_u + e.axis_v + 2.0 * reach * facing)[None] if corner else np.zeros((1, 3))
    assume(float((x[0] - centre) @ facing) > reach)       # the light shines along `facing`
    z = np.array([[0.0, 0.0, 1.0]])
    value, rep = glossy_lights.emitter_glossy(e, x, z, v[None], np.array([alpha]))
    assert finite(value) and finite(rep) and np.all(value >= 0.0)
    assert float(value[0, 0]) <= 1.05 * float(brdf.ggx_albedo(alpha, v[2])) + 1e-9


# --- cube maps and directions -----------------------------------------------------------------

@given(d=unit_vectors())
def test_directions_survive_the_octahedral_and_cube_encodings(d):
    back = cubemap.oct_decode(cubemap.oct_encode(d))
    np.testing.assert_allclose(back, d, atol=1e-9)
    face, uv = cubemap.cube_face_uv(d)
    assert np.all((0.0 <= uv) & (uv <= 1.0))
    np.testing.assert_allclose(cubemap.face_direction(int(face), uv), d, atol=1e-9)


@given(area=st.one_of(st.just(0.0), spread(1e-9, 1e9)), distance=st.one_of(st.just(0.0), spread(1e-9, 1e9)))
def test_a_clusters_solid_angle_is_bounded_however_close(area, distance):
    """The disc form lies in [0, 2π] at any distance, 0 included, and meets the point form far
    away (within 1 % once the disc subtends under 0.02 sr)."""
    disc = float(clusters.localized_solid_angle(area, distance, "disc"))
    point = float(clusters.localized_solid_angle(area, distance, "point"))
    assert finite([disc, point]) and 0.0 <= disc <= 2.0 * math.pi and 0.0 <= point <= 2.0 * math.pi
    assert disc <= point * (1.0 + 1e-9) + 1e-300
    if 0.0 < point < 0.02:
        assert disc == pytest.approx(point, rel=0.01)


# --- the film ---------------------------------------------------------------------------------

@given(ss=st.integers(1, 8), width=st.one_of(st.just(0.0), spread(1e-3, 10.0)),
       jitter=st.floats(-0.5, 0.5), level=spread(1e-6, 1e6))
def test_the_film_keeps_a_flat_image_flat(ss, width, jitter, level):
    """Any supersampling, filter width (0 included) and jitter: positive taps, and a flat image
    resolves to itself, borders too (the filter is normalised)."""
    t, w = film.filter_taps(ss, width, jitter)
    assert len(w) > 0 and np.all(w > 0.0) and finite(w)
    flat = np.full((3 * ss, 5 * ss, 1), level)
    np.testing.assert_allclose(film.resolve(flat, ss, width, (jitter, -jitter)), level, rtol=1e-6)


# --- indirect light ---------------------------------------------------------------------------

@st.composite
def vpl_sets(draw):
    count = draw(st.integers(1, 6))
    scale = draw(spread(1e-4, 1e4))
    position = np.array([[draw(st.floats(-1.0, 1.0)) for _ in range(3)] for _ in range(count)]) * scale
    normal = np.array([draw(unit_vectors()) for _ in range(count)])
    power = np.array([draw(st.one_of(st.just(0.0), spread(1e-6, 1e6))) for _ in range(count)])
    return vpl.VPLs(position, normal, power[:, None] * np.array([1.0, 0.5, 0.25]))


@given(vpls=vpl_sets(), x=points(), n=unit_vectors(), on_vpl=st.booleans(),
       clamp=st.one_of(st.just(0.0), spread(1e-6, 1e3)), more=spread(1.0, 1e3))
def test_the_clamp_bounds_a_vpls_light_however_close_the_point(vpls, x, n, on_vpl, clamp, more):
    """A point on a VPL or next to it: each pair's light ≤ I / (π d_c²), finite for d_c > 0, and
    a larger clamp distance never gives more light."""
    if on_vpl:
        x = vpls.position[0].copy()
    light = vpl.diffuse_pairs(vpls, x, n, clamp)
    assert np.all(light >= 0.0)
    if clamp > 0.0:
        assert finite(light)
        bound = vpls.intensity / (math.pi * clamp * clamp)
        assert np.all(light[0] <= bound * (1.0 + 1e-9))
    wider = vpl.diffuse_pairs(vpls, x, n, clamp * more)
    assert np.all(np.nan_to_num(wider, posinf=np.inf) <= np.nan_to_num(light, posinf=np.inf) * (1.0 + 1e-12))


@given(data=st.data(), points_=st.integers(1, 5), count=st.integers(1, 12),
       threshold=unit_interval, rate=unit_interval, seen=unit_interval, rest=st.sampled_from(q.VPL_REST))
def test_the_triage_is_exact_where_every_pair_sees_alike(data, points_, count, threshold, rate, seen, rest):
    """Whatever the threshold and rate: where every shadow ray would find the same visibility V,
    the triaged sum is V × the sum of the pairs with the rest estimated, at every point that
    traced a shadow ray (one that traced none adds its light unshadowed); with any visibility,
    dropped rest or estimated, it stays between none and all of the light."""
    potential = np.array(data.draw(st.lists(st.one_of(st.just(0.0), spread(1e-9, 1e9)),
                                            min_size=points_ * count, max_size=points_ * count))).reshape(points_, count)
    pairs = potential[..., None] * np.array([1.0, 0.3, 0.0])
    significant, sampled = vpl_triage.triage(potential, threshold, rate)
    for v in (np.full(potential.shape, seen), (vpl_triage.pair_uniform(np.arange(points_)[:, None],
                                                                     np.arange(count)[None]) < 0.5) * 1.0):
        total = vpl_triage.triaged_sum(pairs, potential, pairs, significant, sampled, v, rate, rest)
        assert finite(total) and np.all(total >= 0.0)
        assert np.all(total <= pairs.sum(axis=1) * (1.0 + 1e-9))
    uniform = vpl_triage.triaged_sum(pairs, potential, pairs, significant, sampled,
                                     np.full(potential.shape, seen), rate, rest)
    if rest == "estimated":
        traced = ((significant | sampled) & (potential > 0.0)).any(axis=1)
        np.testing.assert_allclose(uniform[traced], seen * pairs.sum(axis=1)[traced], rtol=1e-9)
        np.testing.assert_allclose(uniform[~traced], pairs.sum(axis=1)[~traced], rtol=1e-9)


# --- the knobs and the planner ----------------------------------------------------------------

@st.composite
def knob_values(draw):
    """A value every knob allows, its ends included."""
    values = {}
    for name, f in q.FIELDS.items():
        k = q.KNOBS[name]
        kind = type(f.default)
        if kind is bool:
            values[name] = draw(st.booleans())
        elif k.choices:
            values[name] = draw(st.sampled_from(k.ids))
        elif kind is int:
            values[name] = draw(st.one_of(st.sampled_from([int(k.min), int(k.max)]),
                                          st.integers(int(k.min), int(k.max))))
        else:
            values[name] = draw(st.one_of(st.sampled_from([k.min, k.max]), st.floats(k.min, k.max)))
    if values['clustering'] == 'uniform':
        values['clusters'] = draw(st.sampled_from(q.UNIFORM_CLUSTER_COUNTS))
    return values


@given(values=knob_values())
def test_every_allowed_setting_makes_a_quality_and_reads_back_from_text(values):
    quality = q.Quality.from_values(values)
    for name, value in values.items():
        text = repr(value) if isinstance(value, float) else str(value)
        assert q.parse_value(name, text) == value
        assert getattr(quality, name) == (float(f"{value:.7g}") if isinstance(value, float) else value)


@given(name=st.sampled_from([n for n, k in q.KNOBS.items() if k.max is not None]),
       beyond=spread(1e-6, 1e12), below=st.booleans())
def test_a_setting_outside_its_range_is_refused_by_name(name, beyond, below):
    k, kind = q.KNOBS[name], type(q.FIELDS[name].default)
    # Past float32's rounding of the end (a float knob keeps 7 digits, as Blender stores it).
    beyond = max(beyond, 1e-5 * max(abs(k.min), abs(k.max), 1.0))
    value = (k.min - beyond) if below else (k.max + beyond)
    if kind is int:
        value = math.floor(value) if below else math.ceil(value)
    with pytest.raises(q.SettingError, match=k.label):
        q.Quality.from_values({name: kind(value)})
    with pytest.raises(q.SettingError, match=k.label):
        q.parse_value(name, str(kind(value)))


@given(values=knob_values(), rough=st.one_of(roughness, st.just(math.inf)), more=unit_interval)
def test_the_planner_gives_narrower_lobes_no_fewer_clusters_and_texels(values, rough, more):
    quality = q.Quality.from_values(values)
    k = planner.cluster_count(quality, rough)
    assert k >= quality.clusters
    if math.isfinite(rough):
        assert planner.cluster_count(quality, rough * more) >= k
    size = planner.cluster_resolution(quality, k)
    assert size >= planner.MIN_CUBE_RESOLUTION and size & (size - 1) == 0


@given(diameter=st.one_of(st.just(0.0), spread(1e-6, 1e9)), grow=spread(1.0, 1e3),
       limit=st.integers(q.KNOBS['cube_resolution'].min, q.KNOBS['cube_resolution'].max))
def test_a_mirror_larger_on_screen_never_gets_a_smaller_map(diameter, grow, limit):
    size = planner.cube_resolution_for(diameter, limit)
    assert min(planner.MIN_CUBE_RESOLUTION, limit) <= size <= limit
    assert planner.cube_resolution_for(diameter * grow, limit) >= size
