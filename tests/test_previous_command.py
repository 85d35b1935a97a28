"""The previous rudder command: observed (env.observe_previous_action) and penalised on its change
(reward.rudder_rate_on=command), the penalty the observation can see."""

from __future__ import annotations

import json

import pytest
import torch
from test_training import TINY, compose_cfg

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig, RewardConfig
from vessel_env.study.scenarios import load_policy
from vessel_env.task.config import VesselConfig
from vessel_env.task.env import ShipPathEnv
from vessel_env.training.trainer import train

PATH = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [20_000.0, 0.0]])


def _env(observe: bool, on: str, vessel: str = "mariner", c: float = 0.01) -> ShipPathEnv:
    return ShipPathEnv(
        EnvConfig(num_envs=3, observe_previous_action=observe, path=PATH),
        RewardConfig(c_delta_dot=c, rudder_rate_on=on),
        CurrentConfig(kind="none"),
        vessel=VesselConfig(name=vessel),
        seed=2,
    )


def _commands(steps: int, limit: float) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return (torch.rand(3, steps, 1, generator=g) * 2 - 1) * limit


@pytest.mark.parametrize("vessel", ["mariner", "tanker"])
def test_command_penalty_is_the_squared_change_of_the_command(vessel):
    env = _env(observe=False, on="command", vessel=vessel)
    limit = env.vessel.delta_max
    commands = _commands(6, limit)
    start = env.scenario(delta=0.05, x=0.0, y=30.0, psi=0.0)
    td = env.reset(start, set_state=True)
    previous = env.vessel.rudder_sign * td["ship", "delta"]  # before the first command: the rudder as it stands
    for k in range(6):
        td["action"] = commands[:, k]
        out = env.step(td)["next"]
        expected = -0.01 * (torch.rad2deg(commands[:, k, 0] - previous) / 1.0) ** 2
        torch.testing.assert_close(out["reward_terms", "rudder_rate"], expected)
        torch.testing.assert_close(out["reward"][:, 0], out["reward_terms", "boundary"] + expected)
        previous, td = commands[:, k, 0], out


def test_actual_rudder_penalty_is_unchanged_and_differs_from_the_command_penalty():
    """The paper's penalty acts on the rate-limited rudder: a large command step is penalised at 5 deg/s
    by it, at the command's jump by the command penalty."""
    out = {}
    for on in ("actual", "command"):
        env = _env(observe=False, on=on)
        td = env.reset(env.scenario(delta=0.0, x=0.0, y=0.0, psi=0.0), set_state=True)
        td["action"] = torch.full((3, 1), 0.5)  # 28.6 deg in one step
        out[on] = env.step(td)["next", "reward_terms", "rudder_rate"]
    torch.testing.assert_close(out["actual"], torch.full((3,), -0.01 * 5.0**2), rtol=1e-3, atol=1e-4)
    torch.testing.assert_close(out["command"], torch.full((3,), -0.01 * torch.rad2deg(torch.tensor(0.5)).item() ** 2))


def test_the_previous_command_is_the_observations_last_entry():
    env = _env(observe=True, on="actual")
    commands = _commands(5, env.vessel.delta_max)
    td = env.reset(env.scenario(delta=0.1, x=0.0, y=30.0, psi=0.0), set_state=True)
    assert td["observation"].shape == (3, 7)
    # mariner.m's delta is the hydrodynamic angle, the command's negative
    torch.testing.assert_close(td["observation"][:, 6], torch.full((3,), -0.1))
    for k in range(5):
        td["action"] = commands[:, k]
        td = env.step(td)["next"]
        torch.testing.assert_close(td["observation"][:, 6], commands[:, k, 0])
    both = ShipPathEnv(EnvConfig(num_envs=3, observe_rudder=True, observe_previous_action=True, path=PATH), seed=2)
    assert both.reset()["observation"].shape == (3, 8)


def test_the_default_env_carries_no_command_state():
    env = MarinerPathEnv(EnvConfig(num_envs=2), seed=0)
    assert env.step_state_keys[-1] == "y_ss" and "delta_c" not in env.state_spec
    assert env.reset()["observation"].shape == (2, 6)
    carried = _env(observe=False, on="command")
    assert carried.step_state_keys[-1] == "delta_c" and "delta_c" in carried.state_spec


@pytest.mark.slow
def test_a_run_with_the_previous_command_trains_exports_and_evaluates(tmp_path):
    overrides = [*TINY, "env.observe_previous_action=true", "reward.rudder_rate_on=command", "reward.c_delta_dot=0.01"]
    train(compose_cfg(overrides), tmp_path)
    meta = json.loads((tmp_path / "actor" / "actor.json").read_text())
    assert meta["input"]["shape"] == [-1, 7] and meta["input"]["fields"][-1] == "previous_action"
    loaded = load_policy(tmp_path)
    assert loaded.columns == [0, 1, 2, 3, 4, 5, 7]  # of the scenario env's [eq. 10, rudder, previous command]
    obs = torch.randn(1, 8)
    torch.testing.assert_close(loaded.policy.module(obs), loaded.module(obs[:, loaded.columns]))
