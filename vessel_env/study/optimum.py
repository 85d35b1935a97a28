"""The clairvoyant optimum of a scenario: the best rudder sequence for a start, path and current known
in advance, found by gradient ascent through the simulator (`vessel_env.task.planning`).

For each start controller (the tuned LOS, and the tuned ILOS where a current flows) the commands are
the controller's own plus a correction per control step, optimised over the whole episode in closed
loop (`planning.rollout`), on a smooth surrogate of the reward. The best sequence found is then
replayed open loop through the scenario's own env and scored with the true reward; that replay is
the optimum reported. It is a lower bound on the true maximum and an upper bound on what the
controllers it is compared with reach only up to local optima: the starts' results are kept
side by side (their spread is the check), and the optimum is never below a start's own return,
which is its first iterate.

Each (scenario, reward variant) is cached as one JSON file under the cache directory, keyed by a
hash of everything that determines it, so a study that stops resumes with what is missing.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from vessel_env.study.scenarios import (
    VARIANTS,
    ScenarioConfig,
    reward_config,
    run_scenario,
    scenario_env,
    scenario_start,
)
from vessel_env.task.control_step import REWARD_TERMS
from vessel_env.task.guidance import GuidanceConfig, bar_controllers
from vessel_env.task.planning import Surrogate, optimise_commands, plan_start


@dataclass
class OptimumConfig:
    """How the clairvoyant optimum is searched (the scenario and reward come from the caller)."""

    iterations: int = 150  # Adam steps over the whole episode, per start controller
    lr: float = 0.01  # Adam's step on the correction, in units of the rudder limit
    # the feedback controllers whose commands the corrections start from ("los", "ilos": tuned, the
    # vessel's line task); ILOS only where a current flows (in calm water it is LOS)
    starts: list[str] = field(default_factory=lambda: ["los", "ilos"])
    surrogate: Surrogate = field(default_factory=Surrogate)
    compile: bool = True  # the compiled control step, forward and backward (~1 min to compile per batch)
    # on a task's evaluation starts, which of its bar controllers the corrections start from: "all", or
    # the "strongest" on those starts alone (the optimum is then above every bar's mean, at a third the cost)
    task_starts: str = "strongest"

    def __post_init__(self) -> None:
        if isinstance(self.surrogate, dict):
            self.surrogate = Surrogate(**self.surrogate)
        if not (isinstance(self.iterations, int) and self.iterations >= 0):
            raise ValueError(f"optimum.iterations must be an integer >= 0, got {self.iterations!r}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"optimum.lr must be finite and > 0, got {self.lr!r}")
        if self.task_starts not in ("all", "strongest"):
            raise ValueError(f"optimum.task_starts must be all or strongest, got {self.task_starts!r}")
        unknown = [s for s in self.starts if s not in ("los", "ilos")]
        if unknown or not self.starts:
            raise ValueError(f"optimum.starts must name los and/or ilos, got {self.starts!r}")


def variant_weights(variants: list[str]) -> torch.Tensor:
    """(V, 3) weights over REWARD_TERMS of Table 1's reward variants, in the given order."""
    rows = []
    for name in variants:
        if name not in VARIANTS:
            raise ValueError(f"unknown reward variant {name!r}; one of {list(VARIANTS)}")
        term, penalised = VARIANTS[name]
        rows.append([float(term == t) if t != "rudder_rate" else float(penalised) for t in REWARD_TERMS])
    return torch.tensor(rows)


class CommandReplay(TensorDictModuleBase):
    """An open-loop policy: ship i's command at step k is `commands[i, k]` (rad), read by the time t."""

    def __init__(self, commands: torch.Tensor, control_interval: float) -> None:
        super().__init__()
        self.in_keys, self.out_keys = ["t"], ["action"]
        self.commands, self.h = commands, control_interval

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        k = torch.round(td.get("t") / self.h).long().clamp(0, self.commands.shape[-1] - 1)
        td.set("action", self.commands.gather(-1, k.unsqueeze(-1)).to(td.get("t").dtype))
        return td


