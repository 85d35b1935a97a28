"""Policy transfer between vessels and path kinds: zero-shot, then after a short fine-tuning.

A *target* is "<vessel>:<path>" with vessel in mariner | container | tanker and path in line |
curved (the `path` config group's options). Every trained run is evaluated on every target, on the
same random starts (the training's evaluation: `eval.num_envs` ships drawn with `eval.seed`, the
run's reward and current), beside the vessel's own LOS. Fine-tuning trains `finetune_iterations`
iterations from the run's networks (`train.init_from`) on each target the run was not trained on.

Metrics per (trained-on, evaluated-on): return (the run's reward, summed per ship over the episode,
mean over ships), settled |y_e| (m, mean over each ship's last 200 s), rudder activity (mean |actual
rudder rate|, deg/s), and the fraction of ships that left the corridor.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from tensordict.nn import TensorDictModule

from vessel_env.study.scenarios import load_policy
from vessel_env.task.config import CurrentConfig, EnvConfig, RewardConfig, VesselConfig, VesselName, _require
from vessel_env.task.env import OPTIONAL_OBSERVATIONS
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, los_policy
from vessel_env.task.rollout import episode_metrics, run_episode
from vessel_env.training.config import saved_agent_schema

PATHS = ("line", "curved")
DEFAULT_TARGETS = [f"{v.value}:{p}" for p in PATHS for v in VesselName]
METRICS = {
    "return": "return",
    "steady_abs_y_e": "settled |y_e| (m)",
    "mean_abs_delta_dot": "rudder rate (deg/s)",
    "terminated_fraction": "left corridor",
}


@dataclass
class TransferConfig:
    """pipelines/transfer.py: which runs to transfer, to which targets, and how long to fine-tune."""

    runs: list[str] = field(default_factory=list)  # training run directories
    targets: list[str] = field(default_factory=lambda: list(DEFAULT_TARGETS))  # "<vessel>:<path>"
    finetune: bool = True
    finetune_iterations: int = 5  # iterations of the default run (16 ships x 1000 s each) per target
    eval_num_envs: int = 16
    eval_seed: int = 2018
    # s, each evaluation episode (None: the target vessel's task, VESSEL_TASKS, as its training's)
    eval_episode_length: float | None = None
    # compile the evaluation envs' control step: ~30 s once per vessel x path, then ~10x faster episodes
    compile: bool = True
    # where the fine-tuning runs go (finished ones are skipped, so an interrupted study resumes)
    finetune_root: str = "outputs/transfer/finetune"

    def __post_init__(self) -> None:
        _require(len(self.runs) >= 1, "runs", "needs at least one training run directory", self.runs)
        for target in self.targets:
            parse_target(target)
        _require(self.finetune_iterations >= 1, "finetune_iterations", "must be >= 1", self.finetune_iterations)
        _require(self.eval_num_envs >= 1, "eval_num_envs", "must be >= 1", self.eval_num_envs)
        length = self.eval_episode_length
        _require(
            length is None or (math.isfinite(length) and length > 0),
            "eval_episode_length",
            "must be a finite number of seconds > 0",
            self.eval_episode_length,
        )


def parse_target(target: str) -> tuple[str, str]:
    vessel, _, path = target.partition(":")
    vessels = [v.value for v in VesselName]
    if vessel not in vessels or path not in PATHS:
        raise ValueError(f"targets: {target!r} must be <vessel>:<path> with vessel in {vessels} and path in {PATHS}")
    return vessel, path


def run_target(config: dict) -> str:
    """The "<vessel>:<path>" a run was trained on, from its resolved config."""
    vessel = config.get("vessel", {}).get("name", "mariner")
    return f"{vessel}:{'curved' if float(config['env']['path'].get('turn_radius', 0.0)) > 0 else 'line'}"


def target_env(
    target: str, config: dict, num_envs: int, seed: int, compile: bool = False, episode_length: float | None = None
):
    """The evaluation env of a target for a run: the target's vessel, path and task (start distribution,
    corridor and, unless `episode_length` is given, episode length: `VESSEL_TASKS`), the run's reward,
    current and observation layout."""
    from torchrl.envs import InitTracker, TransformedEnv

    from vessel_env.task.env import ShipPathEnv
    from vessel_env.training.config import curved_path

    vessel, path = parse_target(target)
    env_cfg = EnvConfig.for_vessel(
        vessel,
        num_envs=num_envs,
        **{flag: bool(config["env"].get(flag, False)) for flag, _ in OPTIONAL_OBSERVATIONS},
        compile=compile,
        path=curved_path() if path == "curved" else EnvConfig().path,
        **({} if episode_length is None else {"episode_length": episode_length}),
    )
    reward = RewardConfig(**config["reward"])
    current = CurrentConfig(**config["current"])
    base = ShipPathEnv(env_cfg, reward, current, vessel=VesselConfig(name=vessel), seed=seed)
    return TransformedEnv(base, InitTracker())


def actor_policy(run: Path):
    """A run's exported actor as a TensorDict policy for a batch of ships, and the run's config."""
    loaded = load_policy(run)
    return TensorDictModule(loaded.module, in_keys=["observation"], out_keys=["action"]), loaded.config


def evaluate_on(policy, target: str, config: dict, cfg: TransferConfig) -> dict[str, float]:
    env = target_env(target, config, cfg.eval_num_envs, cfg.eval_seed, cfg.compile, cfg.eval_episode_length)
    return episode_metrics(run_episode(env, policy, seed=cfg.eval_seed))


def agent_overrides(saved_agent: dict) -> list[str]:
    """The train.py overrides that rebuild a saved run's agent: its option (agent=sac, ...) and every
    setting of it but gamma, which stays the target vessel's task's (`vessel=tanker` sets its own)."""
    name, schema = saved_agent_schema(saved_agent)
    keys = {f.name for f in dataclasses.fields(schema)} - {"gamma"}
    return [f"agent={name}"] + [f"agent.{k}={json.dumps(v)}" for k, v in saved_agent.items() if k in keys]


def observation_overrides(saved_env: dict) -> list[str]:
    """The train.py overrides that give a fine-tuning the saved run's observation layout (every
    optional entry on or off as there), so that its networks fit."""
    return [f"env.{flag}={bool(saved_env.get(flag, False))}" for flag, _ in OPTIONAL_OBSERVATIONS]


def finetune(run: Path, target: str, cfg: TransferConfig, root: Path) -> Path:
    """Train `finetune_iterations` iterations from the run's networks on the target (skipped if done)."""
    loaded = load_policy(run)
    vessel, path = parse_target(target)
    out = root / f"{run.name}__{vessel}_{path}"
    if (out / "final_metrics.json").is_file():
        return out
    c = loaded.config
    overrides = [
        f"train.init_from={run}",
        *agent_overrides(c["agent"]),
        f"vessel={vessel}",
        f"path={path}",
        f"reward={c['reward']['kind']}",
        f"reward.c_delta_dot={c['reward']['c_delta_dot']}",
        f"current={c['current']['kind']}",
        *observation_overrides(c["env"]),
        f"train.iterations={cfg.finetune_iterations}",
        f"train.seed={c['train']['seed']}",
        "logger.rerun=false",
        f"hydra.run.dir={out}",
    ]
    train_py = Path(__file__).resolve().parents[2] / "pipelines" / "train.py"
    subprocess.run([sys.executable, str(train_py), *overrides], check=True)
    return out


