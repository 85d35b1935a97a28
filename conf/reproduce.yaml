# pipelines/reproduce.py: the whole reproduction of Martinsen & Lekkas (2018) in one command.
# Trains the four reward variants of Table 1 and a current-trained policy (each a normal
# pipelines/train.py run with the overrides below), then runs pipelines/evaluate.py's evaluation.
defaults:
  - reproduce_schema
  - _self_

hydra:
  run:
    dir: outputs/reproduce/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
