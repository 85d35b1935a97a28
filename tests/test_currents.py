"""The drifting current: against MSS `oceanCurrents.m` ('stochastic') run under Octave with its draws
recorded (tests/data/mss/currents), where the same normal draws give the same current, rate and BODY
view; then in the env, where it moves the ships as relative-velocity dynamics say it must."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import constant_policy
from torchrl.envs.utils import check_env_specs

from vessel_env.task.config import CurrentConfig, EnvConfig, PathConfig, VesselConfig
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
from vessel_env.task.env import ShipPathEnv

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


# --- the drifting current in the env ---------------------------------------------------------------

NORTH_LINE = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [100_000.0, 0.0]])
# a lively drift, so that a test sees it within a few hundred seconds
LIVELY = dict(kind="gauss_markov", speed_diffusion=0.05, direction_diffusion_deg=3.0, speed_time_constant=60.0)


def _env(current: CurrentConfig, vessel: str = "mariner", **env_kw) -> ShipPathEnv:
    env_kw.setdefault("path", NORTH_LINE)
    env_kw.setdefault("corridor", 1e6)
    return ShipPathEnv(EnvConfig(**env_kw), current=current, vessel=VesselConfig(name=vessel), seed=4)


@pytest.mark.parametrize("vessel", ["mariner", "tanker"])
def test_a_turning_ship_in_a_drifting_current_moves_as_in_calm_water_plus_the_current(vessel):
    """nu_dot = f(nu_r) + nu_c_dot: through the water the ship moves as in calm water whatever the current
    does, and over ground it is carried by the current's integral. Without the current's own rate in
    nu_c_dot (a drift treated as stationary) the heading parts from calm water's."""
    runs = {}
    for kind in ("none", "gauss_markov"):
        env = _env(CurrentConfig(**{**LIVELY, "kind": kind}), vessel, num_envs=1, dtype="float64", sub_step=0.5)
        V_c = 1.0 if kind == "gauss_markov" else 0.0  # the drift's mean
        td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0, V_c=V_c, beta_c=math.radians(60.0)), set_state=True)
        runs[kind] = env.rollout(150, constant_policy(math.radians(5.0)), tensordict=td, auto_reset=False)
    calm, drift = runs["none"]["next"], runs["gauss_markov"]
    V, beta = drift["current", "V_c"][0].numpy(), drift["current", "beta_c"][0].numpy()
    V1, beta1 = drift["current", "V_c_next"][0].numpy(), drift["current", "beta_c_next"][0].numpy()
    assert np.ptp(V) > 0.1 and np.ptp(beta) > math.radians(5)  # the current did drift
    # the current's displacement over each 1 s interval, V and beta linear in it (Gauss-Legendre, 8 points)
    tau, weights = np.polynomial.legendre.leggauss(8)
    tau, weights = (tau + 1) / 2, weights / 2
    Vt, bt = V[:, None] + tau * (V1 - V)[:, None], beta[:, None] + tau * (beta1 - beta)[:, None]
    north = np.cumsum((Vt * np.cos(bt)) @ weights)
    east = np.cumsum((Vt * np.sin(bt)) @ weights)
    dx = (drift["next", "ship", "x"][0] - calm["ship", "x"][0]).numpy()
    dy = (drift["next", "ship", "y"][0] - calm["ship", "y"][0]).numpy()
    np.testing.assert_allclose(dx, north, atol=1e-3, rtol=0)
    np.testing.assert_allclose(dy, east, atol=1e-3, rtol=0)
    torch.testing.assert_close(drift["next", "ship", "psi"], calm["ship", "psi"], atol=1e-7, rtol=0)


def test_the_env_current_is_the_gauss_markov_process_of_its_draws():
    """Each step moves the samples on by one Gauss-Markov step of the env's own draws about each ship's
    mean, within mean +- the deviations; with no diffusion the current stays at its mean."""
    cfg = CurrentConfig(**LIVELY, speed_deviation_max=0.2, direction_deviation_max_deg=10.0)
    env = _env(cfg, num_envs=256, dtype="float64", sub_step=1.0, integrator="euler")  # the ships don't matter
    ro = env.rollout(150, constant_policy(0.0))
    V, beta, mean_V, mean_beta = (ro["current", k] for k in ("V_c", "beta_c", "V_c_mean", "beta_c_mean"))
    assert torch.equal(ro["next", "current", "V_c"][:, :-1], V[:, 1:])  # the next step starts where this ends
    assert torch.equal(ro["next", "current", "V_c"], ro["current", "V_c_next"])
    assert torch.equal(mean_V, mean_V[:, :1].expand_as(mean_V))  # the mean holds over the episode
    assert ((mean_V - 0.2).clamp_min(0) - 1e-12 <= V).all() and (mean_V + 0.2 + 1e-12 >= V).all()
    assert ((beta - mean_beta).abs() <= math.radians(10.0) + 1e-12).all()
    at_limit = ((beta - mean_beta).abs() > math.radians(10.0) - 1e-9).float().mean()
    assert 0.01 < at_limit < 0.5  # the limits are reached, not stuck at
    still = _env(
        CurrentConfig(kind="gauss_markov", speed_diffusion=0.0, direction_diffusion_deg=0.0), num_envs=8, sub_step=1.0
    )
    ro = still.rollout(50, constant_policy(0.0))
    assert torch.equal(ro["next", "current", "V_c"], ro["current", "V_c_mean"])
    assert torch.equal(ro["next", "current", "beta_c"], ro["current", "beta_c_mean"])


def test_a_stationary_current_carries_no_drift_state():
    """The drift's keys exist only where the current drifts: the other currents' specs, state and
    control-step calls are as before."""
    for kind in ("none", "fixed", "random"):
        env = _env(CurrentConfig(kind=kind), num_envs=2)
        assert set(env.state_spec["current"].keys()) == {"V_c", "beta_c"} and not env.drifts
    drifting = _env(CurrentConfig(kind="gauss_markov"), num_envs=2)
    assert set(drifting.state_spec["current"].keys()) == {
        "V_c",
        "beta_c",
        "V_c_next",
        "beta_c_next",
        "V_c_mean",
        "beta_c_mean",
    }
    check_env_specs(drifting)


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"speed_time_constant": 0.0}, "current.speed_time_constant must be > 0 s, got 0.0"),
        ({"direction_time_constant": -5.0}, "current.direction_time_constant must be > 0 s, got -5.0"),
        ({"speed_diffusion": -0.01}, "current.speed_diffusion must be >= 0, got -0.01"),
        ({"speed_deviation_max": float("nan")}, "current.speed_deviation_max must be finite"),
        ({"direction_deviation_max_deg": 200.0}, r"current.direction_deviation_max_deg must be in \[0, 180\]"),
    ],
)
def test_bad_drift_settings_are_refused_naming_the_key(override, match):
    with pytest.raises(ValueError, match=match):
        CurrentConfig(kind="gauss_markov", **override)


def test_a_drift_that_can_outrun_the_ship_is_refused():
    """The fastest current the drift allows (mean at speed_max plus the deviation) must stay below the
    ship's speed, as for the random current."""
    _env(CurrentConfig(kind="random", speed_max=7.5), "tanker", num_envs=1)  # 8.1 m/s: the mean alone is slower
    fast = CurrentConfig(kind="gauss_markov", speed_max=7.5, speed_deviation_max=1.0)
    with pytest.raises(ValueError, match=r"current.speed_max \+ current.speed_deviation_max must be below"):
        _env(fast, "tanker", num_envs=1)
