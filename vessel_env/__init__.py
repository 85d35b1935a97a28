"""Deep-RL path following for three vessels of Fossen's MSS (Mariner, container ship, tanker) under current, wind and
waves."""

from vessel_env.ships.container import container
from vessel_env.ships.mariner import mariner
from vessel_env.ships.tanker import tanker
from vessel_env.task.config import (
    CurrentConfig,
    EnvConfig,
    PathConfig,
    RewardConfig,
    SSEConfig,
    VesselConfig,
    WavesConfig,
    WindConfig,
)
from vessel_env.task.env import MarinerPathEnv, ShipPathEnv

__all__ = [
    "CurrentConfig",
    "EnvConfig",
    "MarinerPathEnv",
    "PathConfig",
    "RewardConfig",
    "SSEConfig",
    "ShipPathEnv",
    "VesselConfig",
    "WavesConfig",
    "WindConfig",
    "container",
    "mariner",
    "tanker",
]

try:  # the optional extra `.[gym]`: make gym.make("MarinerPath-v0") work after `import vessel_env`
    import gymnasium as _gym
except ImportError:
    pass
else:
    if "MarinerPath-v0" not in _gym.registry:
        _gym.register(id="MarinerPath-v0", entry_point="vessel_env.task.gym_env:MarinerGymEnv")
