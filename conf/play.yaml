# pipelines/play.py: one saved actor of a run on that run's evaluation scenarios, beside LOS.
# The schema is PlayConfig in pipelines/play.py; everything it writes goes to <run>/play/.
defaults:
  - play_schema
  - override hydra/job_logging: stdout
  - _self_

hydra:
  help:
    app_name: play
    header: |-
      One saved actor of a training run on that run's evaluation starts, beside LOS (metrics, .rrd).
        python pipelines/play.py run=outputs/train/<run> actor=best
    footer: "Every value is checked before anything runs; see README.md."
    template: |-
      ${hydra.help.header}

      == Config groups (group=option) ==
      $APP_CONFIG_GROUPS
      == Config (override any key: foo.bar=value) ==
      $CONFIG
      ${hydra.help.footer}
  run:
    dir: ${run}/play
  output_subdir: null
  job:
    chdir: false
