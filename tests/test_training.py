"""The Hydra-configured DDPG pipeline: composition, tiny trainings, resume, failures, sweeps."""

from __future__ import annotations

import csv
import io
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from tensordict import TensorDict
from torchrl.objectives import SoftUpdate

from vessel_env.study.recording import evaluation_recorder
from vessel_env.task.config import VESSEL_TASKS
from vessel_env.training import trainer as trainer_module
from vessel_env.training.builders import (
    REPLAY_KEYS,
    activation_class,
    actor_backbone,
    ddpg_objective,
    make_agent,
    make_env,
    make_multistep,
    make_replay_buffer,
)
from vessel_env.training.checkpoint import load_actor, save_atomic
from vessel_env.training.config import Config, register_configs, to_config
from vessel_env.training.overrides import CompiledReLU, FusedSoftUpdate, NStepTargets
from vessel_env.training.run import Progress, RunDirLock, TrainingInterrupted, resume_source
from vessel_env.training.sweep import summarize_sweep
from vessel_env.training.trainer import train

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
# a tiny but complete run: 2 ships, 6 s episodes, 2 iterations, eager physics at RK4 steps of 0.5 s
# (the pipeline is under test here; the 0.1 s sub-step is checked against MSS in the physics tests)
TINY = [
    "env.num_envs=2",
    "env.episode_length=6",
    "env.sub_step=0.5",
    "env.compile=false",
    "train.compile_update=false",
    "train.iterations=2",
    "agent.updates_per_frame=0.34",  # 4 updates per 12-frame iteration
    "train.eval_interval=1",
    "train.progress=false",
    "train.buffer_size=1000",
    "eval.num_envs=2",
    "logger.hull_every=2",
]
GROUPS = {
    "env": ["default"],
    "reward": ["boundary", "gaussian"],
    "current": ["none", "fixed", "random", "gauss_markov"],
    "sse": ["off", "integral"],
    "wind": ["none", "constant", "gusty"],
    "agent": ["ddpg", "paper", "paper_nstep"],  # the paper's networks; td3, sac and crossq have their own presets
    "exploration": ["auto", "ou"],
    "train": ["default"],
    "eval": ["default"],
    "logger": ["default", "none"],
    "vessel": ["mariner", "container", "tanker"],
    "path": ["line", "curved", "curved_test"],
    "guidance": ["tuned", "paper"],
}

register_configs()


