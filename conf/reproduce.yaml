# pipelines/reproduce.py: the reproduction of Martinsen & Lekkas (2018) over several seeds.
# study=main trains Table 1's four reward variants, a current-trained policy and the paper's DDPG;
# study=rudder the claim-2 sweep. The schema is vessel_env.reproduction.ReproduceConfig. Trainings
# live in train_root (shared by both studies) and are skipped or resumed when run again.
defaults:
  - reproduce_schema
  - _self_

hydra:
  run:
    dir: outputs/reproduce/${study}
  job:
    chdir: false
