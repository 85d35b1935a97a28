"""The paper's evaluation: fixed scenarios, every controller through the same rollout, over seeds.

Scenario A (Martinsen & Lekkas 2018, Figs. 5-9): a multi-leg straight-line path with waypoint
switching, no current, the ship starting off the path. Scenario B (Figs. 10-11): one straight leg
in a fixed current (0.9 m/s towards 45 deg). Both are 1000 s, deterministic.

Controllers are TensorDict policies writing "action": trained actors (a run's exported TorchScript
actor), the same with steady-state-error compensation (`SSECompensatedPolicy`), LOS and ILOS (with
or without SIMmariner's reference model). A *group* is the actors of one training variant over its
seeds: they run side by side, one ship per seed (`SeedActors`), through `run_episode` on an
identical env whose reward terms are computed for every reward function at once, so one rollout
gives every seed's cumulative reward under each of Table 1's four reward variants. Every metric is
kept per seed and reported as mean and 95 % bootstrap interval (`vessel_env.study.stats`).

Settled windows: the rudder and steady-error metrics leave out the first `settle_time` (150 s) after
the start and after each waypoint switch, where every controller is still converging.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import torch
import yaml
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env.ships.mariner import L_PP
from vessel_env.study.recording import record_rollouts
from vessel_env.study.stats import RULE, combine, compare, mean_ci
from vessel_env.task.config import (
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    PathConfig,
    PathKind,
    RewardConfig,
    RewardKind,
    SSEConfig,
    _require,
)
from vessel_env.task.env import MarinerPathEnv
from vessel_env.task.guidance import los_policy
from vessel_env.task.rollout import alive_mask, run_episode
from vessel_env.task.sse import SSECompensatedPolicy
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
    duration: float = 1000.0  # s

    def __post_init__(self) -> None:
        _require(len(self.waypoints) >= 2, "scenario.waypoints", "needs 2 waypoints or more", self.waypoints)
        _require(len(self.start) == 3, "scenario.start", "must be [north m, east m, heading deg]", self.start)
        _require(self.current_speed >= 0, "scenario.current_speed", "must be >= 0 m/s", self.current_speed)
        _require(self.duration > 0, "scenario.duration", "must be > 0 s", self.duration)


def _scenario_a() -> ScenarioConfig:
    # legs of ~3.2 km turning +37, -37 and -42 deg: in 1000 s the ship follows three of them for
    # 280-360 s each (switching 400 m before a waypoint); it starts 100 m to starboard of the first
    return ScenarioConfig(
        waypoints=[[0.0, 0.0], [3200.0, 0.0], [5700.0, 1900.0], [8900.0, 1900.0], [11000.0, 0.0]],
        start=[0.0, 100.0, 0.0],
    )


def _scenario_b() -> ScenarioConfig:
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
    module: nn.Module  # the TorchScript actor: observation (..., n_obs) -> rudder command (..., 1)
    n_obs: int  # 6 (eq. 10), or 7 with the rudder angle observed
    config: dict  # the run's config_resolved.yaml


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
    actors = SeedActors([module], [n_obs])
    policy = TensorDictModule(actors, in_keys=["observation"], out_keys=["action"])
    return LoadedPolicy(name, variant, in_current, policy, run_dir, module, n_obs, cfg)


class SeedActors(nn.Module):
    """Several trained actors side by side: ship i is steered by actor i (the seeds of one variant).

    Each actor reads the first `n_obs[i]` observation entries, so actors trained on eq. 10's six
    and on seven (rudder observed) run in one env that observes the rudder.
    """

    def __init__(self, actors: list[nn.Module], n_obs: list[int]) -> None:
        super().__init__()
        self.actors = nn.ModuleList(actors)
        self.n_obs = list(n_obs)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        if observation.shape[0] != len(self.actors):
            raise ValueError(f"{len(self.actors)} actors but {observation.shape[0]} ships")
        obs = observation.float()
        rows = [actor(obs[i : i + 1, :n]) for i, (actor, n) in enumerate(zip(self.actors, self.n_obs, strict=True))]
        return torch.cat(rows).to(observation.dtype)


@dataclass
class Group:
    """The trained actors of one variant, one per seed, and their policy (one ship per seed)."""

    name: str  # "DRL (<variant>)"
    role: str  # the variant's role in the claims: VARIANTS key, "<variant>, random current", "paper_ddpg"
    loaded: list[LoadedPolicy]

    @property
    def policy(self) -> TensorDictModule:
        actors = SeedActors([p.module for p in self.loaded], [p.n_obs for p in self.loaded])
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

    It observes the rudder angle (a 7th observation entry): actors trained without it read the first six.
    """
    env_cfg = EnvConfig(
        num_envs=num_envs,
        sub_step=sub_step,
        episode_length=scenario.duration,
        corridor=1e6,
        compile=compile,
        observe_rudder=True,
        path=PathConfig(kind=PathKind.waypoints, waypoints=[list(map(float, wp)) for wp in scenario.waypoints]),
    )
    current = CurrentConfig(
        kind=CurrentKind.fixed if scenario.current_speed > 0 else CurrentKind.none,
        speed=scenario.current_speed,
        direction_deg=scenario.current_direction_deg,
    )
    base = MarinerPathEnv(env_cfg, reward, current, SSEConfig(), device=device, seed=0)
    return TransformedEnv(base, InitTracker())


