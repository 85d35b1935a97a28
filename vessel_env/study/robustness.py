"""The disturbance study (`pipelines/reproduce.py study=disturbances`): trained-on x evaluated-on over calm
water, current, a drifting current, wind and waves, for every vessel and path kind.

Per cell ("<vessel>:<path>"), the default DDPG trained in calm water (`<vessel>_<path>_calm`) and trained
with every disturbance randomised (`disturbances=all`: `<vessel>_<path>_all`) is evaluated on each of
`conditions()` beside the tuned guidance: LOS and ILOS (and on curved paths the previewing LOS) as tuned
in calm water, and as tuned under `disturbances=all` where the tuned table holds those entries
(`pipelines/tune_los.py disturbances=all`). The DRL trained with the disturbances is also evaluated with
the steady-state-error compensation (`vessel_env.task.sse`) on.

Every controller meets the same ships: `num_envs` starts of the cell's task drawn with `seed`, each ship
with its own draw of the condition's disturbances. Per (cell, controller, condition): return, settled
|y_e| (m, each ship's last 200 s), rudder total variation (deg) and the share of ships that left the
corridor; for the DRL rows the mean and 95 % bootstrap interval over the training seeds, and the ships
each seed lost that the tuned ILOS of the same conditions kept.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule

from vessel_env.compiling import graph_budget
from vessel_env.study.metrics import write_json
from vessel_env.study.stats import mean_ci
from vessel_env.task.config import (
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    RewardConfig,
    SSEConfig,
    VesselConfig,
    WavesConfig,
    WavesKind,
    WindConfig,
    WindKind,
    _require,
)
from vessel_env.task.env import OPTIONAL_OBSERVATIONS
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, tuned_guidance
from vessel_env.task.rollout import run_episode, ship_metrics_of
from vessel_env.training.config import all_disturbances, curved_path

CELLS = ("mariner:line", "container:line", "tanker:line", "mariner:curved", "container:curved", "tanker:curved")
TRAINED_ON = ("calm", "all")  # the variants' suffixes: trained in calm water, trained with disturbances=all
METRICS = {
    "return": "return",
    "steady_abs_y_e": "settled |y_e| (m)",
    "rudder_total_variation": "rudder total variation (deg)",
    "terminated_fraction": "ships lost (share)",
}
# the figure's two axes: the mean wind speed (m/s) and the significant wave height (m) of each condition
WIND_AXIS = {"calm": 0.0, "wind 10 m/s": 10.0, "wind 20 m/s": 20.0}
WAVE_AXIS = {"calm": 0.0, "waves Hs 2 m": 2.0, "waves Hs 4 m": 4.0}


def conditions() -> dict[str, dict]:
    """The evaluation conditions: the ShipPathEnv keywords `current`, `wind` and `waves` of each. The
    drifting current, the gusts and the sea's periods are those of `disturbances=all`; the wind and wave
    conditions fix its mean speed or height, every direction drawn per ship."""
    d = all_disturbances()
    waves = d["waves"]

    def sea(hs: float) -> WavesConfig:
        return WavesConfig(
            kind=WavesKind.jonswap,
            Hs_min=hs,
            Hs_max=hs,
            peak_period_min=waves.peak_period_min,
            peak_period_max=waves.peak_period_max,
        )

    return {
        "calm": {},
        "current": {"current": CurrentConfig(kind=CurrentKind.random)},
        "drifting current": {"current": d["current"]},
        "wind 10 m/s": {"wind": WindConfig(kind=WindKind.gusty, speed_min=10.0, speed_max=10.0)},
        "wind 20 m/s": {"wind": WindConfig(kind=WindKind.gusty, speed_min=20.0, speed_max=20.0)},
        "waves Hs 2 m": {"waves": sea(2.0)},
        "waves Hs 4 m": {"waves": sea(4.0)},
        "all": {k: d[k] for k in ("current", "wind", "waves")},
    }


def parse_cell(cell: str) -> tuple[str, str]:
    vessel, _, path = cell.partition(":")
    known = {c.partition(":")[0] for c in CELLS}
    if vessel not in known or path not in ("line", "curved"):
        raise ValueError(f"cells: {cell!r} must be <vessel>:<path> with vessel in {sorted(known)} and path line|curved")
    return vessel, path


def variant_name(cell: str, trained_on: str) -> str:
    vessel, path = parse_cell(cell)
    return f"{vessel}_{path}_{trained_on}"


def disturbance_variants(cells: list[str] | tuple[str, ...], agent: list[str]) -> dict[str, list[str]]:
    """The study's trainings: per cell, `agent` on the cell's task in calm water and with disturbances=all."""
    variants = {}
    for cell in cells:
        vessel, path = parse_cell(cell)
        task = [*agent, f"vessel={vessel}", f"path={path}"]
        variants[variant_name(cell, "calm")] = task
        variants[variant_name(cell, "all")] = [*task, "disturbances=all"]
    return variants


@dataclass
class DisturbanceStudyConfig:
    """study=disturbances: which cells, and the evaluation's ships."""

    cells: list[str] = field(default_factory=lambda: list(CELLS))
    num_envs: int = 16  # ships per (cell, condition), the training evaluation's count
    seed: int = 2018  # their starts and disturbance draws: the training evaluation's seed
    compile: bool = True  # compile each evaluation env's control step (once per cell x condition)
    episode_length: float | None = None  # s; None: the cell's task's (VESSEL_TASKS), as its trainings'
    sub_step: float = 0.1  # s, the integrator step (the training default)
    # an earlier run's metrics.json (e.g. docs/reproduction/disturbances/metrics.json): its cells that this
    # run evaluates none of are reported beside this run's, so the report grows across machines
    merge: str | None = None

    def __post_init__(self) -> None:
        _require(len(self.cells) >= 1, "disturbances.cells", "needs at least one <vessel>:<path>", self.cells)
        for cell in self.cells:
            try:
                parse_cell(cell)
            except ValueError as err:
                raise ValueError(f"disturbances.{err}") from None
        _require(len(set(self.cells)) == len(self.cells), "disturbances.cells", "must not repeat", self.cells)
        _require(self.num_envs >= 1, "disturbances.num_envs", "must be >= 1", self.num_envs)
        length = self.episode_length
        _require(
            length is None or (math.isfinite(length) and length > 0),
            "disturbances.episode_length",
            "must be a finite number of seconds > 0 (or unset: the task's)",
            length,
        )
        _require(self.sub_step > 0, "disturbances.sub_step", "must be > 0 s", self.sub_step)
        if self.merge is not None:
            merged_cells(self)  # an unreadable file or other conditions fail before anything runs

    def evaluation(self) -> dict:
        """What every cell of one report shares: its ships, their seed and the integrator step."""
        return {
            "num_envs": self.num_envs,
            "seed": self.seed,
            "episode_length": self.episode_length,
            "sub_step": self.sub_step,
        }


