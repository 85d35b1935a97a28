# @package _global_
# The search's default objective (pipelines/search.py): the mean final evaluation return over the
# trial's seeds after search.updates updates, maximised.
search:
  objective: final_return
hydra:
  sweeper:
    direction: maximize
    study_name: ${hydra.runtime.choices.agent}_${hydra.runtime.choices.vessel}_${hydra.runtime.choices.path}
