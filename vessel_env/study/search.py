"""The learners' hyperparameter search: one Optuna trial is one job of `pipelines/search.py -m`.

A trial trains the configured agent on `search.seeds` (3 seeds, none of the benchmark's 0-9) for
`search.updates` updates each, on evaluation starts drawn with `search.eval_seed` (7, the LOS tuning's
seed), never the benchmark's and the reproduction's (2018), and scores `search.objective`: the mean
over seeds of the final evaluation return (`final_return`, maximised), or of the wall seconds, less
the compiling, to the first evaluation above LOS (`time_to_los`, minimised: an evaluation after every
iteration, each training stopped there; a seed that does not get there within the budget counts as
twice its whole training's seconds). The project's Hydra sweeper (`hydra/sweeper=study`,
hydra_plugins/vessel_env_sweeper) asks Optuna for the settings and keeps the study in its storage, so a
search resumes and several workers share it (vessel_env.study.studies); a trial whose training diverges
ends as a failed trial with its reason, and the study goes on. With a pruner (`prune=median`) a
trial evaluates every `search.report_interval` iterations and reports the mean over its seeds so far
at its updates so far (`run_trial`); the pruner stops it where it is clearly behind the trials before it.

    SearchObjective    what a trial scores, and the sweeper direction it needs
    SearchSettings     the trial's seeds, update budget, evaluation seed and objective (`search.*`)
    SearchConfig       the training config plus `search` (the schema of conf/search.yaml)
    run_trial          a trial: its trainings, its objective; TrialFailed on divergence
    parse_search_space the sweeper's params as Optuna distributions, a refused range naming its key
    check_search_space the swept keys exist, their ranges are not empty or inverted, both ends valid
    study_table        the markdown table of a study (docs/learners/)
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from enum import Enum
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from vessel_env.task.config import _enum, _require
from vessel_env.training.config import Config, LoggerConfig, to_config, updates_per_iteration


class SearchObjective(Enum):
    final_return = "final_return"  # the mean final evaluation return over the seeds
    time_to_los = "time_to_los"  # the mean wall seconds, less compiling, to the first evaluation above LOS

    @property
    def direction(self) -> str:
        """The Optuna direction (`hydra.sweeper.direction`) this objective is searched in."""
        return "minimize" if self is SearchObjective.time_to_los else "maximize"


# a seed of a time_to_los trial that never beats LOS within the budget counts as this many times its
# whole training's seconds: worse than any seed that gets there with the same settings
CENSORED_FACTOR = 2.0


@dataclass
class SearchSettings:
    seeds: list[int] = field(default_factory=lambda: [100, 101, 102])
    updates: int = 4000  # updates per training; the iterations follow from agent.updates_per_frame
    eval_seed: int = 7  # the evaluation starts of a trial (the benchmark and the reproduction use 2018)
    objective: SearchObjective = SearchObjective.final_return  # conf/objective/ sets it with its direction
    report_interval: int = 1  # with a pruner: iterations between the evaluations a trial reports
    trial: int | None = None  # the Optuna trial this job runs (its number; the sweeper sets it)

    def __post_init__(self) -> None:
        self.objective = _enum("search.objective", SearchObjective, self.objective)
        _require(len(self.seeds) >= 1, "search.seeds", "must list at least one seed", self.seeds)
        _require(len(set(self.seeds)) == len(self.seeds), "search.seeds", "must not repeat a seed", self.seeds)
        _require(self.updates >= 1, "search.updates", "must be >= 1", self.updates)
        _require(self.eval_seed != 2018, "search.eval_seed", "must not be the evaluation's seed (2018)", self.eval_seed)
        _require(self.report_interval >= 1, "search.report_interval", "must be >= 1", self.report_interval)


@dataclass
class SearchConfig(Config):
    search: SearchSettings = field(default_factory=SearchSettings)


class Pruned(str):
    """What a pruned trial's job returns (the pruner's reason): a value, not an error, so that Hydra
    does not log a pruned trial as a failed job."""


class TrialFailed(Exception):
    """A trial that cannot give an objective (a training diverged); the sweeper records its reason."""


def check_direction(objective: SearchObjective, direction) -> None:
    """Refuse a sweeper direction that does not fit the objective, naming both keys."""
    name = getattr(direction, "name", str(direction)).lower()
    if name != objective.direction:
        raise ValueError(
            f"search.objective={objective.value} is searched with hydra.sweeper.direction={objective.direction}, "
            f"got hydra.sweeper.direction={name} (objective={objective.value} sets both)"
        )


def training_config(cfg: SearchConfig, seed: int, reporting: bool = False) -> Config:
    """One training of a trial: the trial's config on `seed`, `search.updates` updates on the search's
    evaluation starts, no recordings; one evaluation at the end (`final_return`; with `reporting`, one
    every `search.report_interval` iterations too), or one after every iteration and a stop at the
    first above LOS (`time_to_los`)."""
    plain = Config(**{f.name: getattr(cfg, f.name) for f in fields(Config)})
    per_iteration = updates_per_iteration(plain)
    upf = cfg.agent.updates_per_frame
    _require(per_iteration >= 1, "agent.updates_per_frame", "gives no update per iteration", upf)
    iterations = max(1, math.ceil(cfg.search.updates / per_iteration))
    timed = cfg.search.objective is SearchObjective.time_to_los
    train = replace(
        plain.train,
        seed=seed,
        iterations=iterations,
        eval_interval=1 if timed else min(cfg.search.report_interval, iterations) if reporting else iterations,
        checkpoint_interval=iterations,
        progress=False,
        resume=None,
        stop_above_los=timed,
    )
    logger = LoggerConfig(rerun=False, learning_curve=False)
    return replace(plain, train=train, eval=replace(plain.eval, seed=cfg.search.eval_seed), logger=logger)


def seed_score(final: dict, objective: SearchObjective) -> float:
    """One training's part of the objective: its final evaluation return, or its seconds to the first
    evaluation above LOS (CENSORED_FACTOR times its whole training's where it never got there), not
    counting its compiling: a trial's first training compiles and the next ones reuse its graphs, so
    the compiling would weigh on the first seed only and vary with the disk cache."""
    if objective is SearchObjective.final_return:
        return float(final["return"])
    beat, compiling = float(final["beats_los_wall_time_s"]), float(final["time_split_s"].get("compile", 0.0))
    return beat - compiling if beat >= 0 else CENSORED_FACTOR * (float(final["wall_time_s"]) - compiling)


def run_trial(cfg: DictConfig | SearchConfig, out_dir: Path, reporter=None) -> float:
    """Train every seed of the trial; the mean of their scores (`seed_score`). Writes trial.json.

    With a `reporter` (vessel_env.study.studies.TrialReporter), each evaluation reports the mean over
    the seeds so far of their latest evaluation return at step `seed index x search.updates + updates`
    (in updates, so that trials of different updates per iteration meet at common steps), and the trial
    stops where the pruner says (optuna.TrialPruned, recorded in trial.json)."""
    import torch

    from vessel_env.training.trainer import train  # the search module is imported by the sweeper process

    typed = cfg if isinstance(cfg, SearchConfig) else to_config(cfg)
    # the launcher's workers run trial after trial in one process: without this, the compiled graphs
    # of every earlier training pile up until dynamo's recompile limit sends the collection eager
    torch.compiler.reset()
    objective = typed.search.objective
    scores, record = [], {"seeds": typed.search.seeds, "objective_kind": objective.value, "scores": []}
    record |= {"returns": [], "updates": [], "wall_time_s": [], "beats_los_wall_time_s": [], "compile_s": []}
    if typed.search.trial is not None:
        record["trial"] = typed.search.trial
    finals: list[float] = []

    def write() -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "trial.json").write_text(json.dumps(record, indent=2))

    for index, seed in enumerate(typed.search.seeds):
        one = training_config(typed, seed, reporting=reporter is not None)
        hook = None
        if reporter is not None:

            def hook(row: dict, index=index) -> None:
                value = (sum(finals) + float(row["return"])) / (len(finals) + 1)
                reporter.report(index * typed.search.updates + int(row["updates"]), value)

        try:
            final = train(one, output_dir=out_dir / f"seed{seed}", on_eval_metrics=hook)
        except FloatingPointError as err:  # the training diverged: the trial fails, the study goes on
            record["failure"] = f"seed {seed}: {err}"
            write()
            raise TrialFailed(record["failure"]) from err
        except Exception as err:
            if type(err).__name__ == "TrialPruned":  # optuna's, raised by the reporter
                record["pruned"] = f"seed {seed}: {err}"
                write()
            raise
        finals.append(float(final["return"]))
        scores.append(seed_score(final, objective))
        record["scores"].append(scores[-1])
        for key, value in (("returns", final["return"]), ("updates", final["updates"])):
            record[key].append(value)
        for key in ("wall_time_s", "beats_los_wall_time_s"):
            record[key].append(final[key])
        record["compile_s"].append(final["time_split_s"].get("compile", 0.0))
    record["objective"] = sum(scores) / len(scores)
    write()
    return record["objective"]


def parse_search_space(params: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The sweeper's `key=value` strings (Hydra's override grammar) as Optuna distributions and fixed
    values, one at a time, so that a range that is refused names its key:
    `interval(a, b)` a uniform range (integers where both ends are), `tag(log, interval(a, b))` a
    log-uniform one, `range(a, b, step)` a stepped one, `choice(x, y, ...)` a categorical one, and a
    plain value a fixed override of every trial."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    distributions, fixed = {}, {}
    for param in params:
        key, _, text = param.partition("=")
        try:
            (override,) = parser.parse_overrides([param])
            value = _distribution(override)
        except Exception as err:  # Hydra's grammar errors and Optuna's refusals alike
            raise ValueError(f"hydra.sweeper.params.{key}: {text} is refused ({err})") from None
        if value is _FIXED:
            fixed[override.get_key_element()] = override.get_value_element_as_str()
        else:
            distributions[override.get_key_element()] = value
    for name in fixed:
        distributions.pop(name, None)
    return distributions, fixed


_FIXED = object()


def _distribution(override):
    """An override's Optuna distribution, or _FIXED for a plain value."""
    from hydra.core.override_parser.types import Transformer
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    if not override.is_sweep_override():
        return _FIXED
    value = override.value()
    if override.is_choice_sweep() or (override.is_range_sweep() and value.shuffle):
        choices = list(override.sweep_iterator(transformer=Transformer.encode))
        if not all(isinstance(x, str | int | float | bool | type(None)) for x in choices):
            raise TypeError(f"a choice takes str, int, float, bool or null values, got {choices}")
        return CategoricalDistribution(choices)
    if override.is_range_sweep():
        if any(isinstance(x, float) for x in (value.start, value.stop, value.step)):
            return FloatDistribution(value.start, value.stop, step=value.step)
        return IntDistribution(int(value.start), int(value.stop), step=int(value.step))
    if override.is_interval_sweep():
        log = "log" in value.tags
        if isinstance(value.start, int) and isinstance(value.end, int):
            return IntDistribution(value.start, value.end, log=log)
        return FloatDistribution(float(value.start), float(value.end), log=log)
    raise ValueError(f"{override.input_line} is not a sweep Optuna can sample")


def check_search_space(distributions: dict[str, Any], config: DictConfig) -> None:
    """Refuse, naming the key, an empty search space, a key the config does not have, an empty or
    inverted range, and a range whose ends the config's checks refuse (`to_config` on each end)."""
    from optuna.distributions import CategoricalDistribution

    if not distributions:
        raise ValueError("hydra.sweeper.params is empty: give at least one key to search (see docs/learners.md)")
    for key, dist in distributions.items():
        if OmegaConf.select(config, key, default=_MISSING) is _MISSING:
            raise ValueError(f"hydra.sweeper.params.{key}: the config has no key {key}")
        if isinstance(dist, CategoricalDistribution):
            ends = list(dist.choices)
            if not ends:
                raise ValueError(f"hydra.sweeper.params.{key}: no choices")
        else:
            if not dist.low < dist.high:
                raise ValueError(f"hydra.sweeper.params.{key}: empty or inverted range [{dist.low}, {dist.high}]")
            ends = [dist.low, dist.high]
        for value in ends:
            trial = config.copy()
            with read_write(trial), open_dict(trial):
                if "hydra" in trial:
                    del trial["hydra"]  # as Hydra hands a job its config
                OmegaConf.update(trial, key, value, merge=False)
            try:
                typed = to_config(trial)
                training_config(typed, typed.search.seeds[0])
            except (ValueError, KeyError, TypeError) as err:
                raise ValueError(f"hydra.sweeper.params.{key}: the value {value!r} is refused: {err}") from None


_MISSING = object()


def study_table(study) -> str:
    """A study as markdown: its best trial, then every trial (number, state, objective, parameters,
    failure reason), best first (the highest objective, or the lowest in a minimised study)."""
    from optuna.study import StudyDirection
    from optuna.trial import TrialState

    sign = -1.0 if study.direction == StudyDirection.MINIMIZE else 1.0
    trials = study.get_trials(deepcopy=False)
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    keys = sorted({k for t in trials for k in t.params})
    lines = [
        f"Study `{study.study_name}`: {len(trials)} trials ({len(done)} complete, "
        + (f"{pruned} pruned, " if (pruned := sum(t.state == TrialState.PRUNED for t in trials)) else "")
        + f"{sum(t.state == TrialState.FAIL for t in trials)} failed), objective "
        f"{'minimised' if sign < 0 else 'maximised'}.",
        "",
    ]
    if done:
        best = max(done, key=lambda t: sign * t.value)
        lines += [
            f"Best: trial {best.number}, objective {best.value:.1f}: "
            + ", ".join(f"`{k}={_fmt(v)}`" for k, v in best.params.items()),
            "",
        ]
    lines += ["| trial | state | objective | " + " | ".join(f"`{k}`" for k in keys) + " | note |"]
    lines += ["|" + "---|" * (len(keys) + 4)]
    order = sorted(trials, key=lambda t: (t.state != TrialState.COMPLETE, -sign * (t.value or 0.0), t.number))
    for t in order:
        value = f"{t.value:.1f}" if t.value is not None else ""
        note = t.user_attrs.get("failure", "")
        if t.state == TrialState.PRUNED and t.intermediate_values:
            step = max(t.intermediate_values)
            note = f"pruned at step {step} ({t.intermediate_values[step]:.1f})"
        cells = [str(t.number), t.state.name.lower(), value, *(_fmt(t.params.get(k, "")) for k in keys), note]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _fmt(value) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def best_params(storage: str, study_name: str) -> dict[str, Any]:
    """The parameters of a study's best complete trial."""
    import optuna

    from vessel_env.study.studies import open_storage

    study = optuna.load_study(study_name=study_name, storage=open_storage(storage, key="storage"))
    return dict(study.best_trial.params)


def main() -> None:
    """`python -m vessel_env.study.search --storage STORAGE --out DIR`: every study's table to
    DIR/<study>.md (STORAGE: an RDB URL or a journal file's path, vessel_env.study.studies)."""
    import argparse

    import optuna

    from vessel_env.study.studies import open_storage

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--storage", default="sqlite:///outputs/search/studies.db")
    parser.add_argument("--out", type=Path, default=Path("docs/learners"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    storage = open_storage(args.storage, key="--storage")
    for name in optuna.get_all_study_names(storage=storage):
        study = optuna.load_study(study_name=name, storage=storage)
        path = args.out / f"{name}.md"
        path.write_text(f"# Search: `{name}`\n\n" + study_table(study))
        print(path)


if __name__ == "__main__":
    main()