def merged_cells(cfg: DisturbanceStudyConfig) -> dict[str, dict]:
    """The cells of an earlier run's metrics.json (`disturbances.merge`), refused unless it holds this
    study's conditions in their order and (where it records them) the same evaluation ships: one report
    compares every cell on the same conditions."""
    path = Path(cfg.merge)
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"disturbances.merge: cannot read {str(path)!r} as the study's metrics.json ({err})") from None
    if not isinstance(stored, dict) or not isinstance(stored.get("cells"), dict):
        raise ValueError(f"disturbances.merge: {str(path)!r} holds no 'cells' (not a disturbance study's metrics.json)")
    if stored.get("conditions") != list(conditions()):
        raise ValueError(
            f"disturbances.merge: {str(path)!r} was evaluated on the conditions {stored.get('conditions')}, "
            f"not this study's {list(conditions())}"
        )
    ours = cfg.evaluation()
    theirs = stored.get("evaluation", ours)  # a metrics.json written before it recorded them: unchecked
    differ = sorted(k for k in ours if k in theirs and theirs[k] != ours[k])
    if differ:
        raise ValueError(
            f"disturbances.merge: {str(path)!r} was evaluated with "
            + ", ".join(f"disturbances.{k}={theirs[k]!r}" for k in differ)
            + ", this study with "
            + ", ".join(f"{ours[k]!r}" for k in differ)
        )
    unknown = [cell for cell in stored["cells"] if cell not in CELLS]
    if unknown:
        raise ValueError(f"disturbances.merge: {str(path)!r} holds unknown cells {unknown}")
    return stored["cells"]