def guidance_spec(controllers: dict[str, tuple[GuidanceConfig, str]], vessel: str, path: str) -> dict:
    """The start controllers as resolved now (look-ahead, heading loop, kappa: `GuidanceConfig.los_config`),
    for a cache key: an optimum found from a controller tuned otherwise is not found again."""
    return {name: asdict(g.los_config(vessel, path, c)) for name, (g, c) in sorted(controllers.items())}


def cache_key(
    scenario: ScenarioConfig, variant: str, rudder_penalty: float, vessel: str, cfg: OptimumConfig, sub_step: float
) -> str:
    spec = {"scenario": asdict(scenario), "variant": variant, "c": rudder_penalty, "vessel": vessel, "h": sub_step}
    spec["guidance"] = guidance_spec({s: (GuidanceConfig(), s) for s in cfg.starts}, vessel, "line")
    settings = {k: v for k, v in asdict(cfg).items() if k not in ("compile", "task_starts")}  # not a scenario's
    spec["optimum"] = settings | {"compile": None}
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]


def scenario_optimum(
    scenario: ScenarioConfig,
    variants: list[str],
    rudder_penalty: float,
    cfg: OptimumConfig,
    *,
    name: str = "scenario",
    vessel: str = "mariner",
    cache_dir: str | Path | None = None,
    sub_step: float = 0.1,
    cached_only: bool = False,
) -> dict[str, dict]:
    """The clairvoyant optimum of `scenario` under each of Table 1's reward `variants` (every term scored
    with the penalty's c = `rudder_penalty`): {variant: {"optimum", "starts", "start_returns",
    "history", "commands"}}. Cached variants are read back, the missing ones computed in one batch.
    `sub_step` is the env's integrator step (the evaluation's 0.1 s). With `cached_only` nothing is
    computed: the cached variants alone.
    """
    if vessel != "mariner":
        raise ValueError(f"the paper's scenarios are the Mariner's; vessel={vessel!r} has no scenario env here")
    cache = Path(cache_dir) if cache_dir is not None else None
    out, missing = {}, []
    for variant in variants:
        path = (
            cache / f"{name}_{cache_key(scenario, variant, rudder_penalty, vessel, cfg, sub_step)}.json"
            if cache
            else None
        )
        if path is not None and path.is_file():
            out[variant] = json.loads(path.read_text())
        else:
            missing.append((variant, path))
    if not missing or cached_only:
        return out
    starts = [s for s in cfg.starts if s == "los" or scenario.current_speed > 0]
    todo = [v for v, _ in missing]
    ships = len(todo)
    env = scenario_env(scenario, reward_config(rudder_penalty), num_envs=ships, sub_step=sub_step, compile=cfg.compile)
    base = env.base_env
    p = base._control_step_params
    h = p.control_interval
    weights = variant_weights(todo).to(base.dtype).to(base.device)
    feedbacks = {s: GuidanceConfig().policy(vessel, "line", h, s) for s in starts}
    first = env.reset(scenario_start(base, scenario), set_state=True)
    best_commands, results = ascend_from(p, base, first, feedbacks, cfg, name, weights)
    found = {
        v: {
            "starts": {s: float(r.value[i]) for s, r in results.items()},
            "start_returns": {s: float(r.start_value[i]) for s, r in results.items()},
            "history": {s: [round(x, 3) for x in r.history] for s, r in results.items()},
        }
        for i, v in enumerate(todo)
    }
    # the optimum is what the scenario's own env gives the best sequence, replayed open loop
    replay = run_scenario(env, scenario, CommandReplay(best_commands, h))
    terms = torch.stack([replay["next", "reward_terms", t] for t in REWARD_TERMS], -1)  # (B, T, 3)
    replayed = (terms.double() * weights.double()[:, None]).sum((-1, -2))
    for i, (variant, path) in enumerate(missing):
        entry = found[variant] | {
            "optimum": float(replayed[i]),
            "commands": [round(float(c), 7) for c in best_commands[i]],
        }
        out[variant] = entry
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(entry))
    return out


