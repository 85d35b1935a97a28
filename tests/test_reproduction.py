"""Steady-state-error compensation, the scenario rollouts of every controller, the report."""

from __future__ import annotations

import json
import math
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictModule
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env import CurrentConfig, EnvConfig, MarinerPathEnv, PathConfig, SSEConfig
from vessel_env.study.metrics import controller_metrics, settled_mask, ship_metrics
from vessel_env.study.reproduction import (
    EvaluateConfig,
    ReproduceConfig,
    evaluate_groups,
    evaluate_runs,
    write_report_for,
)
from vessel_env.study.scenarios import (
    ScenarioConfig,
    SeedActors,
    load_policy,
    make_groups,
    reward_config,
    run_scenario,
    scenario_env,
)
from vessel_env.study.stats import combine, compare, mean_ci
from vessel_env.task.guidance import los_policy
from vessel_env.task.rollout import run_episode
from vessel_env.task.sse import SSECompensatedPolicy, integrate_steady_state_error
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
    sse = SSEConfig(enabled=True, k_i=0.02, limit=5.0, band=200.0, rate_band=100.0)  # wide: the clamp is reached
    in_env = run_episode(env_with(sse, current), linear_policy(), seed=11)
    wrapped = SSECompensatedPolicy(
        linear_policy(), sse.k_i, sse.limit, 1.0, band=sse.band, reset_on_switch=sse.reset_on_switch, rate_band=100.0
    )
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


def test_settled_windows_leave_out_the_start_and_each_switch():
    scenario = ScenarioConfig(waypoints=[[0.0, 0.0], [3000.0, 0.0], [5000.0, 1500.0]], start=[0.0, 60.0, 0.0])
    scenario.duration = 600.0
    roll = run_scenario(scenario_env(scenario, reward_config(0.0), sub_step=0.5), scenario, los_policy())
    t, wp = roll["next", "t"][0], roll["next", "wp_index"][0]
    t_switch = float(t[(wp == 1).nonzero()[0, 0]]) - 1.0  # the step that switched began at t_switch
    settled = settled_mask(roll, settle_time=100.0)[0]
    expected = ((t > 100.0) & (wp == 0)) | ((t - t_switch > 100.0) & (wp == 1))
    assert torch.equal(settled, expected) and settled.any() and not settled.all()
    m = ship_metrics(roll, settle_time=100.0)
    y_e = roll["next", "y_e"][0].double()
    legs = [float(y_e[expected & (wp == k)].abs().mean()) for k in (0, 1)]
    assert m["steady_abs_y_e_legs"][0] == pytest.approx(legs)
    assert m["steady_abs_y_e"][0] == pytest.approx(sum(legs) / 2)
    d_delta = (roll["next", "ship", "delta"][0] - roll["ship", "delta"][0]).abs().double()
    assert m["rudder_tv_settled"][0] == pytest.approx(math.degrees(float(d_delta[expected].sum())))


def test_sse_integrates_only_inside_the_band_and_restarts_at_a_switch():
    y_ss = torch.tensor([1.0, 1.0, 1.0])
    out = integrate_steady_state_error(y_ss, torch.tensor([5.0, 25.0, 5.0]), 1.0, 0.1, 10.0, band=20.0)
    torch.testing.assert_close(out, torch.tensor([1.5, 1.0, 1.5]))  # |y_e| = 25 m is outside: held
    reset = torch.tensor([False, False, True])
    out = integrate_steady_state_error(y_ss, torch.tensor([5.0, 25.0, 5.0]), 1.0, 0.1, 10.0, 20.0, reset)
    torch.testing.assert_close(out, torch.tensor([1.5, 1.0, 0.5]))
    moving = torch.tensor([0.1, 0.1, 0.5])  # m/s: the third ship is still approaching
    out = integrate_steady_state_error(y_ss, torch.tensor([5.0, 5.0, 5.0]), 1.0, 0.1, 10.0, 20.0, None, moving, 0.2)
    torch.testing.assert_close(out, torch.tensor([1.5, 1.5, 1.0]))


