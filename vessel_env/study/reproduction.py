"""The reproduction's studies: evaluate trained runs on the paper's scenarios against LOS / ILOS, and
the seeds x variants studies of `pipelines/reproduce.py` (study=main, study=rudder).

    scenarios.py  the scenarios, loaded policies, seed groups and their envs
    metrics.py    per-ship metrics of a rollout and their summary over seeds
    claims.py     Table 1 and the paper's claims, decided by `stats.RULE`
    report.py     figures and markdown (draws and writes only)

Controllers are TensorDict policies writing "action": trained actors (a run's exported actor), the
same with steady-state-error compensation (`SSECompensatedPolicy`), LOS and ILOS (with or without
SIMmariner's reference model); every one runs through the same rollout (`task.rollout.run_episode`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from vessel_env.ships.mariner import L_PP
from vessel_env.study.claims import claims, table1
from vessel_env.study.metrics import MIN_SETTLED, SETTLE_TIME, ship_metrics, summarise, write_json
from vessel_env.study.recording import record_rollouts
from vessel_env.study.robustness import (
    TRAINED_ON,
    DisturbanceStudyConfig,
    disturbance_study,
    disturbance_variants,
    variant_name,
)
from vessel_env.study.scenarios import (
    LOS_LOOKAHEAD_PRINTED,
    EnvCache,
    Group,
    LoadedPolicy,
    ScenarioConfig,
    load_policy,
    make_groups,
    paper_scenario_a,
    paper_scenario_b,
    reward_config,
)
from vessel_env.study.stats import RULE, combine, compare
from vessel_env.task.config import (
    EnvConfig,
    _require,
)
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, los_policy
from vessel_env.task.sse import SSECompensatedPolicy
from vessel_env.training.checkpoint import actor_file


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


@dataclass
class EvaluateConfig:
    """pipelines/evaluate.py: which trained runs to compare with LOS/ILOS, and on what."""

    runs: list[str] = field(default_factory=list)  # training run directories (each its own controller)
    scenario_a: ScenarioConfig = field(default_factory=paper_scenario_a)
    scenario_b: ScenarioConfig = field(default_factory=paper_scenario_b)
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
    """LOS and ILOS tuned for the Mariner on straight lines (`guidance=tuned`, docs/baselines.md), and
    as the paper describes them: with the PID heading loop (the default) and with SIMmariner's whole loop."""
    h = EnvConfig().control_interval
    tuned = GuidanceConfig(kind=GuidanceKind.tuned)
    return {
        "LOS, tuned": tuned.policy("mariner", "line", h, "los"),
        "ILOS, tuned": tuned.policy("mariner", "line", h, "ilos"),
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


def evaluate_groups(
    cfg: EvaluateConfig, groups: dict[str, Group], out_dir: str | Path, first_seeds: list[int] | None = None
) -> dict:
    """Every controller on scenarios A and B; metrics per seed, Table 1, the claims, figures, recordings.

    With `first_seeds`, the claims are also decided on those seeds alone (`claims_first_seeds`): what the
    added seeds of some variants changed.
    """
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
    first = None
    if first_seeds is not None:
        subset = {
            key: {
                name: _seed_subset(m, groups.get(name.removesuffix(" + SSE")), first_seeds)
                for name, m in per_ship[key].items()
            }
            for key in per_ship
        }
        first = {
            "seeds": list(first_seeds),
            "claims": claims({key: {name: summarise(m) for name, m in subset[key].items()} for key in subset}, names),
        }
    figs = report.main_figures(rollouts, names, out)
    seeds = {name: g.seeds for name, g in groups.items()}
    write_json(out / "metrics.json", {"seeds": seeds, "scenario_A": results["A"], "scenario_B": results["B"]})
    write_json(out / "claims.json", {"rule": RULE, "claims": claim_rows, "table1": rows, "claims_first_seeds": first})
    return {
        "table1": rows,
        "claims": claim_rows,
        "claims_first_seeds": first,
        "results": results,
        "figures": figs,
        "eval_wall_time_s": t_eval,
        "groups": groups,
        "names": names,
    }


def _seed_subset(per_ship: dict[str, list], group: Group | None, seeds: list[int]) -> dict[str, list]:
    """A controller's per-ship metrics of the ships (seeds) in `seeds`; baselines and SSE rows as they are."""
    if group is None:
        return per_ship
    keep = [i for i, s in enumerate(group.seeds) if s in seeds]
    return {k: [v[i] for i in keep] for k, v in per_ship.items()}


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


def settings_lines(cfg: EvaluateConfig) -> list[str]:
    return [
        f"scenario A: waypoints (N, E) m {cfg.scenario_a.waypoints}, start (N, E, heading deg) {cfg.scenario_a.start}, "
        f"{cfg.scenario_a.duration:.0f} s, no current",
        f"scenario B: waypoints {cfg.scenario_b.waypoints}, start {cfg.scenario_b.start}, current "
        f"{cfg.scenario_b.current_speed} m/s towards {cfg.scenario_b.current_direction_deg} deg, "
        f"{cfg.scenario_b.duration:.0f} s",
        f"rewards: boundary b = 10 m, Gaussian a = 1, sigma = 10 m, both gated on |psi_tilde| < 90 deg; "
        f"rudder penalty -c * delta_dot^2 (deg/s) with c = {cfg.rudder_penalty}",
        _tuned_line(),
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


def _tuned_line() -> str:
    """The tuned LOS / ILOS of the Mariner on straight lines, as the settings list states them."""
    tuned = GuidanceConfig(kind=GuidanceKind.tuned)
    parts = []
    for controller in ("los", "ilos"):
        v = tuned.values("mariner", "line", controller)
        kappa = f", kappa {v['kappa']:.3f}" if controller == "ilos" else ""
        parts.append(
            f"{controller.upper()}, tuned: look-ahead {v['lookahead_lengths']:.2f} L "
            f"({v['lookahead_lengths'] * L_PP:.0f} m), PID placed at omega_n {v['omega_n']:.4f} rad/s, "
            f"zeta {v['zeta']:.2f}{kappa}"
        )
    return "; ".join(parts) + " (pipelines/tune_los.py on the training start distribution, docs/baselines.md)"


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
    disturbances = "disturbances"  # every vessel and path kind, trained calm or disturbed x evaluated on each condition


PENALTY = EvaluateConfig.rudder_penalty  # c of the penalised variants (deg/s squared per step)


# the DDPG of study=main (Table 1, claims 1, 3, 4; docs/reproduction/): the default agent at the
# Mariner's task budget, which `agent=ddpg` and the vessel's task give any training
REPRODUCTION_AGENT = ["agent=ddpg"]
# the DDPG and budget the committed rudder sweep (study=rudder, docs/reproduction/rudder*) was trained
# with: the paper's DDPG with 10-step targets, the pre-tanh penalty and 1/16 update per frame, 20
# iterations. Named, so that the committed sweep keeps its meaning while the default agent moves on
RUDDER_STUDY_AGENT = ["agent=paper_nstep", "train.iterations=20"]


def main_variants() -> dict[str, list[str]]:
    """The trainings of `study=main`: Table 1's four reward variants and the current-trained policy
    (REPRODUCTION_AGENT), and the paper's DDPG as printed (agent=paper: 1-step targets, no pre-tanh
    penalty, one update per environment step, on one ship; 80 episodes = 80k frames and updates, ~6 min
    of a core)."""
    penalty = f"reward.c_delta_dot={PENALTY}"
    return {
        "boundary": [*REPRODUCTION_AGENT, "reward=boundary"],
        "boundary_rudder": [*REPRODUCTION_AGENT, "reward=boundary", penalty],
        "gaussian": [*REPRODUCTION_AGENT, "reward=gaussian"],
        "gaussian_rudder": [*REPRODUCTION_AGENT, "reward=gaussian", penalty],
        "gaussian_current": [*REPRODUCTION_AGENT, "reward=gaussian", "current=random"],
        "paper_ddpg": ["reward=boundary", "agent=paper", "env.num_envs=1", "train.iterations=80"],
    }


RUDDER_PENALTIES = (0.0, 0.003, 0.01, 0.03)  # c of the claim-2 sweep, per (deg/s)^2


COMMAND_OBSERVATION = "command"  # the rudder study's third observation: the previous command, penalised on its change


def rudder_variants() -> dict[str, list[str]]:
    """The trainings of `study=rudder` (boundary reward, as the paper's Figs. 7-8): c in
    RUDDER_PENALTIES x observed rudder {no, yes}, and at c = 0 the same without the pre-tanh
    penalty; then the penalty the observation can see: c in RUDDER_PENALTIES on the commanded
    rudder's change, with the previous command observed (`_command`). Trained with RUDDER_STUDY_AGENT,
    so no name is shared with `main_variants`, whose agent is the default."""
    variants = {}
    for observed in (False, True):
        suffix, extra = ("_observed", ["env.observe_rudder=true"]) if observed else ("", [])
        for c in RUDDER_PENALTIES:
            name = f"boundary_c{c:g}"
            c_override = [f"reward.c_delta_dot={c:g}"] if c else []
            variants[name + suffix] = [*RUDDER_STUDY_AGENT, "reward=boundary", *c_override, *extra]
        nopretanh = [*RUDDER_STUDY_AGENT, "reward=boundary", "agent.preactivation_penalty=0", *extra]
        variants["boundary_nopretanh" + suffix] = nopretanh
    command = ["reward.rudder_rate_on=command", "env.observe_previous_action=true"]
    for c in RUDDER_PENALTIES:
        variants[f"boundary_c{c:g}_command"] = [
            *RUDDER_STUDY_AGENT,
            "reward=boundary",
            *([f"reward.c_delta_dot={c:g}"] if c else []),
            *command,
        ]
    return variants


# seeds 5-9 where five seeds left a claim undecided: claim 1 (boundary + penalty) and claim 3
MORE_SEEDS = {name: [5, 6, 7, 8, 9] for name in ("boundary", "boundary_rudder", "gaussian")}


@dataclass
class ReproduceConfig:
    """pipelines/reproduce.py: the trainings (pipelines/train.py overrides) and the evaluation."""

    study: Study = Study.main
    variants: dict[str, list[str]] = field(default_factory=dict)  # empty: the study's own (Python use)
    only: list[str] = field(default_factory=list)  # train and evaluate only these of the variants
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])  # train.seed of each training
    # seeds added to some variants, {variant: [seeds]} (CLI: +extra_seeds.gaussian=[10,11]); a variant
    # named here gets these instead of the study's own (study=main: MORE_SEEDS)
    extra_seeds: dict[str, list[int]] = field(default_factory=dict)
    more_seeds: bool = True  # study=main's seeds 5-9 of the variants five seeds left undecided; false: none
    train_overrides: list[str] = field(default_factory=list)  # appended to every training
    # where trainings live, <train_root>/<variant>/seed_<k>; shared by the studies, so a training both
    # need runs once. A finished training (final_metrics.json) is skipped, a started one resumed
    train_root: str = "outputs/reproduce/train"
    parallel: int = 2  # trainings at once, one torch thread each
    train_only: bool = False  # stop after the trainings
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)
    disturbances: DisturbanceStudyConfig = field(default_factory=DisturbanceStudyConfig)  # study=disturbances

    def __post_init__(self) -> None:
        self.study = Study(self.study)
        _require(self.parallel >= 1, "parallel", "must be >= 1", self.parallel)
        _require(len(self.seeds) >= 1, "seeds", "needs at least one seed", self.seeds)
        _require(len(set(self.seeds)) == len(self.seeds), "seeds", "must not repeat", self.seeds)
        if not self.variants:
            own = {
                Study.main: main_variants,
                Study.rudder: rudder_variants,
                Study.disturbances: lambda: disturbance_variants(self.disturbances.cells, REPRODUCTION_AGENT),
            }
            self.variants = own[self.study]()
        for key, names in (("only", self.only), ("extra_seeds", list(self.extra_seeds))):
            unknown = [name for name in names if name not in self.variants]
            _require(
                not unknown, key, f"names no variant of study={self.study.value} ({sorted(self.variants)})", unknown
            )
        if self.only:
            self.variants = {name: self.variants[name] for name in self.only}
        # a dict from the command line merges into the default (Hydra), so the study's own seeds are
        # switched off with a flag rather than by an empty extra_seeds
        own = MORE_SEEDS if self.more_seeds and self.study == Study.main else {}
        self.extra_seeds = {k: list(v) for k, v in {**own, **self.extra_seeds}.items() if k in self.variants}
        for name, seeds in self.extra_seeds.items():
            _require(not set(seeds) & set(self.seeds), f"extra_seeds.{name}", "must not repeat seeds", seeds)

    def seeds_of(self, name: str) -> list[int]:
        """Every training seed of a variant: `seeds`, then its `extra_seeds`."""
        return [*self.seeds, *self.extra_seeds.get(name, [])]


