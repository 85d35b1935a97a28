"""Deep-RL path following for three vessels of Fossen's MSS (Mariner, container ship, tanker) under current, wind and
waves."""

from importlib import import_module

# `from vessel_env import ShipPathEnv` imports the env (tensordict, torchrl) when first asked for, so that
# a process that needs one submodule (vessel_env.compiling, a ship's model) starts without it
_LAZY = {
    "container": "vessel_env.ships.container",
    "mariner": "vessel_env.ships.mariner",
    "tanker": "vessel_env.ships.tanker",
    **{
        name: "vessel_env.task.config"
        for name in (
            "CurrentConfig",
            "EnvConfig",
            "PathConfig",
            "RewardConfig",
            "SSEConfig",
            "VesselConfig",
            "WavesConfig",
            "WindConfig",
        )
    },
    "MarinerPathEnv": "vessel_env.task.env",
    "ShipPathEnv": "vessel_env.task.env",
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'vessel_env' has no attribute {name!r}")
    value = getattr(import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
