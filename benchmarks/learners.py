"""The learner benchmark: agents x vessels x path kinds x seeds, each on its task's budget, side by side.

    python benchmarks/learners.py --out outputs/bench_learners [--agents ddpg td3 sac crossq]
        [--vessels mariner container tanker] [--paths line curved] [--seeds 0 1 2 3 4]
        [--iterations N] [--vessel-iterations tanker=6] [--jobs 2] [--report docs/learners]
        [--variant ddpg-target ddpg eval.actor=target] [-- extra overrides]

Each training is `pipelines/train.py agent=<a> vessel=<v> path=<p> train.seed=<s>` with an evaluation
after every iteration (`train.eval_interval=1`: every 1000 updates at the default 1/16 update per
frame, the resolution of "updates to beat LOS") and no recordings, in `<out>/<a>/<v>_<p>/seed_<s>/`,
as its own process with one torch thread, on that vessel's and path kind's task (`vessel=<v>
path=<p>`: start distribution, corridor, episode length, discount, budget, observation; VESSEL_TASKS).
The budget is the task's own (`train.iterations`, in iterations of one episode per ship) unless
`--iterations N` gives every vessel N, or `--vessel-iterations tanker=6` one vessel its own.
`--variant LABEL AGENT OVERRIDE...` adds an agent with its own overrides, reported (and stored under
--out) as LABEL. A training whose final_metrics.json exists is not redone, and one with a checkpoint
but no final metrics continues from it (`train.resume`), so an interrupted benchmark resumes; so
does a finished one whose budget is shorter than `--iterations` / `--vessel-iterations` asks (a
longer budget on the same runs: the exploration's annealing must then not depend on the budget,
e.g. `exploration.annealing_frames` given);
`--jobs 2` runs two at a time (one per core); `--no-train` reports what is finished and starts
nothing. `--merge docs/learners/benchmark.json` reports the trainings an earlier run of the benchmark
recorded there (each with its seed) where `--out` holds no finished training of that label, cell and
seed, so a report grows across machines.

Per cell (agent, vessel:path), over seeds: the final and the best evaluation return with 95 %
bootstrap intervals (`vessel_env.study.stats.mean_ci`), the run's bar (`los_return`: the strongest LOS
on its starts, the highest of the tuned LOS, the paper's and, where the path ahead is observed, the
previewing LOS), how many seeds end above it and the lowest seed's final return over it, the updates
and the wall seconds (compiling included) to the first evaluation above it (median and worst over the
seeds that get there), and the settled |y_e| (mean over each ship's last 200 s) of the final
evaluation. With `--ceiling FILE` (the ceiling study's ceiling.json) each cell also shows its
clairvoyant optimum on the same starts and the final return and the bar as fractions of it. Writes
`<out>/summary.json`, and with `--report DIR` DIR/benchmark.md, DIR/benchmark.json (summary.json),
DIR/learning_curves.png
(median and band of the evaluation return against updates, per agent, one panel per vessel:path) and
DIR/front_table.md (a row per cell, a column per agent: the README's table).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vessel_env.study.stats import fmt_ci, mean_ci  # noqa: E402


def run_one(
    run_dir: Path, agent: str, vessel: str, path: str, seed: int, iterations: int | None, extra: list[str]
) -> Path:
    final = run_dir / "final_metrics.json"
    if final.exists() and (iterations is None or json.loads(final.read_text())["iteration"] >= iterations):
        return run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        str(ROOT / "pipelines" / "train.py"),
        f"agent={agent}",
        f"vessel={vessel}",
        f"path={path}",
        f"train.seed={seed}",
        *([f"train.iterations={iterations}"] if iterations is not None else []),
        "train.eval_interval=1",
        "train.progress=false",
        "logger.rerun=false",
        f"hydra.run.dir={run_dir}",
        *extra,
    ]
    # an interrupted training, or a finished one on a shorter budget, continues from its checkpoint
    if (run_dir / "checkpoints" / "last.pt").is_file():
        cmd.append(f"train.resume={run_dir}")
    t0 = time.perf_counter()
    with (run_dir / "stdout.log").open("w") as log:
        subprocess.run(cmd, cwd=ROOT, env=os.environ | {"PYTHONPATH": str(ROOT)}, stdout=log, stderr=subprocess.STDOUT)
    (run_dir / "process_wall_s.json").write_text(json.dumps({"process_wall_s": time.perf_counter() - t0}))
    return run_dir


def read_run(run_dir: Path) -> dict | None:
    """The evaluations of one training (updates, wall time, return), its LOS bar and final metrics."""
    if not (run_dir / "final_metrics.json").exists():
        return None
    with (run_dir / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    final = json.loads((run_dir / "final_metrics.json").read_text())
    # the run's bar: the strongest LOS on its starts (tuned, the paper's, previewing where observed)
    los = float(final["los_return"])
    paper = next((float(r["return"]) for r in rows if r["kind"] == "los_paper"), None)
    preview = next((float(r["return"]) for r in rows if r["kind"] == "los_preview"), None)
    evals = [
        {"updates": int(r["updates"]), "wall_time_s": float(r["wall_time_s"]), "return": float(r["return"])}
        for r in rows
        if r["kind"] == "eval"
    ]
    beats = next((e for e in evals if e["return"] > los), None)
    config = OmegaConf.load(run_dir / "config_resolved.yaml")
    return {
        "seed": int(config["train"]["seed"]),
        "iterations": int(final["iteration"]),
        "episode_length_s": float(config["env"]["episode_length"]),
        "updates": int(final["updates"]),
        "los": los,
        "los_tuned": next(float(r["return"]) for r in rows if r["kind"] == "los"),
        "los_paper": paper,
        "los_preview": preview,
        "evals": evals,
        "final": evals[-1]["return"],
        "best": max(e["return"] for e in evals),
        "beats_los_updates": beats["updates"] if beats else None,
        "beats_los_wall_s": beats["wall_time_s"] if beats else None,
        "steady_abs_y_e": float(final["steady_abs_y_e"]),
        "wall_time_s": float(final["wall_time_s"]),
    }


def bars_now(agent: str, vessel: str, path: str, extra: list[str]) -> dict[str, float]:
    """The bar's LOS controllers (`vessel_env.task.guidance.bar_controllers`) with the guidance as it is now
    (vessel_env/task/tuned_guidance.json), on the evaluation starts a training of this cell uses."""
    from hydra import compose, initialize_config_dir

    from vessel_env.task.guidance import bar_controllers, path_key
    from vessel_env.task.rollout import episode_metrics, run_episode
    from vessel_env.training.builders import make_env
    from vessel_env.training.config import register_configs, to_config

    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = to_config(compose("config", overrides=[f"agent={agent}", f"vessel={vessel}", f"path={path}", *extra]))
    env = make_env(cfg, num_envs=cfg.eval.num_envs, seed=cfg.eval.seed)
    bars = {}
    for kind, (guidance, controller) in bar_controllers(cfg).items():
        los = guidance.policy(vessel, path_key(cfg.env.path), cfg.env.control_interval, controller)
        bars[kind] = episode_metrics(run_episode(env, los, seed=cfg.eval.seed))["return"]
    return bars


def rebar(run: dict, bars: dict[str, float], where: str) -> dict:
    """A finished run decided again against `bars_now`: the paper's LOS, which no tuning changes, must score
    what the run logged (else the starts differ and nothing is decided); the logged bar is kept beside."""
    if run.get("los_paper") is not None and abs(bars["los_paper"] - run["los_paper"]) > 1e-3:
        raise ValueError(
            f"{where}: the paper's LOS scores {bars['los_paper']:.4f} now, {run['los_paper']:.4f} in the run: "
            "not the same evaluation starts"
        )
    los = max(bars.values())
    beats = next((e for e in run["evals"] if e["return"] > los), None)
    return run | {
        "los_logged": run.get("los_logged", run["los"]),
        "los": los,
        "los_tuned": bars["los"],
        "los_preview": bars.get("los_preview"),
        "beats_los_updates": beats["updates"] if beats else None,
        "beats_los_wall_s": beats["wall_time_s"] if beats else None,
    }


def cell_summary(runs: list[dict]) -> dict:
    reached = [r for r in runs if r["beats_los_updates"] is not None]
    to_beat = {}
    for key in ("beats_los_updates", "beats_los_wall_s"):
        values = [r[key] for r in reached]
        to_beat[key] = {"median": statistics.median(values), "worst": max(values)} if values else None
    return {
        "seeds": len(runs),
        "budget": f"{runs[0]['iterations']} x {runs[0]['episode_length_s']:g} s, {runs[0]['updates']} updates",
        "los": runs[0]["los"],
        "final": mean_ci([r["final"] for r in runs]),
        "best": mean_ci([r["best"] for r in runs]),
        "final_above_los": sum(r["final"] > r["los"] for r in runs),
        "final_below_90pct": sum(r["final"] < 0.9 * r["los"] for r in runs),
        "worst_over_los": min(r["final"] / r["los"] for r in runs),
        "reached_los": len(reached),
        **to_beat,
        "steady_abs_y_e": mean_ci([r["steady_abs_y_e"] for r in runs]),
        "wall_time_s": statistics.median(r["wall_time_s"] for r in runs),
    }


def add_optimum(summary: dict, report: Path) -> None:
    """Each cell's clairvoyant optimum on the same evaluation starts, where the ceiling study's report
    (pipelines/ceiling.py's ceiling.json) has its task: "optimum", and the mean final return and the bar
    over it."""
    optimum = {row["task"]: row["optimum"] for row in json.loads(report.read_text()).get("tasks", [])}
    for cells in summary.values():
        for cell, s in cells.items():
            if cell in optimum:
                s["optimum"] = optimum[cell]
                s["final_over_optimum"] = s["final"]["mean"] / optimum[cell]
                s["bar_over_optimum"] = s["los"] / optimum[cell]


def _optimum(s: dict) -> str:
    if "optimum" not in s:
        return "not run"
    return f"{s['optimum']:.1f} ({s['final_over_optimum']:.3f} / {s['bar_over_optimum']:.3f})"


def report_markdown(summary: dict, header: str) -> str:
    lines = [
        header,
        "",
        "| agent | vessel:path | budget (iterations x episode) | final return | best return | bar (LOS) | "
        "seeds ending above the bar | lowest final / bar | updates to beat the bar (median / worst) | "
        "s to beat the bar (median / worst) | settled abs(y_e) (m) | optimum (final / optimum, bar / optimum) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for agent, cells in summary.items():
        for cell, s in cells.items():
            u, w = s["beats_los_updates"], s["beats_los_wall_s"]
            upd = f"{u['median']:.0f} / {u['worst']:.0f}" if u else "never"
            sec = f"{w['median']:.0f} / {w['worst']:.0f}" if w else "never"
            upd += f" ({s['reached_los']} of {s['seeds']})" if u and s["reached_los"] < s["seeds"] else ""
            lines.append(
                f"| {agent} | {cell} | {s['budget']} | {fmt_ci(s['final'], 1)} | {fmt_ci(s['best'], 1)} | "
                f"{s['los']:.1f} | "
                f"{s['final_above_los']} of {s['seeds']} | {_worst(s)} | {upd} | {sec} | "
                f"{fmt_ci(s['steady_abs_y_e'], 2)} | {_optimum(s)} |"
            )
    return "\n".join(lines) + "\n"


def front_table(summary: dict) -> str:
    """One row per vessel:path, one column per agent: final return, seeds above the bar, median seconds
    to beat it (the README's table)."""
    agents = list(summary)
    cells = list(dict.fromkeys(c for per_agent in summary.values() for c in per_agent))
    lines = [
        "| vessel:path | bar (strongest LOS) | " + " | ".join(f"`{a}`" for a in agents) + " |",
        "|---|---:|" + "---:|" * len(agents),
    ]
    for cell in cells:
        bar = next(summary[a][cell]["los"] for a in agents if cell in summary[a])
        row = [cell, f"{bar:.1f}"]
        for a in agents:
            s = summary[a].get(cell)
            if s is None:
                row.append("not run")
                continue
            w = s["beats_los_wall_s"]
            seconds = f", {w['median']:.0f} s" if w else ""
            row.append(f"{fmt_ci(s['final'], 1)}, {s['final_above_los']} of {s['seeds']}{seconds}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def _worst(s: dict) -> str:
    """The lowest seed's final return over the bar (reports from before it was recorded: blank)."""
    return f"{s['worst_over_los']:.3f}" if "worst_over_los" in s else ""


def plot_curves(results: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cells = list(dict.fromkeys(c for per_agent in results.values() for c in per_agent))
    ncols = min(3, len(cells))
    nrows = -(-len(cells) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5 * ncols, 4 * nrows), squeeze=False)
    for ax in axes.flat[len(cells) :]:
        ax.set_visible(False)
    for ax, cell in zip(axes.flat, cells, strict=False):
        los = None
        for agent, per_agent in results.items():
            runs = per_agent.get(cell, [])
            if not runs:
                continue
            n = min(len(r["evals"]) for r in runs)
            updates = np.array([e["updates"] for e in runs[0]["evals"][:n]])
            returns = np.array([[e["return"] for e in r["evals"][:n]] for r in runs])
            (line,) = ax.plot(updates, np.median(returns, 0), label=f"{agent} (median, {len(runs)} seeds)")
            ax.fill_between(updates, returns.min(0), returns.max(0), color=line.get_color(), alpha=0.15)
            los = runs[0]["los"]
        if los is not None:
            ax.axhline(los, color="k", ls="--", lw=1, label="bar: the strongest LOS")
        ax.set(title=cell, xlabel="updates", ylabel="evaluation return per ship")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)  # per panel: the seed counts differ while a benchmark is under way
    fig.suptitle("Evaluation return against updates:\nmedian, band from the worst to the best seed", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--agents", nargs="*", default=["ddpg", "td3", "sac", "crossq"])
    parser.add_argument(
        "--variant",
        nargs="+",
        action="append",
        default=[],
        metavar=("LABEL AGENT", "OVERRIDE"),
        help="also run agent AGENT with these overrides, reported as LABEL (its directory under --out); repeatable",
    )
    parser.add_argument("--vessels", nargs="+", default=["mariner", "container", "tanker"])
    parser.add_argument("--paths", nargs="+", default=["line", "curved"])
    parser.add_argument(
        "--cells", nargs="+", default=None, metavar="VESSEL:PATH", help="these cells instead of --vessels x --paths"
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument(
        "--iterations", type=int, default=None, help="the budget of every vessel (default: each vessel's task's own)"
    )
    parser.add_argument(
        "--vessel-iterations", nargs="+", default=[], metavar="VESSEL=N", help="a vessel's own budget, in iterations"
    )
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--report", type=Path, default=None, help="write benchmark.md and the figure here")
    parser.add_argument("--no-train", action="store_true", help="report the finished trainings, start none")
    parser.add_argument(
        "--merge",
        type=Path,
        default=None,
        help="a benchmark.json of an earlier run of this benchmark: a seed whose run directory holds no "
        "finished training is reported from it",
    )
    parser.add_argument(
        "--ceiling",
        type=Path,
        default=None,
        help="the ceiling study's report (pipelines/ceiling.py's ceiling.json): each cell's clairvoyant optimum",
    )
    parser.add_argument(
        "--bars-now",
        action="store_true",
        help="decide the finished trainings against the LOS bar as the tuned guidance gives it now, on the "
        "same starts (the bar each run logged is kept beside as los_logged)",
    )
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run (after --)")
    args = parser.parse_args()
    if args.cells is not None:
        pairs = [tuple(c.split(":")) for c in args.cells]
        if any(len(p) != 2 or p[1] not in ("line", "curved") for p in pairs):
            parser.error(f"--cells takes VESSEL:PATH with PATH line or curved, got {args.cells}")
        args.vessels = list(dict.fromkeys(v for v, _ in pairs))
    budget = {v: args.iterations for v in args.vessels}
    for item in args.vessel_iterations:
        vessel, _, n = item.partition("=")
        if vessel not in budget or not n.isdigit() or int(n) < 1:
            parser.error(f"--vessel-iterations takes VESSEL=N for a benchmarked vessel and N >= 1, got {item!r}")
        budget[vessel] = int(n)
    # label -> (agent, its own overrides)
    agents = {a: (a, []) for a in args.agents}
    for variant in args.variant:
        if len(variant) < 2 or variant[0] in agents or "/" in variant[0]:
            parser.error(f"--variant takes LABEL AGENT [OVERRIDE ...] with a new label (no '/'), got {variant}")
        agents[variant[0]] = (variant[1], variant[2:])
    cells = pairs if args.cells is not None else [(v, p) for v in args.vessels for p in args.paths]
    # seed-major, so that an interrupted benchmark has every cell at a few seeds rather than a few cells
    jobs = [(a, v, p, s) for s in args.seeds for v, p in cells for a in agents]
    out = args.out.resolve()
    with ThreadPoolExecutor(args.jobs) as pool:
        for job in [] if args.no_train else jobs:
            a, v, p, s = job
            agent, own = agents[a]
            pool.submit(run_one, out / a / f"{v}_{p}" / f"seed_{s}", agent, v, p, s, budget[v], [*own, *args.overrides])
    earlier = json.loads(args.merge.read_text())["runs"] if args.merge is not None else {}
    results = {a: {} for a in agents}
    for a, v, p, s in jobs:
        run = read_run(out / a / f"{v}_{p}" / f"seed_{s}")
        if run is None:
            run = next((r for r in earlier.get(a, {}).get(f"{v}:{p}", []) if r["seed"] == s), None)
        if run is not None:
            results[a].setdefault(f"{v}:{p}", []).append(run)
        else:
            print(f"{a} {v}:{p} seed {s}: no result (see {out / a / f'{v}_{p}' / f'seed_{s}' / 'stdout.log'})")
    results = {a: per for a, per in results.items() if per}
    if args.bars_now:
        for a, per in results.items():
            agent, own = agents[a]
            for cell, runs in per.items():
                v, p = cell.split(":")
                bars = bars_now(agent, v, p, [*own, *args.overrides])
                per[cell] = [rebar(r, bars, f"{a} {cell} seed {r['seed']}") for r in runs]
    summary = {a: {cell: cell_summary(runs) for cell, runs in per.items()} for a, per in results.items()}
    if args.ceiling is not None:
        add_optimum(summary, args.ceiling)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({"summary": summary, "runs": results}, indent=2))
    header = (
        "Each cell: its budget in iterations of 16 ships x one episode of the vessel's task, and each agent's "
        "updates per iteration; an evaluation after every iteration; seeds "
        f"{', '.join(map(str, args.seeds))}; extra overrides: "
        f"{' '.join(args.overrides) or 'none'}. Intervals: 95 % bootstrap over seeds."
    )
    for label, (agent, own) in agents.items():
        if own:
            header += f" {label}: agent={agent} {' '.join(own)}."
    if args.bars_now:
        header += (
            " The bars are the tuned guidance's as committed now, run on each cell's evaluation starts "
            "(`--bars-now`); the bar each training logged is `los_logged` in benchmark.json."
        )
    text = report_markdown(summary, header)
    print(text)
    if args.report is not None:
        args.report.mkdir(parents=True, exist_ok=True)
        (args.report / "benchmark.md").write_text(text)
        (args.report / "front_table.md").write_text(front_table(summary))
        (args.report / "benchmark.json").write_text((out / "summary.json").read_text())
        plot_curves(results, args.report / "learning_curves.png")


if __name__ == "__main__":
    main()
