"""The ceiling of the paper's scenarios: every controller beside the clairvoyant optimum.

On scenarios A and B (Martinsen & Lekkas 2018; `vessel_env.study.scenarios`) and each of Table 1's
four reward variants: the clairvoyant optimum (`vessel_env.study.optimum`), MPC on the true model
with the current known and estimated (`vessel_env.task.mpc`), the tuned LOS and ILOS, and the
trained DRL of a committed reproduction (its metrics.json, mean and interval over its seeds), each as
its return and as a fraction of the optimum.

MPC runs one ship per reward variant, each planning on its own variant's reward; its results are
cached per (scenario, settings) as the optimum's are, so a stopped study resumes.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from vessel_env.compiling import graph_budget
from vessel_env.study.metrics import ship_metrics, write_json
from vessel_env.study.optimum import OptimumConfig, scenario_optimum, task_optimum, variant_weights
from vessel_env.study.scenarios import (
    VARIANTS,
    ScenarioConfig,
    paper_scenario_a,
    paper_scenario_b,
    reward_config,
    run_scenario,
    scenario_env,
)
from vessel_env.study.stats import fmt_ci
from vessel_env.task.config import _require
from vessel_env.task.guidance import GuidanceConfig
from vessel_env.task.mpc import CurrentKnowledge, MPCConfig, MPCController

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class CeilingConfig:
    """pipelines/ceiling.py: the optimum, MPC and the baselines on the paper's scenarios."""

    scenarios: list[str] = field(default_factory=lambda: ["A", "B"])
    variants: list[str] = field(default_factory=lambda: list(VARIANTS))
    rudder_penalty: float = 0.01  # c of the penalised variants, as Table 1 scores them
    optimum: OptimumConfig = field(default_factory=OptimumConfig)
    mpc: MPCConfig = field(default_factory=MPCConfig)
    # which MPCs run: the current known (clairvoyant about the current only) and estimated online
    mpc_current: list[str] = field(default_factory=lambda: ["known", "estimated"])
    # the committed reproduction whose DRL rows are compared ("" for none)
    reproduction: str = "docs/reproduction/metrics.json"
    # the learner benchmark's tasks ("<vessel>:<path>"): the optimum on each task's 16 evaluation starts
    # beside its bar controllers and the benchmark's default DDPG (`learners`)
    tasks: list[str] = field(
        default_factory=lambda: [f"{v}:{p}" for v in ("mariner", "container", "tanker") for p in ("line", "curved")]
    )
    learners: str = "docs/learners/benchmark.json"  # the benchmark whose final returns are compared ("" for none)
    learner_agent: str = "ddpg"  # which of its agents
    # the benchmark's run directories (its --out: <agent>/<vessel>_<path>/seed_<s>); where given, on each
    # task the exported actor of `learner_agent`'s best seed (by final return) also starts the ascent
    learner_runs: str = ""
    cache_dir: str = "outputs/ceiling/cache"  # the optimum's and MPC's results, one file each
    cached_only: bool = False  # compute nothing: report what the cache holds (a stopped study's results so far)

    def __post_init__(self) -> None:
        for s in self.scenarios:
            _require(s in SCENARIOS, "scenarios", f"must name scenarios of {sorted(SCENARIOS)}", self.scenarios)
        for v in self.variants:
            _require(v in VARIANTS, "variants", f"must name Table 1's variants {list(VARIANTS)}", self.variants)
        for c in self.mpc_current:
            _require(c in list(CurrentKnowledge), "mpc_current", "must name known and/or estimated", self.mpc_current)
        _require(self.rudder_penalty >= 0, "rudder_penalty", "must be >= 0", self.rudder_penalty)
        if self.reproduction:
            path = _resolve(self.reproduction)
            _require(path.is_file(), "reproduction", "must be a reproduction's metrics.json", self.reproduction)
        if self.learners:
            path = _resolve(self.learners)
            _require(path.is_file(), "learners", "must be a learner benchmark's benchmark.json", self.learners)
        if self.learner_runs:
            _require(bool(self.learners), "learner_runs", "needs `learners` (which seed is best)", self.learner_runs)
            path = _resolve(self.learner_runs)
            _require(path.is_dir(), "learner_runs", "must be a learner benchmark's --out directory", self.learner_runs)
        for task in self.tasks:
            vessel, _, path_kind = task.partition(":")
            ok = vessel in ("mariner", "container", "tanker") and path_kind in ("line", "curved")
            _require(ok, "tasks", "must be <mariner|container|tanker>:<line|curved>", task)


