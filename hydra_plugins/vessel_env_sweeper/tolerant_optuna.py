"""Hydra's Optuna sweeper (hydra-optuna-sweeper 1.2) for the learners' search, changed in four ways.

`hydra/sweeper=optuna` with `hydra.sweeper._target_` set to `TolerantOptunaSweeper` (conf/search.yaml)
keeps every setting of the upstream sweeper (sampler, direction, storage, study_name, n_jobs, params)
and its loop (ask a batch of n_jobs trials, launch them, tell their values), and changes:

- a trial whose job raises `TrialFailed` or `FloatingPointError` (a diverged training) is told FAIL
  with the reason in its `failure` user attribute, and the study goes on (upstream re-raises and the
  sweep stops); any other error still stops the sweep, after telling its trial FAIL;
- `n_trials` is the study's total: a resumed study runs only the trials it still lacks, and its
  sampler is reseeded with `seed + finished trials`, so it does not re-propose its first points; a
  trial left running by a stopped sweep is told FAIL ("interrupted"), so one sweep runs a study at a time;
- the search space is checked before any job runs (`vessel_env.study.search.check_search_space`):
  empty, unknown keys, empty or inverted ranges, and range ends the config refuses, by key;
- the jobs are numbered by their trials (a resumed study's jobs do not overwrite the first ones), and
  the sweep directory gets `study.md`, the study's table (`vessel_env.study.search.study_table`).

Plugins are found by Hydra in the `hydra_plugins` namespace package, hence this package's place.
"""

from __future__ import annotations

from typing import Any

from hydra_plugins.hydra_optuna_sweeper.optuna_sweeper import OptunaSweeper


class TolerantOptunaSweeper(OptunaSweeper):
    """OptunaSweeper with the loop of `_tolerant_impl.TolerantImpl`; the same constructor arguments.

    Optuna is imported only here, when a sweep is made, not at every Hydra start (plugin discovery
    imports this module)."""

    def __init__(self, **kwargs: Any) -> None:
        from hydra_plugins.vessel_env_sweeper._tolerant_impl import TolerantImpl

        super().__init__(**kwargs)
        self.sweeper = TolerantImpl(**kwargs)