def compose_cfg(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def read_metrics(run_dir: Path) -> list[dict]:
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(("group", "option"), [(g, o) for g, opts in GROUPS.items() for o in opts])
def test_every_group_option_composes(group, option):
    cfg = to_config(compose_cfg([f"{group}={option}"]))
    assert cfg.agent.actor_hidden == [400, 300] and cfg.agent.critic_hidden == [400, 300]
    rates = (cfg.agent.actor_lr, cfg.agent.critic_lr, cfg.agent.tau)
    paper = group == "agent" and option in ("paper", "paper_nstep")
    assert rates == ((1e-4, 1e-3, 1e-3) if paper else (8.24e-4, 6.70e-4, 0.0347))
    assert cfg.agent.batch_size == 64
    task = VESSEL_TASKS[cfg.vessel.name.value]  # the vessel's task: 0.99 but on the tanker (test_tasks.py)
    assert (cfg.env.episode_length, cfg.agent.gamma) == (task.episode_length, task.gamma)
    assert cfg.train.iterations == task.budget(cfg.env.path)  # and its budget on this path kind
    assert cfg.env.observe_path_preview == (option == "curved")  # a curved path observes the path ahead


def test_the_budget_is_the_tasks_unless_set():
    """train.iterations left unset is the task's budget by vessel and path kind: 12 iterations, 18 on the
    Mariner's curved paths and 36 on the tanker's; a value given wins; the resolved number is what a run
    records."""
    budgets = {
        (vessel, path): to_config(compose_cfg([f"vessel={vessel}", f"path={path}"])).train.iterations
        for vessel in ("mariner", "container", "tanker")
        for path in ("line", "curved")
    }
    curved = {("mariner", "curved"): 18, ("tanker", "curved"): 36}
    assert budgets == {k: curved.get(k, 12) for k in budgets}
    assert to_config(compose_cfg(["vessel=tanker", "path=curved", "train.iterations=3"])).train.iterations == 3
    assert Config().train.iterations == VESSEL_TASKS["mariner"].iterations  # Python users get it too
    with pytest.raises(ValueError, match=r"train\.iterations"):
        to_config(compose_cfg(["train.iterations=0"]))


def test_group_options_carry_their_values():
    assert to_config(compose_cfg(["reward=boundary"])).reward.b == 10.0
    gaussian = to_config(compose_cfg(["reward=gaussian"])).reward
    assert (gaussian.kind.value, gaussian.a, gaussian.sigma, gaussian.c_delta_dot) == ("gaussian", 1.0, 10.0, 0.0)
    paper = to_config(compose_cfg(["agent=paper"])).agent
    assert (paper.n_steps, paper.preactivation_penalty, paper.updates_per_frame) == (1, 0.0, 1.0)
    fixed = to_config(compose_cfg(["current=fixed"])).current
    assert (fixed.speed, fixed.direction_deg) == (0.9, 45.0)
    assert to_config(compose_cfg(["sse=integral"])).sse.enabled


@pytest.mark.parametrize(
    ("override", "error", "match"),
    [
        ("reward.sigma=-1", ValueError, "reward.sigma must be > 0"),
        ("reward.b=0", ValueError, "reward.b must be > 0"),
        ("agent.actor_lr=0", ValueError, "agent.actor_lr must be > 0"),
        ("agent.critic_lr=-0.1", ValueError, "agent.critic_lr must be > 0"),
        ("reward.sigma=inf", ValueError, "reward.sigma must be finite, got inf"),
        ("sse.k_i=inf", ValueError, "sse.k_i must be finite"),
        ("current.direction_deg=nan", ValueError, "current.direction_deg must be finite, got nan"),
        ("env.U0=inf", ValueError, "env.U0 must be finite"),
        ("env.episode_length=inf", ValueError, "env.episode_length must be finite"),
        ("agent.actor_lr=inf", ValueError, "agent.actor_lr must be finite"),
        ("agent.observation_scale=[50,5,1,0.01,1,inf]", ValueError, "agent.observation_scale must be finite"),
        ("agent.updates_per_frame=-1", ValueError, "agent.updates_per_frame must be >= 0"),
        ("exploration.annealing_frames=0", ValueError, "exploration.annealing_frames must be >= 1"),
        ("logger.backend=visdom", ValueError, "logger.backend must be one of"),
        ("train.seed=-1", ValueError, r"train.seed must be in \[0, 2\*\*63\), got -1"),
        ("train.device=cuda:abc", ValueError, r"train.device must be cpu, cuda or cuda:<index>, got 'cuda:abc'"),
        ("train.device=tpu", ValueError, r"train.device must be cpu, cuda or cuda:<index>, got 'tpu'"),
        ("current=fixed current.speed=50", ValueError, "current.speed must be below the ship's speed env.U0"),
        ("current=random current.speed_max=8", ValueError, "current.speed_max must be below the ship's speed"),
        ("vessel=tanker env.U0=9", ValueError, "env.U0 is the Mariner's speed"),
        ("vessel=tanker vessel.water_depth=15", ValueError, "vessel.water_depth must be at least 18.5 m"),
        ("vessel=container current=fixed current.speed=8.5", ValueError, "the vessel's nominal speed"),
        ("path=curved env.path.turn_radius=5000", ValueError, "path.leg_length_min must hold two arcs"),
        ("current=tidal", ConfigCompositionException, "tidal"),
        ("reward.kind=square", ConfigCompositionException, "reward.kind=square"),
        ("reward.b=wide", ConfigCompositionException, "reward.b=wide"),
        ("reward.rudder_rate_on=cmd", ConfigCompositionException, "reward.rudder_rate_on=cmd"),
        ("guidance.lookahead_lengths=0", ValueError, r"guidance\.lookahead_lengths must be finite and > 0"),
        ("guidance=paper guidance.omega_n=-0.05", ValueError, r"guidance\.omega_n must be finite and > 0"),
        ("guidance.ilos_kappa=-1", ValueError, r"guidance\.ilos_kappa must be finite and >= 0"),
        ("guidance=best", ConfigCompositionException, "best"),
        ("+reward.width=3", KeyError, r"unknown config key\(s\): reward\.width"),
        ("reward.wdth=3", ConfigCompositionException, "wdth"),
    ],
)
def test_bad_override_fails_before_training(override, error, match, tmp_path, monkeypatch):
    def no_env(*args, **kwargs):
        raise AssertionError("an env was built despite a bad config")

    monkeypatch.setattr(trainer_module, "make_env", no_env)
    with pytest.raises(error, match=match):
        train(compose_cfg([*TINY, *override.split()]), output_dir=tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


def test_bad_resume_dir_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"train\.resume=.*no checkpoint"):
        train(compose_cfg([*TINY, f"train.resume={tmp_path / 'nope'}"]), output_dir=tmp_path / "run")


def _agent_on_rollout(overrides=(), steps: int = 4):
    """The TINY config's agent (seed 0), with a rollout of its actor of `steps` steps (Q filled in)."""
    cfg = to_config(compose_cfg([*TINY, *overrides]))
    env = make_env(cfg)
    torch.manual_seed(0)
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
    with torch.no_grad():
        td = agent.critic(env.rollout(steps, agent.actor))
    return cfg, agent, td.reshape(-1)


def test_objective_uses_only_the_loss_terms():
    """DDPGLoss's pred_value carries a gradient: summing every key would add sum(Q) to the critic."""
    _, agent, batch = _agent_on_rollout()
    loss = agent.loss

    def critic_grad(objective_fn):
        loss.zero_grad()
        out = loss(batch)
        objective_fn(out).backward()
        return torch.cat([p.grad.flatten() for p in loss.value_network_params.values(True, True) if p.grad is not None])

    ours = critic_grad(ddpg_objective)
    value_only = critic_grad(lambda out: out["loss_value"])
    naive = critic_grad(lambda out: sum(v.sum() for k, v in out.items() if v.requires_grad))
    torch.testing.assert_close(ours, value_only)  # the actor loss leaves the critic untouched
    assert not torch.allclose(naive, value_only)  # the trap this guards against


@pytest.mark.parametrize("agent_name", ["ddpg", "td3"])
def test_preactivation_penalty_is_read_off_the_actor_loss_forward(agent_name):
    """loss_preactivation = c * mean(pre-tanh^2) of the online actor; c = 0 is DDPGLoss's (TD3Loss's) output."""
    outputs, grads = {}, {}
    for penalty in (0.0, 0.5):
        _, agent, batch = _agent_on_rollout([f"agent={agent_name}", f"agent.preactivation_penalty={penalty}"])
        actor, loss = agent.actor, agent.loss
        out = loss(batch)
        outputs[penalty] = out
        ddpg_objective(out).backward()
        grads[penalty] = [p.grad.clone() for p in loss.actor_network_params.values(True, True) if p.grad is not None]
        if penalty:
            pre_tanh = actor_backbone(actor)(batch["observation"])
            torch.testing.assert_close(out["loss_preactivation"], penalty * pre_tanh.pow(2).mean())
    assert "loss_preactivation" not in outputs[0.0]
    torch.testing.assert_close(outputs[0.5]["loss_actor"], outputs[0.0]["loss_actor"])  # -Q, unchanged
    assert not torch.allclose(grads[0.5][0], grads[0.0][0])  # and the penalty reaches the actor


# every stationary current with every reward and SSE in calm water and air; the drifting current in gusts
# and a sea once
CALM = "wind=none waves=none"
COMBOS = [
    *((*combo, CALM) for combo in itertools.product(GROUPS["reward"], ["none", "fixed", "random"], GROUPS["sse"])),
    ("gaussian", "gauss_markov", "integral", "wind=gusty waves=jonswap"),
]


@pytest.mark.parametrize(("reward", "current", "sse", "weather"), COMBOS)
def test_tiny_training_writes_every_output(reward, current, sse, weather, tmp_path):
    cfg = to_config(compose_cfg([*TINY, f"reward={reward}", f"current={current}", f"sse={sse}", *weather.split()]))
    final = train(cfg, output_dir=tmp_path, on_evaluate=evaluation_recorder(cfg))  # as pipelines/train.py
    assert (tmp_path / "checkpoints" / "last.pt").is_file()
    assert (tmp_path / "config_resolved.yaml").read_text().count(f"kind: {reward}") == 1
    rows = read_metrics(tmp_path)
    assert [r["kind"] for r in rows] == ["los", "los_paper", "train", "eval", "train", "eval"]  # the tuned bar first
    assert int(rows[-1]["updates"]) == 8 and int(rows[-1]["frames"]) == 2 * 2 * 6
    evals = [float(r["return"]) for r in rows if r["kind"] == "eval"]
    assert final["best_return"] == max(evals) and final["los_return"] == float(rows[0]["return"])
    assert (tmp_path / "actor_best" / "actor.pt2").is_file()
    assert sorted(p.name for p in (tmp_path / "recordings").glob("*.rrd")) == ["eval_00001.rrd", "eval_00002.rrd"]
    assert (tmp_path / "recordings" / "eval_00002.rrd").stat().st_size > 1000
    assert json.loads((tmp_path / "final_metrics.json").read_text())["return"] == pytest.approx(final["return"])
    assert (tmp_path / "actor" / "actor.pt2").is_file()
    log = (tmp_path / "train.log").read_text()
    assert final["los_paper_return"] == float(rows[1]["return"])
    assert "iteration 2/2" in log and "LOS, tuned return" in log and "finished: final evaluation" in log


def test_logging_can_be_switched_off(tmp_path):
    cfg = to_config(compose_cfg([*TINY, "logger=none"]))
    assert evaluation_recorder(cfg) is None
    train(cfg, output_dir=tmp_path, on_evaluate=evaluation_recorder(cfg))
    assert not (tmp_path / "recordings").exists()


def test_exported_actor_loads_standalone_and_matches(tmp_path):
    cfg = compose_cfg(TINY)
    train(cfg, output_dir=tmp_path)
    code = (
        "import json, sys, torch\n"
        f"p = {str(tmp_path / 'actor')!r}\n"
        "pol = torch.export.load(p + '/actor.pt2').module()\n"
        "meta = json.load(open(p + '/actor.json'))\n"
        "obs = torch.tensor([[20.0, 1.0, 0.1, 0.001, 0.0, 0.0]])\n"
        "print(float(pol(obs)), meta['output']['unit'], meta['input']['fields'][0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    value, unit, first = out.stdout.split()
    assert unit == "rad" and first == "y_e" and abs(float(value)) <= 0.6982
    # it names no path of the machine that exported it (the tracing's source lines are dropped)
    assert str(ROOT).encode() not in (tmp_path / "actor" / "actor.pt2").read_bytes()

    # and it equals the trained actor restored from the checkpoint
    ckpt = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    typed = to_config(cfg)
    env = make_env(typed)
    actor, _, loss, *_ = make_agent(typed, env.action_spec_unbatched, env.fake_tensordict())
    loss.load_state_dict(ckpt["loss"])
    obs = torch.tensor([[20.0, 1.0, 0.1, 0.001, 0.0, 0.0]])
    with loss.actor_network_params.to_module(actor):
        expected = actor(env.fake_tensordict()[:1].set("observation", obs))["action"]
    assert float(value) == pytest.approx(float(expected), abs=1e-6)


def test_resumed_run_reproduces_uninterrupted_metrics(tmp_path, monkeypatch):
    # a fixed annealing length: by default the noise anneals over the run's own frames, so a run
    # stopped at 2 iterations would have annealed twice as fast as the 4-iteration one
    overrides = [
        *TINY,
        "train.iterations=4",
        "train.checkpoint_interval=1",
        "train.eval_interval=2",
        "current=random",
        "exploration.annealing_frames=100",
    ]
    drawn = []  # the evaluations in the rows at each drawing of the learning curve
    plot = trainer_module.plot_learning_curve
    monkeypatch.setattr(
        trainer_module, "plot_learning_curve", lambda rows, p: drawn.append(sum(r["kind"] == "eval" for r in rows))
    )
    train(compose_cfg(overrides), output_dir=tmp_path / "full")
    assert drawn == [1, 2]  # checkpoints at every iteration, a drawing only after each new evaluation
    monkeypatch.setattr(trainer_module, "plot_learning_curve", plot)
    first = [o if not o.startswith("train.iterations") else "train.iterations=2" for o in overrides]
    train(compose_cfg(first), output_dir=tmp_path / "half")
    shutil.copytree(tmp_path / "half", tmp_path / "requeued")
    train(compose_cfg([*overrides, f"train.resume={tmp_path / 'half'}"]), output_dir=tmp_path / "resumed")
    # train.resume=auto continues the run's own directory; a requeued SLURM job does so unasked
    train(compose_cfg([*overrides, "train.resume=auto"]), output_dir=tmp_path / "half")
    monkeypatch.setenv("SLURM_RESTART_COUNT", "1")
    train(compose_cfg(overrides), output_dir=tmp_path / "requeued")
    full = read_metrics(tmp_path / "full")
    assert len(full) == 8  # los, los_paper, 4 x train, 2 x eval
    for name in ("resumed", "half", "requeued"):
        resumed = read_metrics(tmp_path / name)
        assert len(resumed) == len(full), name
        for a, b in zip(full, resumed, strict=True):
            assert {**a, "wall_time_s": 0} == {**b, "wall_time_s": 0}, name


def test_stop_above_los_ends_the_run_at_its_first_evaluation_above_the_bar(tmp_path, monkeypatch):
    los_bar = trainer_module._los_bar
    monkeypatch.setattr(trainer_module, "_los_bar", lambda *args: los_bar(*args) * 0.0 - 1e9)  # any return beats it
    overrides = [*TINY, "train.iterations=4", "train.eval_interval=2", "train.checkpoint_interval=5"]
    final = train(compose_cfg([*overrides, "train.stop_above_los=true"]), output_dir=tmp_path / "run")
    assert final["iteration"] == 2 and 0 <= final["beats_los_wall_time_s"] <= final["wall_time_s"]
    assert [r["kind"] for r in read_metrics(tmp_path / "run")][-2:] == ["train", "eval"]
    assert (tmp_path / "run" / "actor" / "actor.pt2").is_file()  # exported, with a checkpoint to go on from
    assert torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=False)["counters"]["iteration"] == 2
    resume = [*overrides, f"train.resume={tmp_path / 'run'}"]
    with pytest.raises(ValueError, match=r"train.stop_above_los=true but the resumed run beat LOS"):
        train(compose_cfg([*resume, "train.stop_above_los=true"]), output_dir=tmp_path / "again")
    assert train(compose_cfg(resume), output_dir=tmp_path / "on")["iteration"] == 4  # trains on when asked


def test_resume_auto_starts_a_run_without_a_checkpoint(tmp_path, monkeypatch):
    monkeypatch.delenv("SLURM_RESTART_COUNT", raising=False)
    assert resume_source("auto", tmp_path) is None and resume_source(None, tmp_path) is None
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "last.pt").write_bytes(b"")
    assert resume_source("auto", tmp_path) == str(tmp_path) and resume_source(None, tmp_path) is None
    monkeypatch.setenv("SLURM_RESTART_COUNT", "2")  # a requeued job continues its own directory
    assert resume_source(None, tmp_path) == str(tmp_path)
    assert resume_source("elsewhere", tmp_path) == "elsewhere"