SCENARIOS = {"A": paper_scenario_a, "B": paper_scenario_b}
BASELINES = {"LOS, tuned": "los", "ILOS, tuned": "ilos"}


def _resolve(path: str) -> Path:
    p = Path(path)
    return p if p.is_absolute() or p.exists() else ROOT / p


def _drl(metrics: dict, key: str, variant: str) -> dict | None:
    """The reproduction's DRL trained on `variant`, scored on it: mean, lo, hi, n over its seeds."""
    entry = metrics.get(f"scenario_{key}", {}).get(f"DRL ({variant})")
    return None if entry is None else entry[f"reward[{variant}]"]


def mpc_returns(
    scenario: ScenarioConfig,
    key: str,
    variants: list[str],
    c: float,
    cfg: MPCConfig,
    cache: Path,
    cached_only: bool = False,
) -> dict | None:
    """MPC's return per variant on one scenario (one ship each), cached by everything that sets it."""
    spec = {"scenario": asdict(scenario), "variants": variants, "c": c, "mpc": asdict(cfg) | {"compile": None}}
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]
    path = cache / f"mpc_{key}_{cfg.current}_{digest}.json"
    if path.is_file():
        return json.loads(path.read_text())
    if cached_only:
        return None
    env = scenario_env(scenario, reward_config(c), num_envs=len(variants), compile=cfg.compile)
    t0 = time.perf_counter()
    episode = run_scenario(env, scenario, MPCController(env.base_env, cfg, variant_weights(variants)))
    per_ship = ship_metrics(episode)
    out = {
        v: {"return": per_ship[f"reward[{v}]"][i], "steady_abs_y_e": per_ship["steady_abs_y_e"][i]}
        for i, v in enumerate(variants)
    }
    for i, v in enumerate(variants):  # the sequence sailed: a start for a later optimisation
        out[v]["commands"] = [round(float(c), 6) for c in episode["action"][i, :, 0]]
    out["wall_s"] = time.perf_counter() - t0
    write_json(path, out)
    return out


def baseline_returns(scenario: ScenarioConfig, c: float, compile: bool = True) -> dict[str, dict]:
    env = scenario_env(scenario, reward_config(c), num_envs=1, compile=compile)
    h = env.base_env.env_cfg.control_interval
    out = {}
    for name, controller in BASELINES.items():
        per_ship = ship_metrics(run_scenario(env, scenario, GuidanceConfig().policy("mariner", "line", h, controller)))
        out[name] = {v: per_ship[f"reward[{v}]"][0] for v in VARIANTS}
    return out


def ceiling_study(cfg: CeilingConfig, out_dir: str | Path) -> dict:
    """Every scenario and variant: the optimum, MPC, LOS / ILOS and DRL; ceiling.json and ceiling.md."""
    # each scenario and task compiles the control step several times (its envs, forward and backward,
    # MPC's model)
    with graph_budget(16 * (len(cfg.scenarios) + len(cfg.tasks)) + 8):
        return _ceiling_study(cfg, out_dir)


