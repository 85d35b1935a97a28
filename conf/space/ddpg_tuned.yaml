# @package _global_
# agent=ddpg's space, under the name of the removed agent=ddpg_tuned (the best trial of its study
# ddpg_mariner_line), so that a search naming that agent composes and is refused naming its successor.
defaults:
  - ddpg
