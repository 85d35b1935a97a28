# Primary config of pipelines/train.py. The schema and every group's options are typed
# dataclasses registered by vessel_env.training.config.register_configs(); this file only picks
# defaults. Print the composed config with:  python pipelines/train.py --cfg job
defaults:
  - base_config
  - env: default
  - reward: boundary
  - current: none
  - sse: "off"
  - agent: ddpg
  - exploration: ou
  - train: default
  - eval: default
  - logger: default
  - override hydra/launcher: joblib
  - _self_

# the training run compiles the env step and the collection step (actor + OU noise + env) and the
# DDPG update: ~30-40 s once per process on a fresh machine (a few s with torch's on-disk cache),
# then ~2x faster training (README, Performance). Tests and Python users get eager code by default.
env:
  compile: true
train:
  compile_update: true

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    # job numbers, not override strings: a sweep over many keys would exceed the file-name limit;
    # each job's overrides are in <job>/.hydra/overrides.yaml and in the sweep's summary table
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    sweep_summary:
      _target_: vessel_env.training.sweep.SweepSummary