def condition_env(cell: str, condition: dict, observe: dict[str, bool], cfg: DisturbanceStudyConfig):
    """The evaluation env of a cell under a condition: the cell's task, the boundary reward (the
    training's), the runs' observation layout (`observe`: each optional entry on or off)."""
    from torchrl.envs import InitTracker, TransformedEnv

    from vessel_env.task.env import ShipPathEnv

    vessel, path = parse_cell(cell)
    env_cfg = EnvConfig.for_vessel(
        vessel,
        num_envs=cfg.num_envs,
        compile=cfg.compile,
        path=curved_path() if path == "curved" else EnvConfig().path,
        sub_step=cfg.sub_step,
        **({} if cfg.episode_length is None else {"episode_length": cfg.episode_length}),
        **observe,
    )
    base = ShipPathEnv(
        env_cfg,
        RewardConfig(),
        condition.get("current", CurrentConfig(kind=CurrentKind.none)),
        SSEConfig(),
        vessel=VesselConfig(name=vessel),
        wind=condition.get("wind"),
        waves=condition.get("waves"),
        seed=cfg.seed,
    )
    return TransformedEnv(base, InitTracker())


def guidance_controllers(cell: str) -> dict[str, tuple[GuidanceConfig, str]]:
    """The tuned guidance of a cell: LOS, ILOS (and PLOS on curved paths) tuned in calm water, and the
    same tuned under disturbances=all where the tuned table has them."""
    vessel, path = parse_cell(cell)
    names = ["los", "ilos"] + (["plos"] if path == "curved" else [])
    entries = tuned_guidance().get(vessel, {}).get(path, {})
    out = {}
    for disturbances in ("calm", "all"):
        for name in names:
            key = name if disturbances == "calm" else f"{name}@all"
            if key in entries:
                label = f"{name.upper()}, tuned" + ("" if disturbances == "calm" else " under all")
                out[label] = (GuidanceConfig(kind=GuidanceKind.tuned, disturbances=disturbances), name)
    return out


def _summary(per_seed: list[dict[str, float]]) -> dict:
    return {key: mean_ci([m[key] for m in per_seed]) for key in METRICS}


def evaluate_cell(cell: str, runs: dict[str, list[Path]], cfg: DisturbanceStudyConfig) -> dict:
    """Every controller of a cell on every condition. `runs`: {"calm": [run dirs], "all": [run dirs]}."""
    from vessel_env.study.reproduction import EvaluateConfig, sse_policy
    from vessel_env.study.scenarios import load_policy

    loaded = {on: [load_policy(r) for r in dirs] for on, dirs in runs.items()}
    every = [p for ps in loaded.values() for p in ps]
    observe = {flag: bool(every[0].config["env"].get(flag, False)) for flag, _ in OPTIONAL_OBSERVATIONS}
    for p in every:
        seen = {flag: bool(p.config["env"].get(flag, False)) for flag, _ in OPTIONAL_OBSERVATIONS}
        if seen != observe:
            raise ValueError(f"{p.run_dir}: observes {seen}, the cell's other runs {observe}")
    vessel, path = parse_cell(cell)
    h = EnvConfig.for_vessel(vessel).control_interval
    guidance = guidance_controllers(cell)
    # what each row is: a guidance (its controller, and the conditions it was tuned in) or a DRL (the
    # conditions it was trained in, SSE on or off); the bars are found from this, not from the labels
    rows: dict[str, dict] = {
        label: {"kind": "guidance", "controller": controller, "tuned": g.disturbances}
        for label, (g, controller) in guidance.items()
    }
    for on in loaded:
        label = drl_label(on)
        rows[label] = {"kind": "drl", "trained": on, "sse": False}
        if on == "all":
            rows[label + " + SSE"] = {"kind": "drl", "trained": on, "sse": True}
    result: dict = {"controllers": {}, "seeds": {}, "lost_ilos_kept": {}, "rows": rows}
    for name, condition in conditions().items():
        env = condition_env(cell, condition, observe, cfg)
        ships: dict[str, list[dict]] = {}
        for label, (g, controller) in guidance.items():
            ships[label] = [episode_metrics_per_ship(env, g.policy(vessel, path, h, controller), cfg.seed)]
        for on, policies in loaded.items():
            label = drl_label(on)
            ships[label] = [episode_metrics_per_ship(env, _actor(p), cfg.seed) for p in policies]
            result["seeds"][label] = [int(p.config["train"]["seed"]) for p in policies]
            if on == "all":
                sse = [sse_policy(EvaluateConfig(), _actor(p)) for p in policies]
                ships[label + " + SSE"] = [episode_metrics_per_ship(env, policy, cfg.seed) for policy in sse]
                result["seeds"][label + " + SSE"] = result["seeds"][label]
        for label, per_seed in ships.items():
            row = result["controllers"].setdefault(label, {})
            row[name] = {**_summary([_mean(s) for s in per_seed]), "per_seed": [_mean(s) for s in per_seed]}
            # the ILOS of the same conditions as the DRL's training: a ship it kept that a DRL seed lost
            bar = ilos_bar(result, label)
            if bar is not None:
                kept = ~ships[bar][0]["lost"]
                lost = [int((s["lost"] & kept).sum()) for s in per_seed]
                result["lost_ilos_kept"].setdefault(label, {})[name] = {"ilos": bar, "per_seed": lost}
        print(f"{cell} {name}: " + ", ".join(f"{k} {_mean(v[0])['return']:.0f}" for k, v in ships.items()), flush=True)
    return result