def test_update_draws_a_fresh_replay_batch_for_every_update():
    """Batches are drawn SAMPLE_CHUNK updates at a time; each update still gets its own batch."""
    cfg, agent, transitions = _agent_on_rollout(["agent.batch_size=8"], steps=6)
    buffer = make_replay_buffer(100, "cpu", torch.Generator().manual_seed(0))
    buffer.extend(transitions.select(*REPLAY_KEYS))
    seen = []

    def recording_loss(batch):
        seen.append(batch["observation"].clone())
        return agent.loss(batch)

    n = 2 * trainer_module.SAMPLE_CHUNK + 3
    progress = Progress(iteration=1)
    out = trainer_module._update(recording_loss, agent, buffer, n, cfg, progress)
    assert progress.updates == n and len(seen) == n and set(out) == {"loss_actor", "loss_value", "q_mean"}
    assert all(b.shape == (8, 6) for b in seen)
    stacked = torch.stack(seen)
    assert all(not torch.equal(stacked[i], stacked[i + 1]) for i in range(n - 1))
    # every stored transition is reachable: 12 transitions, 1624 draws
    assert torch.unique(stacked.reshape(-1, 6), dim=0).shape[0] == 12


def test_non_finite_loss_stops_and_keeps_last_checkpoint(tmp_path, monkeypatch):
    monkeypatch.setattr(trainer_module, "ddpg_objective", lambda td: td["loss_value"] * float("nan"))
    with pytest.raises(FloatingPointError, match=r"non-finite loss at update 1 .*last good checkpoint is kept"):
        train(compose_cfg(TINY), output_dir=tmp_path)
    ckpt = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    assert ckpt["counters"]["updates"] == 0


