"""Tuning LOS and ILOS per vessel and path kind with Optuna: the bar a learned controller must clear.

The search covers the look-ahead (in ship lengths), the heading PID's pole placement (natural
frequency omega_n and damping zeta on the vessel's Nomoto model) and, for ILOS, the integral gain
kappa. Each trial runs the controller on the same `ships` episodes drawn from the *training* start
distribution with the tuning seed (not the training's evaluation seed 2018, never the paper's
scenarios A and B): LOS without current, ILOS in the training's random current (0-2 m/s, any
direction). The objective is the mean over ships of the two tracking returns of Table 1, boundary
and Gaussian (each at most 1 per step), averaged: one LOS serves both reward rows.

Trials live in an Optuna storage (sqlite by default), one study per controller:vessel:path, so an
interrupted tuning resumes: the finished trials are kept and only the missing ones run. The best
values go to `vessel_env/task/tuned_guidance.json`, which `guidance=tuned` reads.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from torchrl.envs import InitTracker, TransformedEnv

from vessel_env.task.config import (
    VESSEL_TASKS,
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    PathConfig,
    RewardConfig,
    SSEConfig,
    VesselConfig,
    VesselName,
    _enum,
    _require,
)
from vessel_env.task.env import ShipPathEnv
from vessel_env.task.guidance import TUNED_FILE, GuidanceConfig, GuidanceKind, LOSAutopilot, tuned_guidance
from vessel_env.task.rollout import episode_metrics, run_episode
from vessel_env.training.config import all_disturbances, curved_path


class Controller(StrEnum):
    los = "los"
    ilos = "ilos"
    plos = "plos"  # previewing LOS (curved paths): the next piece's turn rate fed forward `preview_lengths` ahead


class PathName(StrEnum):
    line = "line"
    curved = "curved"


class Disturbances(StrEnum):
    calm = "calm"  # no wind or waves; ILOS in the random 0-2 m/s current, LOS in none
    all = "all"  # train.py's disturbances=all: drifting current, gusty wind and a sea, for LOS and ILOS alike


@dataclass
class SearchSpace:
    """[low, high] of each searched value; all but zeta are searched on a log scale."""

    lookahead_lengths: list[float] = field(default_factory=lambda: [0.5, 10.0])  # ship lengths
    omega_n: list[float] = field(default_factory=lambda: [0.01, 0.2])  # rad/s
    zeta: list[float] = field(default_factory=lambda: [0.5, 2.0])
    kappa: list[float] = field(default_factory=lambda: [0.05, 5.0])  # ILOS only
    preview_lengths: list[float] = field(default_factory=lambda: [0.25, 10.0])  # PLOS only, ship lengths
    # LOS and PLOS: the heading loop with its integral term (a PID) and without (a PD), a categorical
    # choice; ILOS keeps the PID
    heading_integral: list[bool] = field(default_factory=lambda: [True, False])

    def __post_init__(self) -> None:
        for key in ("lookahead_lengths", "omega_n", "zeta", "kappa", "preview_lengths"):
            r = getattr(self, key)
            _require(len(r) == 2, f"space.{key}", "must be [low, high]", r)
            _require(all(math.isfinite(x) for x in r), f"space.{key}", "must be finite", r)
            _require(r[0] > 0, f"space.{key}", "must have a low end > 0", r)
            _require(r[1] > r[0], f"space.{key}", "is empty or inverted (high must be > low)", r)
        choices = self.heading_integral
        _require(
            len(choices) >= 1 and len(set(choices)) == len(choices) and all(isinstance(c, bool) for c in choices),
            "space.heading_integral",
            "must be a list of distinct booleans ([true, false], [true] or [false])",
            choices,
        )


@dataclass
class TuneLOSConfig:
    """pipelines/tune_los.py: one Optuna study of a controller on a vessel and path kind."""

    vessel: VesselName = VesselName.mariner
    path_kind: PathName = PathName.line  # line or curved (train.py's path=line|curved)
    controller: Controller = Controller.los
    # the conditions tuned for: the calm entry, or the disturbances=all one (stored as "<controller>@all")
    disturbances: Disturbances = Disturbances.calm
    trials: int = 60  # finished trials the study should hold (a resumed study runs only the missing ones)
    ships: int = 64  # episodes per trial, all from the training start distribution
    seed: int = 7  # the tuning episodes' seed (the training evaluation uses 2018)
    # s, each tuning episode (None: the vessel's task, VESSEL_TASKS, as its training's episode); the
    # start distribution and corridor are always the vessel's task
    episode_length: float | None = None
    storage: str = "sqlite:///outputs/tune_los/studies.db"  # or a journal file's path (vessel_env.study.studies)
    space: SearchSpace = field(default_factory=SearchSpace)
    write: bool = True  # store the best values in vessel_env/task/tuned_guidance.json
    compile: bool = True  # compile the env step (~10 s once, then several times faster episodes)

    def __post_init__(self) -> None:
        self.vessel = _enum("vessel", VesselName, self.vessel)
        self.path_kind = _enum("path_kind", PathName, self.path_kind)
        self.controller = _enum("controller", Controller, self.controller)
        self.disturbances = _enum("disturbances", Disturbances, self.disturbances)
        _require(self.trials >= 1, "trials", "must be >= 1", self.trials)
        _require(self.ships >= 1, "ships", "must be >= 1", self.ships)
        if self.episode_length is not None:
            _require(
                math.isfinite(self.episode_length) and self.episode_length > 0,
                "episode_length",
                "must be finite and > 0 s",
                self.episode_length,
            )
        _require(self.seed != 2018, "seed", "must differ from the training evaluation's seed 2018", self.seed)
        if self.controller == Controller.plos:
            _require(
                self.path_kind == PathName.curved,
                "path_kind",
                "must be curved for controller=plos (a straight-line path has no pieces to preview)",
                self.path_kind.value,
            )

    @property
    def task(self) -> dict[str, float]:
        """The tuning episodes' task: the vessel's (VESSEL_TASKS), with `episode_length` where given."""
        task = VESSEL_TASKS[self.vessel.value].env_values()
        if self.episode_length is not None:
            task["episode_length"] = self.episode_length
        return task

    @property
    def study_name(self) -> str:
        calm = self.disturbances == Disturbances.calm
        return f"{self.controller.value}:{self.vessel.value}:{self.path_kind.value}" + ("" if calm else ":all")

    @property
    def entry(self) -> str:
        """The controller's key in the tuned table: "los", or "los@all" for the disturbed entry."""
        calm = self.disturbances == Disturbances.calm
        return self.controller.value + ("" if calm else f"@{self.disturbances.value}")


