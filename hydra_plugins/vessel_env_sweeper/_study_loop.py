"""The loop of `StudySweeper` (study_sweeper.py), imported when a sweep starts (it imports Optuna).

One sweep is one worker of its study. Before any trial runs it checks everything it was given (the
removed presets, the search space at both ends of each range, the direction against the objective, the
sampler, the pruner, the heartbeat settings, the storage) and the study's recorded settings, so that a
bad value is refused, naming its key, with nothing written. Then, until the study holds `n_trials`
trials (vessel_env.study.studies.counted_trials) and no other worker's trial is still running:

- under the study's ask lock: fail the trials a stopped worker left (their parameters enqueued again),
  and ask up to `n_jobs` trials, each with the sampler seeded by the study's size;
- launch them as Hydra jobs (overrides: their parameters, the fixed ones, `search.trial=<number>`),
  stamping their heartbeats meanwhile;
- tell each its outcome: COMPLETE with its objective; PRUNED (the pruner stopped it); FAIL with the
  reason for a diverged training or a non-finite objective, and the study goes on; FAIL as interrupted
  (its parameters enqueued again) where the worker was told to stop, and the worker stops; FAIL for
  anything else, and the error stops the sweep (a bug, not a trial's outcome).

The sweep directory gets study.md (vessel_env.study.search.study_table) and optimization_results.yaml.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import optuna
from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict, read_write
from optuna.trial import TrialState

log = logging.getLogger(__name__)


def _tolerated() -> tuple[type[Exception], ...]:
    from vessel_env.study.search import TrialFailed

    return (TrialFailed, FloatingPointError)


def run_study(sweeper, arguments: list[str]) -> None:
    from vessel_env.study.search import (
        SearchObjective,
        check_direction,
        check_search_space,
        parse_search_space,
        study_table,
    )
    from vessel_env.study.studies import (
        Heartbeat,
        ask_lock,
        check_study_settings,
        counted_trials,
        fail_stale_trials,
        open_storage,
        worker_label,
    )
    from vessel_env.training.config import check_removed_choices

    config = sweeper.config
    assert config is not None and sweeper.launcher is not None
    check_removed_choices(config.hydra.runtime.get("choices"))
    params = [f"{k}={v}" for k, v in (sweeper.params or {}).items()]
    distributions, fixed = parse_search_space([*params, *arguments])
    check_search_space(distributions, config)
    direction = _direction(sweeper.direction)
    objective = SearchObjective(config.search.objective)
    check_direction(objective, direction)
    pruner = make_pruner(sweeper.pruner, objective)
    make_sampler = sampler_factory(sweeper.sampler)
    _check_positive("hydra.sweeper.n_trials", sweeper.n_trials, integer=True)
    _check_positive("hydra.sweeper.n_jobs", sweeper.n_jobs, integer=True)
    _check_positive("hydra.sweeper.heartbeat_interval", sweeper.heartbeat_interval)
    _check_positive("hydra.sweeper.grace_period", sweeper.grace_period)
    if sweeper.grace_period <= 2 * sweeper.heartbeat_interval:
        raise ValueError(
            f"hydra.sweeper.grace_period={sweeper.grace_period} must exceed twice "
            f"hydra.sweeper.heartbeat_interval={sweeper.heartbeat_interval}, or live workers' trials count as lost"
        )
    if not sweeper.study_name:
        raise ValueError("hydra.sweeper.study_name is not set (conf/objective/ names it)")
    storage = open_storage(str(sweeper.storage))
    lock = ask_lock(str(sweeper.storage), config.hydra.sweep.dir)
    settings = study_settings(config, distributions, fixed, direction, sweeper.pruner)
    with lock:
        study = optuna.create_study(
            study_name=sweeper.study_name, storage=storage, direction=direction, pruner=pruner, load_if_exists=True
        )
        if study.direction.name.lower() != direction:
            raise ValueError(
                f"hydra.sweeper.study_name={study.study_name} is a {study.direction.name.lower()} study, "
                f"got hydra.sweeper.direction={direction}"
            )
        check_study_settings(study, settings, defaults=default_settings())
        stale = fail_stale_trials(study, sweeper.grace_period)
        held = counted_trials(study)
    worker = worker_label()
    log.info(
        f"Study {study.study_name} in {sweeper.storage}: {held} trials held, "
        f"{max(0, sweeper.n_trials - held)} to go (worker {worker})"
        + (f"; interrupted trials {stale} enqueued again" if stale else "")
    )
    while True:
        with lock:
            fail_stale_trials(study, sweeper.grace_period)
            to_go = sweeper.n_trials - counted_trials(study)
            trials = []
            for _ in range(max(0, min(to_go, sweeper.n_jobs))):
                study.sampler = make_sampler(len(study.get_trials(deepcopy=False)))
                trial = study.ask(fixed_distributions=distributions)
                trial.set_user_attr("worker", worker)
                trials.append(trial)
        if not trials:
            running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            if not running:
                break
            # another worker's trials: wait until they end, or until their worker is found lost and
            # their parameters come back to be run here
            time.sleep(min(5.0, sweeper.heartbeat_interval))
            continue
        overrides = [
            (
                *(f"{k}={_override_value(v)}" for k, v in trial.params.items()),
                *(f"{k}={v}" for k, v in fixed.items()),  # as given: the override's own text
                f"search.trial={trial.number}",
            )
            for trial in trials
        ]
        with Heartbeat(study._storage, [t._trial_id for t in trials], sweeper.heartbeat_interval):
            returns = sweeper.launcher.launch(overrides, initial_job_idx=trials[0].number)
        stop = None
        for trial, ret in zip(trials, returns, strict=True):
            stop = _tell(study, trial, ret) or stop
        if stop is not None:
            raise stop
    sweep_dir = Path(config.hydra.sweep.dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    (sweep_dir / "study.md").write_text(study_table(study))
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if complete:
        best = study.best_trial
        log.info(f"Best value {best.value} with {best.params}")
        results = {"name": "optuna", "best_params": best.params, "best_value": best.value}
        OmegaConf.save(OmegaConf.create(results), sweep_dir / "optimization_results.yaml")


def _tell(study: optuna.Study, trial: optuna.Trial, ret) -> BaseException | None:
    """Tell a trial its job's outcome; returns the error that stops this worker, if any."""
    from vessel_env.study.search import Pruned
    from vessel_env.study.studies import INTERRUPTED, RETRY_OF
    from vessel_env.training.run import TrainingInterrupted

    try:
        value = ret.return_value  # raises the job's exception where it failed
        if isinstance(value, Pruned):
            raise optuna.TrialPruned(str(value))
        value = float(value)
    except optuna.TrialPruned as err:
        study.tell(trial, state=TrialState.PRUNED)
        log.info(f"trial {trial.number} pruned ({err})")
        return None
    except _tolerated() as err:
        trial.set_user_attr("failure", f"{type(err).__name__}: {err}"[:500])
        study.tell(trial, state=TrialState.FAIL)
        log.warning(f"trial {trial.number} failed ({type(err).__name__}: {err}); the study goes on")
        return None
    except TrainingInterrupted as err:  # this worker was told to stop: the trial is run again later
        trial.set_user_attr("failure", f"{INTERRUPTED}: {err}"[:500])
        study.tell(trial, state=TrialState.FAIL)
        if RETRY_OF not in trial.user_attrs:
            study.enqueue_trial(dict(trial.params), user_attrs={RETRY_OF: trial.number}, skip_if_exists=False)
        return err
    except Exception as err:
        trial.set_user_attr("failure", f"{type(err).__name__}: {err}"[:500])
        study.tell(trial, state=TrialState.FAIL)
        return err
    if not math.isfinite(value):
        trial.set_user_attr("failure", f"non-finite objective {value}")
        study.tell(trial, state=TrialState.FAIL)
        return None
    study.tell(trial, state=TrialState.COMPLETE, values=[value])
    return None