def test_an_immediate_interrupt_keeps_the_last_consistent_checkpoint(tmp_path, monkeypatch):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module, "_update", interrupt)
    with pytest.raises(KeyboardInterrupt):
        train(compose_cfg(TINY), output_dir=tmp_path)
    # the checkpoint after the LOS reference, not a half-updated snapshot of iteration 1
    assert torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["counters"]["iteration"] == 0
    assert (tmp_path / "metrics.csv").read_text().startswith("kind,iteration")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_at_an_iteration_boundary_and_the_run_resumes(sig, tmp_path):
    run = tmp_path / "run"
    args = [*TINY, "train.iterations=400", "train.eval_interval=1000", "logger=none", f"hydra.run.dir={run}"]
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "pipelines" / "train.py"), *args],
        cwd=ROOT,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    # the signal goes after the third iteration: under load (the suite beside other jobs) a start with its
    # compiling can take minutes, and a signal sent before the handler is installed kills the process
    metrics = run / "metrics.csv"

    def train_rows() -> int:
        return metrics.read_text().count("\ntrain,") if metrics.is_file() else 0

    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and train_rows() < 3 and proc.poll() is None:
        time.sleep(0.2)
    if train_rows() < 3:
        proc.kill()
        out = proc.communicate()[0]
        pytest.fail(f"the run wrote {train_rows()} train rows in 600 s (exit {proc.returncode}): {out[-2000:]}")
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, out[-2000:]
    assert "continue with:" in out and "train.resume=" in out
    ckpt = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    rows = read_metrics(run)
    stopped = ckpt["counters"]["iteration"]
    assert 3 <= stopped < 400 and stopped == sum(r["kind"] == "train" for r in rows)
    assert ckpt["counters"]["updates"] == 4 * stopped  # every counted iteration made its updates
    resumed = train(
        compose_cfg([*TINY, f"train.iterations={stopped + 2}", "logger=none", f"train.resume={run}"]),
        output_dir=tmp_path / "resumed",
    )
    assert resumed["iteration"] == stopped + 2


