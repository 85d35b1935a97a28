"""The batched TorchRL path-following environment."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import STATE_COLUMNS, constant_policy, load_reference
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig, RewardConfig, SSEConfig
from vessel_env.task.path import next_wp_index, path_errors, wrap_to_pi
from vessel_env.task.rewards import boundary_reward, gaussian_reward, rudder_rate_penalty

NORTH_LINE = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [100_000.0, 0.0]])


def make_env(num_envs=4, current=None, sse=None, reward=None, seed=0, **env_kw) -> MarinerPathEnv:
    env_kw.setdefault("path", NORTH_LINE)
    cfg = EnvConfig(num_envs=num_envs, **env_kw)
    return MarinerPathEnv(
        cfg, reward or RewardConfig(), current or CurrentConfig(kind="none"), sse or SSEConfig(), seed=seed
    )


class TestSpecsAndCollectors:
    @pytest.mark.parametrize("num_envs", [1, 7, 64])
    def test_check_env_specs(self, num_envs):
        check_env_specs(MarinerPathEnv(EnvConfig(num_envs=num_envs)))

    def test_collector_rollout(self):
        env = MarinerPathEnv(EnvConfig(num_envs=8, episode_length=20.0))
        collector = Collector(env, None, frames_per_batch=8 * 30, total_frames=8 * 60)
        batches = list(collector)
        collector.shutdown()
        assert len(batches) == 2
        batch = batches[0]
        assert batch.shape == (8, 30)
        assert batch["next", "done"].sum() == 8  # every ship truncated once at t = 20 s
        assert torch.isfinite(batch["next", "observation"]).all()


class TestReferenceThroughEnv:
    @pytest.mark.parametrize(("name", "ui_deg"), [("traj_a_const_plus10_rk4.csv", 10.0)])
    def test_env_reproduces_mss_trajectory(self, name, ui_deg):
        d = load_reference(name)
        # the manoeuvre's first 300 s through the eager env (float32; tests/test_mariner.py has the
        # whole 600 s to round-off in float64)
        ref = np.stack([d[c] for c in STATE_COLUMNS], -1)[1:301]
        env = make_env(num_envs=2, episode_length=300.0, corridor=1e6)
        td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0, u=0.0, v=0.0, r=0.0, delta=0.0), set_state=True)
        roll = env.rollout(300, constant_policy(math.radians(ui_deg)), tensordict=td, auto_reset=False)
        ship = roll["next", "ship"][0]
        pos = torch.stack([ship["x"], ship["y"]], -1).double().numpy()
        assert np.hypot(*(pos - ref[:, 3:5]).T).max() < 0.5
        assert np.degrees(np.abs(ship["psi"].double().numpy() - ref[:, 5]).max()) < 0.01
        assert roll["next", "truncated"][:, -1].all() and not roll["next", "terminated"].any()


class TestPath:
    def test_cross_track_sign_and_path_angle(self):
        wps = torch.tensor([[[0.0, 0.0], [1000.0, 0.0]], [[0.0, 0.0], [0.0, 1000.0]]])
        # ship 1: East of a northbound path (starboard); ship 2: North of an eastbound path (port)
        e = path_errors(torch.tensor([200.0, 10.0]), torch.tensor([10.0, 300.0]), wps, torch.zeros(2, dtype=torch.long))
        torch.testing.assert_close(e.y_e, torch.tensor([10.0, -10.0]))
        torch.testing.assert_close(e.x_e, torch.tensor([200.0, 300.0]))
        torch.testing.assert_close(e.gamma_p, torch.tensor([0.0, math.pi / 2]))

    def test_switching_and_continuing_after_last_waypoint(self):
        wps = torch.tensor([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]]).expand(4, 3, 2)
        x = torch.tensor([850.0, 950.0, 1000.0, 1000.0])
        y = torch.tensor([0.0, 0.0, 950.0, 2500.0])
        k = torch.tensor([0, 0, 1, 1])
        new_k = next_wp_index(path_errors(x, y, wps, k), k, 100.0, 3)
        torch.testing.assert_close(new_k, torch.tensor([0, 1, 1, 1]))
        beyond = path_errors(x[3:], y[3:], wps[3:], new_k[3:])
        assert beyond.y_e.abs().item() < 1e-3 and beyond.x_e.item() == pytest.approx(2500.0)

    def test_env_switches_along_a_multi_leg_path(self):
        path = PathConfig(
            kind="waypoints", waypoints=[[0.0, 0.0], [1500.0, 0.0], [1500.0, 3000.0]], switch_radius=300.0
        )
        env = make_env(num_envs=1, path=path, episode_length=600.0, sub_step=0.5)
        td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0), set_state=True)
        roll = env.rollout(600, constant_policy(math.radians(-1.1078)), tensordict=td, auto_reset=False)
        k = roll["next", "wp_index"][0]
        x_sw = roll["next", "ship", "x"][0][k.argmax()]
        assert k[0] == 0 and k[-1] == 1 and 1500.0 - 300.0 <= x_sw < 1500.0 - 300.0 + 10.0
        assert roll["next", "gamma_p"][0][-1].item() == pytest.approx(math.pi / 2)

    def test_wrap_to_pi_half_open_interval(self):
        a = torch.tensor([math.pi, -math.pi, 3 * math.pi, 0.1 - 2 * math.pi], dtype=torch.float64)
        torch.testing.assert_close(wrap_to_pi(a), torch.tensor([math.pi, math.pi, math.pi, 0.1], dtype=torch.float64))


class TestObservation:
    def test_observation_is_eq_10(self):
        env = make_env(num_envs=1)
        td = env.reset(env.scenario(x=100.0, y=20.0, psi=0.3, u=0.5, v=-0.2, r=0.01), set_state=True)
        obs = td["observation"][0]
        U = 7.7175 + 0.5
        expected = [20.0, U * math.sin(0.3) - 0.2 * math.cos(0.3), 0.3, 0.01, 0.5, -0.2]
        torch.testing.assert_close(obs, torch.tensor(expected), rtol=1e-5, atol=1e-5)

    def test_cross_track_rate_is_the_derivative_of_y_e(self):
        env = make_env(num_envs=1, control_interval=0.1)
        td = env.reset(env.scenario(x=0.0, y=20.0, psi=0.4), set_state=True)
        roll = env.rollout(20, constant_policy(0.1), tensordict=td, auto_reset=False)
        y_e = roll["next", "y_e"][0].double()
        rate = roll["next", "observation"][0, :, 1].double()
        np.testing.assert_allclose((y_e[2:] - y_e[:-2]) / 0.2, rate[1:-1], rtol=2e-3)

    def test_sse_integrates_clamps_and_resets(self):
        sse = SSEConfig(enabled=True, k_i=0.05, limit=3.0, band=200.0, rate_band=100.0)  # wide: the ship drifts off
        env = make_env(num_envs=1, sse=sse)
        scenario = env.scenario(x=0.0, y=20.0, psi=0.0)
        td = env.reset(scenario.clone(), set_state=True)
        assert td["y_ss"].item() == 0.0
        td = env.step(td.set("action", torch.tensor([[-0.02]])))["next"]
        assert td["y_ss"].item() == pytest.approx(0.05 * 1.0 * td["y_e"].item(), rel=1e-5)
        assert td["observation"][0, 0].item() == pytest.approx(td["y_e"].item() + td["y_ss"].item(), rel=1e-6)
        roll = env.rollout(100, constant_policy(-0.02), tensordict=td, auto_reset=False)
        assert roll["next", "y_ss"].max().item() == pytest.approx(3.0)
        assert env.reset(scenario.clone(), set_state=True)["y_ss"].item() == 0.0

    def test_sse_off_leaves_y_e_untouched(self):
        env = make_env(num_envs=1, sse=SSEConfig(enabled=False, k_i=0.5))
        roll = env.rollout(10, constant_policy(0.0))
        assert (roll["next", "y_ss"] == 0).all()
        torch.testing.assert_close(roll["next", "observation"][..., 0], roll["next", "y_e"])


class TestRewards:
    def test_boundary_values(self):
        y_e = torch.tensor([0.0, 9.9, -9.9, 10.1, 0.0, 0.0])
        psi = torch.tensor([0.0, 0.0, 1.5, 0.0, 1.6, -3.0])
        torch.testing.assert_close(boundary_reward(y_e, psi, 10.0), torch.tensor([1.0, 1, 1, 0, 0, 0]))

    def test_gaussian_values(self):
        y_e = torch.tensor([0.0, 10.0, 20.0, 0.0])
        psi = torch.tensor([0.0, 0.0, 0.0, 2.0])
        expected = 2.0 * torch.tensor([1.0, math.exp(-0.5), math.exp(-2.0), 0.0])
        torch.testing.assert_close(gaussian_reward(y_e, psi, 2.0, 10.0), expected)

    def test_rudder_rate_penalty(self):
        torch.testing.assert_close(
            rudder_rate_penalty(torch.tensor([0.0, 5.0, -2.0]), 0.1), torch.tensor([0.0, -2.5, -0.4])
        )

    @pytest.mark.parametrize("kind", ["boundary", "gaussian"])
    def test_env_reward_is_selected_term_plus_penalty(self, kind):
        env = make_env(num_envs=3, reward=RewardConfig(kind=kind, b=10.0, sigma=10.0, c_delta_dot=0.05))
        td = env.reset(env.scenario(x=0.0, y=torch.tensor([0.0, 8.0, 40.0]), psi=0.0), set_state=True)
        out = env.step(td.set("action", torch.full((3, 1), 0.5)))["next"]
        terms = out["reward_terms"]
        torch.testing.assert_close(terms["rudder_rate"], torch.full((3,), -0.05 * 25.0))  # 5 deg/s
        torch.testing.assert_close(out["reward"][:, 0], terms[kind] + terms["rudder_rate"])
        y_e = out["y_e"]
        torch.testing.assert_close(terms["boundary"], (y_e.abs() < 10).float())
        torch.testing.assert_close(terms["gaussian"], torch.exp(-(y_e**2) / 200.0))


class TestEpisodes:
    def test_corridor_terminates_and_time_limit_truncates(self):
        env = make_env(num_envs=2, corridor=50.0, episode_length=30.0)
        td = env.reset(env.scenario(x=0.0, y=torch.tensor([0.0, 45.0]), psi=torch.tensor([0.0, 1.2])), set_state=True)
        roll = env.rollout(30, constant_policy(-0.02), tensordict=td, auto_reset=False, break_when_any_done=False)
        term, trunc, done = (roll["next", k][..., 0] for k in ("terminated", "truncated", "done"))
        assert not term[0].any() and trunc[0, -1] and not trunc[0, :-1].any()
        assert term[1].any()
        torch.testing.assert_close(done, term | trunc)

    def test_nan_state_terminates_with_finite_observation(self):
        env = make_env(num_envs=2)
        td = env.reset()
        td["ship", "u"][1] = float("nan")
        out = env.step(td.set("action", torch.zeros(2, 1)))["next"]
        assert out["terminated"][:, 0].tolist() == [False, True]
        assert out["non_finite"][:, 0].tolist() == [False, True]
        assert torch.isfinite(out["observation"]).all()

    @pytest.mark.parametrize("kind", ["boundary", "gaussian"])
    def test_nan_waypoint_is_flagged_and_terminates_not_shown_as_on_the_path(self, kind):
        """A NaN path makes y_e NaN: flagged and terminated, paid nothing, not read as y_e = 0."""
        env = make_env(num_envs=2, reward=RewardConfig(kind=kind))
        td = env.reset()
        td["waypoints"][1, 1, 0] = float("nan")
        assert td["non_finite"][:, 0].tolist() == [False, False]  # the reset's path was finite
        out = env.step(td.set("action", torch.zeros(2, 1)))["next"]
        assert out["non_finite"][:, 0].tolist() == [False, True]
        assert out["terminated"][:, 0].tolist() == [False, True]
        assert out["reward"][1, 0] == 0.0 and out["reward_terms", kind][1] == 0.0
        assert torch.isfinite(out["observation"]).all()

    def test_partial_reset_touches_only_rows_asked(self):
        env = make_env(num_envs=4, path=PathConfig())
        td = env.reset()
        for _ in range(5):
            td = env.step(td.set("action", torch.full((4, 1), 0.1)))["next"]
        before = td.clone()
        mask = torch.tensor([True, False, True, False]).unsqueeze(-1)
        after = env.reset(td.clone().set("_reset", mask), set_state=False)
        for key in ("t", ("ship", "x"), ("ship", "psi"), "waypoints", ("current", "V_c")):
            torch.testing.assert_close(after[key][~mask[:, 0]], before[key][~mask[:, 0]])
        assert (after["t"][mask[:, 0]] == 0).all() and (before["t"] == 5).all()
        assert not torch.allclose(after["ship", "x"][mask[:, 0]], before["ship", "x"][mask[:, 0]])

    def test_random_starts_lie_within_bounds(self):
        env = make_env(num_envs=512, path=PathConfig(), start_cross_track_max=80.0, start_heading_error_max_deg=30.0)
        td = env.reset()
        assert td["y_e"].abs().max() <= 80.0 + 1e-3 and td["y_e"].abs().max() > 70.0
        assert td["psi_tilde"].abs().max() <= math.radians(30.0) + 1e-5
        assert td["gamma_p"].std() > 1.0  # random path bearings

    def test_explicit_scenario_gives_identical_starts(self):
        env = make_env(num_envs=3, current=CurrentConfig(kind="random"), path=PathConfig())
        scenario = env.scenario(
            x=5.0, y=-3.0, psi=0.2, V_c=0.9, beta_c=math.radians(45.0), waypoints=[[0.0, 0.0], [0.0, 5e3]]
        )
        a = env.reset(scenario.clone(), set_state=True)
        b = env.reset(scenario.clone(), set_state=True)
        for key in ("observation", ("ship", "x"), ("current", "V_c"), "waypoints"):
            torch.testing.assert_close(a[key], b[key])
        assert a["current", "V_c"][0].item() == pytest.approx(0.9)


class TestCurrentInEnv:
    def test_ship_drifts_with_the_current(self):
        V_c, beta_c = 1.0, math.radians(60.0)
        runs = {}
        for V in (0.0, V_c):
            current = CurrentConfig(kind="fixed", speed=V, direction_deg=60.0)
            # RK4 at 0.5 s: the current's drift is exact at any step (a constant velocity added)
            env = make_env(num_envs=1, current=current, dtype="float64", corridor=1e6, sub_step=0.5)
            td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0), set_state=True)
            # both start at rest in the water: over ground, the one in current moves with it
            torch.testing.assert_close(td["ship", "u"], torch.full((1,), V * math.cos(beta_c), dtype=torch.float64))
            runs[V] = env.rollout(300, constant_policy(math.radians(5.0)), tensordict=td, auto_reset=False)["next"]
        t = runs[V_c]["t"][0]
        dx = runs[V_c]["ship", "x"][0] - runs[0.0]["ship", "x"][0]
        dy = runs[V_c]["ship", "y"][0] - runs[0.0]["ship", "y"][0]
        torch.testing.assert_close(dx, V_c * math.cos(beta_c) * t, atol=1e-3, rtol=0)
        torch.testing.assert_close(dy, V_c * math.sin(beta_c) * t, atol=1e-3, rtol=0)
        torch.testing.assert_close(runs[V_c]["ship", "psi"], runs[0.0]["ship", "psi"], atol=1e-7, rtol=0)

    def test_random_current_distribution(self):
        env = make_env(num_envs=4096, current=CurrentConfig(kind="random", speed_min=0.0, speed_max=2.0))
        td = env.reset()
        V, beta = td["current", "V_c"], td["current", "beta_c"]
        assert V.min() >= 0.0 and V.max() <= 2.0 and abs(V.mean().item() - 1.0) < 0.05
        assert abs(torch.cos(beta).mean().item()) < 0.05 and abs(torch.sin(beta).mean().item()) < 0.05


class TestDeterminismAndBatching:
    def test_same_seed_same_rollout(self):
        rolls = [
            make_env(num_envs=3, path=PathConfig(), current=CurrentConfig(), seed=s).rollout(20, constant_policy(0.1))
            for s in (7, 7, 8)
        ]
        torch.testing.assert_close(rolls[0]["next", "observation"], rolls[1]["next", "observation"], rtol=0, atol=0)
        assert not torch.allclose(rolls[0]["next", "observation"], rolls[2]["next", "observation"])

    def test_batched_equals_one_by_one(self):
        env = make_env(num_envs=4, path=PathConfig(), current=CurrentConfig(), seed=3, sub_step=0.5)
        td = env.reset()
        scenario = td.select(*("ship", "current", "waypoints", "wp_index"))
        policy = constant_policy(0.2)
        batched = env.rollout(50, policy, tensordict=env.reset(scenario.clone(), set_state=True), auto_reset=False)
        for i in range(4):
            single_env = make_env(num_envs=1, path=PathConfig(), current=CurrentConfig(), sub_step=0.5)
            single = single_env.rollout(
                50, policy, tensordict=single_env.reset(scenario[i : i + 1].clone(), set_state=True), auto_reset=False
            )
            torch.testing.assert_close(
                single["next", "observation"][0], batched["next", "observation"][i], rtol=1e-5, atol=1e-5
            )


class TestBadInput:
    def test_wrong_action_shape_dtype_and_nan(self):
        env = make_env(num_envs=2)
        td = env.reset()
        with pytest.raises(ValueError, match=r"action must have shape \(2, 1\)"):
            env.step(td.clone().set("action", torch.zeros(2, 2)))
        with pytest.raises(TypeError, match=r"dtype torch\.float32"):
            env.step(td.clone().set("action", torch.zeros(2, 1, dtype=torch.float64)))
        with pytest.raises(ValueError, match=r"NaN or inf \(rows \[1\]\)"):
            env.step(td.clone().set("action", torch.tensor([[0.0], [float("nan")]])))

    @pytest.mark.parametrize(
        ("make", "match"),
        [
            (
                lambda: CurrentConfig(kind="tidal"),
                r"current.kind must be one of \['none', 'fixed', 'random', 'gauss_markov'\], got 'tidal'",
            ),
            (lambda: RewardConfig(sigma=-1.0), "reward.sigma must be > 0 m, got -1.0"),
            (lambda: RewardConfig(b=0.0), "reward.b must be > 0 m, got 0.0"),
            (
                lambda: PathConfig(kind="waypoints", waypoints=[[0, 0], [100, 0], [100, 500]], switch_radius=200.0),
                r"path.switch_radius must not exceed the shortest segment \(100.0 m\), got 200.0",
            ),
            (lambda: EnvConfig(control_interval=0.25, sub_step=0.1), "whole multiple of env.sub_step"),
        ],
    )
    def test_bad_config_is_named(self, make, match):
        with pytest.raises(ValueError, match=match):
            make()

    def test_scenario_switch_radius_checked(self):
        env = make_env(num_envs=1, path=PathConfig(switch_radius=400.0))
        with pytest.raises(ValueError, match=r"shorter than path\.switch_radius"):
            env.reset(env.scenario(waypoints=[[0.0, 0.0], [300.0, 0.0]]), set_state=True)
        with pytest.raises(KeyError, match="unknown scenario key 'speed'"):
            env.scenario(speed=1.0)

    @pytest.mark.parametrize(
        ("values", "match"),
        [
            ({"V_c": -5.0}, r"'V_c'\) = -5 \(ships \[0, 1\]\) is outside the allowed range: \[0, inf\) m/s"),
            ({"V_c": float("inf")}, r"'V_c'\) = inf .*finite values"),
            ({"beta_c": float("nan")}, r"'beta_c'\) = nan .*finite values"),
            ({"wp_index": 5}, r"'wp_index' = 5 .*allowed range: 0\.\.0 \(the path's 1 segment"),
            ({"wp_index": -1}, r"'wp_index' = -1 .*allowed range: 0\.\.0"),
            ({"waypoints": [1.0, 2.0, 3.0]}, r"scenario waypoints must have shape \(2, 2\) or \(2, 2, 2\), got \(3,\)"),
            (
                {"waypoints": [[5.0, 5.0], [5.0, 5.0]]},
                r"all the point \(5\.0, 5\.0\): a path needs at least 2 distinct",
            ),
            ({"waypoints": [[0.0, 0.0], [float("nan"), 0.0]]}, r"'waypoints' = nan .*finite values"),
            ({"x": float("nan")}, r"\('ship', 'x'\) = nan .*finite values"),
            ({"r": float("-inf")}, r"\('ship', 'r'\) = -inf .*finite values"),
        ],
    )
    def test_bad_scenario_is_refused_naming_key_value_and_range(self, values, match):
        env = make_env(num_envs=2)
        with pytest.raises(ValueError, match=match):
            env.scenario(**values)
        ((name, value),) = values.items()
        key = next(k for k in env.scenario_keys if (k[-1] if isinstance(k, tuple) else k) == name)
        td = env.reset()  # the same value in a reset's own tensordict, not built by scenario()
        given = torch.as_tensor(value, dtype=td.get(key).dtype)
        if given.ndim == td.get(key).ndim - 1:
            td.set(key, given.expand_as(td.get(key)).clone())
            with pytest.raises(ValueError, match=match):
                env.reset(td, set_state=True)
        else:  # a wrong shape
            td.set(key, given.expand(2, *given.shape).clone())
            with pytest.raises(ValueError, match=r"scenario 'waypoints' must have shape \(2, 2, 2\), got \(2, 3\)"):
                env.reset(td, set_state=True)

    def test_a_bad_value_in_one_row_names_that_row(self):
        env = make_env(num_envs=4)
        td = env.reset()
        td["current", "V_c"][2] = -0.5
        with pytest.raises(ValueError, match=r"'V_c'\) = -0.5 \(ships \[2\]\)"):
            env.reset(td, set_state=True)

    def test_curved_path_index_range_is_its_pieces(self):
        env = make_env(
            num_envs=1,
            path=PathConfig(
                kind="random_waypoints", legs=3, turn_radius=2000.0, leg_length_min=4500.0, leg_length_max=5500.0
            ),
        )
        assert env.reset(env.scenario(wp_index=4), set_state=True)["wp_index"].item() == 4
        with pytest.raises(ValueError, match=r"'wp_index' = 5 .*0\.\.4 \(the path's 5 lines and arcs\)"):
            env.scenario(wp_index=5)

    def test_step_before_reset_says_so(self):
        env = make_env(num_envs=2)
        with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
            env.step(env.rand_action())


@pytest.mark.gpu
def test_env_runs_on_cuda():
    env = MarinerPathEnv(EnvConfig(num_envs=32), device="cuda")
    check_env_specs(env)
    roll = env.rollout(10, constant_policy(0.1))
    assert roll.device.type == "cuda" and torch.isfinite(roll["next", "observation"]).all()


def test_observed_rudder_is_the_actual_rudder_in_the_command_sign():
    envs = {
        flag: MarinerPathEnv(EnvConfig(num_envs=3, observe_rudder=flag), current=CurrentConfig(kind="none"), seed=4)
        for flag in (False, True)
    }
    tds = {flag: env.reset() for flag, env in envs.items()}
    assert tds[True]["observation"].shape == (3, 7) and envs[True].observation_spec["observation"].shape == (3, 7)
    for _ in range(3):  # a 30 deg command: the rudder moves at its 5 deg/s rate limit
        for flag, env in envs.items():
            tds[flag] = env.step(tds[flag].set("action", torch.full((3, 1), math.radians(30.0))))["next"]
    with_rudder = tds[True]["observation"]
    assert torch.equal(with_rudder[:, :6], tds[False]["observation"])
    assert torch.allclose(with_rudder[:, 6], -tds[True]["ship", "delta"])
    assert torch.allclose(with_rudder[:, 6], torch.full((3,), math.radians(15.0)), atol=1e-6)
