"""Run one search as several workers that share its study: processes here, or SLURM jobs via submitit.

python pipelines/search_workers.py --workers 2 -- agent=sac hydra.sweeper.storage=outputs/search/sac.journal
python pipelines/search_workers.py --workers 8 --slurm --partition cpu --timeout-min 720 -- \
    agent=td3 vessel=tanker hydra.sweeper.storage=/shared/search/td3.journal hydra.sweeper.n_trials=64

Each worker is `pipelines/search.py -m <overrides> hydra.launcher.n_jobs=1 hydra.sweeper.n_jobs=1`: it
asks the shared study for a trial, runs it in its own process, tells the outcome and asks again, until
the study holds hydra.sweeper.n_trials trials (vessel_env.study.studies). A worker that is killed
leaves its trial running; after hydra.sweeper.grace_period without its heartbeat another worker fails
it and runs its parameters again. Workers on several machines need a storage they can all reach: a
journal file on a shared disk (a path, as above) or a database server's URL, not sqlite.

Local workers log to <logs>/worker_<i>.log; SLURM workers to submitit's folder <logs>/<job id>_*.
With --no-wait the SLURM job ids are printed and the command returns; otherwise it waits and fails
if any worker failed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def worker_command(overrides: list[str]) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "pipelines" / "search.py"),
        "-m",
        *overrides,
        "hydra.launcher.n_jobs=1",  # joblib runs a single job in the worker's own process: one trial at a time
        "hydra.sweeper.n_jobs=1",
    ]


def storage_of(overrides: list[str]) -> str:
    given = [o.split("=", 1)[1] for o in overrides if o.startswith("hydra.sweeper.storage=")]
    return given[-1] if given else "sqlite:///outputs/search/studies.db"  # conf/hydra/sweeper/study.yaml


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workers", type=int, required=True, help="how many workers share the study")
    parser.add_argument("--slurm", action="store_true", help="submit the workers as SLURM jobs (submitit)")
    parser.add_argument("--partition", default=None, help="SLURM partition (default: the cluster's)")
    parser.add_argument("--timeout-min", type=int, default=240, help="SLURM time limit per worker, minutes")
    parser.add_argument("--cpus", type=int, default=1, help="CPUs per SLURM worker")
    parser.add_argument("--mem-gb", type=float, default=None, help="memory per SLURM worker")
    parser.add_argument("--logs", type=Path, default=ROOT / "outputs" / "search" / "workers")
    parser.add_argument("--no-wait", action="store_true", help="print the SLURM job ids and return")
    parser.add_argument("overrides", nargs="*", help="pipelines/search.py's overrides (after --)")
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers={args.workers}: at least one worker")
    storage = storage_of(args.overrides)
    if args.slurm and storage.startswith("sqlite:"):
        parser.error(
            f"--slurm: hydra.sweeper.storage={storage} is sqlite, which workers on several machines must not "
            "share; give a journal file on a shared disk (hydra.sweeper.storage=/shared/path/study.journal)"
        )
    from vessel_env.study.studies import open_storage

    try:
        open_storage(storage)  # refused here, naming the key, before any worker starts
    except ValueError as err:
        parser.error(str(err))
    command = worker_command(args.overrides)
    args.logs.mkdir(parents=True, exist_ok=True)
    if args.slurm:
        sys.exit(run_on_slurm(command, args))
    procs = []
    for i in range(args.workers):
        log = (args.logs / f"worker_{i}.log").open("w")
        procs.append(subprocess.Popen(command, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT))
        print(f"worker {i}: pid {procs[-1].pid}, log {args.logs / f'worker_{i}.log'}", flush=True)
    codes = [p.wait() for p in procs]
    failed = [i for i, c in enumerate(codes) if c != 0]
    if failed:
        print(f"workers {failed} failed (exit codes {[codes[i] for i in failed]}): see their logs", file=sys.stderr)
        sys.exit(1)


def run_on_slurm(command: list[str], args) -> int:
    import submitit

    executor = submitit.AutoExecutor(folder=str(args.logs / "%j"), cluster="slurm")
    params = {"timeout_min": args.timeout_min, "cpus_per_task": args.cpus, "nodes": 1, "tasks_per_node": 1}
    if args.partition:
        params["slurm_partition"] = args.partition
    if args.mem_gb is not None:
        params["mem_gb"] = args.mem_gb
    executor.update_parameters(name="search-worker", **params)
    function = submitit.helpers.CommandFunction(command, cwd=str(ROOT))
    jobs = [executor.submit(function) for _ in range(args.workers)]
    for i, job in enumerate(jobs):
        print(f"worker {i}: SLURM job {job.job_id}, logs {args.logs / job.job_id}", flush=True)
    if args.no_wait:
        return 0
    failed = 0
    for i, job in enumerate(jobs):
        try:
            job.result()
        except Exception as err:  # submitit's FailedJobError carries the worker's stderr tail
            failed += 1
            print(f"worker {i} (SLURM job {job.job_id}) failed: {str(err)[-2000:]}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    main()