def ascend_from(p, base, first, feedbacks: dict, cfg: OptimumConfig, label: str, weights=None) -> tuple:
    """The whole-episode ascent (closed loop) from each feedback controller of `feedbacks` {name: policy},
    for the ships of `base` from `first` (the env's reset): the best sequence per ship over every start
    (B, T) and each start's `Optimised`."""
    ships, steps = base.batch_size[0], base.env_cfg.steps_per_episode
    best = torch.full((ships,), -math.inf, dtype=torch.float64, device=base.device)
    best_commands, results = None, {}
    for name, feedback in feedbacks.items():
        result = optimise_commands(
            p,
            plan_start(base, first),
            torch.zeros(ships, steps, dtype=base.dtype, device=base.device),
            base.vessel.delta_max,
            steps=steps,
            iterations=cfg.iterations,
            lr=cfg.lr,
            surrogate=cfg.surrogate,
            compiled=cfg.compile,
            feedback=feedback,
            first=first,
            weights=weights,
            label=f"{label}: the optimum from {name}",
        )
        results[name] = result
        value = result.value.double()
        better = value > best
        best_commands = torch.where(
            better[:, None], result.commands, result.commands if best_commands is None else best_commands
        )
        best = torch.where(better, value, best)
    return best_commands, results


class ActorFeedback(TensorDictModuleBase):
    """A training run's exported actor as a closed-loop start of the ascent: observation -> action, in
    the env's dtype and device, differentiable in the observation (its own weights frozen)."""

    def __init__(self, module: torch.nn.Module) -> None:
        super().__init__()
        self.in_keys, self.out_keys = ["observation"], ["action"]
        self.module = module
        for parameter in self.module.parameters():
            parameter.requires_grad_(False)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        observation = td.get("observation")
        action = self.module(observation.to("cpu", torch.float32))
        td.set("action", action.to(observation.device, observation.dtype))
        return td


def learner_start(run: str | Path, conf) -> tuple[ActorFeedback, str]:
    """The exported actor of the training run `run` as a start of a task's ascent, and its digest (a hash
    of its parameters and buffers, by name: what keys the cache, wherever the file lies and whatever
    metadata it carries). The run must observe what the task's env observes."""
    from vessel_env.study.scenarios import load_policy
    from vessel_env.task.env import observation_names

    loaded = load_policy(run)
    reads, observed = list(observation_names(loaded.config["env"])), list(observation_names(conf.env))
    if reads != observed:
        raise ValueError(f"learner start {run}: its actor reads {reads}, the task's env observes {observed}")
    digest = hashlib.sha256()
    for name, tensor in sorted(loaded.module.state_dict().items()):
        digest.update(name.encode() + tensor.detach().cpu().contiguous().numpy().tobytes())
    return ActorFeedback(loaded.module), digest.hexdigest()[:16]


def _task_file(cache: Path | None, vessel: str, path: str, spec: dict) -> Path | None:
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]
    return cache / f"task_{vessel}_{path}_{digest}.json" if cache is not None else None


