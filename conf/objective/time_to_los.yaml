# @package _global_
# objective=time_to_los (pipelines/search.py): the mean wall seconds, less the compiling, from the start
# of a training to its first evaluation above LOS (an evaluation after every iteration, the training
# stopped there), minimised; a seed that never gets there within search.updates counts as twice its
# whole training's seconds. Its own study, beside the return study of the same agent, vessel and path.
search:
  objective: time_to_los
hydra:
  sweeper:
    direction: minimize
    study_name: ${hydra.runtime.choices.agent}_${hydra.runtime.choices.vessel}_${hydra.runtime.choices.path}_time
