"""Steady-state-error compensation, the scenario rollouts of every controller, the report."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import constant_policy
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictModule
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, SSEConfig
from vessel_env.evaluation import run_episode
from vessel_env.guidance import los_policy
from vessel_env.reproduction import (
    EvaluateConfig,
    ScenarioConfig,
    controller_metrics,
    evaluate_runs,
    leg_steady_abs_y_e,
    load_policy,
    reward_config,
    run_scenario,
    scenario_env,
    write_report_for,
)
from vessel_env.sse import SSECompensatedPolicy, integrate_steady_state_error
from vessel_env.training.config import register_configs
from vessel_env.training.trainer import train

ROOT = Path(__file__).resolve().parents[1]
register_configs()


class LinearActor(torch.nn.Module):
    """A fixed policy that steers towards the path: delta_c = -k_y y_e - k_psi psi_tilde - k_r r."""

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        y_e, psi, r = observation[..., 0:1], observation[..., 2:3], observation[..., 3:4]
        return (-0.004 * y_e - 1.0 * psi - 40.0 * r).clamp(-0.69, 0.69)


def linear_policy() -> TensorDictModule:
    return TensorDictModule(LinearActor(), in_keys=["observation"], out_keys=["action"])


def env_with(sse: SSEConfig, current: CurrentConfig) -> TransformedEnv:
    cfg = EnvConfig(num_envs=3, sub_step=0.5, episode_length=80.0)
    return TransformedEnv(MarinerPathEnv(cfg, current=current, sse=sse, seed=3), InitTracker())


def test_anti_windup_clamps_the_integral():
    y_ss = torch.tensor([0.0, 29.9, -29.9])
    out = integrate_steady_state_error(y_ss, torch.tensor([10.0, 100.0, -100.0]), 1.0, 0.01, 30.0)
    torch.testing.assert_close(out, torch.tensor([0.1, 30.0, -30.0]))


def test_sse_wrapper_matches_the_envs_own_integrator():
    """The eval-time wrapper around a policy equals training-env SSE: same observations, actions, track."""
    current = CurrentConfig(kind="fixed", speed=0.9, direction_deg=45.0)
    sse = SSEConfig(enabled=True, k_i=0.02, limit=5.0)
    in_env = run_episode(env_with(sse, current), linear_policy(), seed=11)
    wrapped = SSECompensatedPolicy(linear_policy(), sse.k_i, sse.limit, control_interval=1.0)
    outside = run_episode(env_with(SSEConfig(), current), wrapped, seed=11)
    torch.testing.assert_close(outside["action"], in_env["action"])
    torch.testing.assert_close(outside["next", "ship", "x"], in_env["next", "ship", "x"])
    torch.testing.assert_close(outside["sse", "y_ss"], in_env["y_ss"])
    assert outside["sse", "y_ss"].abs().max() == pytest.approx(5.0)  # the clamp was reached
    # the wrapper leaves the env's observation untouched (the compensation is the policy's)
    torch.testing.assert_close(outside["observation"][..., 0], outside["y_e"])


def test_sse_state_resets_with_the_episode():
    wrapped = SSECompensatedPolicy(linear_policy(), 0.01, 30.0, control_interval=1.0)
    env = env_with(SSEConfig(), CurrentConfig(kind="none"))
    td = env.reset()
    td.set(("sse", "y_ss"), torch.full((3,), 25.0))
    out = wrapped(td)
    assert (out["sse", "y_ss"] == 0).all()  # is_init clears a stale integral


def test_bad_sse_settings_are_rejected():
    with pytest.raises(ValueError, match="k_i"):
        SSECompensatedPolicy(linear_policy(), -1.0, 30.0, 1.0)


SMALL_A = ScenarioConfig(waypoints=[[0.0, 0.0], [600.0, 0.0], [1100.0, 400.0]], start=[0.0, 60.0, 0.0], duration=150)


def test_every_controller_runs_through_the_same_scenario_rollout():
    env = scenario_env(SMALL_A, reward_config(0.05), sub_step=0.5)
    controllers = {
        "actor": linear_policy(),
        "actor + SSE": SSECompensatedPolicy(linear_policy(), 0.01, 30.0, 1.0),
        "LOS": los_policy(),
        "ILOS": los_policy(kappa=1.0),
    }
    rollouts = {name: run_scenario(env, SMALL_A, c) for name, c in controllers.items()}
    for roll in rollouts.values():
        assert roll.shape == (1, 150)
        assert roll["ship", "x"][0, 0] == 0.0 and roll["ship", "y"][0, 0] == 60.0
        assert (roll["waypoints"][0, 0] == torch.tensor(SMALL_A.waypoints)).all()
    assert rollouts["LOS"]["next", "wp_index"][0, -1] == 1  # the path switched to the second leg
    m = controller_metrics(rollouts["LOS"])
    # the four Table 1 variants from one rollout: penalised = tracking term + rudder-rate term
    assert m["reward[boundary + rudder penalty]"] == pytest.approx(m["return_boundary"] + m["return_rudder_rate"])
    assert m["return_rudder_rate"] < 0 < m["reward[gaussian]"]


def test_leg_steady_error_takes_the_end_of_each_long_leg():
    scenario = ScenarioConfig(waypoints=[[0.0, 0.0], [20000.0, 0.0]], start=[0.0, 30.0, 0.0], duration=500)
    roll = run_scenario(scenario_env(scenario, reward_config(0.0), sub_step=0.5), scenario, constant_policy(0.0))
    # one leg of 500 s: the steady error is the mean |y_e| over its last 200 s
    y_e, t = roll["next", "y_e"][0], roll["next", "t"][0]
    assert leg_steady_abs_y_e(roll) == pytest.approx(float(y_e[t > 300.0 + 1e-9].abs().mean()))


TINY = [
    "env.num_envs=2",
    "env.episode_length=5",
    "env.compile=false",
    "train.compile_update=false",
    "train.iterations=1",
    "agent.updates_per_frame=0.2",  # 2 updates per 10-frame iteration
    "train.progress=false",
    "train.buffer_size=1000",
    "eval.num_envs=1",
    "logger=none",
]
VARIANT_OVERRIDES = {
    "boundary": ["reward=boundary"],
    "boundary_rudder": ["reward=boundary", "reward.c_delta_dot=0.01"],
    "gaussian": ["reward=gaussian"],
    "gaussian_rudder": ["reward=gaussian", "reward.c_delta_dot=0.01"],
    "gaussian_current": ["reward=gaussian", "current=random"],
}


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory) -> list[Path]:
    root = tmp_path_factory.mktemp("runs")
    runs = []
    for name, overrides in VARIANT_OVERRIDES.items():
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose(config_name="config", overrides=TINY + overrides)
        train(cfg, output_dir=root / name)
        runs.append(root / name)
    return runs


def test_load_policy_reads_the_variant_from_the_run(tiny_runs):
    names = [load_policy(run).name for run in tiny_runs]
    assert names == [
        "boundary",
        "boundary + rudder penalty",
        "gaussian",
        "gaussian + rudder penalty",
        "gaussian, random current",
    ]
    with pytest.raises(FileNotFoundError, match="actor"):
        load_policy(tiny_runs[0].parent)


def test_report_from_tiny_trained_policies(tiny_runs, tmp_path):
    cfg = EvaluateConfig(
        runs=[str(r) for r in tiny_runs],
        scenario_a=ScenarioConfig(waypoints=SMALL_A.waypoints, start=SMALL_A.start, duration=30),
        scenario_b=ScenarioConfig(
            waypoints=[[0.0, 0.0], [3000.0, 0.0]], start=[0.0, 50.0, 0.0], duration=30, current_speed=0.9
        ),
        sub_step=0.5,
        compile=False,
    )
    result = evaluate_runs(cfg, tmp_path)
    report = write_report_for(cfg, result, tmp_path, ["training: tiny"]).read_text()
    assert [row["reward"] for row in result["table1"]] == [
        "boundary",
        "boundary + rudder penalty",
        "gaussian",
        "gaussian + rudder penalty",
    ]
    for row in result["table1"]:
        assert math.isfinite(row["DRL"]) and math.isfinite(row["LOS"])
        assert f"| {row['reward']} |" in report
    assert len(result["claims"]) == 4 and "## The paper's claims, checked" in report
    for fig in result["figures"].values():
        assert fig.stat().st_size > 10_000 and f"({fig.name})" in report
    for name in ("scenario_A.rrd", "scenario_B.rrd", "metrics.json", "claims.json"):
        assert (tmp_path / name).stat().st_size > 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert {"LOS", "ILOS", "DRL (gaussian) + SSE"} <= metrics["scenario_A"].keys()
    assert "DRL (gaussian, random current) + SSE" in metrics["scenario_B"]


def test_evaluate_cli_rejects_a_bad_value_before_running(tmp_path):
    cmd = [sys.executable, str(ROOT / "pipelines" / "evaluate.py"), "ilos_kappa=-1", f"hydra.run.dir={tmp_path}"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
    assert done.returncode != 0 and "ilos_kappa" in done.stderr


def test_reproduce_cli_rejects_a_bad_training_override(tmp_path):
    cmd = [
        sys.executable,
        str(ROOT / "pipelines" / "reproduce.py"),
        "train_overrides=[reward.sigma=-1]",
        f"hydra.run.dir={tmp_path}",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
    assert done.returncode != 0 and "reward.sigma" in done.stderr
    assert not (tmp_path / "train").exists()  # nothing was trained
