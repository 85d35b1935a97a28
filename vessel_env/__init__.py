"""Deep-RL straight-path following for the Mariner-class vessel of Fossen's MSS."""

from vessel_env.config import CurrentConfig, EnvConfig, PathConfig, RewardConfig, SSEConfig
from vessel_env.env import MarinerPathEnv
from vessel_env.mariner import mariner

__all__ = ["CurrentConfig", "EnvConfig", "MarinerPathEnv", "PathConfig", "RewardConfig", "SSEConfig", "mariner"]

try:  # the optional extra `.[gym]`: make gym.make("MarinerPath-v0") work after `import vessel_env`
    import gymnasium as _gym
except ImportError:
    pass
else:
    if "MarinerPath-v0" not in _gym.registry:
        _gym.register(id="MarinerPath-v0", entry_point="vessel_env.gym_env:MarinerGymEnv")