def test_sse_wrapper_with_band_and_reset_matches_the_envs_integrator_through_a_switch():
    current = CurrentConfig(kind="fixed", speed=0.9, direction_deg=45.0)
    sse = SSEConfig(enabled=True, k_i=0.05, limit=8.0, band=30.0, rate_band=0.5, reset_on_switch=True)
    path = PathConfig(kind="waypoints", waypoints=SMALL_A.waypoints)

    def env(s: SSEConfig) -> TransformedEnv:
        cfg = EnvConfig(num_envs=3, sub_step=0.5, episode_length=150.0, path=path)
        return TransformedEnv(MarinerPathEnv(cfg, current=current, sse=s, seed=3), InitTracker())

    in_env = run_episode(env(sse), linear_policy(), seed=5)
    assert (in_env["next", "wp_index"] == 1).any()  # a switch happened
    wrapped = SSECompensatedPolicy(
        linear_policy(), sse.k_i, sse.limit, 1.0, band=sse.band, reset_on_switch=True, rate_band=sse.rate_band
    )
    outside = run_episode(env(SSEConfig()), wrapped, seed=5)
    torch.testing.assert_close(outside["action"], in_env["action"])
    torch.testing.assert_close(outside["sse", "y_ss"], in_env["y_ss"])
    # the rate band held the integral on some steps inside the 30 m band (the ship was still moving)
    inside = (in_env["next", "y_e"].abs() < 30.0) & (in_env["next", "observation"][..., 1].abs() >= 0.5)
    assert inside.any()


def test_seed_actors_steer_each_ship_with_its_own_actor():
    class Gain(torch.nn.Module):
        def __init__(self, k: float, n: int) -> None:
            super().__init__()
            self.k, self.n = k, n

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            assert obs.shape[-1] == self.n
            return self.k * obs[..., :1]

    actors = SeedActors([Gain(1.0, 6), Gain(-2.0, 7)], [6, 7])
    obs = torch.arange(14, dtype=torch.float32).reshape(2, 7)
    torch.testing.assert_close(actors(obs), torch.tensor([[0.0], [-14.0]]))
    with pytest.raises(ValueError, match="2 actors but 3 ships"):
        actors(torch.zeros(3, 7))


def test_los_with_simmariners_reference_model_follows_the_path():
    scenario = ScenarioConfig(waypoints=[[0.0, 0.0], [20000.0, 0.0]], start=[0.0, 100.0, 0.0], duration=600)
    env = scenario_env(scenario, reward_config(0.0), sub_step=0.5)
    plain, full = (run_scenario(env, scenario, los_policy(reference_model=r)) for r in (False, True))
    for roll in (plain, full):
        assert float(roll["next", "y_e"][0, -50:].abs().max()) < 2.0
    # the reference model's desired rate stays within its 1 deg/s limit, and its state starts at the ship's
    assert float(full["los", "r_d"].abs().max()) <= math.radians(1.0) + 1e-6
    assert not torch.equal(plain["action"], full["action"])


def test_bootstrap_intervals_and_the_claim_rule():
    x = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    assert x["mean"] == 3.0 and 1.0 < x["lo"] < 3.0 < x["hi"] < 5.0 and x["n"] == 5
    assert mean_ci([2.0, 2.0])["lo"] == mean_ci([2.0, 2.0])["hi"] == 2.0
    assert compare(x, mean_ci([0.5]), "above") == "holds"
    assert compare(x, mean_ci([0.5]), "below") == "does not hold"
    assert compare(x, mean_ci([3.1]), "above") == "undecided"
    assert combine(["holds", "holds"]) == "holds" and combine(["holds", "undecided"]) == "undecided"
    assert combine(["holds", "does not hold", "undecided"]) == "does not hold"