def run_scenario(env: TransformedEnv, scenario: ScenarioConfig, policy) -> TensorDictBase:
    """One deterministic episode of `policy` from the scenario's start, every ship alike (shape (B, T))."""
    north, east, heading_deg = scenario.start
    start = env.base_env.scenario(x=north, y=east, psi=math.radians(heading_deg), r=0.0, delta=0.0)
    return run_episode(env, policy, scenario=start)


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
SETTLE_TIME = 150.0  # s left out after the start and after each waypoint switch
MIN_SETTLED = 50.0  # s, a leg counts in the steady error when at least this much of it is settled


def settled_mask(rollout: TensorDictBase, settle_time: float = SETTLE_TIME) -> torch.Tensor:
    """(B, T) True where a ship is alive and more than `settle_time` s past the start and its last switch."""
    nxt = rollout["next"]
    t, wp = nxt["t"].double(), nxt["wp_index"]
    h = float(nxt["t"][0, 0] - rollout["t"][0, 0])
    switched = torch.ones_like(wp, dtype=torch.bool)
    switched[:, 1:] = wp[:, 1:] != wp[:, :-1]
    # time each leg began: the start (t - h = 0 at the first step) or the switch
    leg_start = torch.where(switched, t - h, torch.full_like(t, -math.inf)).cummax(-1).values
    return alive_mask(rollout) & (t - leg_start > settle_time)


