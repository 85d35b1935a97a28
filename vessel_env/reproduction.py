"""The paper's evaluation: fixed scenarios, every controller through the same rollout, Table 1.

Scenario A (Martinsen & Lekkas 2018, Figs. 5-9): a multi-leg straight-line path with waypoint
switching, no current, the ship starting off the path. Scenario B (Figs. 10-11): one straight leg
in a fixed current (0.9 m/s towards 45 deg). Both are 1000 s, one ship, deterministic.

Controllers are TensorDict policies writing "action": trained actors (loaded from a run's
exported TorchScript actor), the same actors with steady-state-error compensation
(`SSECompensatedPolicy`), LOS and ILOS. Each runs through `run_episode` on an identical env, whose
reward terms are computed for every reward function at once, so one rollout gives the cumulative
reward under each of the four reward variants of Table 1.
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
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env.config import (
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
from vessel_env.env import MarinerPathEnv
from vessel_env.evaluation import alive_mask, episode_metrics, run_episode
from vessel_env.guidance import los_policy
from vessel_env.recording import record_rollouts
from vessel_env.sse import SSECompensatedPolicy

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


@dataclass
class LoadedPolicy:
    """A trained actor and what it was trained on."""

    name: str  # e.g. "gaussian + rudder penalty" or "boundary, random current"
    variant: str  # one of VARIANTS
    trained_in_current: bool
    policy: TensorDictModule
    run_dir: Path


def load_policy(run_dir: str | Path) -> LoadedPolicy:
    """The exported actor of a training run (`<run>/actor/actor.pt`) as a TensorDict policy."""
    run_dir = Path(run_dir)
    actor_path, cfg_path = run_dir / "actor" / "actor.pt", run_dir / "config_resolved.yaml"
    for path in (actor_path, cfg_path):
        if not path.is_file():
            raise FileNotFoundError(f"{run_dir}: no {path.relative_to(run_dir)} (is it a finished training run?)")
    cfg = yaml.safe_load(cfg_path.read_text())
    kind, penalty = cfg["reward"]["kind"], float(cfg["reward"]["c_delta_dot"]) > 0
    variant = next(name for name, spec in VARIANTS.items() if spec == (kind, penalty))
    in_current = cfg["current"]["kind"] != CurrentKind.none.value
    name = variant + (f", {cfg['current']['kind']} current" if in_current else "")
    module = torch.jit.load(str(actor_path), map_location="cpu")
    policy = TensorDictModule(module, in_keys=["observation"], out_keys=["action"])
    return LoadedPolicy(name, variant, in_current, policy, run_dir)


def scenario_env(
    scenario: ScenarioConfig,
    reward: RewardConfig,
    *,
    sub_step: float = 0.1,
    compile: bool = False,
    device: str = "cpu",
) -> TransformedEnv:
    """A one-ship env for `scenario`; the corridor is wide enough that no controller is stopped."""
    env_cfg = EnvConfig(
        num_envs=1,
        sub_step=sub_step,
        episode_length=scenario.duration,
        corridor=1e6,
        compile=compile,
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
    """One deterministic episode of `policy` from the scenario's start (shape (1, T))."""
    north, east, heading_deg = scenario.start
    start = env.base_env.scenario(x=north, y=east, psi=math.radians(heading_deg), r=0.0, delta=0.0)
    return run_episode(env, policy, scenario=start)


def leg_steady_abs_y_e(rollout: TensorDictBase, settle_time: float = 200.0) -> float:
    """Mean |y_e| over the last `settle_time` s of every leg the ship followed at least that long.

    A leg ends at a waypoint switch or at the end of the episode; the mean is over legs and ships.
    """
    alive = alive_mask(rollout)
    nxt = rollout["next"]
    values = []
    for i in range(rollout.shape[0]):
        t, leg, y_e = nxt["t"][i][alive[i]], nxt["wp_index"][i][alive[i]], nxt["y_e"][i][alive[i]]
        for k in leg.unique().tolist():
            on = leg == k
            t_leg = t[on]
            if t_leg.numel() and float(t_leg[-1] - t_leg[0]) >= settle_time:
                tail = t_leg > t_leg[-1] - settle_time
                values.append(float(y_e[on][tail].abs().mean()))
    return sum(values) / len(values) if values else float("nan")


def controller_metrics(rollout: TensorDictBase) -> dict[str, float]:
    """Metrics of one rollout, with the cumulative reward under each of the four variants."""
    metrics = episode_metrics(rollout)
    metrics["steady_abs_y_e_leg"] = leg_steady_abs_y_e(rollout)
    for variant, (term, penalised) in VARIANTS.items():
        metrics[f"reward[{variant}]"] = metrics[f"return_{term}"] + (
            metrics["return_rudder_rate"] if penalised else 0.0
        )
    return metrics


