"""Spectral reflectance integrated to Blender's linear Rec.709 RGB: the accuracy reference for RGB metals.

A metal's Fresnel reflectance F(lambda, theta) from its measured n(lambda), k(lambda) (the
tables `gi_addon.core.metals` reads) is integrated against the CIE 1931 2-degree colour matching functions
under an equal-energy illuminant, taken to linear Rec.709 and white-normalised so a perfect
reflector gives RGB (1, 1, 1). RGB renderers (ours, Cycles, EEVEE) replace this with per-channel
n, k; `metals.rgb_model_error` says how much that costs. Numpy only, no `bpy`.
"""
from __future__ import annotations

import functools

import numpy as np

from . import fresnel

# Visible range and step of the integration, in nanometres.
WAVELENGTH_NM = np.arange(380.0, 780.0 + 0.5, 1.0)

# CIE XYZ -> linear Rec.709 / sRGB primaries, D65 white (IEC 61966-2-1; Blender's scene linear).
XYZ_TO_REC709 = np.array([
    [3.2404542, -1.5371385, -0.4985314],
    [-0.9692660, 1.8760108, 0.0415560],
    [0.0556434, -0.2040259, 1.0572252],
])


def _lobe(wavelength_nm, mu, sigma_below, sigma_above):
    sigma = np.where(wavelength_nm < mu, sigma_below, sigma_above)
    t = (wavelength_nm - mu) / sigma
    return np.exp(-0.5 * t * t)


def cie1931_xyz(wavelength_nm):
    """CIE 1931 2-degree colour matching functions (x_bar, y_bar, z_bar), shape (..., 3).

    The multi-lobe piecewise-Gaussian fit g(l; mu, s1, s2) = exp(-(l - mu)^2 / (2 s^2)),
    s = s1 below mu and s2 above:
        x_bar = 1.056 g(599.8, 37.9, 31.0) + 0.362 g(442.0, 16.0, 26.7) - 0.065 g(501.1, 20.4, 26.2)
        y_bar = 0.821 g(568.8, 46.9, 40.5) + 0.286 g(530.9, 16.3, 31.1)
        z_bar = 1.217 g(437.0, 11.8, 36.0) + 0.681 g(459.0, 26.0, 13.8)
    Source: C. Wyman, P.-P. Sloan, P. Shirley, "Simple Analytic Approximations to the CIE XYZ
    Color Matching Functions", JCGT 2(2), 2013, equation 2 (wavelength in nm).
    """
    l = np.asarray(wavelength_nm, dtype=np.float64)
    x = 1.056 * _lobe(l, 599.8, 37.9, 31.0) + 0.362 * _lobe(l, 442.0, 16.0, 26.7) \
        - 0.065 * _lobe(l, 501.1, 20.4, 26.2)
    y = 0.821 * _lobe(l, 568.8, 46.9, 40.5) + 0.286 * _lobe(l, 530.9, 16.3, 31.1)
    z = 1.217 * _lobe(l, 437.0, 11.8, 36.0) + 0.681 * _lobe(l, 459.0, 26.0, 13.8)
    return np.stack([x, y, z], axis=-1)


@functools.lru_cache(maxsize=1)
def rgb_weights():
    """Weights W, shape (len(WAVELENGTH_NM), 3), with RGB = sum over lambda of R(lambda) W[lambda].

    W = diag(1 / white) M cmf(lambda), equal-energy illuminant, M = XYZ_TO_REC709, white = M
    sum(cmf): a perfect reflector maps to (1, 1, 1) exactly (a white balance from illuminant E to
    Rec.709's white, done in RGB). Rows can be negative where a primary lies outside the locus.
    """
    rgb = cie1931_xyz(WAVELENGTH_NM) @ XYZ_TO_REC709.T
    return rgb / rgb.sum(axis=0)


def reflectance_rgb(reflectance):
    """Linear Rec.709 RGB, shape (..., 3), of spectral reflectance sampled at WAVELENGTH_NM (..., L)."""
    return np.asarray(reflectance, dtype=np.float64) @ rgb_weights()


def nk_at_wavelengths(wavelength_um, n, k):
    """A measured n, k table (wavelengths in µm) at WAVELENGTH_NM, interpolated linearly."""
    wavelength_nm = np.asarray(wavelength_um, np.float64) * 1000.0
    return np.interp(WAVELENGTH_NM, wavelength_nm, n), np.interp(WAVELENGTH_NM, wavelength_nm, k)


def conductor_reflectance_rgb(wavelength_um, n, k, cos_theta):
    """RGB reflectance, shape (..., 3), of a conductor with the measured n, k table at cos_theta
    (...,), integrated spectrally: each wavelength's exact conductor Fresnel F(lambda, theta)
    (`fresnel.exact`) taken to RGB by `reflectance_rgb`. The reference that any RGB Fresnel model
    is measured against."""
    n_l, k_l = nk_at_wavelengths(wavelength_um, n, k)
    c = np.asarray(cos_theta, dtype=np.float64)[..., None]
    return reflectance_rgb(fresnel.exact(c, n_l, k_l))
