# @package _global_
# The search space of agent=ddpg_tuned (pipelines/search.py): agent=ddpg's, around the preset it found.
defaults:
  - ddpg
