"""Sea-state spectra S(w) (m^2 s) of wave frequency w (rad/s): Fossen 2021, §10.2.1; MSS `waveSpectrum.m`.

Pure tensor functions of w (any shape). The spectra, with g = 9.81 m/s^2:

    Bretschneider            S = A w^-5 exp(-B w^-4)
    Pierson-Moskowitz        A = 8.1e-3 g^2, B = 0.74 (g / V_20)^4, V_20 the wind speed 20 m above the sea
    ITTC-modified PM (Hs, T) A = 487 Hs^2 / T0^4, B = 1949 / T0^4 with the modal period T0 = 2 pi / w0;
                             173, 691 with the mean period T1; 123, 495 with the zero-crossing period Tz
    JONSWAP (V_10, fetch)    x = g F / V_10^2, w0 = 2 pi 3.5 (g / V_10) x^-0.33, alpha = 0.076 x^-0.22,
                             S = alpha g^2 w^-5 exp(-5/4 (w0 / w)^4) 3.3^exp(-(w - w0)^2 / (2 (s w0)^2))
    JONSWAP (Hs, w0, gamma)  alpha = 5/16 Hs^2 w0^4 / g^2, the same shape with gamma for 3.3, times
                             DNV's 1 - 0.287 ln(gamma); a gamma outside [1, 7] is replaced by DNV's rule
                             from k = 2 pi / (w0 sqrt(Hs)): 5 for k <= 3.6, exp(5.75 - 1.15 k) to 5, then 1

s = 0.07 below the peak and 0.09 above it. As in MSS, w = 0 is evaluated at 1e-4 rad/s (S is 0 there
to double precision). Exact to Octave's `waveSpectrum.m` (tests/data/mss/waves). Not ported: MSS's
Torsethaugen spectrum (type 8, two-peaked).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

G = 9.81  # m/s^2, as waveSpectrum.m
W_MIN = 1e-4  # rad/s, waveSpectrum.m's replacement of w = 0

# ITTC-modified Pierson-Moskowitz: (A / Hs^2 * T^4, B * T^4) by the period given
ITTC_PERIODS = {"T0": (487.0, 1949.0), "T1": (173.0, 691.0), "Tz": (123.0, 495.0)}


def _w(w: Tensor) -> Tensor:
    return torch.where(w == 0, torch.full_like(w, W_MIN), w)


def bretschneider(w: Tensor, A: float, B: float) -> Tensor:
    """A w^-5 exp(-B / w^4), A in m^2 s^-4 and B in s^-4."""
    w = _w(w)
    return A * w**-5 * torch.exp(-B / w**4)


def pierson_moskowitz(w: Tensor, V_wind20: float) -> Tensor:
    """Fully developed sea for the wind speed V_wind20 (m/s) 20 m above the sea."""
    return bretschneider(w, 8.1e-3 * G**2, 0.74 * (G / V_wind20) ** 4)


def ittc_pierson_moskowitz(w: Tensor, Hs: float, T: float, period: str = "T0") -> Tensor:
    """ITTC-modified Pierson-Moskowitz for the significant wave height Hs (m) and the period T (s): the
    modal period T0, the mean period T1 or the zero-crossing period Tz (`period`)."""
    a, b = ITTC_PERIODS[period]
    return bretschneider(w, a * Hs**2 / T**4, b / T**4)


def _jonswap_shape(w: Tensor, alpha: float, w0: float, gamma: float) -> Tensor:
    sigma = torch.where(w < w0, torch.full_like(w, 0.07), torch.full_like(w, 0.09))
    pm = alpha * G**2 * w**-5 * torch.exp(-(5 / 4) * (w0 / w) ** 4)
    return pm * gamma ** torch.exp(-((w - w0) ** 2) / (2 * (sigma * w0) ** 2))


def jonswap_fetch(w: Tensor, V_wind10: float, fetch: float) -> Tensor:
    """JONSWAP for the wind speed V_wind10 (m/s) 10 m above the sea over the fetch (m)."""
    w = _w(w)
    x = G * fetch / V_wind10**2
    w0 = 2 * math.pi * 3.5 * (G / V_wind10) * x**-0.33
    return _jonswap_shape(w, 0.076 * x**-0.22, w0, 3.3)


def dnv_gamma(Hs: float, w0: float) -> float:
    """DNV's peak-enhancement factor for Hs (m) and the peak frequency w0 (rad/s)."""
    k = 2 * math.pi / (w0 * math.sqrt(Hs))
    if k <= 3.6:
        return 5.0
    return math.exp(5.75 - 1.15 * k) if k <= 5 else 1.0


def jonswap(w: Tensor, Hs: float, w0: float, gamma: float = 3.3) -> Tensor:
    """JONSWAP for the significant wave height Hs (m), the peak frequency w0 (rad/s) and the
    peak-enhancement factor gamma (outside [1, 7]: DNV's, `dnv_gamma`), with DNV's normalisation."""
    w = _w(w)
    if not 1 <= gamma <= 7:
        gamma = dnv_gamma(Hs, w0)
    alpha = (5 / 16) * Hs**2 * w0**4 / G**2
    return (1 - 0.287 * math.log(gamma)) * _jonswap_shape(w, alpha, w0, gamma)
