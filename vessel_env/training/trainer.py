"""`train(cfg)`: the agent (DDPG, the default, or TD3) on the batched ship env, in the shape of TorchRL's
`sota-implementations/ddpg`:

    build: env, evaluation env, actor + critic + loss + optimisers, OU exploration, replay buffer,
           collector; the run state (resumed or started from another run)
    LOS on the evaluation scenarios: the bar every evaluation is compared with
    loop:  collect one episode of every ship (n-step targets) -> store -> update -> evaluate
           -> checkpoint -> log
    finish: export the actor, final_metrics.json

Every iteration starts all ships afresh (`reset_at_each_iter`), so a checkpoint taken between
iterations holds the whole state of the run and a resumed run repeats the uninterrupted one. The run
directory's lock, signals, status lines, metrics file and resume checks are `vessel_env.training.run`.
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase

from vessel_env.task.env import observation_names
from vessel_env.task.guidance import bar_controllers, path_key
from vessel_env.task.rollout import episode_metrics, run_episode
from vessel_env.training.builders import (
    MULTISTEP_KEYS,
    REPLAY_KEYS,
    critic_objective,
    ddpg_objective,
    make_agent,
    make_collector,
    make_env,
    make_exploration,
    make_multistep,
    make_replay_buffer,
)
from vessel_env.training.checkpoint import export_actor, init_from_run, load_checkpoint
from vessel_env.training.config import (
    Config,
    EvalActor,
    agent_name,
    annealing_frames,
    samples_own_actions,
    to_config,
    updates_per_iteration,
)
from vessel_env.training.run import (
    RunDirectory,
    RunState,
    TrainingInterrupted,
    check_resume_config,
    plot_learning_curve,
    resume_source,
    run_directory,
)

# a hook called with each evaluation's rollout, its iteration and the run directory (the pipeline
# passes `vessel_env.study.recording.evaluation_recorder(cfg)`, which writes a rerun recording)
EvaluationHook = Callable[[TensorDictBase, int, Path], None]
# a hook called with each evaluation's metrics row (iteration, updates, frames, wall time, return, ...)
# once it is written; it may stop the run by raising (the search's pruning raises optuna.TrialPruned)
MetricsHook = Callable[[dict], None]
ACTOR_EXTRA = {"config": "config_resolved.yaml"}  # what actor.json points to
TARGET_WEIGHTS = "the target actor: the Polyak average of the trained actor (eval.actor=target)"


def train(
    cfg_in: DictConfig | Config,
    output_dir: str | Path | None = None,
    on_evaluate: EvaluationHook | None = None,
    on_eval_metrics: MetricsHook | None = None,
) -> dict:
    """Train, evaluate and export; returns the final evaluation metrics."""
    cfg = to_config(cfg_in)  # validates every value before anything runs
    path = run_directory(output_dir)
    source = resume_source(cfg.train.resume, path)
    resume = load_checkpoint(source) if source else None
    if resume is not None:
        check_resume_config(resume["config"], cfg, source)
    with RunDirectory(path, cfg) as run:
        _set_up_torch(cfg)
        env, eval_env = make_env(cfg), make_env(cfg, num_envs=cfg.eval.num_envs, seed=cfg.eval.seed)
        agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
        modules = dict(loss=agent.loss)
        ou = None  # a stochastic actor explores by sampling itself (SAC, CrossQ)
        if not samples_own_actions(cfg.agent):
            frames = annealing_frames(cfg)
            modules["exploration"], ou = make_exploration(
                agent.actor, cfg.exploration, env.action_spec_unbatched, frames
            )
        modules |= agent.optimizers
        buffer_rng = torch.Generator().manual_seed(cfg.train.seed)
        buffer = make_replay_buffer(cfg.train.buffer_size, cfg.train.device, buffer_rng)
        collector, postproc = make_collector(env, agent.actor, ou, cfg), make_multistep(cfg.agent)
        state = RunState(modules, buffer, buffer_rng, env.base_env.rng)
        if resume is not None:
            state.load_state_dict(resume)
            run.say(f"resuming {source} at iteration {state.progress.iteration} of {cfg.train.iterations}")
        elif cfg.train.init_from:
            _start_from(agent.loss, cfg.train.init_from, agent_name(cfg.agent), run.say)
        progress, clock, metrics = state.progress, state.clock, run.open_metrics(state.metrics)
        if cfg.train.iterations - progress.iteration < 1:
            raise ValueError(f"train.iterations={cfg.train.iterations} but the resumed run is at {progress.iteration}")
        if cfg.train.stop_above_los and progress.beats_los_wall_time_s >= 0:
            raise ValueError(
                f"train.stop_above_los=true but the resumed run beat LOS at {progress.beats_los_wall_time_s:.0f} s "
                f"(iteration {progress.iteration} or before): set it false to train on"
            )
        t_start = time.perf_counter() - progress.wall_time_s  # compiling and the LOS bar count as training time
        if cfg.env.compile:
            _compile_env(eval_env, collector, run, clock)
        if resume is None:
            with clock("evaluation"):
                progress.los_return = _los_bar(cfg, eval_env, run, metrics, progress)
            run.checkpoint(state)
        n_updates, latest_eval = updates_per_iteration(cfg), {}
        fields = observation_names(cfg.env)
        extra = ACTOR_EXTRA | ({"weights": TARGET_WEIGHTS} if cfg.eval.actor == EvalActor.target else {})
        update_warm = not (cfg.train.compile_update and n_updates)  # compiled in this process
        replay_keys = REPLAY_KEYS + (MULTISTEP_KEYS if cfg.agent.n_steps > 1 else ())
        run.start_bar(progress.iteration, clock)
        curve_stale = False  # an evaluation came since learning_curve.png was last drawn
        for _ in range(progress.iteration, cfg.train.iterations):
            with clock("collection"):
                batch = collector.collect()
                batch = postproc(batch) if postproc is not None else batch
                buffer.extend(batch.select(*replay_keys).reshape(-1))
            progress.iteration, progress.frames = progress.iteration + 1, progress.frames + batch.numel()
            if ou is not None:
                ou.step(batch.numel())  # anneal the OU noise
            if not update_warm:  # after the first collection (a resumed run: its first here), the buffer has data
                update_warm = _compile_update(agent, buffer, buffer_rng, cfg, run, clock)
            with clock("updates"):
                losses = _update(agent.loss_fn, agent, buffer, n_updates, cfg, progress)
            progress.wall_time_s = time.perf_counter() - t_start
            train_return = float(_step_rewards(batch).sum(-2).mean())
            metrics.write({"kind": "train", **progress.row(), **losses, "train_return": train_return})
            last = progress.iteration == cfg.train.iterations
            if progress.iteration % cfg.train.eval_interval == 0 or last:
                with clock("evaluation"), evaluated_weights(agent, cfg.eval.actor):
                    latest_eval = evaluate(agent.actor, eval_env, cfg.eval.seed, progress.iteration, path, on_evaluate)
                row = {"kind": "eval", **progress.row()} | latest_eval
                metrics.write(row)
                curve_stale = True
                if latest_eval["return"] > progress.best_return:  # the evaluation fluctuates: keep the best actor
                    progress.best_return, progress.best_iteration = latest_eval["return"], progress.iteration
                    with clock("checkpoints"), evaluated_weights(agent, cfg.eval.actor):
                        export_actor(agent.actor, env.action_spec_unbatched, path / "actor_best", extra, fields)
                if latest_eval["return"] > progress.los_return and progress.beats_los_wall_time_s < 0:
                    progress.beats_los_wall_time_s = progress.wall_time_s
                    if cfg.train.stop_above_los:
                        last = True
                        run.say(f"above LOS at iteration {progress.iteration}: stopping (train.stop_above_los)")
                if on_eval_metrics is not None:
                    on_eval_metrics(row)
            if progress.iteration % cfg.train.checkpoint_interval == 0 or last:
                run.checkpoint(state)
                # drawn with a checkpoint that follows a new evaluation (~0.3 s a drawing; the last iteration
                # evaluates), and when stopped
                curve_stale = _draw_curve(cfg, metrics, path, curve_stale)
            run.iteration_done(progress, batch.numel(), n_updates, latest_eval)
            if last:
                break
            if run.stop.received is not None:
                saved = run.checkpoint(state)
                _draw_curve(cfg, metrics, path, curve_stale)
                raise TrainingInterrupted(run.stop.received, progress.iteration, saved)
        with evaluated_weights(agent, cfg.eval.actor):
            export_actor(agent.actor, env.action_spec_unbatched, path / "actor", extra, fields)
        return _finish(path, state, latest_eval, time.perf_counter() - t_start, run.say)


def _draw_curve(cfg: Config, metrics, path: Path, stale: bool) -> bool:
    """learning_curve.png redrawn where an evaluation came since the last drawing; whether it is still stale."""
    if stale and cfg.logger.learning_curve:
        plot_learning_curve(metrics.rows, path / "learning_curve.png")
        return False
    return stale


def evaluated_weights(agent, which: EvalActor):
    """A context in which `agent.actor` carries the weights `eval.actor` names: its own (online), or
    its loss's target actor (the Polyak average SoftUpdate keeps, DDPG and TD3).

    The target weights go in as a plain TensorDict of their data: `to_module` on the loss's
    TensorDictParams writes them back as nn.Parameters when the context ends, and the compiled
    loss, whose guards hold the targets' tensor type, recompiled at the next update (~12 s)."""
    if which == EvalActor.target:
        return agent.loss.target_actor_network_params.data.to_module(agent.actor)
    return contextlib.nullcontext()