def ship_metrics(rollout: TensorDictBase, settle_time: float = SETTLE_TIME) -> dict[str, list]:
    """Per-ship metrics of a (B, T) rollout: lists of B values (leg lists for `steady_abs_y_e_legs`).

    reward[<variant>]              cumulative reward under each of Table 1's variants (the env's c)
    return_<term>                  cumulative boundary / gaussian / rudder-rate term
    rms_y_e                        m, whole episode
    steady_abs_y_e                 m, mean over legs of each leg's mean |y_e| on its settled window
                                   (legs with >= MIN_SETTLED s settled)
    steady_abs_y_e_legs            m, the same per leg (NaN: too short to settle)
    rudder_tv                      deg, total variation of the actual rudder, whole episode (paper)
    rudder_tv_settled              deg, the same on the settled windows
    rudder_tv_commanded_settled    deg, total variation of the command on the settled windows
    rms_delta_dot_settled          deg/s, RMS actual rudder rate on the settled windows
    settled_s                      s, length of the settled windows
    """
    data = rollout.detach().to("cpu")
    nxt = data["next"]
    alive = alive_mask(data)
    settled = settled_mask(data, settle_time)
    h = float(nxt["t"][0, 0] - data["t"][0, 0])
    y_e = nxt["y_e"].double()
    delta = torch.rad2deg(torch.cat([data["ship", "delta"][:, :1], nxt["ship", "delta"]], -1).double())
    d_delta = (delta[:, 1:] - delta[:, :-1]).abs()
    command = torch.rad2deg(data["action"][..., 0].double())
    d_command = torch.zeros_like(command)
    d_command[:, 1:] = (command[:, 1:] - command[:, :-1]).abs()
    s, a = settled.double(), alive.double()
    n_settled = s.sum(-1)
    out: dict[str, list] = {}
    terms = {name: (value.double() * a).sum(-1) for name, value in nxt["reward_terms"].items()}
    for variant, (term, penalised) in VARIANTS.items():
        out[f"reward[{variant}]"] = (terms[term] + (terms["rudder_rate"] if penalised else 0.0)).tolist()
    out |= {f"return_{name}": value.tolist() for name, value in terms.items()}
    out["rms_y_e"] = ((y_e**2 * a).sum(-1) / a.sum(-1).clamp_min(1)).sqrt().tolist()
    legs = []
    wp = nxt["wp_index"]
    for i in range(y_e.shape[0]):
        row = []
        for k in range(data["waypoints"].shape[-2] - 1):
            on = settled[i] & (wp[i] == k)
            row.append(float(y_e[i][on].abs().mean()) if float(on.sum()) * h >= MIN_SETTLED else math.nan)
        legs.append(row)
    out["steady_abs_y_e_legs"] = legs
    out["steady_abs_y_e"] = [_nanmean(row) for row in legs]
    out["rudder_tv"] = (d_delta * a).sum(-1).tolist()
    out["rudder_tv_settled"] = (d_delta * s).sum(-1).tolist()
    out["rudder_tv_commanded_settled"] = (d_command * s).sum(-1).tolist()
    rate = d_delta / h
    out["rms_delta_dot_settled"] = ((rate**2 * s).sum(-1) / n_settled.clamp_min(1)).sqrt().tolist()
    out["settled_s"] = (n_settled * h).tolist()
    return out


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def summarise(per_ship: dict[str, list]) -> dict[str, dict]:
    """Every scalar metric as mean and bootstrap interval over the ships (the seeds)."""
    out = {}
    for key, values in per_ship.items():
        if key == "steady_abs_y_e_legs":
            legs = list(zip(*values, strict=True))
            out[key] = [mean_ci(leg) for leg in legs]
        else:
            out[key] = mean_ci(values)
    return out


def controller_metrics(rollout: TensorDictBase) -> dict[str, float]:
    """The per-ship metrics averaged over ships (one number per metric)."""
    return {k: v["mean"] for k, v in summarise(ship_metrics(rollout)).items() if isinstance(v, dict)}


def write_json(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=float))


def reward_config(rudder_penalty: float) -> RewardConfig:
    """The evaluation reward: every term computed with the paper's b, a, sigma and this c."""
    return RewardConfig(kind=RewardKind.boundary, c_delta_dot=rudder_penalty)


@dataclass
class SSESettings:
    """SSE at evaluation (`vessel_env.task.sse`): conditional integration, clamp, reset at switches."""

    k_i: float = 0.01  # 1/s, integral gain of eq. 17
    # m, clamp of y_ss: above the policies' offsets under 0.9 m/s current (4-6 m measured)
    limit: float = 10.0
    # m, integrate only while |y_e| < band: the approach (100 m) does not wind the integral up
    band: float = 20.0
    # m/s, ... and while |y_e_dot| < rate_band: near a steady state (the 20 m band alone still let
    # each approach's last 20 m wind the integral up: 1.5-3 m overshoots on scenario A)
    rate_band: float = 0.2
    reset_on_switch: bool = True  # restart the integral on a new leg

    def __post_init__(self) -> None:
        _require(self.k_i > 0, "sse.k_i", "must be > 0", self.k_i)
        _require(self.limit > 0, "sse.limit", "must be > 0 m", self.limit)
        _require(self.band > 0, "sse.band", "must be > 0 m", self.band)
        _require(self.rate_band > 0, "sse.rate_band", "must be > 0 m/s", self.rate_band)


LOS_LOOKAHEAD_PRINTED = 583.0  # m, the look-ahead printed in the paper next to "three ship lengths"


