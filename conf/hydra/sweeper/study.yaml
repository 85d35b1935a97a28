# The project's Optuna sweeper (hydra_plugins/vessel_env_sweeper/study_sweeper.py), pipelines/search.py's.
_target_: hydra_plugins.vessel_env_sweeper.study_sweeper.StudySweeper
_recursive_: false  # the sweeper instantiates the sampler (reseeded per ask) and the pruner itself
sampler:
  _target_: optuna.samplers.TPESampler
  seed: 7  # each ask is seeded with seed + the trials the study holds: resumed and shared studies differ
pruner: null  # prune=median sets optuna.pruners.MedianPruner
direction: maximize  # conf/objective/ sets it with search.objective
storage: sqlite:///outputs/search/studies.db  # an RDB URL or a journal file's path (several machines)
study_name: null  # conf/objective/ names it <agent>_<vessel>_<path>[_time]
n_trials: 24  # the study's total: a resumed or shared study runs only the trials it lacks
n_jobs: 2  # trials per batch, run side by side by the launcher
params: {}  # the search space: conf/space/<agent>.yaml
heartbeat_interval: 60  # s between a worker's stamps on its running trials
grace_period: 600  # s without a stamp after which a running trial counts as its worker's loss