def transfer_study(cfg: TransferConfig, out_dir: Path) -> dict:
    """Zero-shot and fine-tuned metrics of every run on every target, and LOS on every target."""
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict = {"zero_shot": {}, "fine_tuned": {}, "los": {}, "los_tuned": {}, "trained_on": {}}
    for run_path in cfg.runs:
        run = Path(run_path)
        policy, config = actor_policy(run)
        source = run_target(config)
        results["trained_on"][run.name] = source
        for target in cfg.targets:
            print(f"{run.name} ({source}) on {target} ...", flush=True)
            results["zero_shot"].setdefault(run.name, {})[target] = evaluate_on(policy, target, config, cfg)
            if target not in results["los"]:
                vessel, path = parse_target(target)
                results["los"][target] = evaluate_on(los_policy(vessel=vessel), target, config, cfg)
                bar = GuidanceConfig(kind=GuidanceKind.tuned).policy(vessel, path, 1.0)
                results["los_tuned"][target] = evaluate_on(bar, target, config, cfg)
            if cfg.finetune and target != source:
                tuned, tuned_config = actor_policy(finetune(run, target, cfg, Path(cfg.finetune_root)))
                results["fine_tuned"].setdefault(run.name, {})[target] = evaluate_on(tuned, target, tuned_config, cfg)
            # what is done so far survives an interruption
            (out_dir / "transfer.json").write_text(json.dumps(results, indent=2))
    (out_dir / "transfer.json").write_text(json.dumps(results, indent=2))
    write_table(cfg, results, out_dir)
    plot_transfer(cfg, results, out_dir)
    return results