def _compile_env(eval_env, collector, run: RunDirectory, clock) -> None:
    """The env step and the collection step compiled before the run needs them (status lines)."""
    policy = "OU noise" if collector.ou is not None else "the policy's sampling"
    run.say(f"compiling the env step and the collection step (actor + {policy} + env), once per process ...")
    with clock("compile"):
        _warm_up_env(eval_env)
        collector.warm_up()
    run.say(f"  done in {clock.seconds['compile']:.0f} s")


def _compile_update(agent, buffer, buffer_rng: torch.Generator, cfg: Config, run: RunDirectory, clock) -> bool:
    run.say("compiling the update (loss forward and backward), once per process ...")
    with clock("compile"):
        _warm_up_update(agent, buffer, buffer_rng, cfg.agent.batch_size, cfg.train.device)
    run.say(f"  done: {clock.seconds['compile']:.0f} s of compiling in all")
    return True


def _los_bar(cfg: Config, eval_env, run: RunDirectory, metrics, progress) -> float:
    """The bar to beat: the highest return of `bar_controllers` on the evaluation scenarios, each logged
    as its row (on the tanker's starts the paper's LOS scores above the tuned one)."""
    run.say("LOS on the evaluation scenarios (the bar to clear) ...")
    vessel, path = cfg.vessel.name.value, path_key(cfg.env.path)
    returns = {}
    for kind, (guidance, controller) in bar_controllers(cfg).items():
        los = guidance.policy(vessel, path, cfg.env.control_interval, controller)
        result = episode_metrics(run_episode(eval_env, los, seed=cfg.eval.seed))
        run.say(f"  {guidance.label(controller)} return {result['return']:.1f} per ship")
        metrics.write({"kind": kind, **progress.row()} | result)
        returns[kind] = result["return"]
    return max(returns.values())