def _run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "pipelines" / "train.py"), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


@pytest.mark.slow
def test_cli_run_and_bad_override(tmp_path):
    ok = _run_cli([*TINY, f"hydra.run.dir={tmp_path / 'run'}"], ROOT)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert "outputs in" in ok.stdout and (tmp_path / "run" / "actor" / "actor.pt2").is_file()
    bad = _run_cli([*TINY, "reward.sigma=-5", f"hydra.run.dir={tmp_path / 'bad'}"], ROOT)
    assert bad.returncode != 0 and "reward.sigma must be > 0 m, got -5" in bad.stderr
    assert not (tmp_path / "bad").exists()  # a run that failed validation leaves no directory


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_multirun_sweep_leaves_a_summary(tmp_path, launcher):
    sweep = tmp_path / "sweep"
    args = ["-m", *TINY, "reward=gaussian", f"hydra/launcher={launcher}", f"hydra.sweep.dir={sweep}"]
    if launcher == "submitit_local":  # one job, in a process of its own (the two-job table is joblib's below)
        args += ["reward.sigma=5", "reward.c_delta_dot=0", "hydra.launcher.timeout_min=10"]
        jobs, table = [("0", None)], "| job | return | best_return | los_return |"
    else:  # joblib's jobs in the sweep's process (its two worker processes: the pruned search's test)
        args += ["reward.sigma=5,10", "hydra.launcher.n_jobs=1"]
        jobs, table = [("0", "5"), ("1", "10")], "| job | reward.sigma | return | best_return | los_return |"
    result = _run_cli(args, ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    with (sweep / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["job"], r.get("reward.sigma")) for r in rows] == jobs
    assert all(float(r["rms_y_e"]) >= 0 and float(r["los_return"]) > 0 for r in rows)
    summary = (sweep / "summary.md").read_text()
    assert table in summary
    assert "reward=gaussian" in summary.splitlines()[0]  # shared overrides above the table
    assert (sweep / "summary.png").stat().st_size > 5_000


