"""The path preview as optional observation entries (env.observe_path_preview): the distance to the end
of the active segment or piece, and the next piece's curvature, so that an arc can be seen coming."""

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
from vessel_env.training.config import to_config
from vessel_env.training.trainer import train

# a 60 deg turn to port at (5 km, 0), rounded at 2 km radius: the arc starts 1155 m before the corner
# (3845 m) and is 2094 m long; then a 5 km leg
CUT = 2000.0 * math.tan(math.pi / 6)
WAYPOINTS = [[0.0, 0.0], [5000.0, 0.0], [5000.0 + 5000.0 * math.cos(math.pi / 3), -5000.0 * math.sin(math.pi / 3)]]


def _env(**flags) -> ShipPathEnv:
    path = PathConfig(kind="waypoints", waypoints=WAYPOINTS, turn_radius=2000.0)
    return ShipPathEnv(
        EnvConfig(num_envs=3, path=path, observe_path_preview=True, **flags),
        current=CurrentConfig(kind="none"),
        vessel=VesselConfig(name="container"),
        seed=3,
    )


def test_the_preview_is_the_distance_to_the_piece_end_and_the_next_curvature():
    env = _env()
    assert env.curved and observation_names(env.env_cfg)[-2:] == ("piece_remaining", "next_curvature")
    # on the first line, on the arc (just past its start) and on the last line
    x = torch.tensor([1000.0, 3900.0, 0.0])
    y = torch.tensor([0.0, 0.0, 0.0])
    # the last ship is put on the last leg: 1 km along it from the arc's end
    gamma = -math.pi / 3
    end = (5000.0 + CUT * math.cos(gamma), CUT * math.sin(gamma))
    x[2], y[2] = end[0] + 1000.0 * math.cos(gamma), end[1] + 1000.0 * math.sin(gamma)
    scenario = env.scenario(x=x, y=y, psi=torch.tensor([0.0, 0.0, gamma]), wp_index=torch.tensor([0, 1, 2]))
    td = env.reset(scenario, set_state=True)
    td = env.step(td.set("action", torch.zeros(3, 1)))["next"]
    assert td["wp_index"].tolist() == [0, 1, 2]
    obs, pieces = td["observation"], td["path_pieces"]
    assert obs.shape == (3, 8)
    arc_length = pieces[0, 1, 4].item()
    assert arc_length == pytest.approx(2000.0 * math.pi / 3, rel=1e-5)
    x_now = td["ship", "x"]
    # remaining on the first line: its end (3845 m) less the ship's x; on the arc: its length less the way along
    assert obs[0, 6].item() == pytest.approx(5000.0 - CUT - x_now[0].item(), abs=0.5)
    assert 0 < obs[1, 6].item() < arc_length
    assert obs[2, 6].item() == pytest.approx(5000.0 - CUT - 1000.0 - 8.0, abs=20.0)  # ~1 control step on
    # the next piece: the arc (turning to port, kappa < 0), then the last line (0), then none (0)
    torch.testing.assert_close(obs[:, 7], torch.tensor([-1 / 2000.0, 0.0, 0.0]))


def test_on_straight_line_paths_the_preview_is_the_distance_to_the_next_waypoint_and_no_curvature():
    env = ShipPathEnv(EnvConfig(num_envs=3, observe_path_preview=True), current=CurrentConfig(kind="none"), seed=3)
    assert not env.curved
    td = env.reset()
    obs = td["observation"]
    start, end = td["waypoints"][:, 0], td["waypoints"][:, 1]
    length = torch.linalg.vector_norm(end - start, dim=-1)
    gamma = torch.atan2(end[:, 1] - start[:, 1], end[:, 0] - start[:, 0])
    along = (td["ship", "x"] - start[:, 0]) * torch.cos(gamma) + (td["ship", "y"] - start[:, 1]) * torch.sin(gamma)
    torch.testing.assert_close(obs[:, 6], (length - along).clamp_min(0.0))
    assert (obs[:, 7] == 0).all()


def test_the_preview_comes_after_every_other_optional_entry():
    flags = {"observe_rudder": True, "observe_previous_action": True, "observe_yaw_rate": True}
    names = observation_names({**flags, "observe_path_preview": True})
    assert names[6:] == ("rudder", "previous_action", "yaw_rate", "piece_remaining", "next_curvature")
    env = _env(**flags)
    td = env.reset(env.scenario(x=1000.0, y=0.0, psi=0.0, r=0.01), set_state=True)
    assert td["observation"].shape == (3, 11)
    torch.testing.assert_close(td["observation"][:, 8], torch.full((3,), 0.01))
    torch.testing.assert_close(td["observation"][:, 10], torch.full((3,), -1 / 2000.0))


def test_the_preview_follows_the_ship_onto_the_arc():
    """After 20 steps the second ship is on the arc (next: the last line); the others are still before
    it. The compiled step observes the same preview: tests/test_collection.py compares the compiled
    container on a curved path, observing it, with the eager one."""
    env = ShipPathEnv(
        EnvConfig(num_envs=3, path=_env().env_cfg.path, observe_path_preview=True),
        current=CurrentConfig(kind="none"),
        vessel=VesselConfig(name="container"),
        seed=3,
    )
    td = env.reset(env.scenario(x=torch.tensor([1000.0, 3800.0, 3000.0]), y=0.0, psi=0.0), set_state=True)
    for _ in range(20):
        td = env.step(td.set("action", torch.full((3, 1), -0.1)))["next"]
    torch.testing.assert_close(td["observation"][:, 7], torch.tensor([-1 / 2000.0, 0.0, -1 / 2000.0]))


@pytest.mark.slow
def test_a_run_observing_the_preview_trains_exports_and_is_loaded_with_its_columns(tmp_path):
    assert to_config(compose_cfg(["path=curved"])).env.observe_path_preview  # the curved task observes it
    assert not to_config(compose_cfg(["path=line"])).env.observe_path_preview
    train(compose_cfg([*TINY, "path=curved"]), tmp_path)
    meta = json.loads((tmp_path / "actor" / "actor.json").read_text())
    assert meta["input"]["shape"] == [-1, 8] and meta["input"]["fields"][-2:] == ["piece_remaining", "next_curvature"]
    assert meta["input_units"][-2].startswith("m,") and meta["input_units"][-1].startswith("1/m")
    loaded = load_policy(tmp_path)
    assert loaded.columns == [0, 1, 2, 3, 4, 5, 9, 10]  # of [eq. 10, rudder, command, r, preview]
    obs = torch.randn(1, 11)
    torch.testing.assert_close(loaded.policy.module(obs), loaded.module(obs[:, loaded.columns]))
    state = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)
    scale = next(v for k, v in state["loss"].items() if k.startswith("actor_network_params") and k.endswith("scale"))
    assert scale.tolist()[-2:] == pytest.approx([1000.0, 1e-3])
    overrides = observation_overrides(loaded.config["env"])
    assert "env.observe_path_preview=True" in overrides and "env.observe_yaw_rate=False" in overrides
    with pytest.raises(ValueError, match=r"train\.init_from=.*env\.observe_path_preview=True"):
        train(
            compose_cfg([*TINY, "path=curved", "env.observe_path_preview=false", f"train.init_from={tmp_path}"]),
            output_dir=tmp_path / "again",
        )
