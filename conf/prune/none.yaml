# @package _global_
# prune=none (pipelines/search.py): every trial runs its whole budget, evaluated once at the end.
hydra:
  sweeper:
    pruner: null