def test_sweep_summary_orders_jobs_as_numbers(tmp_path):
    for job in range(12):
        (tmp_path / str(job) / ".hydra").mkdir(parents=True)
        (tmp_path / str(job) / ".hydra" / "overrides.yaml").write_text(f"- agent.tau={job}\n- reward=gaussian\n")
        final = {"return": float(job), "best_return": float(job), "los_return": 5.0, "wall_time_s": 1.0}
        (tmp_path / str(job) / "final_metrics.json").write_text(json.dumps(final))
    rows = summarize_sweep(tmp_path)
    assert [r["job"] for r in rows] == [str(j) for j in range(12)]
    assert [r["agent.tau"] for r in rows] == [str(j) for j in range(12)] and "reward" not in rows[0]
    assert "not comparable" not in (tmp_path / "summary.md").read_text()


@pytest.mark.parametrize("swept", [["reward.sigma"], ["reward.sigma", "agent.tau"], ["reward.sigma", "train.seed"]])
def test_sweep_plot_and_reward_note(swept, tmp_path):
    values = {"reward.sigma": ["5", "10"], "agent.tau": ["0.001", "0.01"], "train.seed": ["0", "1"]}
    combos = list(itertools.product(*(values[k] for k in swept)))
    for job, combo in enumerate(combos):
        (tmp_path / str(job) / ".hydra").mkdir(parents=True)
        lines = "".join(f"- {k}={v}\n" for k, v in zip(swept, combo, strict=True))
        (tmp_path / str(job) / ".hydra" / "overrides.yaml").write_text(lines)
        final = {"return": 100.0 + job, "best_return": 101.0 + job, "los_return": 50.0, "wall_time_s": 1.0}
        (tmp_path / str(job) / "final_metrics.json").write_text(json.dumps(final))
    rows = summarize_sweep(tmp_path)
    assert len(rows) == len(combos) and (tmp_path / "summary.png").stat().st_size > 5_000
    assert "not comparable" in (tmp_path / "summary.md").read_text()


@pytest.mark.gpu
def test_training_on_cuda(tmp_path):
    final = train(compose_cfg([*TINY, "train.device=cuda"]), output_dir=tmp_path)
    assert final["updates"] == 8


def test_preactivation_penalty_changes_the_actor_update(tmp_path):
    weights = {}
    for penalty in (0.0, 5.0):
        train(compose_cfg([*TINY, f"agent.preactivation_penalty={penalty}"]), output_dir=tmp_path / str(penalty))
        state = torch.load(tmp_path / str(penalty) / "checkpoints" / "last.pt", weights_only=False)["loss"]
        weights[penalty] = {k: v for k, v in state.items() if k.startswith("actor_network_params")}
    assert weights[0.0].keys() == weights[5.0].keys()
    changed = [k for k in weights[0.0] if not torch.equal(weights[0.0][k], weights[5.0][k])]
    assert changed  # same seed, same data: only the penalty differs


def test_compiled_relu_has_relus_values_and_gradients():
    x = torch.tensor([[-2.0, -0.0, 0.0, 1e-30, 3.0], [0.5, -1e-30, 0.0, -4.0, 2.0]])
    grad_out = torch.tensor([[1.0, -2.0, 3.0, -4.0, 5.0], [-6.0, 7.0, -8.0, 9.0, 1.5]])
    grads = {}
    for cls in (torch.nn.ReLU, CompiledReLU):
        xi = x.clone().requires_grad_(True)
        out = cls()(xi)
        out.backward(grad_out)
        torch.testing.assert_close(out, torch.relu(x))
        grads[cls] = xi.grad
    assert torch.equal(grads[torch.nn.ReLU], grads[CompiledReLU])
    assert torch.equal(grads[CompiledReLU], torch.where(x > 0, grad_out, 0.0))
    # without gradients (collection, evaluation) and under tracing (the export) it is plain relu
    with torch.no_grad():
        assert torch.equal(CompiledReLU()(x), torch.relu(x))
    net = torch.nn.Sequential(torch.nn.Linear(5, 3), CompiledReLU())
    traced = torch.jit.trace(net, x)
    graph = str(traced.inlined_graph)
    assert "aten::relu" in graph and "PythonOp" not in graph
    saved = io.BytesIO()
    torch.jit.save(traced, saved)
    saved.seek(0)
    assert torch.equal(torch.jit.load(saved)(x), net(x))
    assert activation_class(True) is CompiledReLU and activation_class(False) is torch.nn.ReLU


def test_fused_soft_update_is_torchrls_soft_update():
    cfg = to_config(compose_cfg(TINY))
    env = make_env(cfg)
    results = []
    for updater_cls in (SoftUpdate, FusedSoftUpdate):
        torch.manual_seed(0)
        loss = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict()).loss
        updater = updater_cls(loss, tau=0.1)
        with torch.no_grad():  # move the online networks away from their targets
            for p in loss.actor_network_params.values(True, True):
                p.add_(1.0)
            for p in loss.value_network_params.values(True, True):
                p.mul_(2.0)
        updater.step()
        updater.step()
        results.append(loss.target_actor_network_params.clone().update(loss.target_value_network_params.clone()))
    torch.testing.assert_close(results[0].to_dict(), results[1].to_dict())


