# @package _global_
# The search space of agent=ddpg's time-to-LOS study (pipelines/search.py agent=ddpg space=ddpg_fast
# objective=time_to_los), whose best trial is agent=ddpg's settings: agent=ddpg's keys, with the ranges widened
# where a run's seconds, not its updates, are the cost (smaller batches, faster rates, fewer updates
# per frame) and without the 1-step targets, which learned nothing in 4000 updates in the return study.
hydra:
  sweeper:
    params:
      agent.actor_lr: tag(log, interval(3e-5, 3e-3))
      agent.critic_lr: tag(log, interval(1e-4, 1e-2))
      agent.tau: tag(log, interval(1e-3, 5e-2))
      agent.batch_size: choice(32, 64, 128, 256)
      agent.n_steps: choice(3, 5, 10)
      agent.updates_per_frame: choice(0.015625, 0.03125, 0.0625, 0.125)
      exploration.sigma: interval(0.05, 0.4)
