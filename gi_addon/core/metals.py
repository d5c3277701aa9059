"""Measured metals: n(lambda), k(lambda) tables and the RGB (n, k) presets derived from them.

The tables are the CC0 refractiveindex.info files vendored unchanged in `gi_addon/data/metals/`
(sources in its README.md), read by a small parser of their `data: |` block, so Blender's own Python
needs no PyYAML. A preset's RGB n and k are chosen so that the exact Fresnel curve of each channel
matches the spectrally integrated reflectance of that channel (`gi_addon.core.spectral`) as well as
possible over all angles: for channel c, (n_c, k_c) minimises the sum over theta (uniform in
[0, 90] degrees) of [exact(cos theta, n_c, k_c) - R_c(theta)]^2, R_c the CIE 1931 integral of the
spectral F(lambda, theta). The fit is least squares in (log n, log k) by damped Gauss-Newton,
started from the point samples at 650/550/450 nm. Point samples alone give curves that miss the
spectral result by up to a few hundredths at some angles; the fitted values are what an RGB
renderer should be fed. Gold's red lies outside Rec.709 (its spectral R channel exceeds 1 at
normal incidence), so no (n, k) reaches it and the fit drives red k up (about 15) to stay near
F = 1; its per-channel curves miss the spectral ones by 0.016. Numpy only, no `bpy`.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from . import fresnel, spectral

DATA_DIR = Path(__file__).resolve().parents[1] / "data" / "metals"

PRESET_NAMES = ("gold", "silver", "copper", "aluminium", "iron", "chromium", "titanium",
                "nickel", "platinum", "brass")

_FILES = {
    "gold": "Au-Johnson.yml",
    "silver": "Ag-Johnson.yml",
    "copper": "Cu-Johnson.yml",
    "aluminium": "Al-Rakic.yml",
    "iron": "Fe-Johnson.yml",
    "chromium": "Cr-Johnson.yml",
    "titanium": "Ti-Johnson.yml",
    "nickel": "Ni-Johnson.yml",
    "platinum": "Pt-Rakic-LD.yml",
    "brass": "Cu-Zn-Querry-Cu90Zn10.yml",
}
_ALIASES = {"aluminum": "aluminium"}

# Wavelengths (um) of the point samples that start the per-channel fit, R, G, B.
POINT_SAMPLE_UM = (0.650, 0.550, 0.450)


def canonical_name(name: str) -> str:
    """The PRESET_NAMES spelling of a metal name ('aluminum' -> 'aluminium'); KeyError if unknown."""
    key = name.strip().lower()
    key = _ALIASES.get(key, key)
    if key not in _FILES:
        raise KeyError(f"unknown metal {name!r}; known: {', '.join(PRESET_NAMES)}")
    return key


def parse_nk_table(text: str):
    """(wavelength_um, n, k) float64 arrays from the first `data: |` block of a refractiveindex.info file.

    The block is the indented lines after `data: |`; each row is `wavelength_um n k`. Rows are
    returned sorted by wavelength.
    """
    lines = text.splitlines()
    for start, line in enumerate(lines):
        if line.strip() == "data: |":
            indent_key = len(line) - len(line.lstrip())
            break
    else:
        raise ValueError("no 'data: |' block")
    rows = []
    for line in lines[start + 1:]:
        if not line.strip():
            continue
        if len(line) - len(line.lstrip()) <= indent_key:
            break
        fields = line.split()
        if len(fields) != 3:
            raise ValueError(f"expected 'wavelength n k', got {line.strip()!r}")
        rows.append([float(v) for v in fields])
    if not rows:
        raise ValueError("empty 'data: |' block")
    table = np.array(rows, dtype=np.float64)
    table = table[np.argsort(table[:, 0], kind="stable")]
    return table[:, 0], table[:, 1], table[:, 2]


@functools.lru_cache(maxsize=None)
def _spectrum(key):
    return parse_nk_table((DATA_DIR / _FILES[key]).read_text(encoding="utf-8"))


def spectrum(name: str):
    """(wavelength_um, n, k) of a preset metal, as measured (copies; the cache stays intact)."""
    return tuple(a.copy() for a in _spectrum(canonical_name(name)))


def point_samples(name: str):
    """(n_rgb, k_rgb): the table linearly interpolated at 650 / 550 / 450 nm (the data README's values)."""
    wavelength_um, n, k = _spectrum(canonical_name(name))
    return (np.interp(POINT_SAMPLE_UM, wavelength_um, n), np.interp(POINT_SAMPLE_UM, wavelength_um, k))


def fit_nk(cos_theta, reflectance, n_start, k_start, iterations=60):
    """(n, k) whose exact Fresnel curve best matches reflectance(cos_theta) in least squares.

    Damped Gauss-Newton (Levenberg-Marquardt) on (log n, log k), so n stays positive and n < 1
    (silver) is as easy as n > 1; the Jacobian is by central differences.
    """
    x = np.log([max(n_start, 1e-3), max(k_start, 1e-3)])
    target = np.asarray(reflectance, dtype=np.float64)

    def residual(p):
        return fresnel.exact(cos_theta, np.exp(p[0]), np.exp(p[1])) - target

    r = residual(x)
    damping = 1e-3
    h = 1e-6
    for _ in range(iterations):
        jac = np.stack([(residual(x + h * e) - residual(x - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
        jtj, jtr = jac.T @ jac, jac.T @ r
        step = np.linalg.solve(jtj + damping * np.diag(np.diag(jtj) + 1e-12), -jtr)
        r_new = residual(x + step)
        if r_new @ r_new < r @ r:
            x, r, damping = x + step, r_new, damping * 0.3
            if np.max(np.abs(step)) < 1e-10:
                break
        else:
            damping *= 10.0
    return float(np.exp(x[0])), float(np.exp(x[1]))


@functools.lru_cache(maxsize=None)
def _preset(key):
    cos_theta = np.cos(np.linspace(0.0, 0.5 * np.pi, 181))
    target = spectral_reflectance_rgb(key, cos_theta)
    n0, k0 = point_samples(key)
    fitted = [fit_nk(cos_theta, target[:, c], n0[c], k0[c]) for c in range(3)]
    return np.array([f[0] for f in fitted]), np.array([f[1] for f in fitted])


def preset(name: str):
    """(n_rgb, k_rgb), float64 arrays of shape (3,), of a preset metal (see the module docstring)."""
    n_rgb, k_rgb = _preset(canonical_name(name))
    return n_rgb.copy(), k_rgb.copy()


def spectral_reflectance_rgb(name: str, cos_theta):
    """RGB reflectance, shape (..., 3), of a preset metal at cos_theta (...,), integrated
    spectrally from its measured table (`spectral.conductor_reflectance_rgb`)."""
    return spectral.conductor_reflectance_rgb(*spectrum(canonical_name(name)), cos_theta)


def rgb_model_error(name: str, samples: int = 901) -> float:
    """Max |F_spectral - F_rgb| over theta in [0, 90] deg and RGB channels, F_rgb the exact
    Fresnel of the preset's per-channel n, k: how far per-channel Fresnel, as RGB renderers
    evaluate it, is from the spectral result."""
    cos_theta = np.cos(np.linspace(0.0, 0.5 * np.pi, samples))
    n_rgb, k_rgb = preset(name)
    rgb = fresnel.exact(cos_theta[:, None], n_rgb, k_rgb)
    return float(np.max(np.abs(spectral_reflectance_rgb(name, cos_theta) - rgb)))
