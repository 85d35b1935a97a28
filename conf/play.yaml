# pipelines/play.py: one saved actor of a run on that run's evaluation scenarios, beside LOS.
# The schema is PlayConfig in pipelines/play.py; everything it writes goes to <run>/play/.
defaults:
  - play_schema
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: ${run}/play
  output_subdir: null
  job:
    chdir: false
