"""The default training run (`make train`'s command) over seeds, for one or more source trees.

    python benchmarks/default_run.py --out outputs/bench_default --tree new=. [--tree base=../base]
        [--seeds 0 1 2 3 4] [--jobs 1] [-- extra overrides]

Each (tree, seed) runs `pipelines/train.py train.seed=<seed>` of that tree as its own process
(PYTHONPATH set to the tree, so an older checkout, e.g. a `git worktree` of a past commit, runs its
own code with this venv), in `<out>/<label>/seed_<seed>/`. A finished run (its final_metrics.json
exists) is not redone, so an interrupted study resumes. With `--jobs 2` the runs go two at a time,
taken in the order seed 0 of every tree, seed 1 of every tree, ...: with two trees on two cores,
each pair runs side by side under the same machine conditions.

Printed per tree: process wall time and the training's own wall time, the final and best evaluation
return, time to beat LOS, and the seconds of each phase of the training (compile, collection, updates,
evaluation, checkpoints, other: the trainer's `time_split_s`), each as mean +- 95 % t-interval over
seeds with the per-seed values. `<out>/summary.json` holds everything.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# two-sided 95 % Student-t quantiles by degrees of freedom
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of its 95 % t-interval (nan for fewer than two values)."""
    m = statistics.fmean(values)
    if len(values) < 2:
        return m, math.nan
    return m, T95.get(len(values) - 1, 1.96) * statistics.stdev(values) / math.sqrt(len(values))


def run_one(tree: Path, run_dir: Path, seed: int, extra: list[str]) -> dict:
    final_path = run_dir / "final_metrics.json"
    timing_path = run_dir / "process_wall_s.json"
    if final_path.exists() and timing_path.exists():
        return json.loads(final_path.read_text()) | json.loads(timing_path.read_text())
    run_dir.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        str(tree / "pipelines" / "train.py"),
        f"train.seed={seed}",
        f"hydra.run.dir={run_dir}",
        "train.progress=false",
        *extra,
    ]
    env = os.environ | {"PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    with (run_dir / "stdout.log").open("w") as log:
        subprocess.run(cmd, cwd=tree, env=env, stdout=log, stderr=subprocess.STDOUT, check=True)
    timing = {"process_wall_s": time.perf_counter() - t0}
    timing_path.write_text(json.dumps(timing))
    return json.loads(final_path.read_text()) | timing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--tree", action="append", required=True, help="label=path of a source tree")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run (after --)")
    args = parser.parse_args()
    trees = {}
    for item in args.tree:
        label, sep, path = item.partition("=")
        if not sep or not label:
            parser.error(f"--tree must be label=path, got {item!r}")
        trees[label] = Path(path).resolve()
    jobs = [(label, seed) for seed in args.seeds for label in trees]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {
            job: pool.submit(
                run_one, trees[job[0]], (args.out / job[0] / f"seed_{job[1]}").resolve(), job[1], args.overrides
            )
            for job in jobs
        }
        results = {job: future.result() for job, future in futures.items()}

    summary = {}
    for label in trees:
        rows = [results[(label, seed)] for seed in args.seeds]
        summary[label] = {"seeds": args.seeds, "runs": rows}
        print(f"\n{label} ({trees[label]}), {len(rows)} seeds")
        for key, unit in (
            ("process_wall_s", "s"),
            ("wall_time_s", "s"),
            ("return", ""),
            ("best_return", ""),
            ("los_return", ""),
            ("beats_los_wall_time_s", "s"),
        ):
            values = [float(r[key]) for r in rows]
            m, h = mean_ci(values)
            summary[label][key] = {"mean": m, "ci95": h, "values": values}
            per_seed = ", ".join(f"{v:.1f}" for v in values)
            print(f"  {key:<22} {m:9.1f} +- {h:6.1f} {unit:<2} [{per_seed}]")
        # where each run's time went (the trainer's phase clock), so a regression shows its phase
        phases = list(dict.fromkeys(p for r in rows for p in r.get("time_split_s", {})))
        summary[label]["time_split_s"] = {}
        for phase in phases:
            values = [float(r.get("time_split_s", {}).get(phase, math.nan)) for r in rows]
            m, h = mean_ci(values)
            summary[label]["time_split_s"][phase] = {"mean": m, "ci95": h, "values": values}
            per_seed = ", ".join(f"{v:.1f}" for v in values)
            print(f"  {'phase ' + phase:<22} {m:9.1f} +- {h:6.1f} s  [{per_seed}]")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