def drl_label(trained_on: str) -> str:
    return f"DRL, trained {'in calm water' if trained_on == 'calm' else 'with all'}"


def ilos_bar(result: dict, label: str) -> str | None:
    """The row of the ILOS tuned in the same conditions as a DRL row's training (None: not a DRL row, or
    no such ILOS in the tuned table)."""
    rows = result["rows"]
    if rows.get(label, {}).get("kind") != "drl":
        return None
    trained = rows[label]["trained"]
    matches = [
        name
        for name, row in rows.items()
        if row["kind"] == "guidance" and row["controller"] == "ilos" and row["tuned"] == trained
    ]
    return matches[0] if matches else None


def strongest_guidance(result: dict, condition: str) -> str | None:
    """The guidance row with the highest return under a condition."""
    rows = result["controllers"]
    guidance = [n for n, row in result["rows"].items() if row["kind"] == "guidance" and condition in rows.get(n, {})]
    return max(guidance, key=lambda n: rows[n][condition]["return"]["mean"], default=None)


def _actor(loaded) -> TensorDictModule:
    return TensorDictModule(loaded.module, in_keys=["observation"], out_keys=["action"])


def episode_metrics_per_ship(env, policy, seed: int) -> dict[str, torch.Tensor]:
    """One episode of every ship of `env` from its starts drawn with `seed`: each ship's metrics (B,) and
    "lost", whether it left the corridor."""
    rollout = run_episode(env, policy, seed=seed)
    metrics = ship_metrics_of(rollout)
    return {**metrics, "lost": rollout["next", "terminated"][..., 0].any(-1)}


def _mean(ships: dict[str, torch.Tensor]) -> dict[str, float]:
    return {key: float(ships[key].float().mean()) for key in METRICS}


def disturbance_study(cfg: DisturbanceStudyConfig, runs: dict[str, dict[str, list[Path]]], out: Path) -> Path:
    """Evaluate every cell with finished trainings; write metrics.json, report.md and the figure. With
    `cfg.merge`, the cells of that earlier metrics.json that `runs` has no trainings of are reported too."""
    from vessel_env.study import report

    earlier = merged_cells(cfg) if cfg.merge is not None else {}
    out.mkdir(parents=True, exist_ok=True)
    # each (cell, condition) env compiles its own control step
    with graph_budget(2 * len(conditions()) * len(runs) + 8):
        evaluated = {cell: evaluate_cell(cell, cell_runs, cfg) for cell, cell_runs in runs.items()}
    kept = tuple(cell for cell in earlier if cell not in evaluated)  # a cell evaluated here replaces its record
    if kept:
        print(f"from {cfg.merge}: {', '.join(kept)}", flush=True)
    every = {**earlier, **evaluated}
    results = {cell: every[cell] for cell in CELLS if cell in every}
    stored = {"conditions": list(conditions()), "evaluation": cfg.evaluation(), "cells": results}
    write_json(out / "metrics.json", stored)
    figure = report.plot_disturbances(results, WIND_AXIS, WAVE_AXIS, out / "disturbances")
    return report.write_disturbance_report(
        out / "report.md", results, cfg, list(conditions()), METRICS, figure, merged=kept
    )


def seeds_above(result: dict, label: str, bar: str, condition: str = "all") -> tuple[int, int] | None:
    """How many of a DRL row's seeds end above a guidance row's return under a condition, of how many."""
    rows = result["controllers"]
    if label not in rows or bar not in rows or condition not in rows[label]:
        return None
    target = rows[bar][condition]["return"]["mean"]
    values = [v["return"] for v in rows[label][condition]["per_seed"]]
    return sum(v > target for v in values if math.isfinite(v)), len(values)
