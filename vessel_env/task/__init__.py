"""The path-following task: configuration, current, integrators, paths, rewards, SSE, the env and its baselines."""