def _direction(direction) -> str:
    if isinstance(direction, ListConfig | list | tuple):
        if len(direction) != 1:
            raise ValueError(f"hydra.sweeper.direction: one objective is searched, got {list(direction)}")
        direction = direction[0]
    name = str(getattr(direction, "name", direction)).lower()
    if name not in ("maximize", "minimize"):
        raise ValueError(f"hydra.sweeper.direction={direction}: maximize or minimize")
    return name


def _check_positive(key: str, value, integer: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    if not ok or (integer and int(value) != value):
        raise ValueError(f"{key}={value!r} must be a positive {'integer' if integer else 'number'}")


def _override_value(value) -> str:
    """A trial parameter as a Hydra override value (strings quoted where the grammar needs it)."""
    if isinstance(value, str):
        return value if value.replace("_", "").replace("-", "").replace(".", "").isalnum() else json.dumps(value)
    if value is None:
        return "null"
    return str(value).lower() if isinstance(value, bool) else repr(value)


def make_pruner(conf, objective) -> optuna.pruners.BasePruner:
    """The study's pruner from `hydra.sweeper.pruner` (null: none); refused, naming the key, where
    Optuna refuses its settings or the objective has no intermediate values to prune on."""
    from vessel_env.study.search import SearchObjective

    if conf is None:
        return optuna.pruners.NopPruner()
    if objective is not SearchObjective.final_return:
        raise ValueError(
            f"hydra.sweeper.pruner: pruning compares evaluation returns as trials go, and "
            f"search.objective={objective.value} has none to compare (its trainings stop at LOS): use prune=none"
        )
    return _instantiate("hydra.sweeper.pruner", conf, optuna.pruners.BasePruner)


def sampler_factory(conf):
    """A function of the study's size giving the sampler for the next ask: `hydra.sweeper.sampler`
    seeded with seed + size (a resumed study and workers of one study don't repeat a point)."""
    if conf is None or not conf.get("_target_"):
        raise ValueError("hydra.sweeper.sampler needs a _target_ (an Optuna sampler class)")
    seed = conf.get("seed")

    def make(size: int):
        given = {"seed": int(seed) + size} if seed is not None else {}
        return _instantiate("hydra.sweeper.sampler", conf, optuna.samplers.BaseSampler, **given)

    make(0)  # refused before any trial
    return make


def _instantiate(key: str, conf, kind: type, **kwargs):
    """`conf` instantiated, refused naming `key` where Optuna refuses its settings or it is not a `kind`."""
    try:
        made = instantiate(conf, **kwargs)
    except Exception as err:
        cause = err.__cause__ or err
        raise ValueError(f"{key}={OmegaConf.to_container(conf)} is refused ({type(cause).__name__}: {cause})") from None
    if not isinstance(made, kind):
        raise ValueError(f"{key}: {conf.get('_target_')} is not an Optuna {kind.__name__}")
    return made


def default_settings() -> dict:
    """The training config's defaults, flat by key: what a study started before an option existed ran."""
    from vessel_env.study.studies import flat_settings
    from vessel_env.training.config import Config

    return flat_settings(OmegaConf.to_container(OmegaConf.structured(Config()), enum_to_str=True))


def study_settings(config: DictConfig, distributions: dict, fixed: dict, direction: str, pruner_conf) -> dict:
    """What makes a study's trials comparable, flat by key: the direction, the space, the fixed
    overrides, the pruner, and every config value but the swept ones and those that change how a
    training runs and reports, not what it learns (vessel_env.training.run.RESUME_MAY_CHANGE)."""
    from optuna.distributions import distribution_to_json

    from vessel_env.study.studies import flat_settings
    from vessel_env.training.run import RESUME_MAY_CHANGE

    job = config.copy()
    with read_write(job), open_dict(job):
        del job["hydra"]
    container = OmegaConf.to_container(job, resolve=True)
    skip = [*distributions, *fixed, *RESUME_MAY_CHANGE, "search.trial"]
    settings = {"hydra.sweeper.direction": direction}
    settings |= {f"hydra.sweeper.params.{k}": distribution_to_json(d) for k, d in sorted(distributions.items())}
    settings |= {f"hydra.sweeper.params.{k}": str(v) for k, v in sorted(fixed.items())}
    settings["hydra.sweeper.pruner"] = OmegaConf.to_container(pruner_conf) if pruner_conf is not None else None
    return settings | flat_settings(container, skip)
