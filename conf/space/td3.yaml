# @package _global_
# The search space of agent=td3 (pipelines/search.py), in Hydra's Optuna sweeper syntax:
# interval(low, high), tag(log, interval(...)) for a log-uniform range, choice(a, b, ...).
hydra:
  sweeper:
    params:
      agent.actor_lr: tag(log, interval(3e-5, 1e-3))
      agent.critic_lr: tag(log, interval(1e-4, 3e-3))
      agent.tau: tag(log, interval(1e-3, 5e-2))
      agent.batch_size: choice(64, 128, 256)
      agent.n_steps: choice(1, 3, 5, 10)
      agent.updates_per_frame: choice(0.03125, 0.0625, 0.125)
      agent.policy_delay: choice(1, 2, 3)
      agent.policy_noise: interval(0.05, 0.4)
      agent.preactivation_penalty: choice(0.0, 0.01, 0.1)
      exploration.sigma: interval(0.05, 0.4)
