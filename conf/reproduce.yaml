# pipelines/reproduce.py: the reproduction of Martinsen & Lekkas (2018) over several seeds.
# study=main trains Table 1's four reward variants, a current-trained policy and the paper's DDPG;
# study=rudder the claim-2 sweep; study=disturbances every vessel and path under wind, waves and drift.
# The schema is vessel_env.study.reproduction.ReproduceConfig. Trainings
# live in train_root (shared by both studies) and are skipped or resumed when run again.
defaults:
  - reproduce_schema
  - _self_

hydra:
  help:
    app_name: reproduce
    header: |-
      The reproduction of Martinsen & Lekkas (2018) over seeds (resumable: finished trainings are skipped).
        python pipelines/reproduce.py                 # study=main: Table 1, claims 1, 3, 4, figures
        python pipelines/reproduce.py study=rudder    # claim 2: the rudder-penalty sweep
        python pipelines/reproduce.py study=disturbances 'disturbances.cells=[mariner:line]'  # under wind, waves, drift
        python pipelines/reproduce.py 'seeds=[0,1]' only=[boundary,gaussian] train_root=outputs/quick
      Report: outputs/reproduce/<study>/report.md.
    footer: "Every value is checked before anything runs; see README.md."
    template: |-
      ${hydra.help.header}

      == Config groups (group=option) ==
      $APP_CONFIG_GROUPS
      == Config (override any key: foo.bar=value) ==
      $CONFIG
      ${hydra.help.footer}
  run:
    dir: outputs/reproduce/${study}
  job:
    chdir: false
