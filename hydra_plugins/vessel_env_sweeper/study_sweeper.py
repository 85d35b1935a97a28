"""The learners' search as a Hydra sweeper on Optuna's ask-and-tell API (`hydra/sweeper=study`).

`pipelines/search.py -m` runs it: each trial is one Hydra job, launched by the configured launcher
(joblib on one machine, submitit on SLURM), whose overrides are the trial's parameters. Its settings
(conf/hydra/sweeper/study.yaml): `sampler` and `pruner` (Optuna classes by `_target_`), `direction`,
`storage` (an RDB URL or a journal file's path), `study_name`, `n_trials` (the study's total),
`n_jobs` (trials per batch, side by side), `params` (the search space, conf/space/), and the workers'
`heartbeat_interval` and `grace_period` (seconds). The loop is in `_study_loop` (imported when a sweep
starts: Hydra imports this module at every start to find its plugins, and it imports nothing heavy).
Plugins are found by Hydra in the `hydra_plugins` namespace package, hence this package's place.
"""

from __future__ import annotations

from typing import Any

from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig


class StudySweeper(Sweeper):
    def __init__(
        self,
        sampler: Any,
        pruner: Any,
        direction: str,
        storage: str,
        study_name: str,
        n_trials: int,
        n_jobs: int,
        params: Any,
        heartbeat_interval: float,
        grace_period: float,
    ) -> None:
        self.sampler, self.pruner, self.direction = sampler, pruner, direction
        self.storage, self.study_name, self.params = storage, study_name, params
        self.n_trials, self.n_jobs = n_trials, n_jobs
        self.heartbeat_interval, self.grace_period = heartbeat_interval, grace_period
        self.config: DictConfig | None = None
        self.launcher = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(
            config=config, hydra_context=hydra_context, task_function=task_function
        )

    def sweep(self, arguments: list[str]) -> None:
        from hydra_plugins.vessel_env_sweeper._study_loop import run_study

        run_study(self, arguments)