OBJECTIVE = "mean over the tuning ships of (boundary return + Gaussian return) / 2 over the episode"


def tuning_env(cfg: TuneLOSConfig) -> TransformedEnv:
    """The training's task (start distribution, corridor, reward terms) for the tuning ships, behind the
    InitTracker every evaluation env has: LOS's integral states (ILOS's y_int, the heading PID's e_int)
    start afresh at an episode's start only, which "is_init" marks; without it every step is a start."""
    return TransformedEnv(_tuning_ships(cfg), InitTracker())


def _tuning_ships(cfg: TuneLOSConfig) -> ShipPathEnv:
    path = curved_path() if cfg.path_kind == PathName.curved else PathConfig()
    env_cfg = EnvConfig(num_envs=cfg.ships, compile=cfg.compile, path=path, **cfg.task)
    vessel = VesselConfig(name=cfg.vessel)
    if cfg.disturbances == Disturbances.all:  # the training's disturbances=all, drawn alike
        d = all_disturbances()
        weather = {"wind": d["wind"], "waves": d["waves"]}
        return ShipPathEnv(env_cfg, RewardConfig(), d["current"], SSEConfig(), vessel=vessel, **weather, seed=0)
    current = CurrentConfig(kind=CurrentKind.random if cfg.controller == Controller.ilos else CurrentKind.none)
    return ShipPathEnv(env_cfg, RewardConfig(), current, SSEConfig(), vessel=vessel, seed=0)


def score(env: TransformedEnv, guidance: GuidanceConfig, cfg: TuneLOSConfig) -> dict[str, float]:
    """The controller of `guidance` on the tuning episodes: the objective and the episode metrics."""
    los = guidance.los_config(cfg.vessel.value, cfg.path_kind.value, cfg.controller.value)
    m = episode_metrics(run_episode(env, LOSAutopilot(los, env.base_env.env_cfg.control_interval), seed=cfg.seed))
    return {"objective": (m["return_boundary"] + m["return_gaussian"]) / 2, **m}


