"""The SLURM path for real: a sweep through `hydra/launcher=submitit_slurm`, and a preempted job.

Needs a running SLURM (`bash tests/slurm_localhost.sh start`: a one-node cluster on localhost from
Debian's packages; `.ci/run` starts it where it can). Without one the tests are skipped, saying so.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_search import TINY_SEARCH

ROOT = Path(__file__).resolve().parents[1]
TINY = [  # tests/test_training.py's tiny training
    "env.num_envs=2",
    "env.episode_length=6",
    "env.sub_step=0.5",
    "env.compile=false",
    "train.compile_update=false",
    "agent.updates_per_frame=0.34",
    "train.progress=false",
    "train.buffer_size=1000",
    "eval.num_envs=2",
    "logger.hull_every=2",
]
LAUNCHER = ["hydra/launcher=submitit_slurm", "hydra.launcher.timeout_min=10", "hydra.launcher.cpus_per_task=1"]


def _slurm_down_reason() -> str | None:
    if shutil.which("sinfo") is None:
        return "no SLURM here (sinfo not found); start one with: bash tests/slurm_localhost.sh start"
    try:
        out = subprocess.run(["sinfo", "--noheader", "-o", "%T"], capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return "sinfo did not answer in 20 s (slurmctld not running?)"
    states = out.stdout.split()
    if out.returncode != 0 or not any(s.rstrip("*") in ("idle", "mixed", "allocated") for s in states):
        said = out.stdout.strip() or out.stderr.strip()
        return f"SLURM has no usable node (sinfo: {said!r}); see tests/slurm_localhost.sh"
    return None


DOWN = _slurm_down_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(DOWN is not None, reason=str(DOWN))]


def _train_cli(args: list[str]) -> list[str]:
    return [sys.executable, str(ROOT / "pipelines" / "train.py"), "-m", *TINY, *LAUNCHER, *args]


def _rows(run: Path) -> list[dict]:
    with (run / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def _train_rows(run: Path) -> list[dict]:
    return [row for row in _rows(run) if row["kind"] == "train"]


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{**row, "wall_time_s": None} for row in rows]


def _jobs_of(sweep: Path) -> list[str]:
    """SLURM job ids of a sweep's jobs (array tasks as <array>_<task>): submitit keeps each job's
    pickled call in a folder named by its id."""
    return sorted(p.parent.name for p in (sweep / ".submitit").glob("*/*_submitted.pkl"))


def test_sweep_through_submitit_slurm(tmp_path):
    sweep = tmp_path / "sweep"
    args = ["train.iterations=2", "train.eval_interval=1", "reward=gaussian", "reward.sigma=5,10"]
    result = subprocess.run(
        _train_cli([*args, f"hydra.sweep.dir={sweep}"]), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert len(_jobs_of(sweep)) == 2  # two SLURM jobs, not local processes
    for job, sigma in (("0", 5.0), ("1", 10.0)):
        run = sweep / job
        final = json.loads((run / "final_metrics.json").read_text())
        assert final["iteration"] == 2 and final["los_return"] > 0
        assert [int(r["iteration"]) for r in _train_rows(run)] == [1, 2]
        assert (run / "actor" / "actor.pt2").is_file() and (run / "checkpoints" / "last.pt").is_file()
        assert f"sigma: {sigma}" in (run / "config_resolved.yaml").read_text()
    with (sweep / "summary.csv").open() as f:
        assert [(r["job"], r["reward.sigma"]) for r in csv.DictReader(f)] == [("0", "5"), ("1", "10")]


def test_a_preempted_job_checkpoints_and_its_requeue_resumes_exactly(tmp_path):
    """`scontrol requeue` is what preemption with PreemptMode=REQUEUE does: SIGTERM, then the job
    runs again from its batch script. The training stops at an iteration boundary with a checkpoint
    (exit 143), and the requeued job (SLURM_RESTART_COUNT=1) continues it in the same directory, to
    the metrics of the same training left alone (trained beside it). Eager: tests/test_resume.py
    resumes the compiled path through the CLI; a tiny iteration takes ~0.15 s either way, so the
    requeue, at iteration 3-5, leaves ~40 iterations (~6 s) of margin."""
    sweep, iterations = tmp_path / "sweep", 48
    args = [
        f"train.iterations={iterations}",
        "train.eval_interval=24",
        "train.checkpoint_interval=1",
        "logger=none",
    ]
    alone = subprocess.Popen(
        [sys.executable, str(ROOT / "pipelines" / "train.py"), *TINY, *args, f"hydra.run.dir={tmp_path / 'alone'}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    proc = subprocess.Popen(
        _train_cli([*args, f"hydra.sweep.dir={sweep}"]),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    run = sweep / "0"
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not ((run / "metrics.csv").is_file() and len(_train_rows(run)) >= 3):
            time.sleep(0.2)
        (job,) = _jobs_of(sweep)
        subprocess.run(["scontrol", "requeue", job], check=True, timeout=30)
        # SLURM holds a requeued job for a while (Reason=BeginTime): let it start now
        for _ in range(300):
            state = subprocess.run(["scontrol", "show", "job", job], capture_output=True, text=True).stdout
            if "JobState=PENDING" in state:
                subprocess.run(["scontrol", "update", f"JobId={job}", "StartTime=now"], check=True, timeout=30)
                break
            time.sleep(0.2)
        out, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
        for job in _jobs_of(sweep):
            subprocess.run(["scancel", job], capture_output=True)
    assert proc.returncode == 0, out[-3000:]
    log = (run / "train.log").read_text()
    stopped = [line for line in log.splitlines() if "resuming" in line]
    assert len(stopped) == 1 and f"of {iterations}" in stopped[0], log[-2000:]
    at = int(stopped[0].split("at iteration ")[1].split()[0])
    assert 3 <= at < iterations
    job_log = "".join(p.read_text() for p in (sweep / ".submitit").rglob("*_log.*"))
    assert f"SIGTERM: stopped after iteration {at}" in job_log and "DUE TO JOB REQUEUE" in job_log
    # every iteration once: the requeued job continued the checkpoint, it did not start over
    assert [int(r["iteration"]) for r in _train_rows(run)] == list(range(1, iterations + 1))
    assert json.loads((run / "final_metrics.json").read_text())["iteration"] == iterations
    assert alone.wait(timeout=600) == 0
    assert _without_timing(_rows(run)) == _without_timing(_rows(tmp_path / "alone"))


def _study(journal: Path):
    import optuna

    from vessel_env.study.studies import open_storage

    return optuna.load_study(study_name="sac_mariner_line", storage=open_storage(str(journal)))


def _squeue_has(job: str) -> bool:
    out = subprocess.run(["squeue", "--noheader", "-j", job], capture_output=True, text=True)
    return job in out.stdout


def test_two_slurm_workers_share_one_study_and_it_survives_a_killed_worker(tmp_path):
    """pipelines/search_workers.py --slurm: two SLURM jobs work one journal-file study. Worker 0 is
    killed (SIGKILL: no word to anyone) while its first trial runs; worker 1 runs the rest, finds the
    lost trial by its stale heartbeat, fails it as interrupted and runs its parameters again, so the
    study ends with its n_trials complete trials, no trial run twice."""
    from optuna.trial import TrialState

    journal, sweep, n_trials = tmp_path / "sac.journal", tmp_path / "sweep", 3
    search = [
        *TINY_SEARCH,  # tests/test_search.py's tiny search, a few seconds per trial
        "search.updates=20",
        f"hydra.sweeper.storage={journal}",
        f"hydra.sweep.dir={sweep}",
        f"hydra.sweeper.n_trials={n_trials}",
        # a beat a second: a lost worker's trial is failed 6 s after its last beat (a live worker beats
        # from a thread of its own, which a busy core delays by milliseconds, not seconds)
        "hydra.sweeper.heartbeat_interval=1",
        "hydra.sweeper.grace_period=6",
    ]
    cmd = [sys.executable, "pipelines/search_workers.py", "--workers", "2", "--slurm", "--timeout-min", "15"]
    cmd += ["--cpus", "1", "--logs", str(tmp_path / "logs"), "--no-wait", "--", *search]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    jobs = [line.split("SLURM job ")[1].split(",")[0] for line in done.stdout.splitlines() if "SLURM job" in line]
    assert len(jobs) == 2, done.stdout
    try:
        deadline = time.monotonic() + 300
        killed = None
        while time.monotonic() < deadline and killed is None:
            if journal.is_file() and "sac_mariner_line" in journal.read_text():  # the study exists
                running = _study(journal).get_trials(states=(TrialState.RUNNING,))
                mine = [t for t in running if t.user_attrs.get("worker", "").startswith(f"slurm:{jobs[0]} ")]
                if mine:  # the worker's own process (this one node), as a lost node would leave it
                    os.kill(int(mine[0].user_attrs["worker"].rsplit(":", 1)[1]), signal.SIGKILL)
                    killed = mine[0].number
            time.sleep(0.5)
        assert killed is not None, "worker 0 never ran a trial"
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and _squeue_has(jobs[1]):
            time.sleep(2)
        assert not _squeue_has(jobs[1]), "worker 1 did not finish"
    finally:
        for job in jobs:
            subprocess.run(["scancel", job], capture_output=True)
    trials = _study(journal).get_trials()
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len(complete) == n_trials, [(t.number, t.state, t.user_attrs) for t in trials]
    lost = trials[killed]
    assert lost.state == TrialState.FAIL and lost.user_attrs["failure"].startswith("interrupted: no heartbeat")
    (retry,) = [t for t in complete if t.user_attrs.get("retry_of") == killed]
    assert retry.params == lost.params and retry.user_attrs["worker"].startswith(f"slurm:{jobs[1]} ")
    assert {t.user_attrs["worker"].split()[0] for t in trials} == {f"slurm:{jobs[0]}", f"slurm:{jobs[1]}"}
    # no trial run twice: one job directory per trial number, each recording its own trial once
    records = [json.loads(p.read_text()) for p in sweep.glob("*/trial.json")]
    assert sorted(r["trial"] for r in records) == sorted(t.number for t in complete)
    assert len(trials) == n_trials + 1  # the lost one and its rerun: nothing more asked
