"""The yaw rate as an optional observation entry (env.observe_yaw_rate): on an arc eq. 10's
psi_tilde_dot is r less the path's turn rate, and r observed beside it gives the agent that rate."""

from __future__ import annotations

import json
import math

import pytest
import torch
from test_training import TINY, compose_cfg

from vessel_env import CurrentConfig, EnvConfig, PathConfig
from vessel_env.study.scenarios import load_policy
from vessel_env.study.transfer import observation_overrides
from vessel_env.task.config import VesselConfig
from vessel_env.task.env import ShipPathEnv, observation_names
from vessel_env.training.trainer import train

# a 60 deg turn at (5 km, 0), rounded at 2 km radius: the arc starts 1155 m before the corner
WAYPOINTS = [[0.0, 0.0], [5000.0, 0.0], [5000.0 + 5000.0 * math.cos(math.pi / 3), 5000.0 * math.sin(math.pi / 3)]]


def _env(**flags) -> ShipPathEnv:
    path = PathConfig(kind="waypoints", waypoints=WAYPOINTS, turn_radius=2000.0)
    return ShipPathEnv(
        EnvConfig(num_envs=2, path=path, **flags),
        current=CurrentConfig(kind="none"),
        vessel=VesselConfig(name="container"),
        seed=3,
    )


def test_the_yaw_rate_is_r_and_on_an_arc_differs_from_psi_tilde_dot_by_the_turn_rate():
    env = _env(observe_yaw_rate=True)
    # ship 0 on the first leg, ship 1 past the arc's start (3845 m), both heading along the leg, r = 0
    td = env.reset(env.scenario(x=torch.tensor([1000.0, 4200.0]), y=0.0, psi=0.0, r=0.0), set_state=True)
    assert td["observation"].shape == (2, 7)
    torch.testing.assert_close(td["observation"][:, 6], td["ship", "r"])
    for _ in range(3):
        td = env.step(td.set("action", torch.full((2, 1), 0.05)))["next"]
        torch.testing.assert_close(td["observation"][:, 6], td["ship", "r"])
    assert td["wp_index"].tolist() == [0, 1]  # the line, then the arc
    turn = td["observation"][:, 6] - td["observation"][:, 3]  # r - psi_tilde_dot
    assert abs(turn[0].item()) < 1e-7
    speed = torch.hypot(td["ship", "u"][1], td["ship", "v"][1])
    # kappa times the speed along the path, 1/2000 m times ~8 m/s: 0.004 rad/s
    assert turn[1].item() == pytest.approx(speed.item() / 2000.0, rel=0.05)


def test_the_optional_entries_keep_their_order():
    flags = {"observe_rudder": True, "observe_previous_action": True, "observe_yaw_rate": True}
    env = _env(**flags)
    td = env.reset(env.scenario(x=1000.0, y=0.0, psi=0.0, r=0.01, delta=0.02), set_state=True)
    assert observation_names(EnvConfig(**flags))[6:] == ("rudder", "previous_action", "yaw_rate")
    assert observation_names(flags) == observation_names(EnvConfig(**flags))  # a saved run's env dict
    torch.testing.assert_close(td["observation"][:, 8], torch.full((2,), 0.01))
    # the container's delta is the command's angle (rudder_sign +1); the previous command at a start is it
    torch.testing.assert_close(td["observation"][:, 6:8], torch.full((2, 2), 0.02))
    assert observation_names({"observe_yaw_rate": True})[-1] == "yaw_rate"


@pytest.mark.slow
def test_a_run_observing_the_yaw_rate_trains_exports_and_is_loaded_with_its_columns(tmp_path):
    train(compose_cfg([*TINY, "path=curved", "env.observe_path_preview=false", "env.observe_yaw_rate=true"]), tmp_path)
    meta = json.loads((tmp_path / "actor" / "actor.json").read_text())
    assert meta["input"]["shape"] == [-1, 7] and meta["input"]["fields"][-1] == "yaw_rate"
    assert meta["input_units"][-1].startswith("rad/s")
    loaded = load_policy(tmp_path)
    assert loaded.columns == [0, 1, 2, 3, 4, 5, 8]  # of the scenario env's [eq. 10, rudder, command, r]
    obs = torch.randn(1, 9)
    torch.testing.assert_close(loaded.policy.module(obs), loaded.module(obs[:, loaded.columns]))
    state = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)
    scale = next(v for k, v in state["loss"].items() if k.startswith("actor_network_params") and k.endswith("scale"))
    assert scale.tolist()[-1] == pytest.approx(scale.tolist()[3])  # r is scaled as psi_tilde_dot
    overrides = observation_overrides(loaded.config["env"])
    assert "env.observe_yaw_rate=True" in overrides and "env.observe_rudder=False" in overrides
    with pytest.raises(ValueError, match=r"train\.init_from=.*env\.observe_yaw_rate=True"):
        train(
            compose_cfg([*TINY, "path=curved", "env.observe_path_preview=false", f"train.init_from={tmp_path}"]),
            output_dir=tmp_path / "again",
        )
