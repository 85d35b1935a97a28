"""The container ship and the tanker against MSS reference output (raw models and through the env's
reset/step), their conventions, errors and operating points, and the vessel config group."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import load_reference
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import check_env_specs

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig, container, tanker
from vessel_env.ships.vessels import VESSELS, steady_speed
from vessel_env.task.config import VesselConfig
from vessel_env.task.guidance import los_policy
from vessel_env.task.integrators import rk4_step
from vessel_env.task.nomoto import fit_nomoto
from vessel_env.task.rollout import episode_metrics, run_episode

STATES = {
    "container": ("u", "v", "r", "x", "y", "psi", "p", "phi", "delta", "n"),
    "tanker": ("u", "v", "r", "x", "y", "psi", "delta", "n"),
}
INPUTS = {"container": ("delta_c", "n_c"), "tanker": ("delta_c", "n_c", "h")}
MODELS = {"container": container, "tanker": tanker}
# MSS manoeuvres: file, rudder command delta_c (deg, MSS sign), shaft command (rpm)
TRAJECTORIES = {
    "container": ("container_const_plus10_n70_rk4.csv", 10.0, 70.0),
    "tanker": ("tanker_const_plus10_n70_deep_rk4.csv", 10.0, 70.0),
}


def _reference(name: str) -> np.ndarray:
    return load_reference(f"vessels/{name}")


def _trajectory_states(name: str) -> np.ndarray:
    d = _reference(TRAJECTORIES[name][0])
    columns = {c: next(k for k in d.dtype.names if k.split("_")[0] == c) for c in STATES[name]}
    return np.stack([d[columns[c]] for c in STATES[name]], -1), d


@pytest.mark.parametrize("name", ["container", "tanker"])
class TestAgainstMSS:
    def test_derivatives_match_to_round_off(self, name):
        d = _reference(f"{name}_deriv_checks_sample.csv")
        x = torch.tensor(np.stack([d[c] for c in STATES[name]], -1), dtype=torch.float64)
        ui = torch.tensor(np.stack([d[c] for c in INPUTS[name]], -1), dtype=torch.float64)
        xdot, U = MODELS[name](x, ui)
        ref = np.stack([d["d" + c] for c in STATES[name]], -1)
        np.testing.assert_allclose(xdot.numpy(), ref, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(U.numpy(), d["U"], rtol=1e-12)

    def test_rk4_trajectory_matches(self, name):
        """MSS's interface and `rk4_step` over the manoeuvre's first 100 s (the env test below follows
        the whole manoeuvre through the env, with the same model and integrator)."""
        ref, d = _trajectory_states(name)
        ref = ref[:101]
        ui = torch.tensor(
            [d[c][0] for c in ("delta_c_rad", "n_c_rpm", "h_m") if c in d.dtype.names], dtype=torch.float64
        )
        x = (torch.tensor(ref[0]),)
        states = [x[0]]
        for _ in range(10 * (len(ref) - 1)):
            x = rk4_step(lambda s: (MODELS[name](s[0], ui)[0],), x, 0.1)
            states.append(x[0])
        sim = torch.stack(states)[::10].numpy()
        assert np.hypot(*(sim[:, 3:5] - ref[:, 3:5]).T).max() < 1e-6
        np.testing.assert_allclose(sim, ref, rtol=1e-9, atol=1e-9)

    @pytest.mark.parametrize("dtype", ["float64", "float32"])
    def test_env_reset_and_step_follow_mss(self, name, dtype):
        """The env (no current) reproduces the MSS manoeuvre from its explicit start, one step per second:
        in float64 the whole manoeuvre to round-off; in float32 its first 150 s within 5 mm (its error grows
        to 2-4 cm over the whole manoeuvre; 0.3-0.4 mm over the first 150 s, 1.7-2.4 mm over 300 s). Eagerly
        (~11 s for a whole manoeuvre, against 22-27 s of compiling a float64 graph that no other test
        needs); the compiled step agrees with the eager one (tests/test_collection.py)."""
        ref, _ = _trajectory_states(name)
        if dtype == "float32":
            ref = ref[:151]
        _, delta_c_deg, rpm = TRAJECTORIES[name]
        path = PathConfig(length=1e6)
        cfg = EnvConfig(num_envs=2, dtype=dtype, episode_length=5000.0, corridor=1e9, path=path, compile=False)
        env = MarinerPathEnv(cfg, current=CurrentConfig(kind="none"), vessel=VesselConfig(name=name, shaft_rpm=rpm))
        start = {c: float(v) for c, v in zip(STATES[name], ref[0], strict=True)}
        td = env.reset(env.scenario(**start, waypoints=[[0.0, 0.0], [1e6, 0.0]]), set_state=True)
        # the env's action turns to starboard when positive: the tanker's MSS command is its negative
        action = VESSELS[name].command_sign * math.radians(delta_c_deg)
        states = []
        for _ in range(len(ref) - 1):
            td = env.step(td.set("action", torch.full((2, 1), action, dtype=env.dtype)))["next"]
            states.append(torch.stack([td["ship", c][0] for c in STATES[name]]).double().numpy())
        sim = np.array(states)
        pos_err = np.hypot(*(sim[:, 3:5] - ref[1:, 3:5]).T).max()
        assert pos_err < (1e-6 if dtype == "float64" else 5e-3)
        if dtype == "float64":
            np.testing.assert_allclose(sim, ref[1:], rtol=1e-9, atol=1e-9)

    def test_mss_errors_are_raised_clearly(self, name):
        x = torch.zeros(len(STATES[name]), dtype=torch.float64)
        x[0], x[-1] = 7.0, 70.0
        ui = torch.tensor([0.0, 70.0, 100.0][: len(INPUTS[name])], dtype=torch.float64)
        MODELS[name](x, ui)  # a valid state is accepted
        stopped = x.clone()
        stopped[0] = 0.0
        with pytest.raises(ValueError, match="speed"):
            MODELS[name](stopped, ui)
        with pytest.raises(ValueError, match=r"(10|8) states"):
            MODELS[name](x[:-1], ui)


def test_container_needs_a_turning_shaft_and_tanker_water_under_its_keel():
    x = torch.tensor([7.0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0], dtype=torch.float64)
    with pytest.raises(ValueError, match="shaft speed"):
        container(x, torch.tensor([0.0, 70.0], dtype=torch.float64))
    xt = torch.tensor([7.0, 0, 0, 0, 0, 0, 0, 70.0], dtype=torch.float64)
    with pytest.raises(ValueError, match="water depth"):
        tanker(xt, torch.tensor([0.0, 70.0, 18.4], dtype=torch.float64))
    with pytest.raises(ValueError, match=r"vessel\.water_depth"):
        VesselConfig(name="tanker", water_depth=18.0)
    with pytest.raises(ValueError, match=r"vessel\.shaft_rpm"):
        VesselConfig(name="container", shaft_rpm=200.0)
    with pytest.raises(ValueError, match=r"vessel\.shaft_rpm"):
        VesselConfig(name="mariner", shaft_rpm=80.0)
    with pytest.raises(ValueError, match=r"vessel\.name"):
        VesselConfig(name="ferry")


@pytest.mark.parametrize("name", ["container", "tanker"])
def test_a_stopped_ship_stays_finite_in_the_env(name):
    """MSS raises at U = 0; inside the env the documented floors keep every state finite."""
    env = MarinerPathEnv(EnvConfig(num_envs=2), current=CurrentConfig(kind="none"), vessel=VesselConfig(name=name))
    td = env.reset(env.scenario(u=0.0, v=0.0, n=0.0), set_state=True)
    for _ in range(5):
        td = env.step(td.set("action", torch.zeros(2, 1)))["next"]
    assert torch.isfinite(td["observation"]).all()
    assert not td["non_finite"].any()


@pytest.mark.parametrize("name", ["mariner", "container", "tanker"])
def test_positive_action_turns_to_starboard_and_rudder_observation_has_its_sign(name):
    # RK4 at 0.5 s (the 0.1 s sub-step is checked against MSS above; the signs hold at any step): 5x cheaper eager
    cfg = EnvConfig(num_envs=2, observe_rudder=True, path=PathConfig(length=1e5), sub_step=0.5)
    env = MarinerPathEnv(cfg, current=CurrentConfig(kind="none"), vessel=VesselConfig(name=name))
    td = env.reset(env.scenario(psi=0.0, x=0.0, y=0.0, waypoints=[[0.0, 0.0], [1e5, 0.0]]), set_state=True)
    action = torch.tensor([[1.0], [-1.0]]) * math.radians(5.0)
    for _ in range(120):
        td = env.step(td.set("action", action))["next"]
    r = td["ship", "r"]
    assert r[0] > 1e-4 and r[1] < -1e-4
    np.testing.assert_allclose(td["observation"][:, 6].numpy(), action[:, 0].numpy(), atol=1e-6)


@pytest.mark.parametrize("name", ["container", "tanker"])
def test_steady_speed_is_the_straight_running_speed(name):
    """The nominal speed (root of u_dot = 0) is an equilibrium the ship approaches; u is observed about it."""
    # RK4 at 0.5 s: an equilibrium of the model is one of any step, and the approach is the model's
    cfg = EnvConfig(num_envs=2, dtype="float64", episode_length=5000.0, path=PathConfig(length=1e6), sub_step=0.5)
    env = MarinerPathEnv(cfg, current=CurrentConfig(kind="none"), vessel=VesselConfig(name=name))
    start = torch.tensor([env.nominal_speed, env.nominal_speed - 1.0], dtype=torch.float64)
    td = env.reset(env.scenario(u=start, psi=0.0, y=0.0, x=0.0, waypoints=[[0.0, 0.0], [1e6, 0.0]]), set_state=True)
    for _ in range(300):
        td = env.step(td.set("action", torch.zeros(2, 1, dtype=torch.float64)))["next"]
    u = td["ship", "u"]
    if name == "container":  # symmetric: straight running at zero rudder is an equilibrium
        assert abs(float(u[0]) - env.nominal_speed) < 1e-6
        assert float(td["observation"][0, 4]) == pytest.approx(0.0, abs=1e-6)
    else:  # the tanker's thrust-induced sway force and yaw moment (YT, NT) turn it slowly at zero rudder
        assert abs(float(td["ship", "r"][0])) > 1e-6
    assert start[1] + 0.1 < u[1] < env.nominal_speed  # the slower ship speeds up towards it
    assert env.nominal_speed == pytest.approx(steady_speed(name))
    # a fresh start moves steadily at the nominal speed: u observed as 0, shaft at its held speed
    td = env.reset()
    assert float(td["observation"][0, 4]) == pytest.approx(0.0, abs=1e-12)
    assert float(td["ship", "n"][0]) == VESSELS[name].shaft_rpm


@pytest.mark.parametrize("name", ["container", "tanker"])
def test_current_carries_the_ship_with_it(name):
    """Relative-velocity hydrodynamics: a ship moving steadily through the water drifts with the current,
    its motion through the water unchanged (no asymmetry in these models)."""
    # RK4 at 0.5 s: a constant current adds a constant velocity, which any step integrates exactly
    cfg = EnvConfig(num_envs=1, dtype="float64", episode_length=5000.0, path=PathConfig(length=1e6), sub_step=0.5)
    tracks = {}
    for speed in (0.0, 1.0):
        current = CurrentConfig(kind="fixed", speed=speed, direction_deg=90.0)
        env = MarinerPathEnv(cfg, current=current, vessel=VesselConfig(name=name))
        td = env.reset(env.scenario(psi=0.0, x=0.0, y=0.0, waypoints=[[0.0, 0.0], [1e6, 0.0]]), set_state=True)
        for _ in range(100):
            td = env.step(td.set("action", torch.zeros(1, 1, dtype=torch.float64)))["next"]
        tracks[speed] = (float(td["ship", "x"][0]), float(td["ship", "y"][0]))
    assert tracks[1.0][0] == pytest.approx(tracks[0.0][0], abs=1e-6)
    assert tracks[1.0][1] - tracks[0.0][1] == pytest.approx(100.0, abs=1e-6)


@pytest.mark.parametrize("name", ["container", "tanker"])
def test_env_specs_and_a_los_episode(name):
    cfg = EnvConfig(num_envs=4, sub_step=0.5)  # the RK4 sub-step is checked against MSS above; 5x cheaper eager
    env = TransformedEnv(MarinerPathEnv(cfg, vessel=VesselConfig(name=name)), InitTracker())
    check_env_specs(env)
    assert env.action_spec.space.high.max() == pytest.approx(VESSELS[name].delta_max)
    m = episode_metrics(run_episode(env, los_policy(vessel=name), seed=3))
    assert m["return"] > 100.0  # LOS with the vessel's own gains follows the path


@pytest.mark.parametrize("name", ["container", "tanker"])
def test_documented_nomoto_models_are_the_fit(name):
    # the documented values are the fit at the env's 0.1 s sub-step, rounded to 4 digits; RK4 at 0.5 s
    # gives the same K and T to 3e-4 (and 5x fewer eager steps)
    K, T = fit_nomoto(VesselConfig(name=name), sub_step=0.5)
    assert pytest.approx(VESSELS[name].nomoto_K, rel=2e-3) == K
    assert pytest.approx(VESSELS[name].nomoto_T, rel=2e-3) == T