@dataclass
class EvaluateConfig:
    """pipelines/evaluate.py: which trained runs to compare with LOS/ILOS, and on what."""

    runs: list[str] = field(default_factory=list)  # training run directories (each its own controller)
    scenario_a: ScenarioConfig = field(default_factory=_scenario_a)
    scenario_b: ScenarioConfig = field(default_factory=_scenario_b)
    # c of the penalised reward variants (deg/s squared per step) when scoring every controller; 0.05
    # was tried first: both penalised agents then learned to barely move the rudder and left the path
    rudder_penalty: float = 0.01
    sse: SSESettings = field(default_factory=SSESettings)
    lookahead: float = 3.0 * L_PP  # m, LOS/ILOS look-ahead: 3 ship lengths (482.8 m)
    ilos_kappa: float = 1.0  # ILOS integral gain
    sub_step: float = 0.1  # s, integrator step (the training default)
    compile: bool = True  # compile the integrator (pays ~10 s per env once, then ~10x faster episodes)
    rerun: bool = True  # one .rrd per scenario with every controller

    def __post_init__(self) -> None:
        _require(self.rudder_penalty >= 0, "rudder_penalty", "must be >= 0", self.rudder_penalty)
        _require(self.lookahead > 0, "lookahead", "must be > 0 m", self.lookahead)
        _require(self.ilos_kappa > 0, "ilos_kappa", "must be > 0", self.ilos_kappa)


def baselines(cfg: EvaluateConfig) -> dict:
    """LOS and ILOS, with the PID heading loop (the default) and with SIMmariner's whole loop."""
    h = EnvConfig().control_interval
    return {
        "LOS": los_policy(cfg.lookahead, 0.0, h),
        "LOS, SIMmariner loop": los_policy(cfg.lookahead, 0.0, h, reference_model=True),
        f"LOS, {LOS_LOOKAHEAD_PRINTED:.0f} m": los_policy(LOS_LOOKAHEAD_PRINTED, 0.0, h),
        "ILOS": los_policy(cfg.lookahead, cfg.ilos_kappa, h),
        "ILOS, SIMmariner loop": los_policy(cfg.lookahead, cfg.ilos_kappa, h, reference_model=True),
    }


def sse_policy(cfg: EvaluateConfig, policy) -> SSECompensatedPolicy:
    h = EnvConfig().control_interval
    s = cfg.sse
    return SSECompensatedPolicy(
        policy, s.k_i, s.limit, h, band=s.band, reset_on_switch=s.reset_on_switch, rate_band=s.rate_band
    )


def evaluate_groups(cfg: EvaluateConfig, groups: dict[str, Group], out_dir: str | Path) -> dict:
    """Every controller on scenarios A and B; metrics per seed, Table 1, the claims, figures, recordings."""
    from vessel_env.study import report

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    envs = EnvCache(reward_config(cfg.rudder_penalty), cfg.sub_step, cfg.compile)
    roles = {g.role: g for g in reversed(groups.values())}  # the first group of each role
    controllers: dict[str, dict] = {"A": {}, "B": {}}
    for name, g in groups.items():
        controllers["A"][name] = (g.policy, len(g.loaded))
        controllers["B"][name] = (g.policy, len(g.loaded))
        # SSE: on scenario A for the Gaussian policy (Fig. 9), on B for every policy (Figs. 10-11)
        if g.role == "gaussian" and roles.get("gaussian") is g:
            controllers["A"][f"{name} + SSE"] = (sse_policy(cfg, g.policy), len(g.loaded))
        controllers["B"][f"{name} + SSE"] = (sse_policy(cfg, g.policy), len(g.loaded))
    for key in ("A", "B"):
        controllers[key] |= {name: (policy, 1) for name, policy in baselines(cfg).items()}

    rollouts, per_ship = {}, {}
    for key, scenario in (("A", cfg.scenario_a), ("B", cfg.scenario_b)):
        rollouts[key] = {
            name: envs.run(key, scenario, policy, ships) for name, (policy, ships) in controllers[key].items()
        }
        per_ship[key] = {name: ship_metrics(r) for name, r in rollouts[key].items()}
        if cfg.rerun:
            record_rollouts(rollouts[key], out / f"scenario_{key}.rrd", title=f"scenario_{key}", ships=1)
    t_eval = time.perf_counter() - t0
    results = {key: {name: summarise(m) for name, m in per_ship[key].items()} for key in per_ship}
    names = {role: g.name for role, g in roles.items()}
    rows = table1(results["A"], names)
    claim_rows = claims(results, names)
    figs = report.main_figures(rollouts, names, out)
    seeds = {name: g.seeds for name, g in groups.items()}
    write_json(out / "metrics.json", {"seeds": seeds, "scenario_A": results["A"], "scenario_B": results["B"]})
    write_json(out / "claims.json", {"rule": RULE, "claims": claim_rows, "table1": rows})
    return {
        "table1": rows,
        "claims": claim_rows,
        "results": results,
        "figures": figs,
        "eval_wall_time_s": t_eval,
        "groups": groups,
        "names": names,
    }


