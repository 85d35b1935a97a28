"""`train(cfg)`: DDPG on the batched Mariner env. The recipe, in order:

    env -> actor, critic -> OU exploration -> DDPGLoss + SoftUpdate -> Adam x2 -> replay buffer
    -> collector -> compile (env step, collection step, update; once per process, status lines)
    -> loop: collect one episode of every ship, n-step targets, store, update, log, evaluate, save

Every iteration starts all ships afresh (`reset_at_each_iter`), so a checkpoint taken between
iterations holds the whole state of the run and a resumed run on CPU repeats the uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import signal
import threading
import time
import warnings
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from vessel_env.study.evaluation import episode_metrics, run_episode
from vessel_env.study.recording import record_episode
from vessel_env.study.report import plot_learning_curve
from vessel_env.task.guidance import los_policy
from vessel_env.training.builders import (
    MULTISTEP_KEYS,
    REPLAY_KEYS,
    ddpg_objective,
    make_agent,
    make_collector,
    make_env,
    make_exploration,
    make_multistep,
    make_replay_buffer,
)
from vessel_env.training.checkpoint import export_actor, init_from_run, load_checkpoint, save_atomic
from vessel_env.training.config import Config, annealing_frames, to_config, updates_per_iteration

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


# run counters kept in checkpoints; best_* and los_return let a resumed run keep its best actor
COUNTERS = (
    "iteration",
    "frames",
    "updates",
    "wall_time_s",
    "best_return",
    "best_iteration",
    "los_return",
    "beats_los_wall_time_s",
)
BEST_UNSET = {"best_return": -math.inf, "best_iteration": 0, "los_return": math.inf, "beats_los_wall_time_s": -1.0}
# where the wall time goes (final_metrics.json "time_split_s"); "compile" is the explicit warm-ups
PHASES = ("compile", "collection", "updates", "evaluation", "checkpoints")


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

    def __init__(self, say) -> None:
        self.say, self.received, self._old = say, None, {}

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


class MetricsCSV:
    """metrics.csv: one row per iteration ("train") and per evaluation ("eval"); each new row also goes
    to a TorchRL logger when one is given (scalars named "<kind>/<field>", step = frames)."""

    def __init__(self, path: Path, rows: list[dict], tracker=None) -> None:
        self.rows = list(rows)
        self.tracker = tracker
        self._file = path.open("w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=METRIC_FIELDS, extrasaction="ignore")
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


def _run_dir(cfg: Config, output_dir: str | Path | None) -> Path:
    if output_dir is not None:
        return Path(output_dir)
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        raise RuntimeError("train(cfg) outside Hydra needs output_dir")
    return Path(HydraConfig.get().runtime.output_dir)


RESUME_AUTO = "auto"


def _resume_source(resume: str | None, run_dir: Path) -> str | None:
    """The run directory to continue: `train.resume`, or with "auto" (implied for a requeued SLURM
    job, SLURM_RESTART_COUNT > 0) this run's own directory when it holds a checkpoint."""
    requeued = int(os.environ.get("SLURM_RESTART_COUNT") or 0) > 0
    if resume == RESUME_AUTO or (not resume and requeued):
        return str(run_dir) if (run_dir / "checkpoints" / "last.pt").is_file() else None
    return resume


