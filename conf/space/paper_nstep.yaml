# @package _global_
# The search space of agent=paper_nstep (pipelines/search.py): agent=ddpg's.
defaults:
  - ddpg
