"""A single-ship Gymnasium view of the Mariner path-following task (optional extra: `.[gym]`).

The physics, path, rewards, current and start distribution are `ShipPathEnv`'s own (one ship),
so any Gymnasium library (Stable-Baselines3, CleanRL, ...) trains on exactly the task this
project's trainer sees. numpy in and out:

    observation  float32 (6,)  [y_e m, y_e_dot m/s, psi_tilde rad, psi_tilde_dot rad/s, u m/s, v m/s]
    action       float32 (1,)  commanded rudder ui in rad, in [-40 deg, 40 deg] (positive: starboard)
    reward       the configured reward (boundary or Gaussian, plus the rudder-rate penalty)
    terminated   |y_e| beyond env.corridor; truncated: the episode length is reached
    info         y_e, psi_tilde, gamma_p, t, delta (actual rudder, MSS sign) and each reward term

    import gymnasium as gym
    import vessel_env  # registers MarinerPath-v0 when gymnasium is installed
    env = gym.make("MarinerPath-v0", reward={"kind": "gaussian"}, render_mode="rgb_array")

Stepping an episode that has ended (terminated or truncated) raises until `reset()`.
`render_mode="rgb_array"` draws the path, the track so far and the hull (matplotlib, East to the
right, North up) as an (H, W, 3) uint8 frame.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from vessel_env.task.config import CurrentConfig, EnvConfig, RewardConfig, SSEConfig, VesselConfig
from vessel_env.task.env import REWARD_TERMS, ShipPathEnv, observation_names


def _typed(cls, value):
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, dict):
        return cls(**value)
    raise TypeError(f"expected a {cls.__name__} or a dict of its fields, got {type(value).__name__}")


class MarinerGymEnv(gym.Env):
    """One Mariner ship on `ShipPathEnv`'s task, as a `gymnasium.Env`.

    Args:
        env, reward, current, sse: `vessel_env.task.config` dataclasses or dicts of their fields
            (`env.num_envs` is forced to 1; the keys an `env` dict leaves out, or all of them with
            None, are the vessel's task: `VESSEL_TASKS`, `EnvConfig.for_vessel`).
        compile: compile the control step (~20 s the first time on a machine, ~4 s once Inductor's
            on-disk cache holds it; then ~10x faster steps).
        device: where the ship is simulated.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        env: EnvConfig | dict | None = None,
        reward: RewardConfig | dict | None = None,
        current: CurrentConfig | dict | None = None,
        sse: SSEConfig | dict | None = None,
        vessel: VesselConfig | dict | None = None,
        compile: bool = False,
        device: str = "cpu",
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        vessel_cfg = _typed(VesselConfig, vessel)
        # a dict (or None) is completed from the vessel's task; an EnvConfig is taken as it is
        if env is None or isinstance(env, dict):
            env_cfg = EnvConfig.for_vessel(vessel_cfg.name.value, **(env or {}))
        else:
            env_cfg = _typed(EnvConfig, env)
        env_cfg = EnvConfig(**{**vars(env_cfg), "num_envs": 1, "compile": compile})
        self.task = ShipPathEnv(
            env_cfg,
            _typed(RewardConfig, reward),
            _typed(CurrentConfig, current),
            _typed(SSEConfig, sse),
            vessel=vessel_cfg,
            device=device,
        )
        n_obs = len(observation_names(env_cfg))
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        delta_max = self.task.vessel.delta_max
        self.action_space = spaces.Box(-delta_max, delta_max, shape=(1,), dtype=np.float32)
        self._td = None
        self._ended = False
        self._track: list[tuple[float, float]] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self.task.set_seed(seed)
        self._td = self.task.reset()
        self._ended = False
        self._track = [self._position(self._td)]
        return self._observation(self._td), self._info(self._td)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() before step()")
        a = np.asarray(action, dtype=np.float32).reshape(-1)
        if a.shape != (1,):
            raise ValueError(f"action must hold one rudder command (rad), got shape {np.shape(action)}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        self._td["action"] = torch.as_tensor(a, dtype=self.task.dtype, device=self.task.device).reshape(1, 1)
        out = self.task.step(self._td)
        nxt = out["next"]
        reward = float(nxt["reward"].reshape(()))
        terminated, truncated = bool(nxt["terminated"].reshape(())), bool(nxt["truncated"].reshape(()))
        info = self._info(nxt)
        self._td = nxt.exclude("reward", "done", "terminated", "truncated")
        self._ended = terminated or truncated
        self._track.append(self._position(nxt))
        return self._observation(nxt), reward, terminated, truncated, info

    @staticmethod
    def _position(td) -> tuple[float, float]:
        return float(td["ship", "x"].reshape(())), float(td["ship", "y"].reshape(()))

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 frame of the path, the track so far and the hull (render_mode="rgb_array")."""
        if self.render_mode is None:
            return None
        if self._td is None:
            raise RuntimeError("call reset() before render()")
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from vessel_env.ships.hull import hull_outline

        td = self._td
        wps = td["waypoints"][0].to("cpu", torch.float64).numpy()
        north, east = np.array(self._track).T
        fig = Figure(figsize=(6, 6), dpi=80)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        ax.plot(wps[:, 1], wps[:, 0], "k--", lw=1)
        ax.plot(east, north, color="tab:blue", lw=1.2)
        hull = hull_outline(north[-1], east[-1], float(td["ship", "psi"].reshape(())), self.task.vessel.name)
        ax.plot(hull[:, 0], -hull[:, 1], color="tab:red", lw=1.5)  # hull_outline draws (east, -north)
        span = max(1000.0, 2 * float(np.abs(td["y_e"]).max()) + 400.0)
        ax.set(xlim=(east[-1] - span / 2, east[-1] + span / 2), ylim=(north[-1] - span / 2, north[-1] + span / 2))
        ax.set(aspect="equal", xlabel="East (m)", ylabel="North (m)", title=f"t = {float(td['t'].reshape(())):.0f} s")
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    @staticmethod
    def _observation(td) -> np.ndarray:
        return td["observation"].reshape(-1).to("cpu", torch.float32).numpy()

    @staticmethod
    def _info(td) -> dict[str, float]:
        info = {name: float(td[name].reshape(())) for name in ("y_e", "psi_tilde", "gamma_p", "t")}
        info["delta"] = float(td["ship", "delta"].reshape(()))
        info |= {f"reward_{name}": float(td["reward_terms", name].reshape(())) for name in REWARD_TERMS}
        return info