TINY = [
    "env.num_envs=2",
    "env.episode_length=5",
    "env.sub_step=0.5",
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
        assert math.isfinite(row["DRL"]["mean"]) and math.isfinite(row["LOS"]["mean"])
        assert row["DRL"]["values"] and f"| {row['reward']} |" in report
    assert [c["claim"][:2] for c in result["claims"]] == ["1.", "1b", "2.", "3.", "4."]
    assert "the tuned LOS's" in result["claims"][0]["claim"] and "the paper's LOS's" in result["claims"][1]["claim"]
    for row in result["table1"]:  # the tuned LOS, the ratios and the paper's own values, labelled
        positive = {los for los in ("LOS, tuned", "LOS") if row[los]["mean"] > 0}  # 30 s: a LOS may score 0
        assert set(row["ratio"]) >= positive
        for los in positive:
            assert row["ratio"][los] == pytest.approx(row["DRL"]["mean"] / row[los]["mean"])
        assert row["paper"]["ratio"] == pytest.approx(row["paper"]["DRL"] / row["paper"]["LOS"])
    assert "| the paper: DRL | the paper: LOS | the paper: DRL/LOS |" in report
    assert "| 622 | 598 | 1.04 |" in report and "the paper's values (DRL vs LOS)" in report
    assert all(c["verdict"] in ("holds", "does not hold", "undecided") for c in result["claims"])
    assert "## The paper's claims, checked" in report and "Rule: a claim" in report
    for fig in result["figures"].values():
        assert fig.stat().st_size > 10_000 and f"({fig.name})" in report and fig.with_suffix(".pdf").is_file()
    for name in ("scenario_A.rrd", "scenario_B.rrd", "metrics.json", "claims.json"):
        assert (tmp_path / name).stat().st_size > 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert {"LOS", "ILOS", "LOS, tuned", "ILOS, tuned", "LOS, SIMmariner loop", "DRL (gaussian) + SSE"} <= metrics[
        "scenario_A"
    ].keys()
    assert "DRL (gaussian, random current) + SSE" in metrics["scenario_B"]
    assert json.loads((tmp_path / "claims.json").read_text())["rule"].startswith("a claim that")


def _another_seed(run: Path, root: Path, seed: int) -> Path:
    """A copy of a run that reads as another training seed of its variant."""
    copy = root / f"{run.name}_seed{seed}"
    shutil.copytree(run, copy)
    config = copy / "config_resolved.yaml"
    text = config.read_text()
    assert "  seed: 0\n" in text
    config.write_text(text.replace("  seed: 0\n", f"  seed: {seed}\n", 1))
    return copy


def test_added_seeds_show_the_verdicts_before_and_after(tiny_runs, tmp_path):
    """Claims decided on every seed, and on the first seeds alone: the report says which moved."""
    boundary, gaussian = tiny_runs[0], tiny_runs[2]
    runs = {
        "boundary": [boundary, _another_seed(boundary, tmp_path, 5)],
        "gaussian": [gaussian, _another_seed(gaussian, tmp_path, 5)],
    }
    short = ScenarioConfig(waypoints=SMALL_A.waypoints, start=SMALL_A.start, duration=20)
    cfg = EvaluateConfig(scenario_a=short, scenario_b=short, compile=False, rerun=False, sub_step=0.5)
    result = evaluate_groups(cfg, make_groups(runs), tmp_path / "out", first_seeds=[0])
    first = result["claims_first_seeds"]
    assert first["seeds"] == [0]
    every = {c["claim"]: c for c in result["claims"]}
    for claim in first["claims"]:
        for before, after in zip(claim["parts"], every[claim["claim"]]["parts"], strict=True):
            assert (len(before["x"]["values"]), len(after["x"]["values"])) == (1, 2)  # NaN-safe: not "n"
            assert before["x"]["values"] == after["x"]["values"][:1] or math.isnan(before["x"]["values"][0])
    report = write_report_for(cfg, result, tmp_path / "out").read_text()
    assert (
        "### Verdicts on seeds [0] alone and on every seed" in report and "| boundary: DRL above LOS, tuned" in report
    )


def test_study_seeds_and_variants():
    main = ReproduceConfig()
    assert main.seeds_of("boundary_rudder") == list(range(10)) and main.seeds_of("gaussian") == list(range(10))
    assert main.seeds_of("gaussian_rudder") == [0, 1, 2, 3, 4] and main.seeds_of("paper_ddpg") == [0, 1, 2, 3, 4]
    assert ReproduceConfig(more_seeds=False).seeds_of("boundary") == [0, 1, 2, 3, 4]
    assert ReproduceConfig(extra_seeds={"boundary": [5, 6]}).seeds_of("boundary") == [0, 1, 2, 3, 4, 5, 6]
    assert ReproduceConfig(only=["gaussian_rudder"]).extra_seeds == {}
    with pytest.raises(ValueError, match=r"extra_seeds names no variant of study=main .*\['gausian'\]"):
        ReproduceConfig(extra_seeds={"gausian": [5]})
    with pytest.raises(ValueError, match=r"extra_seeds\.boundary must not repeat seeds"):
        ReproduceConfig(extra_seeds={"boundary": [4, 5]})
    rudder = ReproduceConfig(study="rudder")
    assert rudder.extra_seeds == {}
    command = {k: v for k, v in rudder.variants.items() if k.endswith("_command")}
    assert list(command) == [f"boundary_c{c:g}_command" for c in (0, 0.003, 0.01, 0.03)]
    assert all(
        "reward.rudder_rate_on=command" in v and "env.observe_previous_action=true" in v for v in command.values()
    )
    # the studies share one train root: a name both use must mean the same training (it would be refused)
    shared = rudder.variants.keys() & main.variants.keys()
    assert all(rudder.variants[name] == main.variants[name] for name in shared), shared
    assert "agent=ddpg" in main.variants["boundary"] and "agent=paper_nstep" in rudder.variants["boundary_c0"]


def test_two_runs_of_one_variant_stay_two_controllers(tiny_runs, tmp_path):
    runs = [str(tiny_runs[0]), str(tiny_runs[0])]
    cfg = EvaluateConfig(runs=runs, compile=False)
    with pytest.raises(ValueError, match="listed twice"):
        evaluate_runs(cfg, tmp_path)
    copy = tmp_path / "boundary_again"
    shutil.copytree(tiny_runs[0], copy)
    labels = [load_policy(r).name for r in (tiny_runs[0], copy)]
    assert labels == ["boundary", "boundary"]
    short = ScenarioConfig(waypoints=SMALL_A.waypoints, start=SMALL_A.start, duration=5)
    cfg = EvaluateConfig(
        runs=[str(tiny_runs[0]), str(copy)], scenario_a=short, scenario_b=short, sub_step=0.5, compile=False
    )
    cfg.rerun = False
    names = set(evaluate_runs(cfg, tmp_path / "out")["results"]["A"])
    assert {f"DRL (boundary, {tiny_runs[0].name})", "DRL (boundary, boundary_again)"} <= names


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


def test_reproduce_skips_finished_trainings_and_refuses_other_settings(tmp_path):
    tiny = ",".join(f'"{o}"' for o in [*TINY, "logger=none"])
    base = [
        sys.executable,
        str(ROOT / "pipelines" / "reproduce.py"),
        "seeds=[3]",
        "more_seeds=false",  # not study=main's seeds 5-9 of boundary
        "only=[boundary]",
        f"train_root={tmp_path / 'train'}",
        f"hydra.run.dir={tmp_path / 'out'}",
        "train_only=true",
    ]
    first = subprocess.run([*base, f"train_overrides=[{tiny}]"], capture_output=True, text=True, cwd=ROOT, check=False)
    assert first.returncode == 0, first.stderr[-2000:]
    assert "boundary seed 3: " in first.stdout and (tmp_path / "train/boundary/seed_3/final_metrics.json").is_file()
    assert sorted(p.name for p in (tmp_path / "train/boundary").iterdir()) == ["seed_3"]  # more_seeds=false
    # run again, in this process: the finished training is skipped; other settings for it are refused
    reproduce = runpy.run_path(str(ROOT / "pipelines" / "reproduce.py"))
    run_dir = tmp_path / "train/boundary/seed_3"
    settings = {"seeds": [3], "more_seeds": False, "only": ["boundary"], "train_root": str(tmp_path / "train")}
    same = ReproduceConfig(**settings, train_overrides=[*TINY, "logger=none"])
    other = ReproduceConfig(**settings, train_overrides=[*TINY, "logger=none", "agent.gamma=0.5"])
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        reproduce["check_overrides"](same, {("boundary", 3): run_dir})
        with pytest.raises(SystemExit, match="pass another train_root"):
            reproduce["check_overrides"](other, {("boundary", 3): run_dir})
    assert reproduce["run_training"](reproduce["training_overrides"](same, "boundary", 3), run_dir) == "done before"
    with pytest.raises(ValueError, match=r"only names no variant of study=main .*boundry"):  # checked on composing
        ReproduceConfig(only=["boundry"])


def test_play_runs_a_saved_actor_beside_los(tiny_runs):
    run = tiny_runs[0]
    cmd = [sys.executable, str(ROOT / "pipelines" / "play.py"), f"run={run}", "actor=best", "ships=2", "compile=false"]
    done = subprocess.run([*cmd, "animation=gif"], capture_output=True, text=True, cwd=ROOT, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "DRL (best)" in done.stdout and "LOS" in done.stdout
    metrics = json.loads((run / "play" / "best_seed2018.json").read_text())
    assert set(metrics) == {"DRL (best)", "LOS, tuned", "LOS, paper"}
    assert (run / "play" / "best_seed2018.rrd").stat().st_size > 1000
    assert (run / "play" / "best_seed2018.png").stat().st_size > 5_000
    from PIL import Image

    with Image.open(run / "play" / "best_seed2018.gif") as gif:  # one frame per 10 s: t = 0 of the 5 s episode
        assert gif.n_frames == 1 and gif.size[0] >= 400
    # the CLI's config is its schema's object (OmegaConf.to_object(PlayConfig)), which checks each value
    play_config = runpy.run_path(str(ROOT / "pipelines" / "play.py"))["PlayConfig"]
    with pytest.raises(ValueError, match=r"actor must be one of \['final', 'best'\], got 'worst'"):
        play_config(run=str(run), actor="worst")
    with pytest.raises(ValueError, match=r"animation must be one of none, gif, mp4, got 'avi'"):
        play_config(run=str(run), animation="avi")


def test_damaged_run_files_are_named(tiny_runs, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_runs[0], run)
    (run / "config_resolved.yaml").write_text("")
    with pytest.raises(ValueError, match=r"config_resolved\.yaml is not a training run's resolved config"):
        load_policy(run)
    shutil.copy(tiny_runs[0] / "config_resolved.yaml", run / "config_resolved.yaml")
    actor = run / "actor" / "actor.pt2"
    actor.write_bytes(actor.read_bytes()[:300])
    with pytest.raises(ValueError, match=r"actor\.pt2 is not a loadable exported actor"):
        load_policy(run)


def test_a_scenario_in_wind_puts_every_ship_in_the_same_steady_wind():
    """scenario.wind_speed: a steady wind towards wind_direction_deg for every ship, which a
    controller meets as a push it must steer against (LOS's settled cross-track error grows)."""
    calm = ScenarioConfig(waypoints=[[0.0, 0.0], [8000.0, 0.0]], start=[0.0, 0.0, 0.0], duration=300.0)
    windy = ScenarioConfig(**{**vars(calm), "wind_speed": 25.0, "wind_direction_deg": 270.0})
    rolls = {}
    for name, scenario in (("calm", calm), ("windy", windy)):
        env = scenario_env(scenario, reward_config(0.0), num_envs=2, sub_step=0.5)
        rolls[name] = run_scenario(env, scenario, los_policy())
    wind = rolls["windy"]["wind"]
    assert torch.equal(wind["V_w"], torch.full_like(wind["V_w"], 25.0))
    torch.testing.assert_close(wind["beta_w"], torch.full_like(wind["beta_w"], math.radians(270.0)))
    assert "wind" not in rolls["calm"].keys()  # noqa: SIM118 (a TensorDict has no __contains__)
    late = slice(200, None)
    assert rolls["windy"]["next", "y_e"][:, late].mean() < rolls["calm"]["next", "y_e"][:, late].mean() - 0.5
    with pytest.raises(ValueError, match=r"scenario.wind_speed must be finite and >= 0 m/s, got -3.0"):
        ScenarioConfig(waypoints=[[0.0, 0.0], [1.0, 0.0]], wind_speed=-3.0)


def test_a_scenario_in_a_sea_puts_every_ship_in_the_same_sea():
    """scenario.wave_height: one JONSWAP sea (height, period, direction, phases from wave_seed) for every
    ship, so the ships of a scenario sail alike; another seed is another sea of the same spectrum."""
    calm = ScenarioConfig(waypoints=[[0.0, 0.0], [8000.0, 0.0]], start=[0.0, 0.0, 0.0], duration=30.0)
    rough = ScenarioConfig(**{**vars(calm), "wave_height": 3.0, "wave_period": 8.0, "wave_direction_deg": 90.0})
    env = scenario_env(rough, reward_config(0.0), num_envs=2, sub_step=0.5)
    roll = run_scenario(env, rough, los_policy())
    sea = roll["waves"]
    assert torch.equal(sea["Hs"], torch.full_like(sea["Hs"], 3.0)) and torch.equal(sea["phase"][0], sea["phase"][1])
    torch.testing.assert_close(sea["beta_wave"], torch.full_like(sea["beta_wave"], math.radians(90.0)))
    torch.testing.assert_close(roll["next", "measured", "y_e"][0], roll["next", "measured", "y_e"][1])
    other = ScenarioConfig(**{**vars(rough), "wave_seed": 1})
    assert not torch.equal(run_scenario(env, other, los_policy())["waves", "phase"][0, 0], sea["phase"][0, 0])
    assert "waves" not in run_scenario(scenario_env(calm, reward_config(0.0)), calm, los_policy()).keys()  # noqa: SIM118
    for key, value, match in (("wave_height", -1.0, ">= 0 m"), ("wave_period", 0.0, "> 0 s")):
        with pytest.raises(ValueError, match=rf"scenario.{key} must be finite and {match}, got {value}"):
            ScenarioConfig(waypoints=[[0.0, 0.0], [1.0, 0.0]], **{key: value})
