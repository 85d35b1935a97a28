"""Pruning side by side: one search with `prune=none` and one with `prune=median`, started together,
one worker each (one core each), the same agent, space, sampler seed and trial budget.

    python benchmarks/pruning.py --out outputs/bench_pruning [--agent ddpg] [--trials 20] [-- overrides]
    python benchmarks/pruning.py --out outputs/bench_pruning --report-only

Each arm is `pipelines/search.py -m agent=<agent> prune=<arm> hydra.launcher.n_jobs=1
hydra.sweeper.n_jobs=1 hydra.sweeper.n_trials=<trials>` on its own journal file `<out>/<arm>.journal`
and sweep directory `<out>/<arm>/`, so an interrupted benchmark resumes both studies. Both samplers are
seeded alike, so the arms propose the same points until a pruned trial moves the sampler.

Per arm it prints the trials finished (complete / pruned / failed; an interrupted trial, run again
later, is left out), their busy hours (the sum of the trials' own durations, so that time between runs of the
benchmark does not count), trials per busy hour, the
best value and its trial, and the best value after each arm's first k trials for k = 4, 8, ...: the
figures docs/learners/searches.md reports.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARMS = ("none", "median")


def arm_command(out: Path, agent: str, arm: str, trials: int, extra: list[str]) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "pipelines" / "search.py"),
        "-m",
        f"agent={agent}",
        f"prune={arm}",
        "hydra.launcher.n_jobs=1",
        "hydra.sweeper.n_jobs=1",
        f"hydra.sweeper.n_trials={trials}",
        f"hydra.sweeper.storage={out / f'{arm}.journal'}",
        f"hydra.sweep.dir={out / arm}",
        *extra,
    ]


def summary(out: Path, arm: str, study_name: str) -> dict | None:
    import optuna
    from optuna.trial import TrialState

    from vessel_env.study.studies import is_interrupted, open_storage

    journal = out / f"{arm}.journal"
    if not journal.is_file():
        return None
    storage = open_storage(str(journal))
    if study_name not in optuna.get_all_study_names(storage=storage):
        return None
    trials = optuna.load_study(study_name=study_name, storage=storage).get_trials()
    # an interrupted trial (its worker stopped) is run again from the queue: neither counted nor timed
    done = [t for t in trials if t.state.is_finished() and t.datetime_complete is not None and not is_interrupted(t)]
    if not done:
        return None
    busy = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in done) / 3600
    complete = sorted((t for t in done if t.state == TrialState.COMPLETE), key=lambda t: t.number)
    best = max(complete, key=lambda t: t.value) if complete else None
    running_best, by_k = float("-inf"), {}
    for k, t in enumerate(sorted(done, key=lambda t: t.number), start=1):
        if t.state == TrialState.COMPLETE:
            running_best = max(running_best, t.value)
        if k % 4 == 0:
            by_k[k] = running_best
    return {
        "finished": len(done),
        "complete": len(complete),
        "pruned": sum(t.state == TrialState.PRUNED for t in done),
        "failed": sum(t.state == TrialState.FAIL for t in done),
        "busy_h": busy,
        "per_hour": len(done) / busy if busy > 0 else float("nan"),
        "best": best.value if best else None,
        "best_trial": best.number if best else None,
        "best_params": best.params if best else {},
        "best_after": by_k,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--agent", default="ddpg")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--report-only", action="store_true", help="print the figures, start nothing")
    parser.add_argument("overrides", nargs="*", help="extra overrides for both arms (after --)")
    args = parser.parse_args()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        procs = []
        for arm in ARMS:
            log = (out / f"{arm}.log").open("a")
            cmd = arm_command(out, args.agent, arm, args.trials, args.overrides)
            procs.append(subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT))
        codes = [p.wait() for p in procs]
        if any(codes):
            print(f"an arm failed (exit codes {dict(zip(ARMS, codes, strict=True))}): see {out}/<arm>.log")
    study_name = f"{args.agent}_mariner_line"
    for arm in ARMS:
        s = summary(out, arm, study_name)
        if s is None:
            print(f"prune={arm}: no finished trial in {out / f'{arm}.journal'}")
            continue
        after = ", ".join(f"{k}: {v:.1f}" for k, v in s["best_after"].items())
        print(
            f"prune={arm}: {s['finished']} trials ({s['complete']} complete, {s['pruned']} pruned, "
            f"{s['failed']} failed) in {s['busy_h']:.2f} busy h = {s['per_hour']:.1f} trials/h; best "
            f"{s['best']:.1f} (trial {s['best_trial']}); best after k trials: {after}"
        )


if __name__ == "__main__":
    main()