def test_n_step_targets_stop_at_episode_ends_and_carry_termination():
    B, T = 2, 8
    done = torch.zeros(B, T, 1, dtype=torch.bool)
    done[0, 4] = True  # ship 0 terminates at step 4 and starts again
    terminated = done.clone()
    done[:, -1] = True  # both are truncated at the end
    obs = torch.arange(T, dtype=torch.float32).expand(B, T).unsqueeze(-1)
    batch = TensorDict(
        {"observation": obs, "next": {"observation": obs + 1, "reward": torch.ones(B, T, 1), "done": done}},
        [B, T],
    )
    batch["next", "terminated"] = terminated
    out = NStepTargets(gamma=0.5, n_steps=3)(batch)
    assert out["steps_to_next_obs"][0].flatten().tolist() == [3, 3, 3, 2, 1, 3, 2, 1]
    assert out["next", "observation"][0].flatten().tolist() == [3, 4, 5, 5, 5, 8, 8, 8]
    assert out["next", "reward"][0].flatten().tolist() == [1.75, 1.75, 1.75, 1.5, 1.0, 1.75, 1.5, 1.0]
    # windows ending on the terminal step must not bootstrap; truncated windows still do
    assert out["next", "terminated"][0].flatten().tolist() == [False, False, True, True, True, False, False, False]
    assert not out["next", "terminated"][1].any()
    assert out["next", "original_reward"].shape == (B, T, 1)


def test_one_step_is_the_papers_target(tmp_path):
    assert make_multistep(to_config(compose_cfg([*TINY, "agent.n_steps=1"])).agent) is None
    stored = {}
    for n in (1, 3):
        final = train(compose_cfg([*TINY, f"agent.n_steps={n}"]), output_dir=tmp_path / str(n))
        assert final["updates"] == 8
        stored[n] = str(torch.load(tmp_path / str(n) / "checkpoints" / "last.pt", weights_only=False)["replay_buffer"])
    assert "steps_to_next_obs" not in stored[1] and "steps_to_next_obs" in stored[3]


@pytest.mark.slow
def test_compiled_update_trains_like_the_eager_one(tmp_path):
    eager = train(compose_cfg(TINY), output_dir=tmp_path / "eager")
    compiled = train(compose_cfg([*TINY, "train.compile_update=true"]), output_dir=tmp_path / "compiled")
    assert compiled["updates"] == eager["updates"] == 8
    rows = {name: read_metrics(tmp_path / name) for name in ("eager", "compiled")}
    for a, b in zip(rows["eager"], rows["compiled"], strict=True):
        if a["kind"] == "train":  # same seed, same data: the same losses up to kernel rounding
            assert float(b["loss_value"]) == pytest.approx(float(a["loss_value"]), rel=1e-3, abs=1e-6)


@pytest.mark.slow
def test_training_flushes_denormals(tmp_path):
    """train.flush_denormal (default) sets torch's flush-to-zero for the process: denormal floats,
    which slowed the update as training went on, become 0."""
    torch.set_flush_denormal(False)
    assert float(torch.tensor([1e-39]) * 1.0) != 0.0  # a denormal survives without it
    train(compose_cfg(TINY), output_dir=tmp_path)
    assert float(torch.tensor([1e-39]) * 1.0) == 0.0


def test_resume_refuses_a_checkpoint_that_would_run_code(tmp_path):
    """Checkpoints load with weights_only=True: a pickled callable is refused, naming the file."""
    (tmp_path / "checkpoints").mkdir()
    torch.save({"counters": {"iteration": 1}, "payload": print}, tmp_path / "checkpoints" / "last.pt")
    with pytest.raises(ValueError, match=r"checkpoints/last\.pt is not a loadable checkpoint .*weights_only=True"):
        train(compose_cfg([*TINY, f"train.resume={tmp_path}"]), output_dir=tmp_path / "run")


def test_resume_names_a_truncated_checkpoint(tmp_path):
    train(compose_cfg(TINY), output_dir=tmp_path)
    last = tmp_path / "checkpoints" / "last.pt"
    last.write_bytes(last.read_bytes()[:500])
    with pytest.raises(ValueError, match=r"last\.pt is not a loadable checkpoint"):
        train(compose_cfg([*TINY, "train.iterations=3", f"train.resume={tmp_path}"]), output_dir=tmp_path)


def test_updates_follow_updates_per_frame_and_noise_anneals_over_the_run(tmp_path):
    # 2 ships x 6 steps x 3 iterations = 36 frames; 0.5 updates per frame = 6 per iteration
    final = train(
        compose_cfg([*TINY, "train.iterations=3", "agent.updates_per_frame=0.5"]), output_dir=tmp_path / "half"
    )
    assert (final["frames"], final["updates"]) == (36, 18)
    eps = torch.load(tmp_path / "half" / "checkpoints" / "last.pt", weights_only=True)["exploration"]
    eps = next(v for k, v in eps.items() if k.endswith("eps"))
    assert float(eps) == pytest.approx(0.2)  # exploration.eps_end, reached at the run's last frame
    # the paper's ratio: one update per frame (TINY's own updates_per_frame left out: it would win)
    tiny = [o for o in TINY if not o.startswith("agent.updates_per_frame")]
    assert train(compose_cfg([*tiny, "agent=paper"]), output_dir=tmp_path / "paper")["updates"] == 24