def evaluate_runs(cfg: EvaluateConfig, out_dir: str | Path) -> dict:
    """pipelines/evaluate.py: every run in `cfg.runs` as its own controller (one seed each).

    Controllers are named by the run's variant; two runs of one variant get their directory names too.
    """
    labels = [load_policy(run).name for run in cfg.runs]
    runs = {}
    for label, run in zip(labels, cfg.runs, strict=True):
        if labels.count(label) > 1:
            label = f"{label}, {Path(run).name}"
        if label in runs:
            raise ValueError(f"runs: {run} is listed twice")
        runs[label] = [run]
    return evaluate_groups(cfg, make_groups(runs), out_dir)


LOS_COLUMNS = ("LOS", "LOS, SIMmariner loop", f"LOS, {LOS_LOOKAHEAD_PRINTED:.0f} m")


def table1(results_a: dict[str, dict], names: dict[str, str]) -> list[dict]:
    """Table 1 rows: reward variant, DRL's cumulative reward (mean, interval) and each LOS variant's.

    `names` maps roles (VARIANTS keys, "paper_ddpg") to controller names; the paper's DDPG is scored
    with the boundary reward it was trained on.
    """
    rows = []
    for variant in VARIANTS:
        if variant in names:
            rows.append(_table1_row(variant, names[variant], results_a, variant))
    if "paper_ddpg" in names:
        rows.append(_table1_row("boundary, paper's DDPG (agent=paper)", names["paper_ddpg"], results_a, "boundary"))
    return rows


def _table1_row(label: str, controller: str, results_a: dict, variant: str) -> dict:
    key = f"reward[{variant}]"
    row = {"reward": label, "controller": controller, "DRL": results_a[controller][key]}
    row |= {los: results_a[los][key] for los in LOS_COLUMNS if los in results_a}
    return row


def claims(results: dict, names: dict[str, str]) -> list[dict]:
    """The paper's claims, each decided by `vessel_env.study.stats.RULE` over seeds.

    Each entry: claim, verdict, parts (each: what is compared, its verdict, both sides' intervals
    and per-seed values).
    """
    a, b = results["A"], results["B"]
    out = []

    def part(what: str, x: dict, y: dict, direction: str) -> dict:
        return {"what": what, "verdict": compare(x, y, direction), "x": x, "y": y}

    def claim(text: str, parts: list[dict]) -> None:
        out.append({"claim": text, "verdict": combine([p["verdict"] for p in parts]), "parts": parts})

    claim(
        "1. DRL's cumulative reward on scenario A exceeds LOS's, for each reward variant",
        [
            part(f"{v}: DRL above LOS", a[names[v]][f"reward[{v}]"], a["LOS"][f"reward[{v}]"], "above")
            for v in VARIANTS
            if v in names
        ],
    )
    pairs = (("boundary", "boundary + rudder penalty"), ("gaussian", "gaussian + rudder penalty"))
    claim(
        "2. The rudder-rate penalty lowers the rudder's total variation (scenario A, settled windows; "
        "the sweep of study=rudder answers this claim)",
        [
            part(
                f"{plain}: with the penalty below without",
                a[names[pen]]["rudder_tv_settled"],
                a[names[plain]]["rudder_tv_settled"],
                "below",
            )
            for plain, pen in pairs
            if plain in names and pen in names
        ],
    )
    if "boundary" in names and "gaussian" in names:
        claim(
            "3. The Gaussian reward ends closer to the path than the boundary reward (steady |y_e|, scenario A)",
            [
                part(
                    "gaussian below boundary",
                    a[names["gaussian"]]["steady_abs_y_e"],
                    a[names["boundary"]]["steady_abs_y_e"],
                    "below",
                )
            ],
        )
    current = names.get("gaussian, random current")
    if current is not None:
        one_metre = mean_ci([1.0])
        drl, sse = b[current]["steady_abs_y_e"], b[f"{current} + SSE"]["steady_abs_y_e"]
        claim(
            "4. Under current (scenario B) the current-trained DRL keeps an offset, and with SSE its steady |y_e| "
            "is below 1 m, comparable to ILOS",
            [
                part("DRL without SSE above DRL with SSE", drl, sse, "above"),
                part("DRL with SSE below 1 m", sse, one_metre, "below"),
            ],
        )
        out[-1]["ilos"] = b["ILOS"]["steady_abs_y_e"]
    return out