def table1(results_a: dict[str, dict], drl: dict[str, str], los: str = "LOS") -> list[dict]:
    """Table 1 rows: reward variant, DRL's and LOS's cumulative reward on scenario A.

    `drl` maps each variant to the controller trained with it (absent variants are skipped).
    """
    rows = []
    for variant in VARIANTS:
        if variant in drl:
            key = f"reward[{variant}]"
            rows.append({"reward": variant, "DRL": results_a[drl[variant]][key], "LOS": results_a[los][key]})
    return rows


def write_json(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=float))


def reward_config(rudder_penalty: float) -> RewardConfig:
    """The evaluation reward: every term computed with the paper's b, a, sigma and this c."""
    return RewardConfig(kind=RewardKind.boundary, c_delta_dot=rudder_penalty)


@dataclass
class SSESettings:
    k_i: float = 0.01  # 1/s, integral gain of eq. 17
    # m, anti-windup clamp of y_ss: above the trained policies' offset under 0.9 m/s current (4-6 m
    # measured), small enough that a 100 m approach cannot wind it up (60 m overshot by 47 m)
    limit: float = 10.0

    def __post_init__(self) -> None:
        _require(self.k_i > 0, "sse.k_i", "must be > 0", self.k_i)
        _require(self.limit > 0, "sse.limit", "must be > 0 m", self.limit)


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
class EvaluateConfig:
    """pipelines/evaluate.py: which trained runs to compare with LOS/ILOS, and on what."""

    runs: list[str] = field(default_factory=list)  # training run directories
    scenario_a: ScenarioConfig = field(default_factory=_scenario_a)
    scenario_b: ScenarioConfig = field(default_factory=_scenario_b)
    # c of the penalised reward variants (deg/s squared per step) when scoring every controller; 0.05
    # was tried first: both penalised agents then learned to barely move the rudder and left the path
    rudder_penalty: float = 0.01
    sse: SSESettings = field(default_factory=SSESettings)
    lookahead: float = 3.0 * 160.93  # m, LOS/ILOS look-ahead: 3 ship lengths
    ilos_kappa: float = 1.0  # ILOS integral gain
    sub_step: float = 0.1  # s, integrator step (the training default)
    compile: bool = True  # compile the integrator (pays ~20 s once, then ~10x faster episodes)
    rerun: bool = True  # one .rrd per scenario with every controller

    def __post_init__(self) -> None:
        _require(self.rudder_penalty >= 0, "rudder_penalty", "must be >= 0", self.rudder_penalty)
        _require(self.lookahead > 0, "lookahead", "must be > 0 m", self.lookahead)
        _require(self.ilos_kappa > 0, "ilos_kappa", "must be > 0", self.ilos_kappa)


def evaluate_runs(cfg: EvaluateConfig, out_dir: str | Path) -> dict:
    """Run every controller on scenarios A and B; write metrics, figures, recordings and report.md."""
    from vessel_env import report  # report imports this module

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    loaded = [load_policy(run) for run in cfg.runs]
    reward = reward_config(cfg.rudder_penalty)
    h = EnvConfig().control_interval
    baselines = {
        "LOS": los_policy(cfg.lookahead, 0.0, h),
        "ILOS": los_policy(cfg.lookahead, cfg.ilos_kappa, h),
    }
    drl = {p.variant: f"DRL ({p.name})" for p in loaded if not p.trained_in_current}

    def sse(policy):
        return SSECompensatedPolicy(policy, cfg.sse.k_i, cfg.sse.limit, h)

    controllers_a = {f"DRL ({p.name})": p.policy for p in loaded} | baselines
    for p in loaded:
        if p.variant == "gaussian" and not p.trained_in_current:
            controllers_a[f"{drl['gaussian']} + SSE"] = sse(p.policy)
    controllers_b = {f"DRL ({p.name})": p.policy for p in loaded}
    controllers_b |= {f"DRL ({p.name}) + SSE": sse(p.policy) for p in loaded} | baselines

    rollouts, results = {}, {}
    for key, scenario, controllers in (
        ("A", cfg.scenario_a, controllers_a),
        ("B", cfg.scenario_b, controllers_b),
    ):
        env = scenario_env(scenario, reward, sub_step=cfg.sub_step, compile=cfg.compile)
        rollouts[key] = {name: run_scenario(env, scenario, policy) for name, policy in controllers.items()}
        results[key] = {name: controller_metrics(r) for name, r in rollouts[key].items()}
        if cfg.rerun:
            record_rollouts(rollouts[key], out / f"scenario_{key}.rrd", title=f"scenario_{key}")
    t_eval = time.perf_counter() - t0

    ref = drl.get("gaussian") or next(iter(drl.values()), None)
    names_b = {"ilos": "ILOS", "los": "LOS"}
    if ref is not None:
        names_b |= {"drl": ref, "drl_sse": f"{ref} + SSE"}
    rows = table1(results["A"], drl)
    claim_rows = report.claims(results["A"], results["B"], drl, names_b)
    figs = _figures(report, rollouts, drl, names_b, out)
    write_json(out / "metrics.json", {"scenario_A": results["A"], "scenario_B": results["B"], "table1": rows})
    write_json(out / "claims.json", {"claims": claim_rows})
    return {
        "table1": rows,
        "claims": claim_rows,
        "results": results,
        "figures": figs,
        "eval_wall_time_s": t_eval,
        "drl": drl,
    }