def _set_up_torch(cfg: Config) -> None:
    """The device check, threads, denormal flushing and the global seed, before anything is built."""
    # nothing but the bar and the status lines on the terminal: TorchRL's INFO line at the first
    # replay write, and tensordict's deprecation notice when dynamo traces a module
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=".*inline_inbuilt_nn_modules is deprecated.*", category=FutureWarning)
    if torch.device(cfg.train.device).type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"train.device={cfg.train.device} but CUDA is not available")
    if cfg.train.num_threads:
        torch.set_num_threads(cfg.train.num_threads)
    if cfg.train.flush_denormal:
        torch.set_flush_denormal(True)  # process-wide; a no-op where the CPU cannot (returns False)
    torch.manual_seed(cfg.train.seed)


def _start_from(loss, run_dir: str, agent: str, say) -> None:
    """`train.init_from`: another run's networks (and targets) of the same agent start this one."""
    source = init_from_run(loss, run_dir, agent)
    vessel, path = source.get("vessel", {}).get("name", "mariner"), source["env"]["path"]["kind"]
    say(f"starting from {run_dir} (trained on vessel={vessel}, path kind {path})")


def _finish(path: Path, state: RunState, latest_eval: dict, wall_time_s: float, say) -> dict:
    """final_metrics.json: the counters, where the time went, the throughput and the last evaluation."""
    progress, seconds = state.progress, state.clock.seconds
    progress.wall_time_s = wall_time_s
    final = {
        "run_dir": str(path),
        **asdict(progress),
        "time_split_s": seconds | {"other": wall_time_s - sum(seconds.values())},
        "frames_per_s_collection": progress.frames / max(seconds["collection"], 1e-9),
        "updates_per_s": progress.updates / max(seconds["updates"], 1e-9),
        # the paper's LOS (3 ship lengths) on the same starts, where the bar is the tuned LOS
        "los_paper_return": next((float(r["return"]) for r in state.metrics if r["kind"] == "los_paper"), None),
        **latest_eval,
    }
    (path / "final_metrics.json").write_text(json.dumps(final, indent=2))
    say.log(
        f"finished: final evaluation {final.get('return', float('nan')):.1f}, best {progress.best_return:.1f} at "
        f"iteration {progress.best_iteration}, LOS {progress.los_return:.1f}; {wall_time_s:.0f} s"
    )
    return final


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
    rng, torch_rng = buffer_rng.get_state(), torch.get_rng_state()  # TD3's loss draws its smoothing noise
    batch = buffer.sample(batch_size=2 * batch_size).to(device).split(batch_size)[0]
    training = [m.training for m in agent.loss.modules()]  # CrossQ's batch renorm: its statistics stay
    running = {k: v.clone() for k, v in agent.loss.state_dict().items()}
    ddpg_objective(agent.loss_fn(batch)).backward()
    for opt in agent.optimizers.values():
        opt.zero_grad(set_to_none=True)
    agent.loss.load_state_dict(running)
    for module, mode in zip(agent.loss.modules(), training, strict=True):
        module.train(mode)
    buffer_rng.set_state(rng)
    torch.set_rng_state(torch_rng)


