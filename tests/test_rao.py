"""A ship in waves from RAOs: the WF motion against MSS's waveMotionRAO.m run under Octave
(tests/data/mss/waves), and the relations the drift loads and the tables must keep."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from vessel_env.ships.rao import (
    SeaTables,
    drift_loads,
    encounter_frequency,
    load_table,
    vessel_table,
    wave_elevation,
    wave_frequency_motion,
)

REFS = Path(__file__).parent / "data" / "mss" / "waves"
TABLES = {"s175": "s175", "tanker": "wamit_tanker"}


def _inputs(name: str) -> dict[str, np.ndarray]:
    rows = (line.split() for line in (REFS / f"{name}_wf_inputs.txt").read_text().splitlines())
    return {row[0]: np.array([float(x) for x in row[1:]]) for row in rows}


@pytest.mark.parametrize("name", sorted(TABLES))
def test_wave_frequency_motion_is_mss_wavemotionrao(name):
    """eta_WF, nu_WF (surge, sway, yaw) and the elevation at fixed U and psi, where MSS's phase w_e t + phase
    is the integrated one."""
    table = load_table(TABLES[name])
    given = _inputs(name)
    omega = torch.tensor(given["Omega"], dtype=torch.float64)
    amp = torch.tensor(given["Amp"], dtype=torch.float64)
    phases = torch.tensor(given["phases"], dtype=torch.float64)
    sea = SeaTables.at(table, omega)
    with (REFS / f"{name}_wf_motion.csv").open() as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    col = lambda k: torch.tensor([r[k] for r in rows], dtype=torch.float64)  # noqa: E731
    beta, U, t = col("beta_wave") - col("psi"), col("U"), col("t")
    omega_e = encounter_frequency(omega, U, beta, table.g)
    theta = omega_e * t[:, None] + phases
    eta, nu = wave_frequency_motion(sea.motion_at(beta), amp, theta, omega_e)
    for i, dof in enumerate(("surge", "sway", "yaw")):
        np.testing.assert_allclose(eta[i].numpy(), col(dof).numpy(), rtol=1e-9, atol=1e-12, err_msg=dof)
    for i, rate in enumerate(("u", "v", "r")):
        np.testing.assert_allclose(nu[i].numpy(), col(rate).numpy(), rtol=1e-9, atol=1e-12, err_msg=rate)
    np.testing.assert_allclose(wave_elevation(amp, theta).numpy(), col("elevation").numpy(), rtol=1e-12)
    assert eta[1].abs().max() > 0.1  # a sea of Hs 4 m sways the ship by decimetres: not a test of zeros


def test_a_long_wave_carries_the_ship_with_the_water_and_a_mirrored_sea_mirrors_the_loads():
    table = load_table("s175")
    omega = torch.tensor([0.2, 0.9], dtype=torch.float64)  # a 1540 m and a 76 m wave
    sea = SeaTables.at(table, omega)
    beam, head, port = (torch.tensor([b], dtype=torch.float64) for b in (math.pi / 2, math.pi, -math.pi / 2))
    # in a long beam sea the hull sways with the water's orbit (1 m per m), in a long head sea it surges
    assert sea.motion_at(beam)[1, 0, 0].abs() == pytest.approx(1.0, abs=0.05)
    assert sea.motion_at(head)[0, 0, 0].abs() == pytest.approx(1.0, abs=0.05)
    drift = sea.drift_at(beam)[:, 0]
    # a beam sea pushes the ship the way it travels (to starboard), a head sea backwards, more in short waves
    assert drift[1, 1] > drift[1, 0] > 0 and sea.drift_at(head)[0, 0, 1] < 0
    mirrored = sea.drift_at(port)[:, 0]
    torch.testing.assert_close(mirrored, drift * torch.tensor([[1.0], [-1.0], [-1.0]], dtype=torch.float64))
    for beta in (0.7, 2.1, 2.9):  # and off the beam
        one, other = (sea.drift_at(torch.tensor([b], dtype=torch.float64))[:, 0] for b in (beta, -beta))
        torch.testing.assert_close(other, one * torch.tensor([[1.0], [-1.0], [-1.0]], dtype=torch.float64))


def test_newmans_drift_averages_to_the_mean_drift_and_varies_slowly():
    """Over many random phases the slowly varying drift averages to sum a_k^2 D_k; with one component it
    is that mean, constant."""
    table = vessel_table("container")
    omega = torch.linspace(0.4, 1.2, 30, dtype=torch.float64)
    amp = torch.full((30,), 0.3, dtype=torch.float64)
    sea = SeaTables.at(table, omega)
    beta = torch.full((4000,), 2.4, dtype=torch.float64)
    drift = sea.drift_at(beta)
    theta = 2 * math.pi * torch.rand(4000, 30, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    loads = drift_loads(drift, amp, theta)
    mean = (amp**2 * drift[:, 0]).sum(-1)  # (3,)
    stderr = loads.std(-1) / math.sqrt(4000)
    assert ((loads.mean(-1) - mean).abs() < 4 * stderr).all()
    single = drift_loads(drift[:, :1, :1], amp[:1], theta[:1, :1])
    torch.testing.assert_close(single[:, 0], amp[0] ** 2 * drift[:, 0, 0])
    # two components: the load repeats with their difference frequency's period, the sea does not
    pair, w = drift[:, :1, [0, 20]], omega[[0, 20]]
    period = 2 * math.pi / float(w[1] - w[0])
    phases = lambda t: (w * t + theta[0, [0, 20]]).unsqueeze(0)  # noqa: E731
    for t in (3.0, 11.0):
        torch.testing.assert_close(
            drift_loads(pair, amp[:2], phases(t)), drift_loads(pair, amp[:2], phases(t + period))
        )
    assert abs(float(wave_elevation(amp[:2], phases(3.0)) - wave_elevation(amp[:2], phases(3.0 + period)))) > 1e-3


def test_a_vessel_without_its_own_table_takes_the_nearest_hull_froude_scaled():
    s175, mariner = load_table("s175"), vessel_table("mariner")
    lam = 160.93 / 175.0
    assert mariner.length == pytest.approx(160.93)
    np.testing.assert_allclose(mariner.motion_w, s175.motion_w / math.sqrt(lam))
    np.testing.assert_allclose(mariner.motion[2], s175.motion[2] / lam)  # yaw per metre of wave
    np.testing.assert_allclose(mariner.motion[1], s175.motion[1])  # sway, metre per metre
    np.testing.assert_allclose(mariner.drift[2], s175.drift[2] * lam**2)
    assert vessel_table("tanker").length == pytest.approx(304.8)
    with pytest.raises(ValueError, match=r"no RAO table for vessel 'ferry'"):
        vessel_table("ferry")
    with pytest.raises(ValueError, match=r"no RAO table 'supply'"):
        load_table("supply")
