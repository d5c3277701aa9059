"""Metal tables and presets (gi_addon.core.metals) and the spectral reference (gi_addon.core.spectral)."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gi_addon.core import fresnel, metals, spectral

# The project brief's table of metals (gi_addon/data/metals/README.md): point samples at 650 / 550 / 450 nm (brass is not listed).
README_POINT_SAMPLES = {
    "gold": ((0.156, 0.424, 1.383), (3.602, 2.472, 1.915)),
    "silver": ((0.052, 0.060, 0.040), (4.409, 3.597, 2.648)),
    "copper": ((0.238, 1.007, 1.240), (3.626, 2.582, 2.393)),
    "aluminium": ((1.558, 1.015, 0.633), (7.712, 6.627, 5.454)),
    "iron": ((2.911, 2.950, 2.584), (3.089, 2.932, 2.767)),
    "chromium": ((3.107, 3.181, 2.323), (3.331, 3.329, 3.135)),
    "titanium": ((2.741, 2.542, 2.267), (3.814, 3.435, 3.038)),
    "nickel": ((1.990, 1.921, 1.729), (4.209, 3.616, 2.944)),
    "platinum": ((2.370, 2.091, 1.851), (4.254, 3.704, 3.140)),
}
# Metals whose reflectance changes little across each RGB band: there the curve fit lands near the
# point samples. Gold, copper and brass change steeply in green/blue, and gold's red lies outside
# Rec.709 (spectral R channel > 1 at normal incidence), which drives its fitted red k far up.
FLAT_METALS = ("silver", "aluminium", "iron", "chromium", "titanium", "nickel", "platinum")


def test_parser_reads_every_row_of_the_data_block():
    text = "REFERENCES: |\n    x\nDATA:\n  - type: tabulated nk\n    data: |\n        0.5 1.0 2.0\n        0.4 1.5 2.5E+00\nSPECS:\n  x: 1\n"
    wavelength, n, k = metals.parse_nk_table(text)
    np.testing.assert_array_equal(wavelength, [0.4, 0.5])
    np.testing.assert_array_equal(n, [1.5, 1.0])
    np.testing.assert_array_equal(k, [2.5, 2.0])


@pytest.mark.parametrize("name,rows", [("gold", 49), ("aluminium", 206), ("platinum", 1000), ("brass", 612)])
def test_vendored_tables_parse_to_their_row_counts(name, rows):
    wavelength, n, k = metals.spectrum(name)
    assert wavelength.shape == n.shape == k.shape == (rows,)
    assert np.all(np.diff(wavelength) > 0) and wavelength[0] < 0.38 and wavelength[-1] > 0.78


def test_parser_agrees_with_pyyaml_on_every_file():
    yaml = pytest.importorskip("yaml")
    for name in metals.PRESET_NAMES:
        doc = yaml.safe_load((metals.DATA_DIR / metals._FILES[name]).read_text(encoding="utf-8"))
        table = np.array([[float(v) for v in row.split()] for row in doc["DATA"][0]["data"].splitlines()])
        table = table[np.argsort(table[:, 0], kind="stable")]
        np.testing.assert_array_equal(np.stack(metals.spectrum(name), axis=1), table)


@pytest.mark.subprocess
def test_core_modules_import_without_bpy():
    code = ("import sys; import gi_addon.core.fresnel, gi_addon.core.metals, gi_addon.core.spectral; "
            "gi_addon.core.metals.preset('gold'); assert 'bpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[1])


def test_preset_names_and_aluminum_alias():
    assert metals.PRESET_NAMES == ("gold", "silver", "copper", "aluminium", "iron", "chromium",
                                   "titanium", "nickel", "platinum", "brass")
    n_us, k_us = metals.preset("aluminum")
    n_uk, k_uk = metals.preset("aluminium")
    np.testing.assert_array_equal(n_us, n_uk)
    np.testing.assert_array_equal(k_us, k_uk)
    with pytest.raises(KeyError):
        metals.preset("unobtainium")


def test_presets_are_positive_rgb_triples():
    for name in metals.PRESET_NAMES:
        n, k = metals.preset(name)
        assert n.shape == k.shape == (3,)
        assert np.all(n > 0) and np.all(k > 0)


@pytest.mark.parametrize("name", sorted(README_POINT_SAMPLES))
def test_point_samples_reproduce_the_data_readme(name):
    n, k = metals.point_samples(name)
    np.testing.assert_allclose(n, README_POINT_SAMPLES[name][0], atol=6e-4)
    np.testing.assert_allclose(k, README_POINT_SAMPLES[name][1], atol=6e-4)


@pytest.mark.parametrize("name", sorted(README_POINT_SAMPLES))
def test_preset_normal_reflectance_is_within_0_06_of_the_readme_point_samples(name):
    # Band integration against point sampling: measured worst 0.057 (gold G, steep in 500-600 nm).
    n0, k0 = (np.array(v) for v in README_POINT_SAMPLES[name])
    n, k = metals.preset(name)
    assert np.max(np.abs(fresnel.f0_from_nk(n, k) - fresnel.f0_from_nk(n0, k0))) < 0.06


@pytest.mark.parametrize("name", FLAT_METALS)
def test_flat_metal_presets_are_within_10_percent_of_the_readme_point_samples(name):
    n0, k0 = (np.array(v) for v in README_POINT_SAMPLES[name])
    n, k = metals.preset(name)
    np.testing.assert_allclose(n, n0, rtol=0.10)
    np.testing.assert_allclose(k, k0, rtol=0.10)


def test_perfect_reflector_integrates_to_white():
    np.testing.assert_allclose(spectral.reflectance_rgb(np.ones(spectral.WAVELENGTH_NM.size)), 1.0, atol=1e-12)


def test_cie_fit_peaks_where_the_cie_1931_functions_do():
    xyz = spectral.cie1931_xyz(spectral.WAVELENGTH_NM)
    peaks = spectral.WAVELENGTH_NM[np.argmax(xyz, axis=0)]
    np.testing.assert_allclose(peaks, [599.0, 556.0, 446.0], atol=4.0)  # CIE: 599, 555, 446 nm
    assert xyz[:, 1].max() == pytest.approx(1.0, abs=0.01)


def test_spectral_reflectance_is_one_at_grazing_and_gold_is_yellow_at_normal_incidence():
    rgb = metals.spectral_reflectance_rgb("gold", np.array([0.0, 1.0]))
    np.testing.assert_allclose(rgb[0], 1.0, atol=1e-9)
    assert rgb[1, 0] > rgb[1, 1] > rgb[1, 2] + 0.3


def test_spectral_reflectance_of_a_grey_spectrum_equals_its_fresnel():
    # A wavelength-independent n, k must give the same F in every channel.
    f = fresnel.exact(0.3, 2.0, 3.0)
    rgb = spectral.reflectance_rgb(np.full(spectral.WAVELENGTH_NM.size, f))
    np.testing.assert_allclose(rgb, f, atol=1e-12)


def test_per_channel_rgb_fresnel_is_close_to_spectral_for_every_preset():
    # bench/results/fresnel.md: at most 0.004, except gold (0.016, red outside Rec.709).
    errors = {name: metals.rgb_model_error(name, samples=181) for name in metals.PRESET_NAMES}
    assert errors["gold"] < 0.02
    assert max(e for name, e in errors.items() if name != "gold") < 0.005
