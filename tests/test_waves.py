"""Sea-state spectra against MSS `waveSpectrum.m` run under Octave (tests/data/mss/waves), and the
relations a spectrum must keep: its area is (Hs / 4)^2 and its peak where it is asked to be."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from vessel_env.task.waves import (
    bretschneider,
    dnv_gamma,
    ittc_pierson_moskowitz,
    jonswap,
    jonswap_fetch,
    pierson_moskowitz,
)

REFS = Path(__file__).parent / "data" / "mss" / "waves"
OURS = {
    "bretschneider": lambda w, p: bretschneider(w, *p),
    "pierson_moskowitz": lambda w, p: pierson_moskowitz(w, *p),
    "ittc_T0": lambda w, p: ittc_pierson_moskowitz(w, *p, period="T0"),
    "ittc_T1": lambda w, p: ittc_pierson_moskowitz(w, *p, period="T1"),
    "ittc_Tz": lambda w, p: ittc_pierson_moskowitz(w, *p, period="Tz"),
    "jonswap_fetch": lambda w, p: jonswap_fetch(w, *p),
    "jonswap": lambda w, p: jonswap(w, *p),
    "jonswap_dnv_gamma": lambda w, p: jonswap(w, *p),
}


def _inputs() -> dict[str, list[float]]:
    rows = (line.split() for line in (REFS / "wave_spectra_inputs.txt").read_text().splitlines())
    return {row[0]: [float(x) for x in row[2:]] for row in rows}


@pytest.mark.parametrize("case", sorted(OURS))
def test_the_spectrum_is_msss(case):
    ref = np.genfromtxt(REFS / "wave_spectra.csv", delimiter=",", names=True)
    w = torch.from_numpy(ref["w_rad_s"].copy())
    ours = OURS[case](w, _inputs()[case]).numpy()
    assert ref[case].max() > 0.1  # the case has a sea in it
    np.testing.assert_allclose(ours, ref[case], rtol=1e-12, atol=1e-300)


def test_a_spectrum_of_height_hs_has_area_hs_over_4_squared_and_peaks_at_w0():
    """m0 = (Hs / 4)^2 (Hs = 4 sqrt(m0)) for the ITTC spectrum and, within DNV's normalisation's few
    per cent, for JONSWAP; the ITTC spectrum with modal period T0 peaks at 2 pi / T0, JONSWAP at w0."""
    w = torch.linspace(0.0, 6.0, 60001, dtype=torch.float64)
    Hs, T0 = 4.0, 10.0
    ittc = ittc_pierson_moskowitz(w, Hs, T0)
    assert torch.trapezoid(ittc, w).item() == pytest.approx((Hs / 4) ** 2, rel=0.01)
    assert w[ittc.argmax()].item() == pytest.approx(2 * math.pi / T0, abs=2e-3)
    peaked = jonswap(w, Hs, 0.6, 3.3)
    assert torch.trapezoid(peaked, w).item() == pytest.approx((Hs / 4) ** 2, rel=0.03)
    assert w[peaked.argmax()].item() == pytest.approx(0.6, abs=2e-3)


def test_dnv_gamma_follows_its_rule():
    """k = 2 pi / (w0 sqrt(Hs)): 5 up to k = 3.6, exp(5.75 - 1.15 k) to k = 5, then 1."""
    assert dnv_gamma(4.0, 1.5) == 5.0  # k = 2.09
    assert dnv_gamma(1.0, 1.4) == pytest.approx(math.exp(5.75 - 1.15 * 2 * math.pi / 1.4))  # k = 4.49
    assert dnv_gamma(4.0, 0.6) == 1.0  # k = 5.24
    w = torch.linspace(0.1, 3.0, 50, dtype=torch.float64)
    torch.testing.assert_close(jonswap(w, 4.0, 1.5, 0.0), jonswap(w, 4.0, 1.5, 5.0), rtol=0, atol=0)
