"""Wind loads: Blendermann (1994)'s coefficients against MSS `blendermann94.m` run under Octave
(tests/data/mss/wind), the relative wind, and the symmetry a port-starboard symmetric ship has."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from vessel_env.task.wind import (
    BLENDERMANN_1994,
    RHO_AIR,
    WindArea,
    blendermann_coefficients,
    relative_wind,
    wind_loads,
)

REFS = Path(__file__).parent / "data" / "mss" / "wind"
MSS_NUMBERS = {2: "cargo_vessel_loaded", 4: "container_ship_loaded", 15: "tanker_loaded"}


def _case(number: int):
    rows = (line.split() for line in (REFS / f"blendermann94_vessel{number}_inputs.txt").read_text().splitlines())
    p = {row[0]: float(row[1]) for row in rows}
    area = WindArea(A_F=p["AFw"], A_L=p["ALw"], s_H=p["sH"], s_L=p["sL"], L_oa=p["Loa"])
    ref = np.genfromtxt(REFS / f"blendermann94_vessel{number}.csv", delimiter=",", names=True)
    return p, area, ref


@pytest.mark.parametrize("number", sorted(MSS_NUMBERS))
def test_coefficients_and_loads_are_msss_for_winds_from_starboard_to_port_over_the_bow_to_the_stern(number):
    """gamma in [0, pi]: the range Blendermann's formulas are written for."""
    p, area, ref = _case(number)
    ref = ref[ref["gamma_r_rad"] >= 0]
    gamma = torch.from_numpy(ref["gamma_r_rad"].copy())
    c = BLENDERMANN_1994[MSS_NUMBERS[number]]
    ours = blendermann_coefficients(gamma, c, area)
    for name in ("C_X", "C_Y", "C_K", "C_N"):
        np.testing.assert_allclose(getattr(ours, name).numpy(), ref[name.replace("_", "")], rtol=1e-12, atol=1e-15)
    X, Y, _, N = wind_loads(torch.full_like(gamma, p["V_r"]), gamma, c, area)
    for value, column in ((X, "tau_X_N"), (Y, "tau_Y_N"), (N, "tau_N_Nm")):
        np.testing.assert_allclose(value.numpy(), ref[column], rtol=1e-12, atol=1e-6)


@pytest.mark.parametrize("number", sorted(MSS_NUMBERS))
def test_a_mirrored_wind_mirrors_the_loads_where_mss_does_not(number):
    """The wind at -gamma is the wind at gamma seen in a mirror: the same surge force, the opposite sway
    force and moments. MSS evaluates its C_N formula at negative angles as it stands; where the two
    differ it is MSS's moment that is not mirrored."""
    _, area, ref = _case(number)
    c = BLENDERMANN_1994[MSS_NUMBERS[number]]
    gamma = torch.from_numpy(ref["gamma_r_rad"].copy())
    ours = blendermann_coefficients(gamma, c, area)
    mirrored = blendermann_coefficients(-gamma, c, area)
    torch.testing.assert_close(mirrored.C_X, ours.C_X, rtol=0, atol=1e-15)
    for name in ("C_Y", "C_K", "C_N"):
        torch.testing.assert_close(getattr(mirrored, name), -getattr(ours, name), rtol=0, atol=1e-15)
    negative = ref["gamma_r_rad"] < 0
    np.testing.assert_allclose(ours.C_Y.numpy()[negative], ref["CY"][negative], rtol=1e-12, atol=1e-15)
    mss_mirror = ref["CN"][negative] + ref["CN"][::-1][negative]  # C_N(-g) + C_N(g) in MSS: 0 if mirrored
    assert np.abs(mss_mirror).max() > 0.05


def test_relative_wind_angles_and_speeds():
    """A ship at rest heading North: a wind blowing towards the West comes from starboard (-pi/2) and
    pushes it to port; one blowing towards the South is a head wind; a ship at 5 m/s in calm air
    meets a 5 m/s head wind."""
    zero = torch.zeros(1, dtype=torch.float64)
    V, gamma = relative_wind(zero, zero, zero, zero + 10.0, zero - math.pi / 2)
    assert V.item() == pytest.approx(10.0) and gamma.item() == pytest.approx(-math.pi / 2)
    area = WindArea(A_F=500.0, A_L=2000.0, s_H=10.0, s_L=0.0, L_oa=170.0)
    X, Y, _, _ = wind_loads(V, gamma, BLENDERMANN_1994["cargo_vessel_loaded"], area)
    assert Y.item() < 0 and abs(X.item()) < 1e-6 * abs(Y.item())
    V, gamma = relative_wind(zero, zero, zero + 0.3, zero + 10.0, zero + 0.3 + math.pi)
    assert V.item() == pytest.approx(10.0) and gamma.item() == pytest.approx(0.0, abs=1e-12)
    V, gamma = relative_wind(zero + 5.0, zero, zero, zero, zero)
    assert V.item() == pytest.approx(5.0) and gamma.item() == pytest.approx(0.0)
    X, _, _, _ = wind_loads(V, gamma, BLENDERMANN_1994["cargo_vessel_loaded"], area)
    assert X.item() == pytest.approx(-0.5 * RHO_AIR * 25.0 * 500.0 * 0.65)  # drag astern, C_X = -C_Dl,AF
