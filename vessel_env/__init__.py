"""Deep-RL straight-path following for the Mariner-class vessel of Fossen's MSS."""

from vessel_env.config import CurrentConfig, EnvConfig, PathConfig, RewardConfig, SSEConfig
from vessel_env.env import MarinerPathEnv
from vessel_env.mariner import mariner

__all__ = ["CurrentConfig", "EnvConfig", "MarinerPathEnv", "PathConfig", "RewardConfig", "SSEConfig", "mariner"]
