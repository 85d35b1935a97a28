"""Curved paths (lines joined by circular arcs): geometry, errors, switching, and the env on them."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import check_env_specs

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig
from vessel_env.task.config import PathKind
from vessel_env.task.guidance import los_policy
from vessel_env.task.path import fillet_pieces, next_piece_index, piece_errors
from vessel_env.task.rollout import run_episode
from vessel_env.training.config import curved_path, register_configs, to_config

WAYPOINTS = [[0.0, 0.0], [3000.0, 0.0], [3000.0, 3000.0], [6000.0, 6000.0]]


def _end(piece: torch.Tensor) -> tuple[float, float, float]:
    """End point and tangent angle of a piece, from its start, curvature and length."""
    x0, y0, g0, k, length = (float(v) for v in piece)
    if k == 0:
        return x0 + length * math.cos(g0), y0 + length * math.sin(g0), g0
    R, s = 1 / abs(k), math.copysign(1.0, k)
    cx, cy = x0 - s * R * math.sin(g0), y0 + s * R * math.cos(g0)
    g = g0 + k * length
    return cx + s * R * math.sin(g), cy - s * R * math.cos(g), g


def test_fillets_join_the_legs_smoothly():
    pieces = fillet_pieces(torch.tensor([WAYPOINTS], dtype=torch.float64), 1000.0)[0]
    assert pieces.shape == (5, 5)
    for a, b in itertools.pairwise(pieces):
        x, y, g = _end(a)
        assert (x, y) == pytest.approx((float(b[0]), float(b[1])), abs=1e-9)  # continuous position ...
        assert math.remainder(g - float(b[2]), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)  # ... and tangent
    # a 90 deg turn at 1 km radius cuts 1 km from each leg and adds a quarter circle
    assert float(pieces[0, 4]) == pytest.approx(2000.0)
    assert float(pieces[1, 3]) == pytest.approx(1e-3) and float(pieces[1, 4]) == pytest.approx(500.0 * math.pi)
    assert float(pieces[3, 3]) == pytest.approx(-1e-3)  # the second corner turns to port


def test_errors_on_an_arc_are_to_the_closest_point():
    pieces = fillet_pieces(torch.tensor([WAYPOINTS], dtype=torch.float64), 1000.0).expand(3, -1, -1)
    # the first arc: centre (2000, 1000), from (2000, 0) heading North, turning to starboard (East)
    angle = math.radians(30.0)
    on = (2000.0 + 1000 * math.sin(angle), 1000.0 - 1000 * math.cos(angle))
    outside = (2000.0 + 1100 * math.sin(angle), 1000.0 - 1100 * math.cos(angle))
    inside = (2000.0 + 900 * math.sin(angle), 1000.0 - 900 * math.cos(angle))
    x = torch.tensor([on[0], outside[0], inside[0]], dtype=torch.float64)
    y = torch.tensor([on[1], outside[1], inside[1]], dtype=torch.float64)
    e = piece_errors(x, y, pieces, torch.ones(3, dtype=torch.int64))
    np.testing.assert_allclose(e.y_e.numpy(), [0.0, -100.0, 100.0], atol=1e-9)  # inside the turn = starboard
    np.testing.assert_allclose(e.gamma_p.numpy(), angle, atol=1e-12)
    np.testing.assert_allclose(e.x_e.numpy(), 1000.0 * angle, atol=1e-9)
    np.testing.assert_allclose(e.curvature.numpy(), [1e-3, 1 / 1100, 1 / 900], rtol=1e-12)
    # past the arc's end the next piece becomes active; the last piece is never left
    end = torch.tensor([3000.0 + 1.0], dtype=torch.float64), torch.tensor([1000.0 + 1.0], dtype=torch.float64)
    e_end = piece_errors(*end, pieces[:1], torch.ones(1, dtype=torch.int64))
    assert int(next_piece_index(e_end, torch.ones(1, dtype=torch.int64), 5)) == 2
    last = torch.full((1,), 4, dtype=torch.int64)
    assert int(next_piece_index(piece_errors(*end, pieces[:1], last), last, 5)) == 4


def test_turn_radius_must_fit_the_legs():
    with pytest.raises(ValueError, match=r"path\.turn_radius"):
        PathConfig(kind="waypoints", waypoints=WAYPOINTS, turn_radius=2500.0)
    with pytest.raises(ValueError, match=r"path\.leg_length_min"):
        PathConfig(kind="random_waypoints", turn_radius=2000.0, leg_length_min=1000.0)
    with pytest.raises(ValueError, match=r"path\.turn_radius"):
        PathConfig(turn_radius=-1.0)


@pytest.mark.parametrize("vessel", ["mariner", "container", "tanker"])
def test_los_follows_a_curved_path_through_its_arcs(vessel):
    from vessel_env.task.config import VesselConfig

    # 2 km: the tanker cannot hold a 1 km arc at speed (vessel_env.training.config.curved_path)
    path = PathConfig(kind="waypoints", waypoints=WAYPOINTS, turn_radius=2000.0)
    # 0.5 s RK4 sub-steps: the path logic under test is per control step, and eager 0.1 s steps cost 5x
    cfg = EnvConfig(num_envs=2, path=path, episode_length=900.0, sub_step=0.5)
    env = TransformedEnv(
        MarinerPathEnv(cfg, current=CurrentConfig(kind="none"), vessel=VesselConfig(name=vessel)), InitTracker()
    )
    check_env_specs(env)
    scenario = env.base_env.scenario(x=0.0, y=0.0, psi=0.0, waypoints=WAYPOINTS)
    roll = run_episode(env, los_policy(vessel=vessel), scenario=scenario)
    pieces_visited = roll["next", "wp_index"].max()
    assert pieces_visited >= 2  # into the first arc and out of it
    assert not roll["next", "terminated"].any()
    # psi_tilde_dot = r - kappa * (speed along the path): on the arc it differs from r
    on_arc = roll["next", "wp_index"] == 1
    obs = roll["next", "observation"]
    assert (obs[..., 3] - roll["next", "ship", "r"])[on_arc].abs().max() > 1e-4


def test_random_curved_paths_are_drawn_per_ship():
    env = MarinerPathEnv(EnvConfig(num_envs=3, path=curved_path()), seed=4)
    td = env.reset()
    assert td["waypoints"].shape == (3, 4, 2) and td["path_pieces"].shape == (3, 5, 5)
    legs = (td["waypoints"][:, 1:] - td["waypoints"][:, :-1]).norm(dim=-1)
    assert ((legs >= 4500.0 - 1e-3) & (legs <= 5500.0 + 1e-3)).all()
    assert not torch.equal(td["waypoints"][0], td["waypoints"][1])
    assert env.env_cfg.path.kind == PathKind.random_waypoints


def test_vessel_and_path_groups_compose(tmp_path):
    register_configs()
    conf = str(__import__("pathlib").Path(__file__).resolve().parents[1] / "conf")
    with initialize_config_dir(config_dir=conf, version_base=None):
        cfg = to_config(compose("config", overrides=["vessel=tanker", "path=curved"]))
    assert cfg.vessel.name.value == "tanker"
    assert cfg.env.path.turn_radius == 2000.0 and cfg.env.path.kind == PathKind.random_waypoints
    with initialize_config_dir(config_dir=conf, version_base=None):
        plain = to_config(compose("config"))
    assert plain.vessel.name.value == "mariner" and plain.env.path.turn_radius == 0.0


def test_the_standard_curved_test_path_composes_and_is_followed():
    register_configs()
    conf = str(__import__("pathlib").Path(__file__).resolve().parents[1] / "conf")
    with initialize_config_dir(config_dir=conf, version_base=None):
        cfg = to_config(compose("config", overrides=["path=curved_test", "vessel=container"]))
    path = cfg.env.path
    assert path.kind == PathKind.waypoints and path.turn_radius == 2000.0 and len(path.waypoints) == 5
    pieces = fillet_pieces(torch.tensor([path.waypoints], dtype=torch.float64), path.turn_radius)[0]
    assert (pieces[:, 4] > 0).all()  # every leg holds its arcs
    turns = [math.degrees(float(p[3] * p[4])) for p in pieces[1::2]]
    np.testing.assert_allclose(turns, [45.0, -90.0, 45.0], atol=1e-9)


def test_the_previewing_los_feeds_the_arcs_turn_rate_forward_before_the_arc():
    """controller=plos: within `preview` m of the active piece's end its desired yaw rate is the next
    piece's turn rate (an arc's kappa * speed along the path); further away it acts as LOS."""
    from dataclasses import replace

    from vessel_env.task.config import VesselConfig
    from vessel_env.task.guidance import GuidanceConfig, LOSAutopilot

    # the first arc (2 km radius, 90 deg to starboard) starts at x = 1000 m: the ship is 400 m before it
    path = PathConfig(kind="waypoints", waypoints=WAYPOINTS, turn_radius=2000.0)
    vessel = VesselConfig(name="tanker")
    env = MarinerPathEnv(EnvConfig(num_envs=1, path=path), current=CurrentConfig(kind="none"), vessel=vessel)
    td = env.reset(env.scenario(x=600.0, y=-2.0, psi=0.0, r=0.0, waypoints=WAYPOINTS, wp_index=0), set_state=True)
    td.set("is_init", torch.ones(1, 1, dtype=torch.bool))  # a start: the autopilot's integrators from zero
    assert float(td["path_pieces"][0, 0, 4]) == pytest.approx(1000.0)  # line 0 ends 400 m ahead
    los = GuidanceConfig().los_config("tanker", "curved")

    def action(preview: float, td) -> float:
        return float(LOSAutopilot(replace(los, preview=preview), 1.0)(td.clone())["action"])

    assert action(300.0, td) == action(0.0, td)  # the arc is further ahead than the preview
    # LOS on a line reads the path's turn rate as r - psi_tilde_dot (0): with the arc's fed forward
    fed = td.clone()
    fed["observation"][..., 3] -= (1 / 2000.0) * float(env.nominal_speed)  # psi = gamma_p, u = U, v = 0
    assert action(500.0, td) == pytest.approx(action(0.0, fed), rel=1e-5)
    assert action(500.0, td) > action(0.0, td) + 1e-3  # the rate term asks for the arc's (positive) turn rate
