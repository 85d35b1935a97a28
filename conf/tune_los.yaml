# pipelines/tune_los.py: an Optuna study of LOS or ILOS for one vessel and path kind.
# The schema is vessel_env.study.los_tuning.TuneLOSConfig (typed; unknown keys and bad values fail).
defaults:
  - tune_los_schema
  - _self_

hydra:
  help:
    app_name: tune_los
    header: |-
      Tune LOS / ILOS (look-ahead, heading PID, ILOS kappa) on the training start distribution.
        python pipelines/tune_los.py vessel=tanker path_kind=curved controller=ilos trials=60
    footer: "Every value is checked before anything runs; see docs/baselines.md."
    template: |-
      ${hydra.help.header}

      == Config groups (group=option) ==
      $APP_CONFIG_GROUPS
      == Config (override any key: foo.bar=value) ==
      $CONFIG
      ${hydra.help.footer}
  run:
    dir: outputs/tune_los/${controller}_${vessel}_${path_kind}
  sweep:
    dir: outputs/tune_los/multirun
    subdir: ${controller}_${vessel}_${path_kind}
  job:
    chdir: false