def task_optimum(
    vessel: str,
    path: str,
    cfg: OptimumConfig,
    cache_dir: str | Path | None = None,
    overrides: tuple[str, ...] = (),
    cached_only: bool = False,
    learner: str | Path | None = None,
) -> dict | None:
    """The clairvoyant optimum on a task's evaluation starts: the training config of `vessel=<vessel>
    path=<path>` (and `overrides`), its evaluation env and seed, one ship per start (what the learner
    benchmark's final return is scored on, in the task's reward). The corrections start from the
    controllers of the task's bar (`bar_controllers`; `cfg.task_starts`) and, with `learner` (a training run of
    the task), from that run's exported actor (the bar controllers' ascents read from the cache where it
    holds the task without a learner); per ship the best is kept, then the sequences are replayed
    through the evaluation env. Returns {"optimum": the mean return over the starts, "per_ship", "bars":
    each bar controller's own mean, "learner": the learner's own mean (with `learner`), "starts": the
    optimum's mean from each}.
    """
    from vessel_env.study.seeds import _setting_config
    from vessel_env.task.guidance import path_key
    from vessel_env.task.rollout import alive_mask, episode_metrics, run_episode
    from vessel_env.training.builders import make_env

    conf = _setting_config(f"vessel={vessel} path={path}", overrides)
    cache = Path(cache_dir) if cache_dir is not None else None
    spec = {"task": f"{vessel}:{path}", "overrides": list(overrides), "optimum": {**asdict(cfg), "compile": None}}
    spec["guidance"] = guidance_spec(bar_controllers(conf), vessel, path_key(conf.env.path))
    actor, bars_only = None, None
    if learner is not None:  # keyed by the actor itself too; without one, the bars-only task's key
        bars_only = _task_file(cache, vessel, path, spec)
        actor, spec["learner"] = learner_start(learner, conf)
    file = _task_file(cache, vessel, path, spec)
    if file is not None and file.is_file():
        return json.loads(file.read_text())
    if cached_only:
        return None
    env = make_env(conf, num_envs=conf.eval.num_envs, seed=conf.eval.seed)
    base = env.base_env
    p, h = base._control_step_params, conf.env.control_interval
    # the bar controllers' ascents where the cache holds them already: only the learner's is run
    earlier = json.loads(bars_only.read_text()) if bars_only is not None and bars_only.is_file() else None
    if earlier is not None:
        found, feedbacks = {"bars": earlier["bars"]}, {}
    else:
        found = {"bars": {}}
        feedbacks = {
            name: guidance.policy(vessel, path_key(conf.env.path), h, controller)
            for name, (guidance, controller) in bar_controllers(conf).items()
        }
        for name, feedback in feedbacks.items():
            found["bars"][name] = episode_metrics(run_episode(env, feedback, seed=conf.eval.seed))["return"]
        if cfg.task_starts == "strongest":
            strongest = max(found["bars"], key=found["bars"].get)
            feedbacks = {strongest: feedbacks[strongest]}
    if actor is not None:
        feedbacks["learner"] = actor
        found["learner"] = episode_metrics(run_episode(env, actor, seed=conf.eval.seed))["return"]
    base.set_seed(conf.eval.seed)
    first = env.reset()
    best_commands, results = ascend_from(p, base, first, feedbacks, cfg, f"{vessel}:{path}")
    found["starts"] = {name: float(r.value.double().mean()) for name, r in results.items()}
    found["history"] = {name: [round(x, 3) for x in r.history] for name, r in results.items()}
    if earlier is not None:  # per ship the better of the cached sequence and the learner's ascent
        value = results["learner"].value.double()
        cached = torch.tensor(earlier["commands"], dtype=best_commands.dtype, device=best_commands.device)
        keep = torch.tensor(earlier["per_ship"], dtype=value.dtype, device=value.device) >= value
        best_commands = torch.where(keep[:, None], cached, best_commands)
        found["starts"] = earlier["starts"] | found["starts"]
        found["history"] = earlier["history"] | found["history"]
    replay = run_episode(env, CommandReplay(best_commands, h), seed=conf.eval.seed)
    per_ship = (replay["next", "reward"][..., 0].double() * alive_mask(replay)).sum(-1)
    entry = found | {
        "task": f"{vessel}:{path}",
        "optimum": episode_metrics(replay)["return"],
        "per_ship": per_ship.tolist(),
        "commands": [[round(float(c), 6) for c in row] for row in best_commands],
    }
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_text(json.dumps(entry))
    return entry