def _step_rewards(batch) -> torch.Tensor:
    """The env's per-step rewards of a collected batch (MultiStep keeps them as original_reward)."""
    original = batch.get(("next", "original_reward"), None)
    return original if original is not None else batch.get(("next", "reward"))


SAMPLE_CHUNK = 100  # updates whose replay batches are drawn at once


def _update(loss, agent, buffer, n: int, cfg: Config, progress) -> dict:
    """`n` actor-critic updates with `loss` (the agent's loss or its compiled form); raises on a
    non-finite loss (no checkpoint is written).

    Every update steps the critic; the actor, the temperature (SAC, CrossQ) and the target networks
    step on every update for DDPG and on one in `agent.policy_delay` for the others (counted over the
    run, so a resumed run keeps the rhythm). Nothing is read back to the host inside the loop: the
    losses of every update are kept on the device and checked once at the end, which names the first
    update that went non-finite.
    """
    batch_size, delay = cfg.agent.batch_size, getattr(cfg.agent, "policy_delay", 1)
    target_updater, opt_actor, opt_critic, opt_alpha = (
        agent.target_updater,
        agent.opt_actor,
        agent.opt_critic,
        agent.opt_alpha,
    )
    # objective, loss_actor, loss_value, then mean Q (DDPG, TD3) or the temperature and entropy (SAC, CrossQ)
    diagnostics = ("alpha", "entropy") if opt_alpha is not None else ("q_mean",)
    stats = torch.empty(n, 3 + len(diagnostics), device=cfg.train.device)
    for i in range(n):
        if i % SAMPLE_CHUNK == 0:
            # the batches of the next SAMPLE_CHUNK updates in one draw (each is still an i.i.d.
            # uniform sample of the buffer, which does not change during the loop): one gather per
            # key instead of one per key and update
            draws = min(SAMPLE_CHUNK, n - i)
            batches = buffer.sample(batch_size=draws * batch_size).to(cfg.train.device).split(batch_size)
        loss_td = loss(batches[i % SAMPLE_CHUNK])
        update_actor = (progress.updates + i) % delay == 0
        objective = ddpg_objective(loss_td) if update_actor else critic_objective(loss_td)
        opt_actor.zero_grad(set_to_none=True)
        opt_critic.zero_grad(set_to_none=True)
        if opt_alpha is not None:
            opt_alpha.zero_grad(set_to_none=True)
        objective.backward()
        opt_critic.step()
        if update_actor:
            opt_actor.step()
            if opt_alpha is not None:
                opt_alpha.step()
            if target_updater is not None:
                target_updater.step()
        with torch.no_grad():
            extra = [loss_td[k] for k in diagnostics] if opt_alpha is not None else [loss_td["pred_value"].mean()]
            stats[i] = torch.stack([objective, loss_td["loss_actor"], critic_objective(loss_td), *extra])
    finite = torch.isfinite(stats).all(-1)
    if not bool(finite.all()):
        first = int((~finite).nonzero()[0])
        raise FloatingPointError(
            f"non-finite loss at update {progress.updates + first + 1} (iteration {progress.iteration}): "
            f"loss_actor={float(stats[first, 1])}, loss_value={float(stats[first, 2])}; "
            "the last good checkpoint is kept"
        )
    progress.updates += n
    means = stats[:, 1:].mean(0).tolist()
    return dict(zip(("loss_actor", "loss_value", *diagnostics), means, strict=True)) if n else {}


def evaluate(
    actor, eval_env, seed: int, iteration: int, run_dir: Path, on_evaluate: EvaluationHook | None = None
) -> dict:
    """Deterministic episodes on the fixed evaluation scenarios (the env reseeded with `seed`)."""
    rollout = run_episode(eval_env, actor, seed=seed)
    result = episode_metrics(rollout)
    if on_evaluate is not None:
        on_evaluate(rollout, iteration, run_dir)
    return result
