# pipelines/ceiling.py: the clairvoyant optimum and MPC on the paper's scenarios beside LOS, ILOS and DRL.
# The schema is vessel_env.study.ceiling.CeilingConfig (typed; unknown keys and bad values fail).
#   python pipelines/ceiling.py optimum.iterations=150 'scenarios=[A]'
defaults:
  - ceiling_schema
  - _self_

hydra:
  help:
    app_name: ceiling
    header: |-
      The best rudder sequence for each of the paper's scenarios, found through the differentiable
      simulator, and MPC on the true model, beside the tuned LOS / ILOS and a reproduction's DRL.
        python pipelines/ceiling.py
    footer: "Every value is checked before anything runs; see README.md."
    template: |-
      ${hydra.help.header}

      == Config (override any key: foo.bar=value) ==
      $CONFIG
      ${hydra.help.footer}
  run:
    dir: outputs/ceiling/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