def settings_lines(cfg: EvaluateConfig) -> list[str]:
    return [
        f"scenario A: waypoints (N, E) m {cfg.scenario_a.waypoints}, start (N, E, heading deg) {cfg.scenario_a.start}, "
        f"{cfg.scenario_a.duration:.0f} s, no current",
        f"scenario B: waypoints {cfg.scenario_b.waypoints}, start {cfg.scenario_b.start}, current "
        f"{cfg.scenario_b.current_speed} m/s towards {cfg.scenario_b.current_direction_deg} deg, "
        f"{cfg.scenario_b.duration:.0f} s",
        f"rewards: boundary b = 10 m, Gaussian a = 1, sigma = 10 m, both gated on |psi_tilde| < 90 deg; "
        f"rudder penalty -c * delta_dot^2 (deg/s) with c = {cfg.rudder_penalty}",
        f"LOS look-ahead {cfg.lookahead:.1f} m (3 ship lengths; the paper prints 583 m, run as 'LOS, 583 m'), ILOS "
        f"kappa = {cfg.ilos_kappa}; heading PID of MSS SIMmariner (Kp 1.45, Td 36.3 s, Ti 200 s), and 'SIMmariner "
        "loop': its reference model (omega 0.1 rad/s, zeta 1, 1 deg/s) and Nomoto feed-forward",
        f"SSE (evaluation only): k_i = {cfg.sse.k_i} 1/s, integrating only while |y_e| < {cfg.sse.band} m and "
        f"|y_e_dot| < {cfg.sse.rate_band} m/s, "
        f"|y_ss| <= {cfg.sse.limit} m, " + ("restarted at each waypoint switch" if cfg.sse.reset_on_switch else ""),
        f"settled windows: {SETTLE_TIME:.0f} s after the start and after each waypoint switch are left out of the "
        f"steady |y_e| (mean per leg with >= {MIN_SETTLED:.0f} s settled, then over legs) and the settled rudder "
        "metrics",
        f"statistics: {RULE}",
    ]


def write_report_for(cfg: EvaluateConfig, result: dict, out_dir: str | Path, timings: list[str] = ()) -> Path:
    """report.md for the result of `evaluate_groups` / `evaluate_runs`."""
    from vessel_env.study import report

    groups = result["groups"]
    trained = [
        f"{name}: {len(g.loaded)} seed(s) {g.seeds}, runs {', '.join(_relative(p.run_dir) for p in g.loaded)}"
        for name, g in groups.items()
    ]
    return report.write_main_report(
        Path(out_dir) / "report.md",
        result=result,
        settings=[*settings_lines(cfg), *trained],
        timings=[*timings, f"evaluation: {result['eval_wall_time_s']:.0f} s"],
        duration_a=cfg.scenario_a.duration,
    )


