# Primary config of pipelines/search.py: the learners' hyperparameter search with Hydra's Optuna sweeper.
# The schema is vessel_env.study.search.SearchConfig: the training config plus `search` (seeds, update
# budget, evaluation seed). The groups' defaults are conf/config.yaml's (tests/test_search.py checks);
# `space: ${agent}` picks the agent's search space from conf/space/.
#   python pipelines/search.py -m agent=sac                       # a study of 24 trials; resumes if stopped
#   python pipelines/search.py -m agent=sac hydra.sweeper.n_trials=40   # 16 more
#   python pipelines/search.py -m agent=ddpg objective=time_to_los       # seconds to beat LOS, minimised
defaults:
  - search_base_config
  - env: default
  - reward: boundary
  - current: none
  - sse: "off"
  - path: line
  - guidance: tuned
  - exploration: auto  # before agent: an agent's preset may set its exploration noise (agent=td3)
  - agent: ddpg
  - vessel: mariner  # after agent: the vessel's task sets agent.gamma
  - train: default
  - eval: default
  - logger: default
  - space: ${agent}
  - objective: final_return  # search.objective with the sweeper's direction and study name
  - override hydra/sweeper: optuna
  - override hydra/launcher: joblib
  - _self_

env:
  compile: true
train:
  compile_update: true

hydra:
  sweeper:
    # Hydra's Optuna sweeper with the project's handling of failed trials and of resumed studies
    _target_: hydra_plugins.vessel_env_sweeper.tolerant_optuna.TolerantOptunaSweeper
    storage: sqlite:///outputs/search/studies.db
    n_trials: 24  # the study's total: a resumed study runs only the trials it lacks
    n_jobs: 2  # trials per batch, run side by side by the launcher
    sampler:
      seed: 7
  launcher:
    n_jobs: 2
  sweep:
    dir: outputs/search/${hydra.sweeper.study_name}
    subdir: ${hydra.job.num}  # the Optuna trial's number
  job:
    chdir: false
