"""The loop of `TolerantOptunaSweeper` (tolerant_optuna.py), which imports it when a sweep is made:
Hydra imports every plugin module but those named with a leading underscore at each start, and
this one imports Optuna (seconds)."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import optuna
from hydra.utils import instantiate
from hydra_plugins.hydra_optuna_sweeper._impl import OptunaSweeperImpl
from omegaconf import OmegaConf
from optuna.trial import TrialState

log = logging.getLogger(__name__)


def _tolerated() -> tuple[type[Exception], ...]:
    from vessel_env.study.search import TrialFailed

    return (TrialFailed, FloatingPointError)


class TolerantImpl(OptunaSweeperImpl):
    def sweep(self, arguments: list[str]) -> None:
        from vessel_env.study.search import (
            SearchObjective,
            check_direction,
            check_search_space,
            fail_interrupted,
            parse_search_space,
            study_table,
        )

        assert self.config is not None and self.launcher is not None
        from vessel_env.training.config import check_removed_choices

        check_removed_choices(self.config.hydra.runtime.get("choices"))
        self._process_searchspace_config()
        distributions, fixed = parse_search_space([*self._parse_sweeper_params_config(), *arguments])
        check_search_space(distributions, self.config)
        directions = self._get_directions()
        if len(directions) != 1:
            raise ValueError(f"hydra.sweeper.direction: one objective is searched, got {directions}")
        check_direction(SearchObjective(self.config.search.objective), directions[0])
        if isinstance(self.storage, str) and self.storage.startswith("sqlite:///"):
            Path(self.storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
        study = optuna.create_study(
            study_name=self.study_name,
            storage=self.storage,
            sampler=self.sampler,
            directions=directions,
            load_if_exists=True,
        )
        fail_interrupted(study)  # trials a stopped sweep left running
        existing = study.get_trials(deepcopy=False)
        finished = sum(t.state.is_finished() for t in existing)
        # job numbers (the sweep's subdirectories) are the trials' numbers; enqueued trials (WAITING) are
        # asked first, so they take the next numbers
        self.job_idx = sum(t.state != TrialState.WAITING for t in existing)
        sampler_conf = self.config.hydra.sweeper.sampler
        if finished and sampler_conf.get("seed") is not None:
            study.sampler = instantiate(sampler_conf, seed=int(sampler_conf.seed) + finished)
        to_go = max(0, self.n_trials - finished)
        log.info(f"Study {study.study_name} in {self.storage}: {finished} trials finished, {to_go} to go")
        while to_go > 0:
            batch = min(to_go, self.n_jobs)
            trials = [study.ask() for _ in range(batch)]
            overrides = self._configure_trials(trials, distributions, fixed)
            returns = self.launcher.launch(overrides, initial_job_idx=self.job_idx)
            self.job_idx += len(returns)
            for trial, ret in zip(trials, returns, strict=True):
                self._tell(study, trial, ret)
            to_go -= batch
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        (sweep_dir / "study.md").write_text(study_table(study))
        complete = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
        if complete:
            best = study.best_trial
            log.info(f"Best value {best.value} with {best.params}")
            results = {"name": "optuna", "best_params": best.params, "best_value": best.value}
            OmegaConf.save(OmegaConf.create(results), sweep_dir / "optimization_results.yaml")

    @staticmethod
    def _tell(study: optuna.Study, trial: optuna.Trial, ret) -> None:
        try:
            value = float(ret.return_value)  # raises the job's exception where it failed
        except _tolerated() as err:
            trial.set_user_attr("failure", f"{type(err).__name__}: {err}"[:500])
            study.tell(trial, state=TrialState.FAIL)
            log.warning(f"trial {trial.number} failed ({type(err).__name__}: {err}); the study goes on")
            return
        except Exception:
            study.tell(trial, state=TrialState.FAIL)
            raise
        if not math.isfinite(value):
            trial.set_user_attr("failure", f"non-finite objective {value}")
            study.tell(trial, state=TrialState.FAIL)
            return
        study.tell(trial, state=TrialState.COMPLETE, values=[value])