def _relative(path: Path) -> str:
    """A path relative to the working directory when it is below it (reports name no machine paths)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return Path(path).name


class Study(StrEnum):
    main = "main"  # Table 1, claims 1, 3, 4, the paper's DDPG, the figures
    rudder = "rudder"  # claim 2: rudder penalty x observed rudder x pre-tanh penalty


PENALTY = 0.01  # c of the penalised variants (deg/s squared per step) = EvaluateConfig.rudder_penalty


def main_variants() -> dict[str, list[str]]:
    """The trainings of `study=main`: Table 1's four reward variants, the current-trained policy,
    and the paper's DDPG as printed (agent=paper: 1-step targets, no pre-tanh penalty, one update per
    environment step, on one ship; 80 episodes = 80k frames and updates, ~6 min of a core)."""
    penalty = f"reward.c_delta_dot={PENALTY}"
    return {
        "boundary": ["reward=boundary"],
        "boundary_rudder": ["reward=boundary", penalty],
        "gaussian": ["reward=gaussian"],
        "gaussian_rudder": ["reward=gaussian", penalty],
        "gaussian_current": ["reward=gaussian", "current=random"],
        "paper_ddpg": ["reward=boundary", "agent=paper", "env.num_envs=1", "train.iterations=80"],
    }


RUDDER_PENALTIES = (0.0, 0.003, 0.01, 0.03)  # c of the claim-2 sweep, per (deg/s)^2


def rudder_variants() -> dict[str, list[str]]:
    """The trainings of `study=rudder` (boundary reward, as the paper's Figs. 7-8): c in
    RUDDER_PENALTIES x observed rudder {no, yes}, and at c = 0 the same without the pre-tanh
    penalty. Names shared with `main_variants` (boundary, boundary_rudder) are the same trainings."""
    variants = {}
    for observed in (False, True):
        suffix, extra = ("_observed", ["env.observe_rudder=true"]) if observed else ("", [])
        for c in RUDDER_PENALTIES:
            name = "boundary" if c == 0 else "boundary_rudder" if c == PENALTY else f"boundary_c{c:g}"
            variants[name + suffix] = ["reward=boundary", *([f"reward.c_delta_dot={c:g}"] if c else []), *extra]
        variants["boundary_nopretanh" + suffix] = ["reward=boundary", "agent.preactivation_penalty=0", *extra]
    return variants


@dataclass
class ReproduceConfig:
    """pipelines/reproduce.py: the trainings (pipelines/train.py overrides) and the evaluation."""

    study: Study = Study.main
    variants: dict[str, list[str]] = field(default_factory=dict)  # empty: the study's own (Python use)
    only: list[str] = field(default_factory=list)  # train and evaluate only these of the variants
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])  # train.seed of each training
    train_overrides: list[str] = field(default_factory=list)  # appended to every training
    # where trainings live, <train_root>/<variant>/seed_<k>; shared by the studies, so a training both
    # need runs once. A finished training (final_metrics.json) is skipped, a started one resumed
    train_root: str = "outputs/reproduce/train"
    parallel: int = 2  # trainings at once, one torch thread each
    train_only: bool = False  # stop after the trainings
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)

    def __post_init__(self) -> None:
        self.study = Study(self.study)
        _require(self.parallel >= 1, "parallel", "must be >= 1", self.parallel)
        _require(len(self.seeds) >= 1, "seeds", "needs at least one seed", self.seeds)
        _require(len(set(self.seeds)) == len(self.seeds), "seeds", "must not repeat", self.seeds)
        if not self.variants:
            self.variants = main_variants() if self.study == Study.main else rudder_variants()
        unknown = [name for name in self.only if name not in self.variants]
        _require(
            not unknown, "only", f"names no variant of study={self.study.value} ({sorted(self.variants)})", unknown
        )
        if self.only:
            self.variants = {name: self.variants[name] for name in self.only}


def run_label(loaded: LoadedPolicy, study: Study = Study.main) -> str:
    """A controller label from a run's config: its variant (main), or its rudder settings (rudder)."""
    agent, env = loaded.config["agent"], loaded.config["env"]
    if study == Study.rudder:
        c = float(loaded.config["reward"]["c_delta_dot"])
        label = f"c={c:g}, rudder {'observed' if env.get('observe_rudder') else 'not observed'}"
        return label + (", no pre-tanh penalty" if float(agent["preactivation_penalty"]) == 0 else "")
    paper = agent["updates_per_frame"] >= 1 and agent["n_steps"] == 1
    return loaded.name + (", agent=paper" if paper else "")


def evaluate_study(cfg: ReproduceConfig, runs: dict[tuple[str, int], Path], out: Path, timings: list[str]) -> Path:
    """Evaluate the finished trainings of a study (every seed of a variant as one group); write report.md."""
    by_variant: dict[str, list[Path]] = {}
    for (name, _seed), run_dir in runs.items():
        if actor_file(run_dir / "actor") is not None:
            by_variant.setdefault(name, []).append(run_dir)
    missing = [f"{n} seed {s}" for (n, s), d in runs.items() if actor_file(d / "actor") is None]
    if missing:
        print(f"not trained (left out): {', '.join(missing)}")
    labelled = {}
    for name in cfg.variants:
        if name in by_variant:
            labelled[run_label(load_policy(by_variant[name][0]), cfg.study)] = by_variant[name]
    groups = make_groups(labelled)
    if cfg.study == Study.main:
        result = evaluate_groups(cfg.evaluate, groups, out)
        return write_report_for(cfg.evaluate, result, out, timings)
    result = evaluate_rudder(cfg.evaluate, groups, out)
    from vessel_env.study import report

    settings = [*settings_lines(cfg.evaluate)[:3], *settings_lines(cfg.evaluate)[-2:], *timings]
    return report.write_rudder_report(out / "report.md", result, settings, RUDDER_METRICS)


RUDDER_METRICS = (
    ("return_boundary", "tracking return (boundary)"),
    ("rudder_tv_settled", "actual TV settled (deg)"),
    ("rudder_tv_commanded_settled", "commanded TV settled (deg)"),
    ("rms_delta_dot_settled", "RMS δ̇ settled (deg/s)"),
    ("rudder_tv", "actual TV whole episode (deg)"),
    ("steady_abs_y_e", "steady |y_e| (m)"),
)


def evaluate_rudder(cfg: EvaluateConfig, groups: dict[str, Group], out: Path) -> dict:
    """study=rudder: every setting's seeds on scenario A; the rudder metrics; claim 2 per condition.

    Claim 2 is decided per (rudder observed?, c > 0) against c = 0 with the same observation, on the
    settled actual rudder total variation, and against c = 0 without the pre-tanh penalty (whose own
    smoothing could hide the rudder penalty's effect).
    """
    from vessel_env.study import report

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    envs = EnvCache(reward_config(cfg.rudder_penalty), cfg.sub_step, cfg.compile)
    rollouts = {name: envs.run("A", cfg.scenario_a, g.policy, len(g.loaded)) for name, g in groups.items()}
    rollouts["LOS"] = envs.run("A", cfg.scenario_a, baselines(cfg)["LOS"], 1)
    per_ship = {name: ship_metrics(r) for name, r in rollouts.items()}
    results = {name: summarise(m) for name, m in per_ship.items()}
    settings = {
        name: {
            "c": float(g.loaded[0].config["reward"]["c_delta_dot"]),
            "observed": bool(g.loaded[0].config["env"].get("observe_rudder")),
            "pretanh": float(g.loaded[0].config["agent"]["preactivation_penalty"]) > 0,
            "seeds": g.seeds,
        }
        for name, g in groups.items()
    }
    parts = []
    for observed in (False, True):
        same = {n: st for n, st in settings.items() if st["observed"] == observed}
        base = next((n for n, st in same.items() if st["c"] == 0 and st["pretanh"]), None)
        bare = next((n for n, st in same.items() if st["c"] == 0 and not st["pretanh"]), None)
        for name, st in sorted(same.items(), key=lambda kv: kv[1]["c"]):
            if st["c"] == 0:
                continue
            for ref in (base, bare):
                if ref is None:
                    continue
                tv, ref_tv = results[name]["rudder_tv_settled"], results[ref]["rudder_tv_settled"]
                ret, ref_ret = results[name]["return_boundary"], results[ref]["return_boundary"]
                parts.append(
                    {
                        "what": f"{name}: settled rudder TV below {ref}",
                        "verdict": compare(tv, ref_tv, "below"),
                        "x": tv,
                        "y": ref_tv,
                        "tracking_return": ret,
                        "reference_tracking_return": ref_ret,
                        "tracking_cost": compare(ret, ref_ret, "below"),
                    }
                )
    claim = {
        "claim": "2. The rudder-rate penalty lowers the rudder's total variation (scenario A, settled windows)",
        "verdict": combine([p["verdict"] for p in parts]),
        "holds_for": [p["what"] for p in parts if p["verdict"] == "holds"],
        "parts": parts,
    }
    figs = {
        "Claim 2: rudder activity against tracking return, one point per seed": report.plot_pareto(
            per_ship, settings, results, out / "rudder_pareto"
        ),
        "Rudder of c = 0 and the largest c, rudder observed or not (seed 0 of each)": report.plot_rudder_settings(
            rollouts, settings, out / "rudder_traces"
        ),
    }
    write_json(out / "metrics.json", {"settings": settings, "scenario_A": results})
    write_json(out / "claims.json", {"rule": RULE, "claims": [claim]})
    return {
        "results": results,
        "settings": settings,
        "claim": claim,
        "figures": figs,
        "eval_wall_time_s": time.perf_counter() - t0,
        "groups": groups,
    }