def suggest(trial, cfg: TuneLOSConfig) -> GuidanceConfig:
    s = cfg.space
    values = dict(
        lookahead_lengths=trial.suggest_float("lookahead_lengths", *s.lookahead_lengths, log=True),
        omega_n=trial.suggest_float("omega_n", *s.omega_n, log=True),
        zeta=trial.suggest_float("zeta", *s.zeta),
    )
    kappa = trial.suggest_float("kappa", *s.kappa, log=True) if cfg.controller == Controller.ilos else None
    if cfg.controller == Controller.plos:
        values["preview_lengths"] = trial.suggest_float("preview_lengths", *s.preview_lengths, log=True)
    if cfg.controller != Controller.ilos:
        values["heading_integral"] = trial.suggest_categorical("heading_integral", list(s.heading_integral))
    return GuidanceConfig(kind=GuidanceKind.paper, ilos_kappa=kappa, **values)


def tune(cfg: TuneLOSConfig, out_dir: str | Path) -> dict:
    """Run (or resume) the study up to `cfg.trials` finished trials; returns and writes the summary."""
    import optuna

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from vessel_env.study.studies import open_storage

    storage = open_storage(cfg.storage, key="storage")
    study = optuna.create_study(study_name=cfg.study_name, storage=storage, direction="maximize", load_if_exists=True)
    check_study_settings(study, cfg)
    if not study.trials:  # a new study: its first trials are the committed entry's values
        for params in warm_start(cfg):
            study.enqueue_trial(params)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    # seeded per invocation by the trials stored: a resumed study does not replay its first suggestions
    study.sampler = optuna.samplers.TPESampler(seed=cfg.seed + len(study.trials))
    env = tuning_env(cfg)

    def objective(trial) -> float:
        result = score(env, suggest(trial, cfg), cfg)
        for key in ("return_boundary", "return_gaussian", "terminated_fraction", "steady_abs_y_e"):
            trial.set_user_attr(key, result[key])
        if not math.isfinite(result["objective"]):
            raise optuna.TrialPruned(f"non-finite objective {result['objective']}")
        return result["objective"]

    t0 = time.perf_counter()
    missing = cfg.trials - len(done)
    print(f"study {cfg.study_name}: {len(done)} finished trials stored, {max(missing, 0)} to run", flush=True)
    if missing > 0:
        study.optimize(objective, n_trials=missing, catch=(ValueError, RuntimeError))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best = study.best_trial
    paper = score(env, GuidanceConfig(kind=GuidanceKind.paper), cfg)
    params = dict(best.params)
    params.setdefault("kappa", 0.0)
    params.setdefault("heading_integral", True)
    preview = {"preview_lengths": params["preview_lengths"]} if cfg.controller == Controller.plos else {}
    summary = {
        "controller": cfg.controller.value,
        "vessel": cfg.vessel.value,
        "path": cfg.path_kind.value,
        "lookahead_lengths": params["lookahead_lengths"],
        "omega_n": params["omega_n"],
        "zeta": params["zeta"],
        "kappa": params["kappa"],
        "heading_integral": params["heading_integral"],
        **preview,
        "objective": best.value,
        "return_boundary": best.user_attrs.get("return_boundary"),
        "return_gaussian": best.user_attrs.get("return_gaussian"),
        "terminated_fraction": best.user_attrs.get("terminated_fraction"),
        "paper": {k: paper[k] for k in ("objective", "return_boundary", "return_gaussian", "terminated_fraction")},
        "trials": len(complete),
        "trials_failed": len(study.trials) - len(complete),
        "best_trial": best.number,
        "tuning_seed": cfg.seed,
        "ships": cfg.ships,
        "episode_length_s": cfg.task["episode_length"],
        "task": cfg.task,
        "current": "random 0-2 m/s" if cfg.controller == Controller.ilos else "none",
        **(
            {}
            if cfg.disturbances == Disturbances.calm
            else {"current": "gauss_markov about 0-2 m/s", "disturbances": cfg.disturbances.value, "entry": cfg.entry}
        ),
        "objective_name": OBJECTIVE,
        "space": searched_space(cfg),
        "sampler": f"TPE (seed {cfg.seed})",
        "wall_time_s_this_invocation": time.perf_counter() - t0,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if cfg.write:
        write_tuned(summary)
        (out.parent / "tuned.md").write_text(tuned_table_markdown() + "\n")
    return summary


def warm_start(cfg: TuneLOSConfig) -> list[dict]:
    """The first trials of a new study: the committed entry of its controller, vessel:path and conditions
    (vessel_env/task/tuned_guidance.json), with each heading loop the space offers for LOS and PLOS, so a
    study ends at least where the committed values score on its episodes. Values outside the space are
    clipped to it; none where nothing is committed."""
    entry = tuned_guidance().get(cfg.vessel.value, {}).get(cfg.path_kind.value, {}).get(cfg.entry)
    if entry is None:
        return []
    space = searched_space(cfg)
    keys = ["lookahead_lengths", "omega_n", "zeta"]
    keys += ["kappa"] * (cfg.controller == Controller.ilos) + ["preview_lengths"] * (cfg.controller == Controller.plos)
    point = {k: min(max(float(entry[k]), space[k][0]), space[k][1]) for k in keys}
    if cfg.controller != Controller.ilos:
        return [point | {"heading_integral": choice} for choice in space["heading_integral"]]
    return [point]


def study_settings(cfg: TuneLOSConfig) -> dict:
    """What makes a study's trials comparable: a resumed study must have been started with the same."""
    return {
        "ships": cfg.ships,
        "seed": cfg.seed,
        "episode_length": cfg.task["episode_length"],
        **({} if cfg.task == VESSEL_TASKS["mariner"].env_values() else {"task": cfg.task}),
        "space": searched_space(cfg),
        "objective": OBJECTIVE,
    }


def searched_space(cfg: TuneLOSConfig) -> dict[str, list[float]]:
    """The space's ranges as stored with a study (the preview's only for PLOS, whose alone it is; the
    heading loop's choice for LOS and PLOS)."""
    space = {k: list(v) for k, v in vars(cfg.space).items()}
    if cfg.controller != Controller.plos:
        del space["preview_lengths"]
    if cfg.controller == Controller.ilos:
        del space["heading_integral"]
    return space


def check_study_settings(study, cfg: TuneLOSConfig) -> None:
    """Record the settings in a new study; refuse to add trials to a study started with other settings."""
    wanted = study_settings(cfg)
    stored = study.user_attrs.get("settings")
    if stored is None:
        study.set_user_attr("settings", wanted)
    elif stored != wanted:
        changed = sorted(k for k in wanted if stored.get(k) != wanted[k])
        was = ", ".join(f"{k}={stored.get(k)}" for k in changed)
        raise ValueError(
            f"study {cfg.study_name} in {cfg.storage} was started with {was}"
            f", not {', '.join(f'{k}={wanted[k]}' for k in changed)}: its trials would not be comparable; "
            "pass another storage to tune these settings"
        )


def write_tuned(summary: dict, file: Path = TUNED_FILE) -> None:
    """Store a study's best values as the vessel:path entry of its controller (the other entries kept)."""
    table = tuned_guidance() if file == TUNED_FILE else (json.loads(file.read_text()) if file.is_file() else {})
    keep = {
        k: v
        for k, v in summary.items()
        if k not in ("controller", "vessel", "path", "entry", "wall_time_s_this_invocation")
    }
    entry = summary.get("entry", summary["controller"])  # "los", or "los@all" tuned under disturbances=all
    table.setdefault(summary["vessel"], {}).setdefault(summary["path"], {})[entry] = keep
    # replaced whole, never half written: trainings and studies read the table while a tuning stores
    tmp = file.with_name(f".{file.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(table, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, file)


def tuned_table_markdown(table: dict | None = None) -> str:
    """The tuned LOS and ILOS of every vessel:path beside the paper's on the same tuning episodes."""
    table = tuned_guidance() if table is None else table
    lines = [
        "| controller | vessel | path | look-ahead (L) | omega_n (rad/s) | zeta | heading loop | kappa | preview (L) | "
        "objective, tuned | objective, paper's | boundary / Gaussian return, tuned | lost ships, tuned / paper's | "
        "trials |",
        "|---|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    entries = [(c.value, c.value.upper()) for c in Controller]
    disturbed = [d for d in Disturbances if d != Disturbances.calm]
    entries += [(f"{c}@{d}", f"{c.value.upper()}, disturbances={d}") for d in disturbed for c in Controller]
    for key, label in entries:
        for vessel in VesselName:
            for path in PathName:
                e = table.get(vessel.value, {}).get(path.value, {}).get(key)
                if e is None:
                    continue
                p = e["paper"]
                preview = f"{e['preview_lengths']:.2f}" if "preview_lengths" in e else "-"
                lines.append(
                    f"| {label} | {vessel.value} | {path.value} | {e['lookahead_lengths']:.2f} | "
                    f"{e['omega_n']:.4f} | {e['zeta']:.2f} | {'PID' if e.get('heading_integral', True) else 'PD'} | "
                    f"{e['kappa']:.3f} | {preview} | {e['objective']:.1f} | "
                    f"{p['objective']:.1f} | {e['return_boundary']:.1f} / {e['return_gaussian']:.1f} | "
                    f"{100 * e['terminated_fraction']:.0f} % / {100 * p['terminated_fraction']:.0f} % | {e['trials']} |"
                )
    return "\n".join(lines)