def _fmt(metrics: dict | None, key: str) -> str:
    if metrics is None:
        return "—"
    value = metrics[key]
    return "nan" if math.isnan(value) else (f"{value:.0f}" if key == "return" else f"{value:.2f}")


def write_table(cfg: TransferConfig, results: dict, out_dir: Path) -> Path:
    episodes = "the target vessel's task" if cfg.eval_episode_length is None else f"{cfg.eval_episode_length:g} s"
    lines = [
        "# Policy transfer: trained-on x evaluated-on",
        "",
        f"{cfg.eval_num_envs} ships per target, episodes of {episodes}, starts and corridor of the target's task "
        "(VESSEL_TASKS), random starts drawn with "
        f"seed {cfg.eval_seed} (the training's evaluation). Fine-tuned: {cfg.finetune_iterations} iterations from "
        "the run's networks (`train.init_from`). One training run per row: a single seed, not a distribution.",
        "",
    ]
    for key, label in METRICS.items():
        lines += [f"## {label}", "", "| run (trained on) | mode | " + " | ".join(cfg.targets) + " |"]
        lines.append("|---|---|" + "---|" * len(cfg.targets))
        for los, label in (("los_tuned", "LOS, tuned (each vessel:path's own)"), ("los", "LOS, 3 ship lengths")):
            row = results.get(los, {})
            lines.append(f"| {label} | — | " + " | ".join(_fmt(row.get(t), key) for t in cfg.targets) + " |")
        for run, source in results["trained_on"].items():
            for mode in ("zero_shot", "fine_tuned"):
                row = results[mode].get(run, {})
                if not row:
                    continue
                cells = " | ".join(_fmt(row.get(t), key) for t in cfg.targets)
                lines.append(f"| {run} ({source}) | {mode.replace('_', '-')} | {cells} |")
        lines.append("")
    path = out_dir / "transfer.md"
    path.write_text("\n".join(lines))
    return path


def plot_transfer(cfg: TransferConfig, results: dict, out_dir: Path) -> Path:
    """Return relative to LOS (DRL - LOS, per ship) as a heat map: rows = run x mode, columns = targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows, labels = [], []
    for run, source in results["trained_on"].items():
        for mode in ("zero_shot", "fine_tuned"):
            row = results[mode].get(run)
            if row:
                rows.append(
                    [row[t]["return"] - results["los"][t]["return"] if t in row else np.nan for t in cfg.targets]
                )
                labels.append(f"{run}\n({source}, {mode.replace('_', '-')})")
    data = np.array(rows, dtype=float)
    fig, ax = plt.subplots(figsize=(1.6 * len(cfg.targets) + 3, 0.7 * len(rows) + 2))
    limit = np.nanmax(np.abs(data)) if np.isfinite(data).any() else 1.0
    image = ax.imshow(data, cmap="RdBu", vmin=-limit, vmax=limit, aspect="auto")
    for (i, j), value in np.ndenumerate(data):
        ax.text(j, i, "—" if np.isnan(value) else f"{value:+.0f}", ha="center", va="center", fontsize=9)
    ax.set_xticks(range(len(cfg.targets)), cfg.targets, rotation=30, ha="right")
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_xlabel("evaluated on (vessel:path)")
    fig.colorbar(image, ax=ax, label="return - LOS return (per ship)")
    ax.set_title("Transfer: DRL return above LOS")
    fig.tight_layout()
    path = out_dir / "transfer.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
