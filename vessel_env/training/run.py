"""The machinery around one training run, apart from its recipe (`vessel_env.training.trainer`).

    RunState        the run's mutable state (counters, metric rows, phase times, modules, replay buffer,
                    random generators); `state_dict()` is what a checkpoint holds
    RunDirectory    the run directory while a training writes it: lock, resolved config, stop signals,
                    status lines and train.log, metrics.csv (and a TorchRL logger), the progress bar
    resume_source / check_resume_config    which checkpoint `train.resume` continues, and whether it may
    PhaseClock, MetricsCSV, plot_learning_curve, StopSignals, RunDirLock    their parts

Nothing here imports matplotlib or rerun at module level: `import vessel_env.training` stays light.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import threading
import time
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml
from omegaconf import OmegaConf
from tqdm import tqdm

from vessel_env.training.checkpoint import save_atomic
from vessel_env.training.config import Config, samples_own_actions, saved_agent_schema, to_config

METRIC_FIELDS = (
    "kind",
    "iteration",
    "frames",
    "updates",
    "wall_time_s",
    "loss_actor",
    "loss_value",
    "q_mean",
    "train_return",
    "return",
    "rms_y_e",
    "final_abs_y_e",
    "steady_abs_y_e",
    "mean_abs_delta_dot",
    "rudder_total_variation",
    "terminated_fraction",
)
# where the wall time goes (final_metrics.json "time_split_s"); "compile" is the explicit warm-ups
PHASES = ("compile", "collection", "updates", "evaluation", "checkpoints")


@dataclass
class Progress:
    """The run's counters. best_* and los_return let a resumed run keep its best actor and its bar."""

    iteration: int = 0
    frames: int = 0
    updates: int = 0
    wall_time_s: float = 0.0
    best_return: float = -math.inf
    best_iteration: int = 0
    los_return: float = math.inf
    beats_los_wall_time_s: float = -1.0  # -1: not yet

    def row(self) -> dict:
        """The counters every metrics row starts with."""
        return {
            "iteration": self.iteration,
            "frames": self.frames,
            "updates": self.updates,
            "wall_time_s": self.wall_time_s,
        }


class PhaseClock:
    """Accumulates wall time per phase: `with clock("updates"): ...`."""

    def __init__(self, seconds: dict | None = None) -> None:
        self.seconds = dict.fromkeys(PHASES, 0.0) | (seconds or {})
        self._phase: str | None = None

    def __call__(self, phase: str) -> PhaseClock:
        self._phase = phase
        return self

    def __enter__(self) -> None:
        self._t0 = time.perf_counter()

    def __exit__(self, *exc) -> None:
        self.seconds[self._phase] += time.perf_counter() - self._t0