def _ceiling_study(cfg: CeilingConfig, out_dir: str | Path) -> dict:
    out = Path(out_dir)
    cache = Path(cfg.cache_dir)
    metrics = json.loads(_resolve(cfg.reproduction).read_text()) if cfg.reproduction else {}
    result = {}
    for key in cfg.scenarios:
        scenario = SCENARIOS[key]()
        t0 = time.perf_counter()
        optimum = scenario_optimum(
            scenario,
            cfg.variants,
            cfg.rudder_penalty,
            cfg.optimum,
            name=key,
            cache_dir=cache,
            cached_only=cfg.cached_only,
        )
        if set(optimum) != set(cfg.variants):  # cached_only, and not all cached
            continue
        optimum_s = time.perf_counter() - t0
        mpcs = {}
        for knowledge in cfg.mpc_current:
            mpc_cfg = MPCConfig(**{**asdict(cfg.mpc), "current": knowledge, "surrogate": cfg.mpc.surrogate})
            found = mpc_returns(scenario, key, cfg.variants, cfg.rudder_penalty, mpc_cfg, cache, cfg.cached_only)
            if found is not None:
                mpcs[f"MPC, current {knowledge}"] = found
        baselines = baseline_returns(scenario, cfg.rudder_penalty, cfg.optimum.compile)
        rows = []
        for v in cfg.variants:
            # the optimum is the best sequence either optimiser found: the whole-episode ascent's, or an
            # MPC's episode (a sequence the env itself sailed), whichever earns more
            found = {"gradient ascent": optimum[v]["optimum"]} | {name: m[v]["return"] for name, m in mpcs.items()}
            by = max(found, key=found.get)
            best = found[by]
            row = {"variant": v, "optimum": best, "optimum_by": by, "gradient_ascent": found["gradient ascent"]}
            row["optimum_starts"] = optimum[v]["starts"]
            row["controllers"] = {name: b[v] for name, b in baselines.items()}
            row["controllers"] |= {name: m[v]["return"] for name, m in mpcs.items()}
            drl = _drl(metrics, key, v)
            if drl is not None:
                row["DRL"] = drl
                row["controllers"]["DRL"] = drl["mean"]
            row["fraction"] = {name: value / best for name, value in row["controllers"].items() if best > 0}
            row["best_controller"] = max(row["controllers"].values())
            rows.append(row)
        result[key] = {
            "rows": rows,
            "optimum_wall_s": optimum_s,
            "mpc_wall_s": {n: m["wall_s"] for n, m in mpcs.items()},
        }
    tasks = task_rows(cfg, cache)
    write_json(out / "ceiling.json", {"settings": _settings(cfg), "scenarios": result, "tasks": tasks})
    (out / "ceiling.md").write_text(report(cfg, result) + "\n" + task_report(cfg, tasks))
    return {"scenarios": result, "tasks": tasks}


def task_rows(cfg: CeilingConfig, cache: Path) -> list[dict]:
    """Each task: the optimum on its evaluation starts, its bar controllers and the benchmark's learner."""
    benchmark = json.loads(_resolve(cfg.learners).read_text()) if cfg.learners else {}
    learner = benchmark.get("summary", {}).get(cfg.learner_agent, {})
    rows = []
    for task in cfg.tasks:
        vessel, _, path = task.partition(":")
        t0 = time.perf_counter()
        run = best_learner_run(cfg, benchmark, task)
        found = task_optimum(vessel, path, cfg.optimum, cache, cached_only=cfg.cached_only, learner=run)
        if found is None and run is not None:  # cached_only: the task without the learner's start, if cached
            found = task_optimum(vessel, path, cfg.optimum, cache, cached_only=True)
        if found is None:
            continue
        row = {"task": task, "optimum": found["optimum"], "optimum_starts": found["starts"]}
        if "learner" in found:  # the best seed's own return on the starts, before its ascent
            row["learner_start"] = {"run": str(run), "return": found["learner"]}
        row["controllers"] = {BAR_NAMES[name]: value for name, value in found["bars"].items()}
        if task in learner:
            row["DRL"] = learner[task]["final"]
            row["controllers"][f"DRL ({cfg.learner_agent})"] = learner[task]["final"]["mean"]
        best = row["optimum"]
        row["fraction"] = {name: value / best for name, value in row["controllers"].items() if best > 0}
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def best_learner_run(cfg: CeilingConfig, benchmark: dict, task: str) -> Path | None:
    """The run directory of `cfg.learner_agent`'s best seed on `task` (by the benchmark's final return)
    under `cfg.learner_runs`; None without learner_runs, where the benchmark has no run of the task, or
    (cached_only) where learner_runs lacks that run."""
    runs = benchmark.get("runs", {}).get(cfg.learner_agent, {}).get(task, [])
    if not cfg.learner_runs or not runs:
        return None
    best = max(runs, key=lambda r: r["final"])
    vessel, _, path = task.partition(":")
    run = _resolve(cfg.learner_runs) / cfg.learner_agent / f"{vessel}_{path}" / f"seed_{best['seed']}"
    if cfg.cached_only and not run.is_dir():  # a report of what is cached: the task without the learner's start
        return None
    _require(run.is_dir(), "learner_runs", f"must hold {task}'s best seed's run ({run})", cfg.learner_runs)
    return run


