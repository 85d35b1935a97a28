"""LOS / ILOS guidance and the heading autopilot on hand-made cases."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig
from vessel_env.task.guidance import LOSConfig, los_heading, los_policy
from vessel_env.task.rollout import episode_metrics, run_episode


def test_los_steers_back_towards_the_path():
    gamma = torch.tensor([0.0, 0.0, math.pi / 2])
    y_e = torch.tensor([100.0, -100.0, 0.0])
    psi_d, _ = los_heading(gamma, y_e, 500.0, torch.zeros(3), 0.0)
    # to starboard of a northbound path (y_e > 0): steer to port, psi_d < gamma_p
    torch.testing.assert_close(psi_d, torch.tensor([-math.atan(0.2), math.atan(0.2), math.pi / 2]))


def test_ilos_integral_rate_and_kappa_zero_is_los():
    y_e, y_int = torch.tensor([30.0]), torch.tensor([10.0])
    los, _ = los_heading(torch.zeros(1), y_e, 400.0, y_int, 0.0)
    ilos, rate = los_heading(torch.zeros(1), y_e, 400.0, y_int, 0.5)
    assert los.item() == pytest.approx(-math.atan(30.0 / 400.0))
    assert ilos.item() == pytest.approx(-math.atan(35.0 / 400.0))
    assert rate.item() == pytest.approx(400.0 * 30.0 / (400.0**2 + 35.0**2))


def test_pole_placement_gains_are_simmariners():
    kp, td, ti = LOSConfig().gains
    assert kp == pytest.approx(1.45, abs=1e-3) and td == pytest.approx(36.2721, abs=1e-3) and ti == 200.0


def test_heading_error_wraps_across_pi():
    # westbound path (gamma_p = pi), ship to port of it (y_e = -100 m): psi_d = pi + 0.2 rad lies
    # beyond +pi. The ship heads psi_tilde = -3.0 rad from the path: psi - psi_d = -3.2 rad, which is
    # +3.08 rad the short way round, so the autopilot must turn to port (negative command)
    policy = los_policy(lookahead=500.0)
    td = TensorDict(
        {"y_e": torch.tensor([-100.0]), "gamma_p": torch.tensor([math.pi]), "psi_tilde": torch.tensor([-3.0])},
        batch_size=[1],
    ).set("observation", torch.zeros(1, 6))
    assert policy(td.set("is_init", torch.ones(1, 1, dtype=torch.bool)))["action"].item() < 0


def test_los_policy_resets_its_state_with_the_episode():
    policy = los_policy(kappa=1.0)
    td = TensorDict(
        {"y_e": torch.full((2,), 50.0), "gamma_p": torch.zeros(2), "psi_tilde": torch.zeros(2)}, batch_size=[2]
    )
    td["observation"] = torch.zeros(2, 6)
    td["is_init"] = torch.tensor([[True], [True]])
    policy(td)
    first = td["los", "y_int"].clone()
    td["is_init"] = torch.tensor([[False], [True]])
    policy(td)
    assert td["los", "y_int"][0] > first[0] and td["los", "y_int"][1] == first[1]


def _env(current: CurrentConfig, num_envs: int = 2) -> TransformedEnv:
    # RK4 at the 1 s control step is ample for these closed-loop checks and keeps them 10x cheaper than 0.1 s
    path = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [20_000.0, 0.0]])
    cfg = EnvConfig(num_envs=num_envs, path=path, sub_step=1.0, episode_length=1000.0)
    return TransformedEnv(MarinerPathEnv(cfg, current=current), InitTracker())


def test_los_converges_to_a_straight_path_without_oscillation():
    env = _env(CurrentConfig(kind="none"))
    scenario = env.base_env.scenario(x=0.0, y=torch.tensor([100.0, -100.0]), psi=0.0)
    roll = run_episode(env, los_policy(), scenario=scenario)
    y_e = roll["next", "y_e"]
    assert y_e[:, -200:].abs().max() < 2.0  # on the path after the transient
    crossings = (torch.sign(y_e[:, 1:]) != torch.sign(y_e[:, :-1])).sum(-1)
    assert crossings.max() <= 3  # converges, no sustained oscillation
    assert episode_metrics(roll)["return"] > 700


def test_ilos_removes_the_offset_that_los_keeps_in_current():
    env = _env(CurrentConfig(kind="fixed", speed=0.9, direction_deg=45.0), num_envs=1)
    scenario = env.base_env.scenario(x=0.0, y=50.0, psi=0.0)
    steady = {
        k: episode_metrics(run_episode(env, los_policy(kappa=k), scenario=scenario))["steady_abs_y_e"]
        for k in (0.0, 1.0)
    }
    assert steady[0.0] > 20.0  # heading LOS is pushed off the path by the cross-current
    assert steady[1.0] < 0.25 * steady[0.0]
