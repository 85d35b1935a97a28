# @package _global_
# prune=median (pipelines/search.py): a trial evaluates every search.report_interval iterations and
# reports the mean over its seeds so far at step `seed index x search.updates + updates`; Optuna's
# MedianPruner stops it where its best report is below the median of the finished trials' reports at the
# same step, once n_startup_trials have finished and from n_warmup_steps updates of its first seed on
# (docs/learners/searches.md: the measurement).
hydra:
  sweeper:
    pruner:
      _target_: optuna.pruners.MedianPruner
      n_startup_trials: 2
      n_warmup_steps: 1000  # updates: a verdict at the first evaluation of a trial's first seed
      interval_steps: 1
