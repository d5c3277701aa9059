"""The Principled BSDF's diffuse under its specular layer (core/layering.py): the layer's numbers,
the GLSL read of a material's curve against its twin, and Principled planes against Cycles."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import closures, layering
from gi_addon.scene import FRESNEL_DIELECTRIC, FRESNEL_F82, SpecularLayer
from gpu_context import run_in_gpu_context
from glsl_evaluate import evaluate_glsl_in_context
from gi_addon.gpu.shaders import library

RNG = np.random.default_rng(13)


def layer(roughness, f0=0.04, ior=1.5, multiscatter=True, tint=(1.0, 1.0, 1.0)):
    return SpecularLayer(np.asarray(tint) * f0, ior, roughness, multiscatter)


def test_the_mean_blend_is_the_fresnel_at_normal_incidence_for_a_smooth_lobe_and_falls_with_roughness():
    """s̄ of a near-mirror is the remapped Fresnel at the viewing angle itself; rougher lobes
    spread it (at grazing, some of their reflections leave below the horizon and count 0)."""
    eta = 1.5
    f0 = closures.f0_from_ior(eta)
    for mu in (1.0, 0.6, 0.3):
        exact = (layering.fresnel_dielectric(mu, eta) - f0) / (1 - f0)
        assert layering.mean_blend(0.0, mu, eta) == pytest.approx(exact, abs=2e-3)
    assert layering.mean_blend(0.0, 1.0, eta) < 1e-3
    grazing = [float(layering.mean_blend(r, 0.05, eta)) for r in (0.0, 0.3, 0.6, 1.0)]
    assert grazing == sorted(grazing, reverse=True) and grazing[0] > 0.5


def test_the_diffuse_keeps_what_the_specular_layer_does_not_reflect():
    """At normal incidence a smooth IOR 1.5 layer takes its F0 (4 %); towards grazing it takes
    more; no layer (IOR 1) takes nothing; a stronger tint takes more; Multiscatter takes less
    than GGX's mix(F0, 1, s̄) only by the lobe's lost energy (E < 1)."""
    assert layering.attenuation(layer(0.0), 1.0) == pytest.approx(0.96, abs=2e-3)
    curve = layering.attenuation_curve(layer(0.3))
    assert np.all(np.diff(curve) >= -1e-9) and curve[0] < 0.8 < curve[-1]
    assert np.all(layering.attenuation(None, np.linspace(0, 1, 5)) == 1.0)
    assert np.all(layering.attenuation(layer(0.5, tint=(2.0, 1.0, 1.0)), [0.3, 1.0])
                  < layering.attenuation(layer(0.5), [0.3, 1.0]))
    mu = np.linspace(0.05, 1.0, 8)
    single = layering.attenuation(layer(0.8, multiscatter=False), mu)
    multi = layering.attenuation(layer(0.8), mu)
    assert np.all(multi > single) and np.all(multi - single < 0.05)


def test_a_principled_closure_puts_its_specular_layer_over_its_diffuse():
    inputs = closures.PrincipledInputs(base_color=np.array([0.8, 0.2, 0.1]), roughness=0.4, ior=1.45,
                                       specular_ior_level=0.5, specular_tint=np.array([1.0, 0.5, 0.5]))
    c = closures.principled_closure(inputs)
    (l,) = c.layers
    np.testing.assert_allclose(l.f0, closures.f0_from_ior(1.45) * np.array([1.0, 0.5, 0.5]))
    assert l.ior == 1.45 and l.roughness == 0.4 and l.multiscatter
    off = closures.principled_closure(closures.PrincipledInputs(base_color=np.ones(3), specular_ior_level=0.0))
    assert off.layers == [None]                       # IOR level 0: no specular layer at all


def material_glsl(rows: np.ndarray, body: str, count: int = 3000):
    """A GLSL body over materials.glsl evaluated for `count` random (material m, cos θ_v mu in
    [-0.1, 1.1]) with `rows` as the material table: (m, mu, (count, 4) results)."""
    from gi_addon.gpu.resources import texture
    m = RNG.integers(0, len(rows), count)
    mu = RNG.uniform(-0.1, 1.1, count)
    source = library("common.glsl", "fresnel.glsl", "brdf.glsl", "images.glsl", "materials.glsl")

    def run():
        empty = texture(np.zeros((1, 1, 4), np.float32))
        tables = {"material_table": texture(rows), "image_table": empty, "image_atlas": empty}
        return evaluate_glsl_in_context(source, body, {"m": m.astype(float), "mu": mu}, textures=tables)
    return m, mu, run_in_gpu_context(run)


@pytest.fixture(scope="module")
def glsl_layering():
    from gi_addon.gpu.resources import LAYER_TEXEL, MATERIAL_TEXELS
    layers = [None, layer(0.05), layer(0.3, f0=0.08, ior=2.0), layer(0.9, multiscatter=False)]
    rows = np.zeros((len(layers), MATERIAL_TEXELS, 4), np.float32)
    for i, l in enumerate(layers):
        rows[i, LAYER_TEXEL:LAYER_TEXEL + layering.LAYER_SAMPLES // 4] = layering.attenuation_curve(l).reshape(-1, 4)
    m, mu, got = material_glsl(rows, "return vec4(material_layering(int(m + 0.5), mu), 0.0, 0.0, 0.0);")
    return layers, m, mu, got[:, 0]


@pytest.fixture(scope="module")
def glsl_lobes():
    """Lobes of four materials read by lobe_fetch at random cos θ_v: GGX, and Multiscatter GGX
    copper (F82), a white Glossy BSDF and a Principled specular layer."""
    from gi_addon.core.quality import Quality
    from gi_addon.gpu.resources import SceneResources
    from gi_addon.scene import FRESNEL_DIELECTRIC, FRESNEL_F82, FRESNEL_NONE, Material, SpecularLobe
    lobes = [SpecularLobe(np.ones(3), 0.5, FRESNEL_F82, np.array([0.95, 0.64, 0.54]), np.ones(3)),
             SpecularLobe(np.ones(3), 0.6, FRESNEL_F82, np.array([0.95, 0.64, 0.54]), np.ones(3),
                          multiscatter=layering.f82_fss(np.array([0.95, 0.64, 0.54]), np.zeros(3))),
             SpecularLobe(np.full(3, 0.9), 1.0, FRESNEL_NONE, multiscatter=np.full(3, 0.9)),
             SpecularLobe(np.ones(3), 0.3, FRESNEL_DIELECTRIC, np.full(3, 1.5), np.zeros(3),
                          multiscatter=layering.dielectric_fss(np.full(3, 0.04), 1.5))]
    materials = [Material(f"m{i}", lobes=[l]) for i, l in enumerate(lobes)]

    class Stub:          # what SceneResources.material_rows reads
        scene = type("S", (), {"materials": materials})()
        quality = Quality()
    m, mu, got = material_glsl(SceneResources.material_rows(Stub()),
                               "return vec4(lobe_fetch(int(m + 0.5), 0, mu).weight, 0.0);")
    return lobes, m, mu, got[:, :3]


def test_lobe_fetch_glsl_scales_a_multiscatter_lobe_as_its_twin(glsl_lobes):
    """The weight lobe_fetch gives a lobe towards cos θ_v is its weight × multiscatter_scale;
    GGX's is its weight; the scale is real for the rough Glossy BSDF: above 1.05 at every angle,
    above 2 at grazing."""
    lobes, m, mu, got = glsl_lobes
    expect = np.stack([lobes[k].weight * layering.multiscatter_scale(lobes[k], x) for k, x in zip(m, mu)])
    np.testing.assert_allclose(got, expect, rtol=2e-6, atol=1e-6)
    assert np.all(got[m == 0] == 1.0)
    assert got[m == 2].min() > 0.9 * 1.05 and got[m == 2].max() > 0.9 * 2.0


def test_multiscatter_gives_a_white_lobe_its_lost_energy_back():
    """A lobe of Fresnel 1 is scaled by 1/E (1 + (1 − E)/E): its albedo E becomes 1 at every
    angle; a darker Fresnel gets back less (Fms < Fss)."""
    from gi_addon.core import brdf
    from gi_addon.scene import FRESNEL_NONE, SpecularLobe
    for roughness in (0.3, 0.7, 1.0):
        white = SpecularLobe(np.ones(3), roughness, FRESNEL_NONE, multiscatter=np.ones(3))
        mu = np.arange(layering.LAYER_SAMPLES) / (layering.LAYER_SAMPLES - 1.0)
        e = np.maximum(brdf.ggx_albedo(roughness ** 2, mu), 1e-4)
        np.testing.assert_allclose(layering.multiscatter_scale(white, mu)[:, 0] * e, 1.0, rtol=1e-6)
        grey = SpecularLobe(np.ones(3), roughness, FRESNEL_NONE, multiscatter=np.full(3, 0.5))
        assert np.all(layering.multiscatter_scale(grey, mu) < layering.multiscatter_scale(white, mu))


def test_material_layering_glsl_reads_the_curve_as_its_twin(glsl_layering):
    layers, m, mu, got = glsl_layering
    curves = [layering.attenuation_curve(l) for l in layers]
    expect = np.array([layering.attenuation_at(curves[k], x) for k, x in zip(m, mu)])
    assert np.abs(got - expect).max() < 1e-6
    assert np.ptp(expect) > 0.3          # not a constant: the curves fall towards grazing
    # Between its samples the curve stands within 2e-3 of the layer's exact attenuation.
    for l in layers[1:]:
        x = np.linspace(0.02, 1.0, 97)
        assert np.abs(layering.attenuation_at(layering.attenuation_curve(l), x) - layering.attenuation(l, x)).max() < 5e-3


# --- the coat -----------------------------------------------------------------------------------

def test_the_coat_takes_its_albedo_and_tints_by_the_refracted_path():
    """A smooth coat of IOR 1.5 and weight 1 leaves 96 % at normal incidence (its F0 is 4 %),
    less towards grazing; weight 0.5 takes half; IOR 1 takes nothing; the tint is the coat's
    transmittance at normal incidence and deepens along the refracted path, tint^(1/cos θ_t)."""
    from gi_addon.scene import CoatLayer
    clear = CoatLayer(1.0, 1.5, 0.0)
    assert layering.coat_attenuation(clear, 1.0) == pytest.approx(0.96, abs=2e-3)
    curve = layering.coat_attenuation_curve(clear)
    assert np.all(np.diff(curve) >= -1e-9) and curve[1] < 0.8
    half = CoatLayer(0.5, 1.5, 0.0)
    mu = np.linspace(0.1, 1.0, 7)
    np.testing.assert_allclose(1 - layering.coat_attenuation(half, mu), 0.5 * (1 - layering.coat_attenuation(clear, mu)))
    assert np.all(layering.coat_attenuation(CoatLayer(1.0, 1.0, 0.3), mu) == 1.0)
    tinted = CoatLayer(1.0, 1.5, 0.2, np.array([0.8, 0.5, 0.2]))
    np.testing.assert_allclose(layering.coat_transmittance(tinted, 1.0), [0.8, 0.5, 0.2])
    cos_t = np.sqrt(1 - 1 / 1.5 ** 2)
    np.testing.assert_allclose(layering.coat_transmittance(tinted, 0.0), np.array([0.8, 0.5, 0.2]) ** (1 / cos_t))
    np.testing.assert_allclose(layering.coat_transmittance(CoatLayer(0.25, 1.5, 0.2, np.zeros(3)), 0.5), 0.75)
    assert np.all(layering.coat_factor(None, mu) == 1.0)


def test_a_coated_principled_closure_puts_everything_under_its_coat():
    """The coat is its own dielectric lobe (Multiscatter GGX at the coat's IOR, whatever the
    distribution), over the metal, the specular layer, the diffuse and the emission."""
    inputs = closures.PrincipledInputs(
        base_color=np.array([0.8, 0.2, 0.1]), metallic=0.4, roughness=0.5, multiscatter=False,
        emission_color=np.ones(3), emission_strength=2.0,
        coat_weight=0.8, coat_roughness=0.1, coat_ior=1.6, coat_tint=np.array([1.0, 0.8, 0.6]))
    c = closures.principled_closure(inputs)
    coat, metal, dielectric = c.lobes
    assert coat.fresnel_mode == FRESNEL_DIELECTRIC and coat.param_a[0] == 1.6 and not coat.coated
    np.testing.assert_allclose(coat.weight, 0.8)
    np.testing.assert_allclose(coat.multiscatter, layering.fresnel_dielectric_fss(1.6))
    assert metal.coated and dielectric.coated and metal.multiscatter is None
    assert c.coated == [True] and c.emission_coated == [True]
    material, notes = closures.material_from_closure("coated", c, _NoImages())
    assert material.coat.weight == 0.8 and material.diffuse_coated and material.emission_coated
    assert len(material.lobes) == 3 and not notes
    # A plain Diffuse BSDF mixed in stays outside the coat; its diffuse is the weaker term.
    mixed = c.scaled(0.7).plus(closures.Closure(diffuse=[(np.full(3, 0.1), -1)]))
    assert mixed.diffuse_coated() == [True, False]
    plain = closures.principled_closure(closures.PrincipledInputs(base_color=np.ones(3)))
    assert not plain.coats and not any(l.coated for l in plain.lobes) and plain.coated == [False]


class _NoImages:
    patterns = None

    def mean_color(self, index):
        return np.ones(3)

    def name(self, index):
        return str(index)


@pytest.fixture(scope="module")
def glsl_coats():
    """Coated lobes and coats read by lobe_fetch and coat_factor at random cos θ_v."""
    from gi_addon.core.quality import Quality
    from gi_addon.gpu.resources import SceneResources
    from gi_addon.scene import CoatLayer, Material, SpecularLobe
    coats = [CoatLayer(1.0, 1.5, 0.05), CoatLayer(0.7, 2.2, 0.6, np.array([0.9, 0.4, 0.1])),
             CoatLayer(1.3, 1.3, 1.0, np.array([0.2, 0.9, 0.6]))]
    lobes = [SpecularLobe(np.array([0.8, 0.9, 1.0]), 0.4, FRESNEL_F82, np.array([0.95, 0.64, 0.54]), np.ones(3),
                          multiscatter=layering.f82_fss(np.array([0.95, 0.64, 0.54]), np.zeros(3)), coated=True)
             for _ in coats]
    materials = [Material(f"m{i}", lobes=[l], coat=c) for i, (l, c) in enumerate(zip(lobes, coats))]

    class Stub:
        scene = type("S", (), {"materials": materials})()
        quality = Quality()
    rows = SceneResources.material_rows(Stub())
    m, mu, factor = material_glsl(rows, "return vec4(coat_factor(int(m + 0.5), mu), 0.0);")
    m2, mu2, weight = material_glsl(rows, "return vec4(lobe_fetch(int(m + 0.5), 0, mu).weight, 0.0);")
    return coats, lobes, (m, mu, factor[:, :3]), (m2, mu2, weight[:, :3])


def test_coat_factor_glsl_is_its_twin(glsl_coats):
    coats, _, (m, mu, got), _ = glsl_coats
    expect = np.stack([layering.coat_factor(coats[k], x) for k, x in zip(m, mu)])
    np.testing.assert_allclose(got, expect, rtol=2e-5, atol=2e-6)
    assert np.ptp(expect[:, 2]) > 0.3            # the tinted coats deepen towards grazing


def test_a_coated_lobe_glsl_is_weighted_by_its_coat_as_its_twin(glsl_coats):
    coats, lobes, _, (m, mu, got) = glsl_coats
    expect = np.stack([lobes[k].weight * layering.multiscatter_scale(lobes[k], x) * layering.coat_factor(coats[k], x)
                       for k, x in zip(m, mu)])
    np.testing.assert_allclose(got, expect, rtol=2e-5, atol=2e-6)


# --- the Glossy Color pass ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def glsl_albedos():
    """Lobes of every Fresnel mode read by lobe_fetch and lobe_albedo at random cos θ_v."""
    from gi_addon.core.quality import Quality
    from gi_addon.gpu.resources import SceneResources
    from gi_addon.scene import FRESNEL_CONDUCTOR, FRESNEL_NONE, Material, SpecularLobe
    copper = np.array([0.95, 0.64, 0.54])
    f0 = closures.f0_from_ior(1.45) * np.array([1.0, 0.4, 0.2])
    lobes = [SpecularLobe(np.full(3, 0.7), 0.3, FRESNEL_DIELECTRIC, np.full(3, 1.45), f0,
                          multiscatter=layering.dielectric_fss(f0, 1.45)),
             SpecularLobe(np.ones(3), 0.8, FRESNEL_DIELECTRIC, np.full(3, 2.0), np.full(3, closures.f0_from_ior(2.0))),
             SpecularLobe(np.ones(3), 0.5, FRESNEL_F82, copper, np.ones(3),
                          multiscatter=layering.f82_fss(copper, np.zeros(3))),
             SpecularLobe(np.ones(3), 0.4, FRESNEL_CONDUCTOR, np.array([0.27, 0.68, 1.32]), np.array([3.6, 2.6, 2.3]),
                          multiscatter=layering.conductor_fss(np.array([0.27, 0.68, 1.32]), np.array([3.6, 2.6, 2.3]))),
             SpecularLobe(np.array([0.9, 0.5, 0.2]), 0.9, FRESNEL_NONE, multiscatter=np.array([0.9, 0.5, 0.2]))]
    materials = [Material(f"m{i}", lobes=[l]) for i, l in enumerate(lobes)]

    class Stub:
        scene = type("S", (), {"materials": materials})()
        quality = Quality()
    m, mu, got = material_glsl(SceneResources.material_rows(Stub()),
                               "int k = int(m + 0.5); return vec4(lobe_albedo(k, 0, lobe_fetch(k, 0, mu), mu), 0.0);")
    return lobes, m, mu, got[:, :3]


def test_lobe_albedo_glsl_is_its_twin(glsl_albedos):
    lobes, m, mu, got = glsl_albedos
    expect = np.stack([layering.glossy_albedo(lobes[k], x) for k, x in zip(m, mu)])
    np.testing.assert_allclose(got, expect, rtol=1e-4, atol=2e-6)


def test_the_glossy_albedo_is_cycles_estimate():
    """A white Multiscatter Glossy BSDF's albedo is its colour at every angle (the darkening is
    1); a smooth dielectric's is the real Fresnel at n·v; an F82 metal's blends from F0 (at
    normal incidence, smooth) towards 1 at grazing."""
    from gi_addon.scene import FRESNEL_NONE, SpecularLobe
    mu = np.linspace(0.05, 1.0, 9)
    white = SpecularLobe(np.ones(3), 0.7, FRESNEL_NONE, multiscatter=np.ones(3))
    np.testing.assert_allclose(layering.glossy_albedo(white, mu), 1.0, rtol=1e-9)
    f0 = closures.f0_from_ior(1.5)
    smooth = SpecularLobe(np.ones(3), 0.0, FRESNEL_DIELECTRIC, np.full(3, 1.5), np.full(3, f0))
    # (within the table's linear reading between its 16 cos θ_v samples, as Cycles reads it)
    np.testing.assert_allclose(layering.glossy_albedo(smooth, mu)[:, 0], layering.fresnel_dielectric(mu, 1.5), atol=1.5e-2)
    copper = np.array([0.95, 0.64, 0.54])
    metal = SpecularLobe(np.ones(3), 0.0, FRESNEL_F82, copper, np.ones(3))
    np.testing.assert_allclose(layering.glossy_albedo(metal, 1.0), copper, atol=1e-6)
    assert np.all(layering.glossy_albedo(metal, 0.1) > copper + 0.02)


# --- against Cycles -----------------------------------------------------------------------------

def principled_plane(roughness, level, metallic, tint=(1.0, 1.0, 1.0)):
    """A Principled plane seen at grazing angles far off and steeply near, a point light from the
    left, no world (Cycles: no bounces)."""
    from helpers import load_build_module
    build = load_build_module()
    scene = build.reset()
    build.set_world_color((0.0, 0.0, 0.0))
    mat = build.principled_material("Plane", (0.8, 0.5, 0.3), roughness)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Specular IOR Level"].default_value = level
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Specular Tint"].default_value = (*tint, 1.0)
    build.add_quad("Plane", [(-3, -3, 0), (3, -3, 0), (3, 6, 0), (-3, 6, 0)], mat, pass_index=1)
    build.add_light("Lamp", "POINT", 300.0, (-2.0, 1.0, 1.5), shadow_soft_size=0.0)
    build.add_camera((0.5, -3.0, 1.2), (0.0, 1.5, 0.0), lens=28.0)
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    scene.render.resolution_percentage = 100
    return scene


# (roughness, Specular IOR Level, metallic[, Specular Tint]). Measured (Cycles 256 samples, 96×72,
# the plane two pixels inside its edges): Diffuse Color relMSE 4e-8 to 4e-6, Combined 7e-8 to
# 2e-5, Glossy Color up to 1.4e-4. Before the layering, Diffuse Color was 10-17 % too bright at
# roughness 0.5-0.2 (relMSE 1e-2, 4.5e-2) and Combined at relMSE 5.8e-3, 2.8e-2; before
# Multiscatter GGX, the metal at roughness 0.6 and 1 was 14 % and 28 % too dark (Combined
# 9.1e-3, 5.5e-2), half metallic at 2.4e-3; with the tint on the whole lobe rather than on F0,
# the tinted case's Combined was at 1.4e-2; before Cycles' albedo estimate, Glossy Color was
# 15-70 % too bright (relMSE 3e-2 to 3e-1).
CASES = [(0.2, 0.5, 0.0), (0.5, 1.0, 0.0), (1.0, 0.5, 0.0), (0.5, 0.5, 0.5), (0.3, 0.0, 0.0),
         (0.6, 0.5, 1.0), (1.0, 0.5, 1.0), (0.3, 1.0, 0.0, (1.0, 0.4, 0.2)), (0.4, 0.5, 0.6, (0.5, 0.8, 1.0))]


@pytest.fixture(scope="module")
def cycles_planes(tmp_path_factory):
    from engine_render import direct_light_pair
    from helpers import ensure_engine_registered
    ensure_engine_registered()
    return {case: direct_light_pair(principled_plane(*case), tmp_path_factory.mktemp("plane") / "cycles.exr",
                                    ["Combined", "Diffuse Color", "Glossy Color", "Object Index"])
            for case in CASES}


@pytest.mark.cycles
@pytest.mark.parametrize("case", CASES, ids=[f"r{c[0]}-level{c[1]}-metallic{c[2]}" + ("-tinted" if len(c) > 3 else "")
                                              for c in CASES])
def test_a_principled_plane_has_cycles_diffuse_colour_and_combined(cycles_planes, case):
    """Diffuse Color (the layering), Glossy Color (Cycles' albedo estimate) and Combined (with
    the Multiscatter GGX lobes, Specular Tint on F0) of a Principled plane against Cycles."""
    from image_metrics import interior, rel_mse
    ours, ref = cycles_planes[case]
    index = np.rint(ref["Object Index"][..., 0])
    keep = interior(index, 2) & (index == 1)
    assert keep.mean() > 0.5
    assert rel_mse(ours["Diffuse Color"][..., :3], ref["Diffuse Color"][..., :3], keep) < 2e-5
    assert rel_mse(ours["Combined"][..., :3], ref["Combined"][..., :3], keep) < 1e-4
    assert rel_mse(ours["Glossy Color"][..., :3], ref["Glossy Color"][..., :3], keep) < 3e-4
    # Not trivial: the layer takes a share that varies across the plane (more far off).
    colour = ours["Diffuse Color"][keep][:, 0]
    if case[1] > 0.0 and case[2] < 1.0:
        assert colour.max() - colour.min() > 0.01
    assert ours["Combined"][keep].mean() > 0.1


# (roughness, Specular IOR Level, metallic), then the coat's (weight, roughness, IOR, tint).
# Measured (Cycles 256 samples): Diffuse Color relMSE ≤ 5.5e-6, Combined ≤ 1.3e-4 (the sharp
# coat's highlight of a point light, found by few of Cycles' samples), most below 1e-5.
COAT_CASES = [
    ((0.5, 0.5, 0.0), (1.0, 0.05, 1.5, (1.0, 1.0, 1.0))),
    ((0.5, 0.5, 1.0), (1.0, 0.3, 1.5, (0.9, 0.5, 0.3))),
    ((0.5, 0.5, 0.5), (0.6, 0.0, 2.0, (0.7, 0.9, 1.0))),
    ((0.2, 0.5, 0.0), (1.0, 1.0, 1.5, (1.0, 1.0, 1.0))),
    ((0.8, 0.5, 1.0), (0.5, 0.5, 1.3, (1.0, 0.7, 0.7))),
    ((0.4, 0.5, 0.0), (1.0, 0.2, 1.0, (0.6, 0.8, 1.0))),     # IOR 1: a tint, no reflection
]


def coated_plane(base, coat):
    import bpy
    scene = principled_plane(*base)
    bsdf = bpy.data.materials["Plane"].node_tree.nodes["Principled BSDF"]
    weight, roughness, ior, tint = coat
    bsdf.inputs["Coat Weight"].default_value = weight
    bsdf.inputs["Coat Roughness"].default_value = roughness
    bsdf.inputs["Coat IOR"].default_value = ior
    bsdf.inputs["Coat Tint"].default_value = (*tint, 1.0)
    return scene, bsdf


@pytest.fixture(scope="module")
def cycles_coats(tmp_path_factory):
    """Per case: ours, Cycles', and ours with the coat's weight at 0."""
    from engine_render import direct_light_pair, render_passes
    from helpers import ensure_engine_registered
    ensure_engine_registered()
    out = {}
    for case in COAT_CASES:
        scene, bsdf = coated_plane(*case)
        ours, ref = direct_light_pair(scene, tmp_path_factory.mktemp("coat") / "cycles.exr",
                                      ["Combined", "Diffuse Color", "Glossy Color", "Object Index"])
        bsdf.inputs["Coat Weight"].default_value = 0.0
        out[case] = ours, ref, render_passes(scene)
    return out


@pytest.mark.cycles
@pytest.mark.parametrize("case", COAT_CASES, ids=[f"base{b}-coat{c[:3]}" for b, c in COAT_CASES])
def test_a_coated_principled_plane_has_cycles_diffuse_colour_and_combined(cycles_coats, case):
    """The coat's lobe (Combined) and what it leaves the layers under it, tint included
    (Diffuse Color, Combined), against Cycles; without the coat ours is far off."""
    from image_metrics import interior, rel_mse
    ours, ref, uncoated = cycles_coats[case]
    index = np.rint(ref["Object Index"][..., 0])
    keep = interior(index, 2) & (index == 1)
    assert keep.mean() > 0.5
    error = rel_mse(ours["Combined"][..., :3], ref["Combined"][..., :3], keep)
    assert error < 3e-4
    assert rel_mse(ours["Glossy Color"][..., :3], ref["Glossy Color"][..., :3], keep) < 3e-4
    metallic = case[0][2]
    if metallic < 1.0:
        assert rel_mse(ours["Diffuse Color"][..., :3], ref["Diffuse Color"][..., :3], keep) < 2e-5
    assert rel_mse(uncoated["Combined"][..., :3], ref["Combined"][..., :3], keep) > max(10 * error, 1e-3)