def test_observed_rudder_trains_and_exports_seven_inputs(tmp_path):
    cfg = compose_cfg([*TINY, "env.observe_rudder=true"])
    train(cfg, output_dir=tmp_path)
    meta = json.loads((tmp_path / "actor" / "actor.json").read_text())
    assert meta["input"]["shape"] == [-1, 7] and meta["input"]["fields"][-1] == "rudder"
    policy = torch.export.load(tmp_path / "actor" / "actor.pt2").module()
    assert policy(torch.zeros(3, 7)).shape == (3, 1) and policy(torch.zeros(1, 7)).shape == (1, 1)
    with pytest.raises(Exception, match="7"):  # the program's input shape is checked
        policy(torch.zeros(3, 6))


def test_resume_refuses_changed_settings_and_names_them(tmp_path):
    train(compose_cfg(TINY), output_dir=tmp_path / "run")
    resume = f"train.resume={tmp_path / 'run'}"
    with pytest.raises(ValueError, match=r"agent\.gamma: 0\.99 -> 0\.5.*reward\.kind: 'boundary' -> 'gaussian'"):
        train(compose_cfg([*TINY, "reward=gaussian", "agent.gamma=0.5", resume]), output_dir=tmp_path / "bad")
    final = train(compose_cfg([*TINY, "train.iterations=3", "logger=none", resume]), output_dir=tmp_path / "ok")
    assert final["iteration"] == 3


def test_a_second_training_in_the_same_run_dir_is_refused(tmp_path):
    holder = RunDirLock(tmp_path)
    with pytest.raises(RuntimeError, match=f"in use by another training \\(pid {os.getpid()}\\)"):
        train(compose_cfg(TINY), output_dir=tmp_path)
    holder.release()
    assert train(compose_cfg(TINY), output_dir=tmp_path)["iteration"] == 2


def test_torchrl_logger_backend_and_learning_curve(tmp_path):
    train(compose_cfg([*TINY, "logger.backend=csv"]), output_dir=tmp_path)
    assert (tmp_path / "learning_curve.png").stat().st_size > 5_000
    logged = {f"{p.parent.name}/{p.name}" for p in (tmp_path / "logs").rglob("*.csv")}
    assert {"eval/return.csv", "train/loss_value.csv", "los/return.csv"} <= logged, logged


@pytest.mark.parametrize(("script", "phrase"), [("train", "agent=paper"), ("reproduce", "study=rudder")])
def test_app_help_says_what_the_pipeline_does(script, phrase):
    out = subprocess.run(
        [sys.executable, str(ROOT / "pipelines" / f"{script}.py"), "--help"], capture_output=True, text=True, check=True
    ).stdout
    assert phrase in out and "== Config groups (group=option) ==" in out and "powered by Hydra" not in out


def test_an_older_runs_torchscript_actor_still_loads(tmp_path):
    net = torch.nn.Linear(6, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.jit.trace(net, torch.zeros(1, 6)).save(str(tmp_path / "actor.pt"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # loading it warns about nothing
        loaded = load_actor(tmp_path)
    x = torch.randn(4, 6)
    torch.testing.assert_close(loaded(x), net(x))
    with pytest.raises(FileNotFoundError, match=r"actor\.pt2"):
        load_actor(tmp_path / "missing")


def test_a_failed_checkpoint_write_names_the_file_and_keeps_the_previous(tmp_path, monkeypatch):
    path = tmp_path / "checkpoints" / "last.pt"
    save_atomic({"a": torch.zeros(2)}, path)

    def full_disk(obj, f, *args, **kwargs):
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 64 vs 0")

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OSError, match=r"could not write the checkpoint .*last\.pt .*is the disk full"):
        save_atomic({"a": torch.ones(2)}, path)
    monkeypatch.undo()
    assert torch.equal(torch.load(path, weights_only=True)["a"], torch.zeros(2))
    assert not path.with_name("last.pt.tmp").exists()


def test_an_interrupt_inside_the_update_loop_resumes_to_the_uninterrupted_run(tmp_path, monkeypatch):
    overrides = [*TINY, "train.iterations=4", "train.checkpoint_interval=10", "exploration.annealing_frames=100"]
    train(compose_cfg(overrides), output_dir=tmp_path / "full")
    real_update, calls = trainer_module._update, []

    def update_then_sigterm(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # SIGTERM arrives while iteration 2's updates run
            os.kill(os.getpid(), signal.SIGTERM)
        return real_update(*args, **kwargs)

    monkeypatch.setattr(trainer_module, "_update", update_then_sigterm)
    with pytest.raises(TrainingInterrupted, match="SIGTERM: stopped after iteration 2"):
        train(compose_cfg(overrides), output_dir=tmp_path / "cut")
    monkeypatch.setattr(trainer_module, "_update", real_update)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is removed again
    train(compose_cfg([*overrides, f"train.resume={tmp_path / 'cut'}"]), output_dir=tmp_path / "resumed")
    full, resumed = read_metrics(tmp_path / "full"), read_metrics(tmp_path / "resumed")
    for a, b in zip(full, resumed, strict=True):
        a.pop("wall_time_s"), b.pop("wall_time_s")
        assert a == b