def _figures(report, rollouts: dict, drl: dict[str, str], names_b: dict[str, str], out: Path) -> dict[str, Path]:
    a, b = rollouts["A"], rollouts["B"]
    figs = {}
    shown = {name: a[name] for name in [*drl.values(), "LOS"]}
    figs["Fig. 5: scenario A, path and tracks"] = report.plot_tracks(shown, out / "fig5_tracks.png", "scenario A")
    figs["Fig. 6: scenario A, cross-track error"] = report.plot_signals(
        shown, out / "fig6_cross_track.png", ("y_e",), "scenario A: cross-track error"
    )
    for tracking in ("gaussian", "boundary"):
        pen = f"{tracking} + rudder penalty"
        if tracking in drl and pen in drl:
            figs[f"Figs. 7-8: rudder without / with the penalty ({tracking})"] = report.plot_rudder_pair(
                a[drl[tracking]], a[drl[pen]], out / "fig7_8_rudder.png", (drl[tracking], drl[pen])
            )
            break
    conv = {drl[v]: a[drl[v]] for v in ("boundary", "gaussian") if v in drl}
    if "gaussian" in drl and f"{drl['gaussian']} + SSE" in a:
        conv[f"{drl['gaussian']} + SSE"] = a[f"{drl['gaussian']} + SSE"]
    if conv:
        figs["Fig. 9: convergence of y_e (scenario A)"] = report.plot_signals(
            conv, out / "fig9_convergence.png", ("y_e",), "scenario A: y_e convergence", ylim={"y_e": (-25, 25)}
        )
    figs["Figs. 10-11: under current (scenario B)"] = report.plot_signals(
        {name: b[name] for name in names_b.values() if name in b},
        out / "fig10_11_current.png",
        ("y_e", "psi_tilde"),
        "scenario B: 0.9 m/s current towards 45 deg",
    )
    return figs


def write_report_for(cfg: EvaluateConfig, result: dict, out_dir: str | Path, timings: list[str] = ()) -> Path:
    """report.md for the result of `evaluate_runs`."""
    from vessel_env import report

    out = Path(out_dir)
    settings = [
        f"trained runs: {', '.join(str(Path(r)) for r in cfg.runs) or 'none'}",
        f"scenario A: waypoints (N, E) m {cfg.scenario_a.waypoints}, start (N, E, heading deg) {cfg.scenario_a.start}, "
        f"{cfg.scenario_a.duration:.0f} s, no current",
        f"scenario B: waypoints {cfg.scenario_b.waypoints}, start {cfg.scenario_b.start}, current "
        f"{cfg.scenario_b.current_speed} m/s towards {cfg.scenario_b.current_direction_deg} deg, "
        f"{cfg.scenario_b.duration:.0f} s",
        f"rewards: boundary b = 10 m, Gaussian a = 1, sigma = 10 m, both gated on |psi_tilde| < 90 deg; "
        f"rudder penalty -c * delta_dot^2 (deg/s) with c = {cfg.rudder_penalty}",
        f"LOS look-ahead {cfg.lookahead:.1f} m (3 ship lengths), ILOS kappa = {cfg.ilos_kappa}; heading PID of MSS "
        "SIMmariner (Kp 1.45, Td 36.3 s, Ti 200 s)",
        f"SSE (evaluation only): k_i = {cfg.sse.k_i} 1/s, anti-windup |y_ss| <= {cfg.sse.limit} m",
    ]
    return report.write_report(
        out / "report.md",
        table1_rows=result["table1"],
        results_a=result["results"]["A"],
        results_b=result["results"]["B"],
        claim_rows=result["claims"],
        figures=result["figures"],
        settings=settings,
        timings=[*timings, f"evaluation: {result['eval_wall_time_s']:.0f} s"],
        duration_a=cfg.scenario_a.duration,
    )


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
    variants: dict[str, list[str]] = field(default_factory=dict)  # empty: the study's own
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


def evaluate_study(cfg: ReproduceConfig, runs: dict, out: Path, timings: list[str]) -> Path:
    raise NotImplementedError("in progress")