@dataclass
class RunState:
    """Everything a training changes as it runs; a checkpoint is `state_dict()` (plus the config).

    `modules` are the learner's parts with a state dict (loss with its networks and targets,
    exploration noise, optimisers); `env_rng` is the training env's generator, `buffer_rng` the
    replay buffer's sampler.
    """

    modules: dict[str, Any]
    buffer: Any
    buffer_rng: torch.Generator
    env_rng: torch.Generator
    progress: Progress = field(default_factory=Progress)
    metrics: list[dict] = field(default_factory=list)
    clock: PhaseClock = field(default_factory=PhaseClock)

    def state_dict(self) -> dict:
        return {
            **{name: module.state_dict() for name, module in self.modules.items()},
            "replay_buffer": self.buffer.state_dict(),
            "counters": asdict(self.progress),
            "metrics": list(self.metrics),
            "rng": {
                "torch": torch.get_rng_state(),
                "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
                "env": self.env_rng.get_state(),
                "buffer": self.buffer_rng.get_state(),
            },
            "time_split_s": dict(self.clock.seconds),
        }

    def load_state_dict(self, checkpoint: dict) -> None:
        for name, module in self.modules.items():
            module.load_state_dict(checkpoint[name])
        # TorchRL's ReplayBuffer.load_state_dict gives the buffer a new torch.Generator with the saved
        # state; the run's own generator is handed back, so that the one whose state is restored below
        # (and which the update warm-up saves and puts back around its draw) is the one that samples
        self.buffer.load_state_dict(checkpoint["replay_buffer"])
        self.buffer.set_rng(self.buffer_rng)
        self.progress = Progress(**checkpoint["counters"])
        self.metrics = list(checkpoint["metrics"])
        self.clock = PhaseClock(checkpoint.get("time_split_s"))
        rng = checkpoint["rng"]
        torch.set_rng_state(rng["torch"])
        if rng["cuda"]:
            torch.cuda.set_rng_state_all(rng["cuda"])
        self.env_rng.set_state(rng["env"])
        self.buffer_rng.set_state(rng["buffer"])


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM stopped the run at an iteration boundary, after a checkpoint to last.pt."""

    def __init__(self, signum: int, iteration: int, checkpoint: Path) -> None:
        name = signal.Signals(signum).name
        super().__init__(f"{name}: stopped after iteration {iteration}; checkpoint {checkpoint}")
        self.signum, self.iteration, self.checkpoint = signum, iteration, checkpoint


class StopSignals:
    """SIGINT (Ctrl-C) and SIGTERM (a cluster's preemption) end the run at the next iteration boundary.

    The first signal lets the iteration in progress finish its collection and updates, so the
    checkpoint written then holds a consistent state that `train.resume` continues exactly; a second
    signal stops at once (KeyboardInterrupt), keeping the last checkpoint. Installed only when
    `train()` runs in the main thread (signal handlers cannot be set elsewhere).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None
        self._old: dict = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            self._old = {sig: signal.signal(sig, self._handle) for sig in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = signum
        print(
            f"\n{signal.Signals(signum).name}: stopping after this iteration with a checkpoint "
            "(send it again to stop now, keeping the last checkpoint)",
            flush=True,
        )


def metric_fields(cfg: Config) -> tuple[str, ...]:
    """metrics.csv's columns: METRIC_FIELDS, and after q_mean the entropy temperature and the policy's
    entropy for the agents that learn one (SAC, CrossQ; they have no q_mean)."""
    if not samples_own_actions(cfg.agent):
        return METRIC_FIELDS
    at = METRIC_FIELDS.index("q_mean") + 1
    return (*METRIC_FIELDS[:at], "alpha", "entropy", *METRIC_FIELDS[at:])


class MetricsCSV:
    """metrics.csv: one row per iteration ("train") and per evaluation ("eval"); each new row also goes
    to a TorchRL logger when one is given (scalars named "<kind>/<field>", step = frames)."""

    def __init__(self, path: Path, rows: list[dict], tracker=None, fields: tuple[str, ...] = METRIC_FIELDS) -> None:
        self.rows = rows  # the run state's list: a checkpoint holds every row written
        self.tracker = tracker
        self._file = path.open("w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=fields, extrasaction="ignore")
        self._writer.writeheader()
        for row in self.rows:
            self._writer.writerow(row)
        self._file.flush()

    def write(self, row: dict) -> None:
        self.rows.append(row)
        self._writer.writerow(row)
        self._file.flush()
        if self.tracker is not None:
            for key, value in row.items():
                if key not in ("kind", "frames") and isinstance(value, int | float) and math.isfinite(value):
                    self.tracker.log_scalar(f"{row['kind']}/{key}", float(value), step=int(row["frames"]))

    def close(self) -> None:
        self._file.close()


def plot_learning_curve(rows: list[dict], path: Path) -> Path:
    """A training run's learning curve from its metrics rows: evaluation return against frames (and
    wall time), the collection episodes' return, and LOS's return on the same evaluation scenarios."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    evals = [r for r in rows if r["kind"] == "eval"]
    train = [r for r in rows if r["kind"] == "train"]
    los = next((float(r["return"]) for r in rows if r["kind"] == "los"), None)
    los_paper = next((float(r["return"]) for r in rows if r["kind"] == "los_paper"), None)
    los_preview = next((float(r["return"]) for r in rows if r["kind"] == "los_preview"), None)
    fig, ax = plt.subplots(figsize=(7, 4))
    if train:
        ax.plot(
            [int(r["frames"]) for r in train],
            [float(r["train_return"]) for r in train],
            color="0.6",
            lw=1,
            label="collection episodes (with exploration noise)",
        )
    ax.plot(
        [int(r["frames"]) for r in evals],
        [float(r["return"]) for r in evals],
        "o-",
        color="tab:blue",
        label="evaluation (deterministic, fixed scenarios)",
    )
    if los is not None:
        ax.axhline(los, color="black", ls="--", lw=1, label=f"LOS on the same scenarios ({los:.1f})")
    if los_paper is not None:
        ax.axhline(los_paper, color="0.4", ls=":", lw=1, label=f"the paper's LOS, 3 ship lengths ({los_paper:.1f})")
    if los_preview is not None:
        ax.axhline(los_preview, color="tab:red", ls="--", lw=1, label=f"previewing LOS ({los_preview:.1f})")
    ax.set(xlabel="frames (control steps of all ships)", ylabel="return per ship", title="learning curve")
    if evals:
        frames = np.array([0.0, *[float(r["frames"]) for r in evals]])
        wall = np.array([0.0, *[float(r["wall_time_s"]) for r in evals]])
        top = ax.secondary_xaxis(
            "top", functions=(lambda f: np.interp(f, frames, wall), lambda w: np.interp(w, wall, frames))
        )
        top.set_xlabel("training wall time (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


class RunDirLock:
    """An exclusive lock on `<run_dir>/.lock` for the life of the process (fcntl.flock).

    Two trainings writing one run directory would interleave metrics.csv and overwrite each other's
    checkpoints; the second fails at once, naming the directory and the holder's pid.
    """

    def __init__(self, run_dir: Path) -> None:
        import fcntl

        self._file = (run_dir / ".lock").open("a+")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "?"
            self._file.close()
            raise RuntimeError(
                f"{run_dir} is in use by another training (pid {holder}); give this run its own hydra.run.dir"
            ) from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(str(os.getpid()))
        self._file.flush()

    def release(self) -> None:
        self._file.close()  # closing the file drops the lock


class StatusPrinter:
    """Status lines, printed above the progress bar when one runs (silent with train.progress=false),
    and kept with one line per iteration in the run's train.log."""

    def __init__(self, enabled: bool, log_path: Path) -> None:
        self.enabled, self.log_path = enabled, log_path
        self.bar: tqdm | None = None

    def __call__(self, message: str) -> None:
        if self.enabled:
            (self.bar.write if self.bar is not None else print)(message)
        self.log(message)

    def log(self, message: str) -> None:
        with self.log_path.open("a") as f:
            f.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {message}\n")


class RunDirectory:
    """A run directory while a training writes it (`with RunDirectory(...) as run:`).

    Entering takes the lock (a second training there fails), writes config_resolved.yaml, opens
    metrics.csv (rewritten from the run state's rows: a resumed run drops rows logged after its
    checkpoint) and installs the stop signals. Leaving restores the signal handlers, closes the bar
    and the file, and releases the lock, however the training ended.
    """

    def __init__(self, path: Path, cfg: Config) -> None:
        self.path, self.cfg = path, cfg
        self.say = StatusPrinter(cfg.train.progress, path / "train.log")
        self.stop = StopSignals()

    def __enter__(self) -> RunDirectory:
        self.path.mkdir(parents=True, exist_ok=True)
        self._open = ExitStack()
        self._open.callback(RunDirLock(self.path).release)
        (self.path / "config_resolved.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(self.cfg)))
        self._open.enter_context(self.stop)
        self.metrics: MetricsCSV | None = None
        return self

    def open_metrics(self, rows: list[dict]) -> MetricsCSV:
        tracker = None
        if self.cfg.logger.backend:
            from torchrl.record.loggers import get_logger

            tracker = get_logger(
                self.cfg.logger.backend, logger_name=str(self.path / "logs"), experiment_name=self.path.name
            )
        self.metrics = MetricsCSV(self.path / "metrics.csv", rows, tracker, metric_fields(self.cfg))
        return self.metrics

    def checkpoint(self, state: RunState) -> Path:
        """checkpoints/last.pt: the run state and the config, written atomically (timed as "checkpoints")."""
        with state.clock("checkpoints"):
            config = OmegaConf.to_container(OmegaConf.structured(self.cfg), enum_to_str=True)
            return save_atomic(state.state_dict() | {"config": config}, self.path / "checkpoints" / "last.pt")

    def start_bar(self, initial: int, clock: PhaseClock) -> None:
        total = self.cfg.train.iterations
        self.say.bar = tqdm(total=total, initial=initial, disable=not self.cfg.train.progress, unit="it")
        self._clock, self._seen = clock, dict(clock.seconds)

    def iteration_done(self, progress: Progress, frames: int, updates: int, latest_eval: dict) -> None:
        """The bar's figures (this iteration's collection and update rates, the returns) and the
        iteration's line in train.log."""
        seconds = self._clock.seconds
        collect_s, update_s = (max(seconds[k] - self._seen[k], 1e-9) for k in ("collection", "updates"))
        self._seen = dict(seconds)
        postfix = {
            "fps": f"{frames / collect_s:.0f}",
            "ups": f"{updates / update_s:.0f}",
            "eval": f"{latest_eval.get('return', float('nan')):.1f}",
            "best": f"{progress.best_return:.1f}",
            "los": f"{progress.los_return:.1f}",
        }
        self.say.bar.set_postfix(postfix)
        self.say.bar.update(1)
        self.say.log(
            f"iteration {progress.iteration}/{self.cfg.train.iterations}, {progress.wall_time_s:.0f} s: "
            + ", ".join(f"{k} {v}" for k, v in postfix.items())
        )

    def __exit__(self, kind, exc, tb) -> None:
        if kind is KeyboardInterrupt:
            # a second signal, mid-iteration: its state is half-updated, so the last checkpoint stands
            print("\nstopped during an iteration; the last checkpoint is kept", flush=True)
        if self.say.bar is not None:
            self.say.bar.close()
        if self.metrics is not None:
            self.metrics.close()
        self._open.close()  # the signal handlers restored, then the lock released


def run_directory(output_dir: str | Path | None) -> Path:
    """`output_dir`, or Hydra's run directory when train() runs inside a Hydra app."""
    if output_dir is not None:
        return Path(output_dir)
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        raise RuntimeError("train(cfg) outside Hydra needs output_dir")
    return Path(HydraConfig.get().runtime.output_dir)


RESUME_AUTO = "auto"


def resume_source(resume: str | None, run_dir: Path) -> str | None:
    """The run directory to continue: `train.resume`, or with "auto" (implied for a requeued SLURM
    job, SLURM_RESTART_COUNT > 0) this run's own directory when it holds a checkpoint."""
    requeued = int(os.environ.get("SLURM_RESTART_COUNT") or 0) > 0
    if resume == RESUME_AUTO or (not resume and requeued):
        return str(run_dir) if (run_dir / "checkpoints" / "last.pt").is_file() else None
    return resume


# keys a resumed run may change: how long it runs and how it reports, not what it learns
RESUME_MAY_CHANGE = (
    "train.iterations",
    "train.resume",
    "train.flush_denormal",
    "train.progress",
    "train.eval_interval",
    "train.checkpoint_interval",
    "train.stop_above_los",
    "train.num_threads",
    "train.compile_update",
    "train.device",
    "env.compile",
    "env.validate_actions",
    "logger.",
)


def run_config(run: Path) -> Config:
    """A training run's saved config (config_resolved.yaml), on today's schema and checked."""
    path = Path(run) / "config_resolved.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"run={run}: no config_resolved.yaml (is it a training run directory?)")
    saved = yaml.safe_load(path.read_text())
    if not isinstance(saved, dict):
        raise ValueError(f"{path} is not a training run's resolved config (empty or damaged)")
    _, agent = saved_agent_schema(saved.get("agent") or {})
    return to_config(OmegaConf.merge(OmegaConf.structured(Config(agent=agent())), saved))


def check_resume_config(saved: dict, cfg: Config, run: str) -> None:
    """A resumed run continues the saved one: only keys in RESUME_MAY_CHANGE may differ.

    Anything else (the reward, the current, gamma, the networks, the number of ships...) would train
    a different run from the saved state, silently; the error lists every differing key.
    """
    now = _flat(OmegaConf.to_container(OmegaConf.structured(cfg), enum_to_str=True))
    # a key the saved run predates (a later version's option) counts as having had its default
    defaults = _flat(OmegaConf.to_container(OmegaConf.structured(Config()), enum_to_str=True))
    before = {**defaults, **_flat(saved)}
    changed = [
        f"{key}: {before.get(key, '<absent>')!r} -> {now.get(key, '<absent>')!r}"
        for key in sorted(set(now) | set(before))
        if before.get(key) != now.get(key) and not key.startswith(RESUME_MAY_CHANGE)
    ]
    if changed:
        raise ValueError(
            f"train.resume={run}: the run was trained with other settings ({'; '.join(changed)}); a resumed run "
            f"may change only {', '.join(k.rstrip('.') for k in RESUME_MAY_CHANGE)}. Start a new run to train these."
        )


def _flat(node, prefix: str = "") -> dict:
    if isinstance(node, dict):
        return {k: v for key, value in node.items() for k, v in _flat(value, f"{prefix}{key}.").items()}
    return {prefix.rstrip("."): node}