def run_label(loaded: LoadedPolicy, study: Study = Study.main) -> str:
    """A controller label from a run's config: its variant (main), or its rudder settings (rudder)."""
    agent, env = loaded.config["agent"], loaded.config["env"]
    if study == Study.rudder:
        c = float(loaded.config["reward"]["c_delta_dot"])
        if _observation(loaded.config) == COMMAND_OBSERVATION:
            return f"c={c:g} on the command, previous command observed"
        label = f"c={c:g}, rudder {'observed' if env.get('observe_rudder') else 'not observed'}"
        return label + (", no pre-tanh penalty" if float(agent["preactivation_penalty"]) == 0 else "")
    paper = agent["updates_per_frame"] >= 1 and agent["n_steps"] == 1
    return loaded.name + (", agent=paper" if paper else "")


def _observation(config: dict) -> str:
    """The rudder study's observation of a run: "command" (previous command observed, the penalty on its
    change), "rudder" (actual rudder observed) or "eq10" (the paper's)."""
    if config["env"].get("observe_previous_action") or config["reward"].get("rudder_rate_on") == "command":
        return COMMAND_OBSERVATION
    return "rudder" if config["env"].get("observe_rudder") else "eq10"


def evaluate_study(cfg: ReproduceConfig, runs: dict[tuple[str, int], Path], out: Path, timings: list[str]) -> Path:
    """Evaluate the finished trainings of a study (every seed of a variant as one group); write report.md."""
    by_variant: dict[str, list[Path]] = {}
    for (name, _seed), run_dir in runs.items():
        if actor_file(run_dir / "actor") is not None:
            by_variant.setdefault(name, []).append(run_dir)
    missing = [f"{n} seed {s}" for (n, s), d in runs.items() if actor_file(d / "actor") is None]
    if missing:
        print(f"not trained (left out): {', '.join(missing)}")
    if cfg.study == Study.disturbances:
        cells = {
            cell: {on: by_variant[variant_name(cell, on)] for on in TRAINED_ON if variant_name(cell, on) in by_variant}
            for cell in cfg.disturbances.cells
        }
        return disturbance_study(cfg.disturbances, {c: r for c, r in cells.items() if r}, out)
    labelled = {}
    for name in cfg.variants:
        if name in by_variant:
            labelled[run_label(load_policy(by_variant[name][0]), cfg.study)] = by_variant[name]
    groups = make_groups(labelled)
    if cfg.study == Study.main:
        result = evaluate_groups(cfg.evaluate, groups, out, first_seeds=cfg.seeds if cfg.extra_seeds else None)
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
            "observation": _observation(g.loaded[0].config),
            "pretanh": float(g.loaded[0].config["agent"]["preactivation_penalty"]) > 0,
            "seeds": g.seeds,
        }
        for name, g in groups.items()
    }
    parts = []
    for observation in ("eq10", "rudder", COMMAND_OBSERVATION):
        same = {n: st for n, st in settings.items() if st["observation"] == observation}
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