BAR_NAMES = {"los": "LOS, tuned", "los_paper": "LOS, paper", "los_preview": "PLOS, tuned"}
START_NAMES = {"los": "LOS", "los_paper": "LOS (paper)", "los_preview": "PLOS"}


def task_report(cfg: CeilingConfig, rows: list[dict]) -> str:
    if not rows:
        return ""
    lines = [
        "## The learner benchmark's tasks",
        "",
        "Mean return per ship over each task's 16 evaluation starts (the training's evaluation env and seed), in the",
        f"task's reward; DRL is the benchmark's `{cfg.learner_agent}`, final return, mean [95 % CI] over its seeds. In",
        "brackets the fraction of the optimum. The ascent starts from the strongest bar controller and, where",
        "given (`learner_runs`), from the best seed's actor (its own return before the arrow); per start the mean",
        "its ascent reached.",
        "",
        "| vessel:path | optimum | LOS, tuned | LOS, paper | PLOS, tuned | DRL | ascent from |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for row in rows:
        cells = []
        for name in ("LOS, tuned", "LOS, paper", "PLOS, tuned"):
            value = row["controllers"].get(name)
            cells.append("" if value is None else f"{value:.1f} ({row['fraction'].get(name, 0):.2f})")
        drl = row.get("DRL")
        key = f"DRL ({cfg.learner_agent})"
        cells.append("" if drl is None else f"{fmt_ci(drl, 1)} ({row['fraction'][key]:.2f})")
        starts = []
        for name, value in row["optimum_starts"].items():
            if name == "learner" and "learner_start" in row:
                seed = Path(row["learner_start"]["run"]).name.replace("_", " ")
                starts.append(f"DRL {seed} {row['learner_start']['return']:.1f} -> {value:.1f}")
            else:
                starts.append(f"{START_NAMES.get(name, name)} {value:.1f}")
        cells.append(", ".join(starts))
        lines.append(f"| {row['task']} | {row['optimum']:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _settings(cfg: CeilingConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg), default=str))


def report(cfg: CeilingConfig, result: dict) -> str:
    lines = [
        "# The ceiling of the paper's scenarios",
        "",
        "Cumulative reward over 1000 s; in brackets the fraction of the clairvoyant optimum. The optimum is the",
        "best rudder sequence found with start, path and current known: by gradient ascent through the simulator",
        f"over the whole episode ({cfg.optimum.iterations} Adam steps from each start controller, replayed open",
        "loop through the env), or by an MPC's episode where that earned more (its sequence, sailed by the env).",
        "It is a lower bound of the true maximum. DRL: the committed reproduction's mean [95 % CI] over its seeds.",
        "",
    ]
    for key, entry in result.items():
        rows = entry["rows"]
        names = list(rows[0]["controllers"])
        lines += [
            f"## Scenario {key}",
            "",
            "| reward | optimum | found by | gradient ascent | " + " | ".join(names) + " |",
        ]
        lines.append("|---|---:|---|---:|" + "---:|" * len(names))
        for row in rows:
            cells = []
            for name in names:
                value, fraction = row["controllers"][name], row["fraction"].get(name)
                text = f"{value:.1f}"
                if name == "DRL":
                    d = row["DRL"]
                    text = f"{d['mean']:.1f} [{d['lo']:.1f}, {d['hi']:.1f}]"
                cells.append(text + (f" ({fraction:.2f})" if fraction is not None else ""))
            lines.append(
                f"| {row['variant']} | {row['optimum']:.1f} | {row['optimum_by']} | {row['gradient_ascent']:.1f} | "
                + " | ".join(cells)
                + " |"
            )
        starts = ", ".join(
            f"{row['variant']}: " + ", ".join(f"{s.upper()} {v:.1f}" for s, v in row["optimum_starts"].items())
            for row in rows
        )
        lines += ["", f"The optimum from each start: {starts}.", ""]
        lines.append(
            f"Wall time: the optimum {entry['optimum_wall_s']:.0f} s in this run (0: read from the cache); "
            + ", ".join(f"{n} {s:.0f} s" for n, s in entry["mpc_wall_s"].items())
            + " when first computed."
        )
        lines.append("")
    return "\n".join(lines)
