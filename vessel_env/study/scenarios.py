"""The paper's evaluation scenarios and the controllers that sail them.

Scenario A (Martinsen & Lekkas 2018, Figs. 5-9): a multi-leg straight-line path with waypoint
switching, no current, the ship starting off the path. Scenario B (Figs. 10-11): one straight leg
in a fixed current (0.9 m/s towards 45 deg). Both are 1000 s, deterministic. A *group* is the
actors of one training variant over its seeds: they run side by side, one ship per seed
(`SeedActors`), on an identical env whose reward terms are computed for every reward function at
once, so one rollout gives every seed's cumulative reward under each of Table 1's reward variants.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import torch
import yaml
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env.task.config import (
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    PathConfig,
    PathKind,
    RewardConfig,
    RewardKind,
    SSEConfig,
    WavesConfig,
    WavesKind,
    WindConfig,
    WindKind,
    _require,
)
from vessel_env.task.env import OPTIONAL_OBSERVATIONS, ShipPathEnv, observation_names
from vessel_env.task.rollout import run_episode
from vessel_env.training.checkpoint import ACTOR_FILE, actor_file, load_actor

# the four reward variants of Table 1, in its row order: (tracking term, rudder penalty on?)
VARIANTS = {
    "boundary": ("boundary", False),
    "boundary + rudder penalty": ("boundary", True),
    "gaussian": ("gaussian", False),
    "gaussian + rudder penalty": ("gaussian", True),
}


@dataclass
class ScenarioConfig:
    """One fixed evaluation scenario (one ship)."""

    waypoints: list[list[float]]  # (north, east) m
    start: list[float] = field(default_factory=lambda: [0.0, 100.0, 0.0])  # north m, east m, heading deg
    current_speed: float = 0.0  # m/s
    current_direction_deg: float = 0.0  # direction the current flows towards, deg from North
    wind_speed: float = 0.0  # m/s, a steady wind (Blendermann's loads, `vessel_env.ships.wind`)
    wind_direction_deg: float = 0.0  # direction the wind blows towards, deg from North
    # a long-crested JONSWAP sea (`waves=jonswap`'s model), the same for every ship: its components'
    # phases drawn once from `wave_seed`
    wave_height: float = 0.0  # m, significant wave height Hs; 0: calm water
    wave_period: float = 9.0  # s, peak period T_p
    wave_direction_deg: float = 0.0  # direction the waves travel towards, deg from North
    wave_seed: int = 0
    duration: float = 1000.0  # s

    def __post_init__(self) -> None:
        _require(len(self.waypoints) >= 2, "scenario.waypoints", "needs 2 waypoints or more", self.waypoints)
        _require(len(self.start) == 3, "scenario.start", "must be [north m, east m, heading deg]", self.start)
        _require(self.current_speed >= 0, "scenario.current_speed", "must be >= 0 m/s", self.current_speed)
        _require(
            math.isfinite(self.wind_speed) and self.wind_speed >= 0,
            "scenario.wind_speed",
            "must be finite and >= 0 m/s",
            self.wind_speed,
        )
        _require(
            math.isfinite(self.wave_height) and self.wave_height >= 0,
            "scenario.wave_height",
            "must be finite and >= 0 m",
            self.wave_height,
        )
        _require(
            math.isfinite(self.wave_period) and self.wave_period > 0,
            "scenario.wave_period",
            "must be finite and > 0 s",
            self.wave_period,
        )
        _require(self.duration > 0, "scenario.duration", "must be > 0 s", self.duration)


def paper_scenario_a() -> ScenarioConfig:
    # legs of ~3.2 km turning +37, -37 and -42 deg: in 1000 s the ship follows three of them for
    # 280-360 s each (switching 400 m before a waypoint); it starts 100 m to starboard of the first
    return ScenarioConfig(
        waypoints=[[0.0, 0.0], [3200.0, 0.0], [5700.0, 1900.0], [8900.0, 1900.0], [11000.0, 0.0]],
        start=[0.0, 100.0, 0.0],
    )


def paper_scenario_b() -> ScenarioConfig:
    return ScenarioConfig(
        waypoints=[[0.0, 0.0], [12000.0, 0.0]],
        start=[0.0, 100.0, 0.0],
        current_speed=0.9,
        current_direction_deg=45.0,
    )


@dataclass
class LoadedPolicy:
    """A trained actor and what it was trained on."""

    name: str  # e.g. "gaussian + rudder penalty" or "boundary, random current"
    variant: str  # one of VARIANTS
    trained_in_current: bool
    policy: TensorDictModule
    run_dir: Path
    module: nn.Module  # the exported actor: observation (..., n_obs) -> rudder command (..., 1)
    n_obs: int  # 6 (eq. 10), and one more per optional entry observed (`task.env.observed_extras`)
    config: dict  # the run's config_resolved.yaml

    @property
    def columns(self) -> list[int]:
        """The entries of the scenario env's observation (`scenario_env`: eq. 10's six and every optional
        entry) this actor reads, in its own order."""
        return observation_columns(self.config["env"])


def observation_columns(env) -> list[int]:
    """The entries of the scenario env's observation, which holds every optional entry, that an actor
    trained with `env` (its config's env: EnvConfig or dict) reads."""
    everything = observation_names({flag: True for flag, _ in OPTIONAL_OBSERVATIONS})
    return [everything.index(name) for name in observation_names(env)]


def load_policy(run_dir: str | Path) -> LoadedPolicy:
    """The exported actor of a training run (`<run>/actor/actor.pt2`) as a TensorDict policy."""
    run_dir = Path(run_dir)
    cfg_path = run_dir / "config_resolved.yaml"
    if actor_file(run_dir / "actor") is None or not cfg_path.is_file():
        raise FileNotFoundError(
            f"{run_dir}: no actor/{ACTOR_FILE} or config_resolved.yaml (is it a finished training run?)"
        )
    cfg = yaml.safe_load(cfg_path.read_text())
    if not isinstance(cfg, dict) or not {"reward", "current", "agent", "env", "train"} <= cfg.keys():
        raise ValueError(f"{cfg_path} is not a training run's resolved config (empty or damaged)")
    kind, penalty = cfg["reward"]["kind"], float(cfg["reward"]["c_delta_dot"]) > 0
    variant = next(name for name, spec in VARIANTS.items() if spec == (kind, penalty))
    in_current = cfg["current"]["kind"] != CurrentKind.none.value
    name = variant + (f", {cfg['current']['kind']} current" if in_current else "")
    module = load_actor(run_dir / "actor")
    meta_path = run_dir / "actor" / "actor.json"
    n_obs = json.loads(meta_path.read_text())["input"]["shape"][-1] if meta_path.is_file() else 6
    env = cfg["env"]
    columns = observation_columns(env)
    if len(columns) != n_obs:
        raise ValueError(f"{run_dir}: the actor reads {n_obs} observation entries, its config names {len(columns)}")
    actors = SeedActors([module], [columns])
    policy = TensorDictModule(actors, in_keys=["observation"], out_keys=["action"])
    return LoadedPolicy(name, variant, in_current, policy, run_dir, module, n_obs, cfg)


class SeedActors(nn.Module):
    """Several trained actors side by side: ship i is steered by actor i (the seeds of one variant).

    Actor i reads the observation entries `columns[i]` (a count n: the first n), so actors trained
    on eq. 10's six, with the rudder or with the previous command run in one env that observes all.
    """

    def __init__(self, actors: list[nn.Module], columns: list[int | list[int]]) -> None:
        super().__init__()
        self.actors = nn.ModuleList(actors)
        self.columns = [list(range(c)) if isinstance(c, int) else list(c) for c in columns]

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        if observation.shape[0] != len(self.actors):
            raise ValueError(f"{len(self.actors)} actors but {observation.shape[0]} ships")
        obs = observation.float()
        rows = [
            actor(obs[i : i + 1, cols]) for i, (actor, cols) in enumerate(zip(self.actors, self.columns, strict=True))
        ]
        return torch.cat(rows).to(observation.dtype)


@dataclass
class Group:
    """The trained actors of one variant, one per seed, and their policy (one ship per seed)."""

    name: str  # "DRL (<variant>)"
    role: str  # the variant's role in the claims: VARIANTS key, "<variant>, random current", "paper_ddpg"
    loaded: list[LoadedPolicy]

    @property
    def policy(self) -> TensorDictModule:
        actors = SeedActors([p.module for p in self.loaded], [p.columns for p in self.loaded])
        return TensorDictModule(actors, in_keys=["observation"], out_keys=["action"])

    @property
    def seeds(self) -> list[int]:
        return [int(p.config["train"]["seed"]) for p in self.loaded]


def make_groups(runs: dict[str, list[str | Path]]) -> dict[str, Group]:
    """Groups keyed by controller name, from {label: [run dirs, one per seed]}.

    The label names the controller ("DRL (<label>)"); the role is read from the first run's config.
    """
    groups = {}
    for label, dirs in runs.items():
        loaded = [load_policy(d) for d in dirs]
        if not loaded:
            continue
        first = loaded[0]
        paper = first.config["agent"]["updates_per_frame"] >= 1 and first.config["agent"]["n_steps"] == 1
        role = "paper_ddpg" if paper else first.name
        groups[f"DRL ({label})"] = Group(f"DRL ({label})", role, loaded)
    return groups


def scenario_env(
    scenario: ScenarioConfig,
    reward: RewardConfig,
    *,
    num_envs: int = 1,
    sub_step: float = 0.1,
    compile: bool = False,
    device: str = "cpu",
) -> TransformedEnv:
    """An env of `num_envs` ships for `scenario`, its corridor wide enough that no controller is stopped.

    It observes every optional entry (the rudder angle, the previous command, the yaw rate, the path
    preview): each actor reads its own entries (`LoadedPolicy.columns`).
    """
    env_cfg = EnvConfig(
        num_envs=num_envs,
        sub_step=sub_step,
        episode_length=scenario.duration,
        corridor=1e6,
        compile=compile,
        **{flag: True for flag, _ in OPTIONAL_OBSERVATIONS},
        path=PathConfig(kind=PathKind.waypoints, waypoints=[list(map(float, wp)) for wp in scenario.waypoints]),
    )
    current = CurrentConfig(
        kind=CurrentKind.fixed if scenario.current_speed > 0 else CurrentKind.none,
        speed=scenario.current_speed,
        direction_deg=scenario.current_direction_deg,
    )
    wind = None
    if scenario.wind_speed > 0:  # every ship in the same steady wind
        wind = WindConfig(
            kind=WindKind.constant,
            speed_min=scenario.wind_speed,
            speed_max=scenario.wind_speed,
            direction_deg=scenario.wind_direction_deg,
            direction_spread_deg=0.0,
        )
    waves = None
    if scenario.wave_height > 0:  # every ship in the same sea
        waves = WavesConfig(
            kind=WavesKind.jonswap,
            Hs_min=scenario.wave_height,
            Hs_max=scenario.wave_height,
            peak_period_min=scenario.wave_period,
            peak_period_max=scenario.wave_period,
            direction_deg=scenario.wave_direction_deg,
            direction_spread_deg=0.0,
        )
    base = ShipPathEnv(env_cfg, reward, current, SSEConfig(), wind=wind, waves=waves, device=device, seed=0)
    return TransformedEnv(base, InitTracker())


def scenario_start(base: ShipPathEnv, scenario: ScenarioConfig) -> TensorDictBase:
    """The scenario's start for every ship of `base`: its position and heading, moving steadily at U0
    (the env's default), not turning, the rudder amidships."""
    north, east, heading_deg = scenario.start
    sea = {}
    if base.wavy:
        draw = torch.rand(base.waves_cfg.components, generator=torch.Generator().manual_seed(scenario.wave_seed))
        sea = {"phase": 2 * math.pi * draw}
    return base.scenario(x=north, y=east, psi=math.radians(heading_deg), r=0.0, delta=0.0, **sea)


def run_scenario(env: TransformedEnv, scenario: ScenarioConfig, policy) -> TensorDictBase:
    """One deterministic episode of `policy` from the scenario's start, every ship alike (shape (B, T))."""
    return run_episode(env, policy, scenario=scenario_start(env.base_env, scenario))


class EnvCache:
    """One scenario env per (scenario, number of ships), built on first use."""

    def __init__(self, reward: RewardConfig, sub_step: float, compile: bool) -> None:
        self.reward, self.sub_step, self.compile = reward, sub_step, compile
        self._envs: dict = {}

    def run(self, key: str, scenario: ScenarioConfig, policy, ships: int) -> TensorDictBase:
        if (key, ships) not in self._envs:
            self._envs[key, ships] = scenario_env(
                scenario, self.reward, num_envs=ships, sub_step=self.sub_step, compile=self.compile
            )
        return run_scenario(self._envs[key, ships], scenario, policy)


# --- metrics ---------------------------------------------------------------------------------
def reward_config(rudder_penalty: float) -> RewardConfig:
    """The evaluation reward: every term computed with the paper's b, a, sigma and this c."""
    return RewardConfig(kind=RewardKind.boundary, c_delta_dot=rudder_penalty)


LOS_LOOKAHEAD_PRINTED = 583.0  # m, the look-ahead printed in the paper next to "three ship lengths"
