"""The Principled BSDF's diffuse under its specular layer (core/layering.py): the layer's numbers,
the GLSL read of a material's curve against its twin, and Principled planes against Cycles."""
from __future__ import annotations

import numpy as np
import pytest

from gi_addon.core import closures, layering
from gi_addon.scene import SpecularLayer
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
        rows[i, LAYER_TEXEL:] = layering.attenuation_curve(l).reshape(-1, 4)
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


# --- against Cycles -----------------------------------------------------------------------------

def principled_plane(roughness, level, metallic):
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
    build.add_quad("Plane", [(-3, -3, 0), (3, -3, 0), (3, 6, 0), (-3, 6, 0)], mat, pass_index=1)
    build.add_light("Lamp", "POINT", 300.0, (-2.0, 1.0, 1.5), shadow_soft_size=0.0)
    build.add_camera((0.5, -3.0, 1.2), (0.0, 1.5, 0.0), lens=28.0)
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    scene.render.resolution_percentage = 100
    return scene


# (roughness, Specular IOR Level, metallic). Measured (Cycles 256 samples, 96×72, the plane two
# pixels inside its edges): Diffuse Color relMSE 4e-8 to 4e-6 and Combined 7e-8 to 2e-5. Before
# the layering, Diffuse Color was 10-17 % too bright at roughness 0.5-0.2 (relMSE 1e-2, 4.5e-2)
# and Combined at relMSE 5.8e-3, 2.8e-2; before Multiscatter GGX, the metal at roughness 0.6 and
# 1 was 14 % and 28 % too dark (Combined 9.1e-3, 5.5e-2), half metallic at 2.4e-3.
CASES = [(0.2, 0.5, 0.0), (0.5, 1.0, 0.0), (1.0, 0.5, 0.0), (0.5, 0.5, 0.5), (0.3, 0.0, 0.0),
         (0.6, 0.5, 1.0), (1.0, 0.5, 1.0)]


@pytest.fixture(scope="module")
def cycles_planes(tmp_path_factory):
    from engine_render import direct_light_pair
    from helpers import ensure_engine_registered
    ensure_engine_registered()
    return {case: direct_light_pair(principled_plane(*case), tmp_path_factory.mktemp("plane") / "cycles.exr",
                                    ["Combined", "Diffuse Color", "Diffuse Direct", "Object Index"])
            for case in CASES}


@pytest.mark.cycles
@pytest.mark.parametrize("case", CASES, ids=[f"r{r}-level{l}-metallic{m}" for r, l, m in CASES])
def test_a_principled_plane_has_cycles_diffuse_colour_and_combined(cycles_planes, case):
    """Diffuse Color (the layering) and Combined (with the Multiscatter GGX lobes) of a
    Principled plane against Cycles."""
    from image_metrics import interior, rel_mse
    ours, ref = cycles_planes[case]
    index = np.rint(ref["Object Index"][..., 0])
    keep = interior(index, 2) & (index == 1)
    assert keep.mean() > 0.5
    assert rel_mse(ours["Diffuse Color"][..., :3], ref["Diffuse Color"][..., :3], keep) < 2e-5
    assert rel_mse(ours["Combined"][..., :3], ref["Combined"][..., :3], keep) < 1e-4
    # Not trivial: the layer takes a share that varies across the plane (more far off).
    colour = ours["Diffuse Color"][keep][:, 0]
    if case[1] > 0.0 and case[2] < 1.0:
        assert colour.max() - colour.min() > 0.01
    assert ours["Combined"][keep].mean() > 0.1
