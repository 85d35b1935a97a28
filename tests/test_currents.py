"""The drifting current against MSS `oceanCurrents.m` ('stochastic') run under Octave with its draws
recorded (tests/data/mss/currents): the same normal draws give the same current, rate and BODY view."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from vessel_env.task.currents import (
    GaussMarkov,
    NedCurrent,
    body_current,
    first_direction_sample,
    first_speed_sample,
    gauss_markov_step,
    interpolate,
    ned_current,
)

REFS = Path(__file__).parent / "data" / "mss" / "currents"


def _inputs(case: str) -> dict[str, list[float]]:
    rows = (line.split() for line in (REFS / f"current_{case}_inputs.txt").read_text().splitlines())
    return {row[0]: [float(x) for x in row[1:]] for row in rows}


def _series(case: str):
    """The current at every reference time from our functions: samples drawn with Octave's draws,
    interpolated within each 1 s interval, with the interval's rate."""
    p = _inputs(case)
    (h,) = p["h"]
    draws = torch.from_numpy(np.loadtxt(REFS / f"current_{case}_draws.csv", delimiter=",", skiprows=1))
    speed = GaussMarkov(p["mean"][0], p["T"][0], p["sigma"][0], p["min"][0], p["max"][0])
    direction = GaussMarkov(p["mean"][1], p["T"][1], p["sigma"][1], p["min"][1], p["max"][1])
    x = torch.tensor([p["init"][0], p["init"][1]], dtype=torch.float64)
    samples = [torch.stack([first_speed_sample(x[0], speed), first_direction_sample(x[1], direction)])]
    for w in draws:
        V, beta = samples[-1]
        samples.append(torch.stack([gauss_markov_step(V, speed, h, w[0]), gauss_markov_step(beta, direction, h, w[1])]))
    samples = torch.stack(samples)
    ref = np.genfromtxt(REFS / f"current_{case}.csv", delimiter=",", names=True)
    t = torch.from_numpy(ref["t_s"])
    k = torch.floor(t / h).long()
    fraction = t / h - k
    now, nxt = samples[k], samples[k + 1]
    value = interpolate(now, nxt, fraction.unsqueeze(-1))
    rate = (nxt - now) / h
    return p, ref, ned_current(value[:, 0], value[:, 1], rate[:, 0], rate[:, 1])


@pytest.mark.parametrize("case", ["slow", "saturating"])
def test_the_gauss_markov_current_is_msss_given_the_same_draws(case):
    _, ref, ned = _series(case)
    for ours, theirs in zip(ned, ("north_mps", "east_mps", "north_dot_mps2", "east_dot_mps2"), strict=True):
        np.testing.assert_allclose(ours.numpy(), ref[theirs], rtol=0, atol=1e-12, err_msg=theirs)


@pytest.mark.parametrize("case", ["slow", "saturating"])
def test_the_body_current_and_its_rate_are_msss_for_a_turning_ship(case):
    p, ref, ned = _series(case)
    psi = torch.full_like(ned.north, p["psi"][0])
    r = torch.full_like(ned.north, p["r"][0])
    u_c, v_c, u_c_dot, v_c_dot = body_current(psi, r, ned)
    names = ("u_c_mps", "v_c_mps", "u_c_dot_mps2", "v_c_dot_mps2")
    for ours, theirs in zip((u_c, v_c, u_c_dot, v_c_dot), names, strict=True):
        np.testing.assert_allclose(ours.numpy(), ref[theirs], rtol=0, atol=1e-12, err_msg=theirs)


def test_the_saturating_case_reaches_its_limits_and_the_slow_one_does_not():
    """The reference cases test what they say: one saturates (speed at a limit), the other never does."""
    for case, saturates in (("slow", False), ("saturating", True)):
        p, _, ned = _series(case)
        speed = torch.hypot(ned.north, ned.east)
        at_limit = (speed <= p["min"][0] + 1e-12) | (speed >= p["max"][0] - 1e-12)
        assert bool(at_limit.any()) == saturates, case


def test_a_constant_current_has_no_rate_and_the_stationary_spread_is_sigma_sqrt_t_over_2():
    """Without noise the samples decay to the mean by exp(-h/T) per step; with noise and wide limits
    the stationary standard deviation is sigma sqrt(T / 2) (Fossen 2027, §10.3.2)."""
    c = GaussMarkov(mean=1.0, T=50.0, sigma=0.0, low=0.0, high=10.0)
    x = gauss_markov_step(torch.tensor([2.0], dtype=torch.float64), c, 1.0, torch.zeros(1, dtype=torch.float64))
    assert x.item() == pytest.approx(1.0 + math.exp(-1.0 / 50.0))
    zero = torch.zeros(3, dtype=torch.float64)
    still = ned_current(torch.ones(3, dtype=torch.float64), zero + 0.3, zero, zero)
    assert torch.equal(still.north_dot, zero) and torch.equal(still.east_dot, zero)
    noisy = GaussMarkov(mean=1.0, T=50.0, sigma=0.02, low=-100.0, high=100.0)
    gen = torch.Generator().manual_seed(0)
    x = torch.ones(20_000, dtype=torch.float64)
    for _ in range(400):  # 8 time constants: the initial value is forgotten
        x = gauss_markov_step(x, noisy, 1.0, torch.randn(x.shape, generator=gen, dtype=torch.float64))
    assert x.std().item() == pytest.approx(0.02 * math.sqrt(50.0 / 2), rel=0.03)


def test_the_ned_rate_is_the_derivative_of_the_ned_current():
    """J (V_c_dot, beta_c_dot) against a central difference of v_c^n along a straight line in (V, beta)."""
    V, beta = torch.tensor([0.7], dtype=torch.float64), torch.tensor([2.5], dtype=torch.float64)
    V_dot, beta_dot, eps = torch.tensor([0.01], dtype=torch.float64), torch.tensor([-0.003], dtype=torch.float64), 1e-4
    rate = ned_current(V, beta, V_dot, beta_dot)
    ahead, behind = (ned_current(V + s * eps * V_dot, beta + s * eps * beta_dot, V_dot, beta_dot) for s in (1, -1))
    assert isinstance(rate, NedCurrent)
    torch.testing.assert_close(rate.north_dot, (ahead.north - behind.north) / (2 * eps), rtol=1e-6, atol=0)
    torch.testing.assert_close(rate.east_dot, (ahead.east - behind.east) / (2 * eps), rtol=1e-6, atol=0)