def train(cfg_in: DictConfig | Config, output_dir: str | Path | None = None) -> dict:
    """Train, evaluate and export; returns the final evaluation metrics."""
    # nothing but the bar and the status lines on the terminal: TorchRL's INFO line at the first
    # replay write, and tensordict's deprecation notice when dynamo traces a module
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=".*inline_inbuilt_nn_modules is deprecated.*", category=FutureWarning)
    cfg = to_config(cfg_in)  # validates every value before anything runs
    run_dir = _run_dir(cfg, output_dir)
    resume_from = _resume_source(cfg.train.resume, run_dir)
    resume = load_checkpoint(resume_from) if resume_from else None
    if resume is not None:
        check_resume_config(resume["config"], cfg, resume_from)
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = RunDirLock(run_dir)  # released when the process ends, however it ends
    (run_dir / "config_resolved.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(cfg)))
    device = torch.device(cfg.train.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"train.device={cfg.train.device} but CUDA is not available")
    if cfg.train.num_threads:
        torch.set_num_threads(cfg.train.num_threads)
    if cfg.train.flush_denormal:
        torch.set_flush_denormal(True)  # process-wide; a no-op where the CPU cannot (returns False)
    torch.manual_seed(cfg.train.seed)

    env = make_env(cfg)
    eval_env = make_env(cfg, num_envs=cfg.eval.num_envs, seed=cfg.eval.seed)
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
    actor = agent.actor
    exploration, ou_noise = make_exploration(actor, cfg.exploration, env.action_spec_unbatched, annealing_frames(cfg))
    n_updates = updates_per_iteration(cfg)
    buffer_rng = torch.Generator().manual_seed(cfg.train.seed)
    buffer = make_replay_buffer(cfg.train.buffer_size, device, buffer_rng)
    collector = make_collector(env, actor, ou_noise, cfg)
    postproc = make_multistep(cfg.agent)

    state = {"iteration": 0, "frames": 0, "updates": 0, "wall_time_s": 0.0, "metrics": []} | dict(BEST_UNSET)
    start_iteration = resume["counters"]["iteration"] if resume else 0
    if cfg.train.iterations - start_iteration < 1:
        raise ValueError(f"train.iterations={cfg.train.iterations} but the resumed run is at {start_iteration}")
    replay_keys = REPLAY_KEYS + (MULTISTEP_KEYS if cfg.agent.n_steps > 1 else ())
    modules = {
        "loss": agent.loss,
        "exploration": exploration,
        "opt_actor": agent.opt_actor,
        "opt_critic": agent.opt_critic,
    }
    if cfg.train.init_from and not resume:
        source = init_from_run(agent.loss, cfg.train.init_from)
        vessel, path = source.get("vessel", {}).get("name", "mariner"), source["env"]["path"]["kind"]
        init_message = f"starting from {cfg.train.init_from} (trained on vessel={vessel}, path kind {path})"
    if resume:
        for name, module in modules.items():
            module.load_state_dict(resume[name])
        load_replay_buffer(buffer, resume["replay_buffer"], buffer_rng)
        state.update(resume["counters"], metrics=resume["metrics"])
        _set_rng_state(resume["rng"], env, buffer_rng)
    clock = PhaseClock(resume.get("time_split_s") if resume else None)

    def checkpoint(tag: str = "last") -> Path:
        return save_atomic(
            {
                **{name: module.state_dict() for name, module in modules.items()},
                "replay_buffer": buffer.state_dict(),
                "counters": {k: state[k] for k in COUNTERS},
                "metrics": metrics.rows,
                "rng": _rng_state(env, buffer_rng),
                "time_split_s": clock.seconds,
                "config": OmegaConf.to_container(OmegaConf.structured(cfg), enum_to_str=True),
            },
            run_dir / "checkpoints" / f"{tag}.pt",
        )

    tracker = None
    if cfg.logger.backend:
        from torchrl.record.loggers import get_logger

        tracker = get_logger(cfg.logger.backend, logger_name=str(run_dir / "logs"), experiment_name=run_dir.name)
    metrics = MetricsCSV(run_dir / "metrics.csv", state["metrics"], tracker)
    actor_extra = {"config": "config_resolved.yaml"}
    say = _status_printer(cfg.train.progress, run_dir / "train.log")
    if cfg.train.init_from and not resume:
        say(init_message)
    if resume:
        say(f"resuming {resume_from} at iteration {start_iteration} of {cfg.train.iterations}")
    latest_eval: dict = {}
    t_start = time.perf_counter() - state["wall_time_s"]
    bar = None
    update_warm = not (cfg.train.compile_update and n_updates)  # compiled in this process
    stop = StopSignals(say)
    try:
        stop.__enter__()
        if cfg.env.compile:
            say("compiling the env step and the collection step (actor + OU noise + env), once per process ...")
            with clock("compile"):
                _warm_up_env(eval_env)
                collector.warm_up()
            say(f"  done in {clock.seconds['compile']:.0f} s")
        if not resume:
            say("LOS on the evaluation scenarios (the bar to clear) ...")
            with clock("evaluation"):
                los = episode_metrics(
                    run_episode(
                        eval_env,
                        los_policy(control_interval=cfg.env.control_interval, vessel=cfg.vessel.name.value),
                        seed=cfg.eval.seed,
                    )
                )
            state["los_return"] = los["return"]
            say(f"  LOS return {los['return']:.1f} per ship")
            metrics.write({"kind": "los", **_progress(state)} | los)
            with clock("checkpoints"):
                checkpoint()
        bar = tqdm(total=cfg.train.iterations, initial=start_iteration, disable=not cfg.train.progress, unit="it")
        for _ in range(start_iteration, cfg.train.iterations):
            collect_s, update_s = clock.seconds["collection"], clock.seconds["updates"]
            with clock("collection"):
                batch = collector.collect()
                if postproc is not None:
                    batch = postproc(batch)
                buffer.extend(batch.select(*replay_keys).reshape(-1))
            state["iteration"] += 1
            state["frames"] += batch.numel()
            ou_noise.step(batch.numel())  # anneal the OU noise
            if not update_warm:  # after the first collection (a resumed run: its first here), the buffer has data
                say("compiling the DDPG update (loss forward and backward), once per process ...", bar)
                with clock("compile"):
                    _warm_up_update(agent, buffer, buffer_rng, cfg.agent.batch_size, cfg.train.device)
                update_warm = True
                say(f"  done: {clock.seconds['compile']:.0f} s of compiling in all", bar)
            with clock("updates"):
                updaters = agent.target_updater, agent.opt_actor, agent.opt_critic
                losses = _update(agent.loss_fn, *updaters, buffer, n_updates, cfg, state)
            collect_s, update_s = clock.seconds["collection"] - collect_s, clock.seconds["updates"] - update_s
            state["wall_time_s"] = time.perf_counter() - t_start
            row = {
                "kind": "train",
                **_progress(state),
                **losses,
                "train_return": float(_step_rewards(batch).sum(-2).mean()),
            }
            metrics.write(row)
            last = state["iteration"] == cfg.train.iterations
            if state["iteration"] % cfg.train.eval_interval == 0 or last:
                with clock("evaluation"):
                    latest_eval = evaluate(actor, eval_env, cfg, run_dir, state["iteration"])
                metrics.write({"kind": "eval", **_progress(state)} | latest_eval)
                if cfg.logger.learning_curve:
                    plot_learning_curve(metrics.rows, run_dir / "learning_curve.png")
                if latest_eval["return"] > state["best_return"]:
                    # keep the best evaluated actor too: DDPG's evaluation return fluctuates
                    state["best_return"], state["best_iteration"] = latest_eval["return"], state["iteration"]
                    with clock("checkpoints"):
                        export_actor(actor, env.action_spec_unbatched, run_dir / "actor_best", extra=actor_extra)
                if latest_eval["return"] > state["los_return"] and state["beats_los_wall_time_s"] < 0:
                    state["beats_los_wall_time_s"] = state["wall_time_s"]
            if state["iteration"] % cfg.train.checkpoint_interval == 0 or last:
                with clock("checkpoints"):
                    checkpoint()
            postfix = {
                "fps": f"{batch.numel() / max(collect_s, 1e-9):.0f}",
                "ups": f"{n_updates / max(update_s, 1e-9):.0f}",
                "eval": f"{latest_eval.get('return', float('nan')):.1f}",
                "best": f"{state['best_return']:.1f}",
                "los": f"{state['los_return']:.1f}",
            }
            bar.set_postfix(postfix)
            bar.update(1)
            say.log(
                f"iteration {state['iteration']}/{cfg.train.iterations}, {state['wall_time_s']:.0f} s: "
                + ", ".join(f"{k} {v}" for k, v in postfix.items())
            )
            if stop.received is not None and not last:
                with clock("checkpoints"):
                    path = checkpoint()
                raise TrainingInterrupted(stop.received, state["iteration"], path)
    except KeyboardInterrupt:
        # a second signal, mid-iteration: its state is half-updated, so the last checkpoint stands
        print(f"\nstopped during iteration {state['iteration'] + 1}; the last checkpoint is kept", flush=True)
        raise
    except BaseException:
        lock.release()
        raise
    finally:
        stop.__exit__()
        if bar is not None:
            bar.close()
        metrics.close()
    export_actor(actor, env.action_spec_unbatched, run_dir / "actor", extra=actor_extra)
    state["wall_time_s"] = time.perf_counter() - t_start
    final = {
        "run_dir": str(run_dir),
        **{k: state[k] for k in COUNTERS},
        "time_split_s": clock.seconds | {"other": state["wall_time_s"] - sum(clock.seconds.values())},
        "frames_per_s_collection": state["frames"] / max(clock.seconds["collection"], 1e-9),
        "updates_per_s": state["updates"] / max(clock.seconds["updates"], 1e-9),
        **latest_eval,
    }
    (run_dir / "final_metrics.json").write_text(json.dumps(final, indent=2))
    say.log(
        f"finished: final evaluation {final.get('return', float('nan')):.1f}, best {state['best_return']:.1f} at "
        f"iteration {state['best_iteration']}, LOS {state['los_return']:.1f}; {state['wall_time_s']:.0f} s"
    )
    lock.release()
    return final


# keys a resumed run may change: how long it runs and how it reports, not what it learns
RESUME_MAY_CHANGE = (
    "train.iterations",
    "train.resume",
    "train.flush_denormal",
    "train.progress",
    "train.eval_interval",
    "train.checkpoint_interval",
    "train.num_threads",
    "train.compile_update",
    "train.device",
    "env.compile",
    "env.validate_actions",
    "logger.",
)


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


class _status_printer:
    """Status lines, printed above the progress bar when one runs (silent with train.progress=false),
    and kept with one line per iteration in the run's train.log."""

    def __init__(self, enabled: bool, log_path: Path) -> None:
        self.enabled, self.log_path = enabled, log_path

    def __call__(self, message: str, bar: tqdm | None = None) -> None:
        if self.enabled:
            (bar.write if bar is not None else print)(message)
        self.log(message)

    def log(self, message: str) -> None:
        with self.log_path.open("a") as f:
            f.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {message}\n")


def _warm_up_env(env) -> None:
    """One reset and step of `env` (compiles its step), leaving its random generator as it was."""
    base = env.base_env
    rng = base.rng.get_state()
    with torch.no_grad():
        td = base.reset()
        base.step(td.set("action", torch.zeros_like(base.action_spec.zero())))
    base.rng.set_state(rng)


def _warm_up_update(agent, buffer, buffer_rng: torch.Generator, batch_size: int, device: str) -> None:
    """The compiled loss forward and backward once (compiles both), without changing the run's state.

    The batch comes the way `_update`'s do (a draw of two batches, moved and split): a batch of
    another provenance let tensordict memoise another type during the first real update, and
    dynamo guards the length of that memo (`_TENSORCLASS_MEMO`), so the loss recompiled there (~3 s).
    """
    rng = buffer_rng.get_state()
    batch = buffer.sample(batch_size=2 * batch_size).to(device).split(batch_size)[0]
    ddpg_objective(agent.loss_fn(batch)).backward()
    for opt in (agent.opt_actor, agent.opt_critic):
        opt.zero_grad(set_to_none=True)
    buffer_rng.set_state(rng)


def _progress(state: dict) -> dict:
    """The counters every metrics row starts with."""
    return {k: state[k] for k in COUNTERS[:4]}


def _step_rewards(batch) -> torch.Tensor:
    """The env's per-step rewards of a collected batch (MultiStep keeps them as original_reward)."""
    original = batch.get(("next", "original_reward"), None)
    return original if original is not None else batch.get(("next", "reward"))


SAMPLE_CHUNK = 100  # updates whose replay batches are drawn at once


def _update(loss, target_updater, opt_actor, opt_critic, buffer, n: int, cfg: Config, state: dict) -> dict:
    """`n` DDPG updates; raises on a non-finite loss (no checkpoint is written).

    Nothing is read back to the host inside the loop: the losses of every update are kept on the
    device and checked once at the end, which names the first update that went non-finite.
    """
    batch_size = cfg.agent.batch_size
    stats = torch.empty(n, 4, device=cfg.train.device)  # objective, loss_actor, loss_value, mean Q
    for i in range(n):
        if i % SAMPLE_CHUNK == 0:
            # the batches of the next SAMPLE_CHUNK updates in one draw (each is still an i.i.d.
            # uniform sample of the buffer, which does not change during the loop): one gather per
            # key instead of one per key and update
            draws = min(SAMPLE_CHUNK, n - i)
            batches = buffer.sample(batch_size=draws * batch_size).to(cfg.train.device).split(batch_size)
        loss_td = loss(batches[i % SAMPLE_CHUNK])
        objective = ddpg_objective(loss_td)
        opt_actor.zero_grad(set_to_none=True)
        opt_critic.zero_grad(set_to_none=True)
        objective.backward()
        opt_critic.step()
        opt_actor.step()
        target_updater.step()
        with torch.no_grad():
            q_mean = loss_td["pred_value"].mean()
            stats[i] = torch.stack([objective, loss_td["loss_actor"], loss_td["loss_value"], q_mean])
    finite = torch.isfinite(stats).all(-1)
    if not bool(finite.all()):
        first = int((~finite).nonzero()[0])
        raise FloatingPointError(
            f"non-finite DDPG loss at update {state['updates'] + first + 1} (iteration {state['iteration']}): "
            f"loss_actor={float(stats[first, 1])}, loss_value={float(stats[first, 2])}; "
            "the last good checkpoint is kept"
        )
    state["updates"] += n
    means = stats[:, 1:].mean(0).tolist()
    return dict(zip(("loss_actor", "loss_value", "q_mean"), means, strict=True)) if n else {}


def evaluate(actor, eval_env, cfg: Config, run_dir: Path, iteration: int) -> dict:
    """Deterministic episodes on the fixed evaluation scenarios, and their recording."""
    rollout = run_episode(eval_env, actor, seed=cfg.eval.seed)
    result = episode_metrics(rollout)
    if cfg.logger.rerun:
        record_episode(
            rollout,
            run_dir / "recordings" / f"eval_{iteration:05d}.rrd",
            title=f"eval_{iteration:05d}",
            ships=cfg.logger.rerun_ships,
            hull_every=cfg.logger.hull_every,
            vessel=cfg.vessel.name.value,
        )
    return result


def load_replay_buffer(buffer, state: dict, generator: torch.Generator) -> None:
    """The buffer's saved contents, sampled from `generator` as before the save.

    TorchRL's `ReplayBuffer.load_state_dict` hands the buffer a new `torch.Generator` holding the
    saved state, so the run's own generator (whose state the checkpoint restores, and which the
    update warm-up saves and puts back around its draw) would no longer be the one that samples: a
    resumed run with a compiled update drew its batches one warm-up draw later than the
    uninterrupted one. The run's generator is handed back to the buffer.
    """
    buffer.load_state_dict(state)
    buffer.set_rng(generator)


def _rng_state(env, buffer_rng: torch.Generator) -> dict:
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "env": env.base_env.rng.get_state(),
        "buffer": buffer_rng.get_state(),
    }


def _set_rng_state(rng: dict, env, buffer_rng: torch.Generator) -> None:
    torch.set_rng_state(rng["torch"])
    if rng["cuda"]:
        torch.cuda.set_rng_state_all(rng["cuda"])
    env.base_env.rng.set_state(rng["env"])
    buffer_rng.set_state(rng["buffer"])
