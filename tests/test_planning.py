"""Planning through the simulator: the differentiable rollout, the optimiser, MPC and the clairvoyant optimum."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from vessel_env.study.optimum import CommandReplay, OptimumConfig, scenario_optimum, variant_weights
from vessel_env.study.scenarios import (
    ScenarioConfig,
    paper_scenario_a,
    paper_scenario_b,
    reward_config,
    run_scenario,
    scenario_env,
    scenario_start,
)
from vessel_env.task.config import CurrentConfig, CurrentKind, EnvConfig
from vessel_env.task.env import ShipPathEnv
from vessel_env.task.guidance import GuidanceConfig
from vessel_env.task.mpc import MPCConfig, MPCController
from vessel_env.task.planning import Surrogate, optimise_commands, plan_start, rollout

H = 1.0  # s, the control interval
SUB_STEP = 0.5  # s: a coarser integrator than the evaluation's keeps the eager steps cheap


def short(scenario: ScenarioConfig, duration: float) -> ScenarioConfig:
    scenario.duration = duration
    return scenario


def start_of(env, scenario: ScenarioConfig):
    return env.reset(scenario_start(env.base_env, scenario), set_state=True)


def test_closed_loop_rollout_at_zero_correction_is_the_feedback_controllers_episode():
    scenario = short(paper_scenario_b(), 30.0)
    env = scenario_env(scenario, reward_config(0.01), num_envs=1, sub_step=SUB_STEP)
    ilos = GuidanceConfig().policy("mariner", "line", H, "ilos")
    episode = run_scenario(env, scenario, ilos)
    first = start_of(env, scenario)
    p = env.base_env._control_step_params
    traj = rollout(
        p, plan_start(env.base_env, first), torch.zeros(1, 30), 0.7, compiled=False, feedback=ilos, first=first
    )
    torch.testing.assert_close(traj.commands, episode["action"][..., 0], rtol=0, atol=1e-6)
    torch.testing.assert_close(traj.reward, episode["next", "reward"][..., 0], rtol=0, atol=1e-6)
    torch.testing.assert_close(traj.y_e, episode["next", "y_e"], rtol=0, atol=1e-4)


def test_rollout_gradient_matches_finite_differences():
    cfg = EnvConfig(num_envs=2, sub_step=SUB_STEP, dtype="float64", episode_length=12.0)
    env = ShipPathEnv(cfg, current=CurrentConfig(kind=CurrentKind.fixed, speed=0.5, direction_deg=60.0), seed=3)
    start = plan_start(env, env.reset())
    p = env._control_step_params
    smooth = Surrogate(temperature=0.5)
    z = torch.linspace(-0.5, 0.5, 24, dtype=torch.float64).reshape(2, 12).requires_grad_(True)
    value = rollout(p, start, z, 0.7, smooth, compiled=False).surrogate.sum()
    (grad,) = torch.autograd.grad(value, z)
    eps = 1e-6
    for i, k in ((0, 0), (1, 5), (0, 9)):
        dz = torch.zeros_like(z)
        dz[i, k] = eps
        with torch.no_grad():
            up = rollout(p, start, z + dz, 0.7, smooth, compiled=False).surrogate.sum()
            down = rollout(p, start, z - dz, 0.7, smooth, compiled=False).surrogate.sum()
        assert float(grad[i, k]) == pytest.approx(float((up - down) / (2 * eps)), rel=1e-4, abs=1e-9)
    assert float(grad.abs().sum()) > 0


def _ascend_on_scenario_a(feedback, weights, iterations: int):
    """`iterations` Adam steps on 40 s of scenario A, two ships, corrections to `feedback`."""
    scenario = short(paper_scenario_a(), 40.0)
    env = scenario_env(scenario, reward_config(0.01), num_envs=2, sub_step=SUB_STEP)
    first = start_of(env, scenario)
    found = optimise_commands(
        env.base_env._control_step_params,
        plan_start(env.base_env, first),
        torch.zeros(2, 40),
        0.7,
        steps=40,
        iterations=iterations,
        lr=0.02,
        compiled=False,
        feedback=feedback,
        first=first,
        weights=weights,
    )
    return scenario, env, found


def test_the_optimiser_improves_on_its_start_and_its_commands_replay_to_its_value():
    weights = variant_weights(["gaussian", "boundary + rudder penalty"])
    scenario, env, found = _ascend_on_scenario_a(GuidanceConfig().policy("mariner", "line", H, "los"), weights, 6)
    assert (found.value >= found.start_value).all()
    assert float(found.value[0]) > float(found.start_value[0])  # the Gaussian term has a gradient everywhere
    replay = run_scenario(env, scenario, CommandReplay(found.commands, H))
    terms = torch.stack([replay["next", "reward_terms", t] for t in ("boundary", "gaussian", "rudder_rate")], -1)
    torch.testing.assert_close((terms * weights[:, None]).sum((-1, -2)), found.value, rtol=0, atol=1e-3)


class _OverflowsForShipZero(torch.autograd.Function):
    """The identity, whose gradient overflows for ship 0 (as a whole episode back through a high-gain
    feedback can in float32)."""

    @staticmethod
    def forward(ctx, x):
        return x.clone()

    @staticmethod
    def backward(ctx, grad):
        grad = grad.clone()
        grad[0] = math.inf
        return grad


def test_a_ship_whose_gradient_overflows_keeps_its_plan_and_the_others_go_on():
    los = GuidanceConfig().policy("mariner", "line", H, "los")

    def overflowing(td):
        td = los(td)
        return td.set("action", td.get("action") + 0.0 * _OverflowsForShipZero.apply(td.get("y_e")).unsqueeze(-1))

    _, _, found = _ascend_on_scenario_a(overflowing, variant_weights(["gaussian", "gaussian"]), 4)
    assert torch.isfinite(found.z).all()
    assert float(found.value[0]) == float(found.start_value[0])  # ship 0 never moved off its start
    assert float(found.value[1]) > float(found.start_value[1])


def test_a_non_finite_objective_stops_naming_the_plan():
    scenario = short(paper_scenario_a(), 5.0)
    env = scenario_env(scenario, reward_config(0.01), num_envs=1, sub_step=SUB_STEP)
    first = start_of(env, scenario)
    p, start = env.base_env._control_step_params, plan_start(env.base_env, first)
    with pytest.raises(FloatingPointError, match=r"X: the surrogate return is not finite at iteration 0"):
        nan = torch.full((1, 3), math.nan)
        optimise_commands(
            p, start, torch.zeros(1, 5), 0.7, steps=5, iterations=2, lr=0.01, compiled=False, weights=nan, label="X"
        )
    with pytest.raises(ValueError, match=r"at least one control step"):
        optimise_commands(p, start, torch.zeros(1, 5), 0.7, steps=0, iterations=2, lr=0.01)


def test_mpc_estimates_the_current_online():
    scenario = short(paper_scenario_b(), 30.0)
    env = scenario_env(scenario, reward_config(0.01), num_envs=1, sub_step=SUB_STEP)
    # no optimisation: the zero plan (the LOS's own commands) while the observer runs
    cfg = MPCConfig(horizon=10.0, iterations=0, first_iterations=0, sub_step=SUB_STEP, compile=False)
    episode = run_scenario(env, scenario, MPCController(env.base_env, cfg, variant_weights(["boundary"])))
    true_north = true_east = 0.9 * math.cos(math.radians(45.0))
    assert float(episode["mpc", "current_north"][0, 0]) == 0.0  # nothing is known at the start
    assert float(episode["mpc", "current_north"][0, -1]) == pytest.approx(true_north, abs=0.02)
    assert float(episode["mpc", "current_east"][0, -1]) == pytest.approx(true_east, abs=0.02)
    los = run_scenario(env, scenario, GuidanceConfig().policy("mariner", "line", H, "los"))
    torch.testing.assert_close(episode["action"], los["action"])


def test_mpc_on_the_exact_model_ends_at_least_where_its_feedback_does():
    # the model is the plant (its sub-step, the current known) and the horizon covers the episode: the
    # first plan starts from the LOS's commands and every later one from the previous plan's remainder,
    # and each keeps the best, so the episode's return cannot fall below the LOS's
    scenario = short(paper_scenario_b(), 30.0)
    env = scenario_env(scenario, reward_config(0.01), num_envs=1, sub_step=SUB_STEP)
    cfg = MPCConfig(
        horizon=30.0, block=5.0, iterations=1, first_iterations=3, sub_step=SUB_STEP, current="known", compile=False
    )
    episode = run_scenario(env, scenario, MPCController(env.base_env, cfg, variant_weights(["gaussian"])))
    los = run_scenario(env, scenario, GuidanceConfig().policy("mariner", "line", H, "los"))
    mpc_return = float(episode["next", "reward_terms", "gaussian"].sum())
    los_return = float(los["next", "reward_terms", "gaussian"].sum())
    assert mpc_return > los_return


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"horizon": 0.0}, "mpc.horizon must be finite and > 0"),
        ({"lr": math.inf}, "mpc.lr must be finite"),
        ({"block": 200.0}, "mpc.block"),
        ({"current": "psychic"}, "mpc.current must be one of"),
        ({"iterations": -1}, "mpc.iterations"),
        ({"observer_gain": 2.0}, "mpc.observer_gain"),
    ],
)
def test_bad_mpc_settings_are_refused_naming_the_key(change, match):
    with pytest.raises(ValueError, match=match):
        MPCConfig(**change)


def test_mpc_refuses_a_horizon_longer_than_the_episode_a_drifting_current_and_a_sea():
    from vessel_env.task.config import WavesConfig

    env = ShipPathEnv(EnvConfig(num_envs=1, episode_length=60.0))
    with pytest.raises(ValueError, match=r"mpc.horizon must not exceed the episode"):
        MPCController(env, MPCConfig(horizon=120.0))
    drifting = ShipPathEnv(EnvConfig(num_envs=1), current=CurrentConfig(kind=CurrentKind.gauss_markov))
    with pytest.raises(ValueError, match=r"stationary over the plan"):
        plan_start(drifting, drifting.reset())
    sea = ShipPathEnv(EnvConfig(num_envs=1), waves=WavesConfig(kind="jonswap"))
    with pytest.raises(ValueError, match=r"planning does not take a sea yet.*waves=none"):
        plan_start(sea, sea.reset())


def test_bad_optimum_and_surrogate_settings_are_refused_naming_the_key():
    with pytest.raises(ValueError, match=r"surrogate.temperature"):
        Surrogate(temperature=math.nan)
    with pytest.raises(ValueError, match=r"optimum.lr"):
        OptimumConfig(lr=-1.0)
    with pytest.raises(ValueError, match=r"optimum.starts"):
        OptimumConfig(starts=["mpc"])
    with pytest.raises(ValueError, match=r"unknown reward variant"):
        variant_weights(["gaussian squared"])


def test_the_optimum_beats_its_start_and_is_cached(tmp_path, monkeypatch):
    scenario = short(paper_scenario_b(), 30.0)
    cfg = OptimumConfig(iterations=3, lr=0.02, compile=False)
    variants = ["gaussian", "boundary"]
    found = scenario_optimum(scenario, variants, 0.01, cfg, name="B", cache_dir=tmp_path, sub_step=SUB_STEP)
    for variant in variants:
        entry = found[variant]
        assert set(entry["starts"]) == {"los", "ilos"}  # a current flows: ILOS is a start too
        assert entry["optimum"] >= max(entry["start_returns"].values()) - 1e-3
        assert len(entry["commands"]) == 30
    assert found["gaussian"]["optimum"] > max(found["gaussian"]["start_returns"].values())
    assert len(list(tmp_path.glob("B_*.json"))) == 2

    def recompute(*args, **kwargs):
        raise AssertionError("a cached optimum was computed again")

    monkeypatch.setattr("vessel_env.study.optimum.optimise_commands", recompute)
    again = scenario_optimum(scenario, variants, 0.01, cfg, name="B", cache_dir=tmp_path, sub_step=SUB_STEP)
    assert again == found
    # the start controllers as tuned now are part of the key: a re-tuned LOS is not read from the cache
    from vessel_env.task import guidance

    table = guidance.tuned_guidance()
    table["mariner"]["line"]["los"] = {**table["mariner"]["line"]["los"], "lookahead_lengths": 2.0}
    monkeypatch.setattr(guidance, "tuned_guidance", lambda: table)
    with pytest.raises(AssertionError, match="computed again"):
        scenario_optimum(scenario, variants, 0.01, cfg, name="B", cache_dir=tmp_path, sub_step=SUB_STEP)


def test_the_ceiling_study_reports_every_controller_against_the_optimum(tmp_path, monkeypatch):
    from vessel_env.study import ceiling

    monkeypatch.setitem(ceiling.SCENARIOS, "A", lambda: short(paper_scenario_a(), 20.0))
    cfg = ceiling.CeilingConfig(
        scenarios=["A"],
        variants=["boundary", "gaussian"],
        optimum=OptimumConfig(iterations=2, lr=0.02, compile=False),
        mpc=MPCConfig(horizon=10.0, iterations=1, first_iterations=2, sub_step=SUB_STEP, compile=False),
        mpc_current=["known"],
        reproduction="",
        tasks=[],
        learners="",
        cache_dir=str(tmp_path / "cache"),
    )
    result = ceiling.ceiling_study(cfg, tmp_path / "out")
    rows = result["scenarios"]["A"]["rows"]
    assert [r["variant"] for r in rows] == ["boundary", "gaussian"]
    for row in rows:
        assert set(row["controllers"]) == {"LOS, tuned", "ILOS, tuned", "MPC, current known"}
        assert row["optimum"] >= row["controllers"]["LOS, tuned"] - 1e-3  # LOS is the optimum's start
        assert row["optimum"] == max(row["gradient_ascent"], row["controllers"]["MPC, current known"])
        assert row["optimum_by"] in {"gradient ascent", "MPC, current known"}
        if row["optimum"] > 0:  # 100 m off, no controller reaches the 10 m band in 20 s: 0 for all
            assert row["fraction"]["LOS, tuned"] == pytest.approx(row["controllers"]["LOS, tuned"] / row["optimum"])
    assert rows[1]["optimum"] > 0
    text = (tmp_path / "out" / "ceiling.md").read_text()
    assert "| boundary |" in text and "MPC, current known" in text
    assert len(list((tmp_path / "cache").glob("mpc_A_known_*.json"))) == 1
    # cached_only computes nothing: the cache's results again, and nothing where the cache is empty
    again = ceiling.ceiling_study(dataclasses.replace(cfg, cached_only=True), tmp_path / "again")
    assert again["scenarios"]["A"]["rows"] == rows
    empty = dataclasses.replace(cfg, cached_only=True, cache_dir=str(tmp_path / "empty"))
    assert ceiling.ceiling_study(empty, tmp_path / "none")["scenarios"] == {}


def test_a_bad_ceiling_setting_is_refused_naming_the_key():
    from vessel_env.study.ceiling import CeilingConfig

    with pytest.raises(ValueError, match=r"scenarios"):
        CeilingConfig(scenarios=["C"])
    with pytest.raises(ValueError, match=r"mpc_current"):
        CeilingConfig(mpc_current=["guessed"])
    with pytest.raises(ValueError, match=r"reproduction"):
        CeilingConfig(reproduction="no/such/metrics.json")
    with pytest.raises(ValueError, match=r"tasks"):
        CeilingConfig(tasks=["mariner:spiral"])
    with pytest.raises(ValueError, match=r"learner_runs"):
        CeilingConfig(learner_runs="no/such/benchmark/out")


def test_the_learner_start_is_the_benchmarks_best_seed_and_a_missing_run_is_refused_unless_reporting(tmp_path):
    from vessel_env.study.ceiling import CeilingConfig, best_learner_run

    benchmark = {"runs": {"ddpg": {"mariner:curved": [{"seed": 0, "final": 900.0}, {"seed": 3, "final": 905.0}]}}}
    learners = tmp_path / "benchmark.json"
    learners.write_text("{}")
    cfg = CeilingConfig(learners=str(learners), learner_runs=str(tmp_path), reproduction="")
    with pytest.raises(ValueError, match=r"learner_runs must hold mariner:curved's best seed's run .*seed_3"):
        best_learner_run(cfg, benchmark, "mariner:curved")
    (tmp_path / "ddpg" / "mariner_curved" / "seed_3").mkdir(parents=True)
    assert best_learner_run(cfg, benchmark, "mariner:curved") == tmp_path / "ddpg" / "mariner_curved" / "seed_3"
    assert best_learner_run(cfg, benchmark, "container:line") is None  # no run of the task in the benchmark
    reporting = dataclasses.replace(cfg, cached_only=True)
    assert (
        best_learner_run(reporting, {"runs": {"ddpg": {"mariner:line": [{"seed": 1, "final": 1.0}]}}}, "mariner:line")
        is None
    )


def test_the_optimum_on_a_tasks_evaluation_starts_replays_to_at_least_its_bar(tmp_path):
    from vessel_env.study.optimum import task_optimum

    cfg = OptimumConfig(iterations=2, lr=0.02, compile=False)
    shrink = ("env.episode_length=15", "eval.num_envs=2", "env.sub_step=0.5", "env.compile=false")
    found = task_optimum("mariner", "curved", cfg, tmp_path, overrides=shrink)
    assert set(found["bars"]) == {"los", "los_paper", "los_preview"}  # the curved task observes its preview
    assert found["optimum"] >= max(found["bars"].values()) - 1e-3
    assert len(found["per_ship"]) == 2 and len(found["commands"][0]) == 15
    assert found["optimum"] == pytest.approx(sum(found["per_ship"]) / 2)


def test_a_learners_actor_starts_the_tasks_ascent_from_its_own_episode(tmp_path, monkeypatch):
    from test_training import TINY, compose_cfg

    from vessel_env.study import optimum as optimum_module
    from vessel_env.study.optimum import task_optimum
    from vessel_env.training.trainer import train

    run = tmp_path / "run"
    train(compose_cfg([*TINY, "logger=none"]), output_dir=run)
    cfg = OptimumConfig(iterations=2, lr=0.02, compile=False)
    shrink = ("env.episode_length=15", "eval.num_envs=2", "env.sub_step=0.5", "env.compile=false")
    bars_only = task_optimum("mariner", "line", cfg, tmp_path / "cache", overrides=shrink)
    ascents = []  # the starts each ascent runs from
    ascend = optimum_module.ascend_from
    monkeypatch.setattr(
        optimum_module,
        "ascend_from",
        lambda p, b, f, feedbacks, *a: ascents.append(list(feedbacks)) or ascend(p, b, f, feedbacks, *a),
    )
    found = task_optimum("mariner", "line", cfg, tmp_path / "cache", overrides=shrink, learner=run)
    assert ascents == [["learner"]]  # LOS's ascent is the cached one
    assert set(found["starts"]) == {"los", "learner"} and found["history"]["los"] == bars_only["history"]["los"]
    # at zero correction the closed-loop rollout is the actor's own episode on the evaluation starts
    assert found["history"]["learner"][0] == pytest.approx(found["learner"], abs=1e-3)
    assert found["optimum"] >= max(found["learner"], bars_only["optimum"]) - 1e-3
    assert len(list((tmp_path / "cache").glob("task_mariner_line_*.json"))) == 2  # keyed by the actor too
    with pytest.raises(ValueError, match=r"learner start .*its actor reads .*the task's env observes"):
        task_optimum("mariner", "curved", cfg, tmp_path / "cache", overrides=shrink, learner=run)


def test_the_ceiling_cli_refuses_a_bad_value_before_running(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    cmd = [
        sys.executable,
        str(root / "pipelines" / "ceiling.py"),
        "mpc.horizon=-1",
        f"cache_dir={tmp_path / 'cache'}",
        f"hydra.run.dir={tmp_path}",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=root, check=False)
    assert done.returncode != 0 and "mpc.horizon" in done.stderr
    assert not (tmp_path / "cache").exists() and not (tmp_path / "ceiling.md").exists()


@pytest.mark.gpu
def test_mpc_and_the_optimiser_run_on_cuda():
    scenario = short(paper_scenario_b(), 10.0)
    env = scenario_env(scenario, reward_config(0.01), num_envs=2, sub_step=SUB_STEP, device="cuda")
    cfg = MPCConfig(horizon=10.0, iterations=1, first_iterations=2, sub_step=SUB_STEP, compile=False)
    episode = run_scenario(env, scenario, MPCController(env, cfg, variant_weights(["boundary", "gaussian"])))
    assert episode.device.type == "cuda" and torch.isfinite(episode["next", "y_e"]).all()
    first = start_of(env, scenario)
    found = optimise_commands(
        env.base_env._control_step_params,
        plan_start(env.base_env, first),
        torch.zeros(2, 10, device="cuda"),
        0.7,
        steps=10,
        iterations=2,
        lr=0.02,
        compiled=False,
        feedback=GuidanceConfig().policy("mariner", "line", H, "los"),
        first=first,
    )
    assert found.commands.device.type == "cuda" and (found.value >= found.start_value).all()
