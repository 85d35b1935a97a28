# pipelines/evaluate.py: compare trained policies with LOS / ILOS on the paper's scenarios.
# The schema is vessel_env.study.reproduction.EvaluateConfig (typed; unknown keys and bad values fail).
#   python pipelines/evaluate.py 'runs=[outputs/train/<run-a>,outputs/train/<run-b>]'
# Scenario A (Figs. 5-9): legs of ~3.2 km turning +37, -37, -42 deg, no current, start 100 m off.
# Scenario B (Figs. 10-11): one leg north in a 0.9 m/s current towards 45 deg, start 100 m off.
defaults:
  - evaluate_schema
  - _self_

hydra:
  help:
    app_name: evaluate
    header: |-
      Trained runs against LOS / ILOS on the paper's scenarios A and B, with report.md and figures.
        python pipelines/evaluate.py 'runs=[outputs/train/<a>,outputs/train/<b>]'
    footer: "Every value is checked before anything runs; see README.md."
    template: |-
      ${hydra.help.header}

      == Config groups (group=option) ==
      $APP_CONFIG_GROUPS
      == Config (override any key: foo.bar=value) ==
      $CONFIG
      ${hydra.help.footer}
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
