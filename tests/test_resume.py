"""Exact resume on the path `pipelines/train.py` runs: compiled env step, fused compiled collection
step and compiled update. After kill -9, Ctrl-C or SIGTERM at any moment of an iteration,
`train.resume` ends with the uninterrupted run's metrics, bit for bit (timing aside).

The compiled update is warmed up in every process (one forward and backward on a replay batch, the
replay generator put back afterwards), so a resumed process runs code the uninterrupted one ran at
another moment: what these tests check.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from interrupting import signal_at
from test_training import TINY, compose_cfg, read_metrics

from vessel_env.training.run import TrainingInterrupted
from vessel_env.training.trainer import train

ROOT = Path(__file__).resolve().parents[1]
COMPILED = ["env.compile=true", "train.compile_update=true"]  # what conf/config.yaml gives the CLI
# 10 iterations of 12 frames and 60 updates; checkpoints every 3 iterations, so a kill -9 loses the
# iterations after the last one, which the resumed run must redo exactly as the first run did them
RUN = [
    *[o for o in TINY if not o.startswith(("env.compile", "train.compile_update", "train.iterations"))],
    *COMPILED,
    "train.iterations=10",
    "agent.updates_per_frame=5",
    "train.eval_interval=2",
    "train.checkpoint_interval=3",
    "current=random",
    "logger=none",
    "eval.actor=target",  # evaluated with the target actor's weights (the tanker's curved paths do)
]


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{**row, "wall_time_s": None} for row in rows]


def _cli(args: list[str]) -> subprocess.CompletedProcess:
    """A fresh process, logging dynamo's recompilations (see _loss_recompiles)."""
    env = {**os.environ, "TORCH_LOGS": "recompiles"}
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)


def _loss_recompiles(done: subprocess.CompletedProcess) -> list[str]:
    """The loss's recompilations in a process: it compiles in its warm-up only. A warm-up batch of
    another provenance than the updates' let tensordict memoise a new type during the first update,
    and evaluating the target actor turned the targets into Parameters; the loss's guards hold both
    (tensordict's memo size, the targets' tensor type), so it recompiled there (~3-12 s)."""
    recompiled = [line for line in done.stderr.splitlines() if "Recompiling function" in line]
    return [line for line in recompiled if "torchrl/objectives" in line]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> list[dict]:
    """The run left alone, trained once per test process (in-process, as the CLI trains: one thread,
    the same compiled graphs) and compared with every interrupted one below."""
    out = tmp_path_factory.mktemp("full")
    train(compose_cfg(RUN), output_dir=out)
    rows = read_metrics(out)
    assert len(rows) == 2 + 10 + 5  # los and los_paper, train rows, eval rows
    return _without_timing(rows)


@pytest.mark.slow
def test_kill_9_and_sigterm_through_the_cli_then_resume_give_the_uninterrupted_metrics(uninterrupted, tmp_path):
    """One run interrupted twice through the CLI, each process by one signal, each resumed with
    `train.resume`: kill -9 at the start of a collection (nothing cleaned up: the iterations after the
    last checkpoint are lost and redone), then SIGTERM (what SLURM sends before preemption) during the
    updates of the resumed process (the iteration ends with a checkpoint), then the rest of the run. SIGINT
    and SIGTERM at every moment of an iteration are tested in one process below. Neither CLI process, the
    resumed one included, compiles the loss again after its warm-up."""
    run = tmp_path / "cut"
    # (signal, moment, n-th of that moment in the process): where each process is stopped, and the
    # iteration its resumed successor starts from
    chain = [
        ("SIGKILL", "collection", 5),  # iteration 5; checkpoint of 3 -> 3
        ("SIGTERM", "updates", 2),  # iteration 5, which ends with a checkpoint -> 5
    ]
    starts = []
    for i, (sig, moment, nth) in enumerate(chain):
        resume = [f"train.resume={run}"] if i else []
        done = _cli(
            [str(ROOT / "tests" / "interrupting.py"), sig, moment, str(nth), *RUN, *resume, f"hydra.run.dir={run}"]
        )
        assert not _loss_recompiles(done), _loss_recompiles(done)
        signum = signal.Signals[sig]
        if signum == signal.SIGKILL:
            assert done.returncode == -signal.SIGKILL, done.stdout[-2000:] + done.stderr[-2000:]
        else:  # stopped at the iteration's end, with a checkpoint, saying how to continue
            assert done.returncode == 128 + signum, done.stdout[-2000:] + done.stderr[-2000:]
            assert f"{signum.name}: stopped after iteration" in done.stdout and "train.resume=" in done.stdout
            assert "Traceback" not in done.stderr
        checkpoint = torch.load(run / "checkpoints" / "last.pt", weights_only=True)["counters"]
        assert checkpoint["updates"] == 60 * checkpoint["iteration"]  # every counted iteration made its updates
        starts.append(checkpoint["iteration"])
    assert starts == [3, 5]
    # the SIGTERM process was itself a fresh process resumed from the kill -9; the rest of the run goes on
    # in this one (its compiled graphs are the fixture's), which is what the in-process test below does
    train(compose_cfg([*RUN, f"train.resume={run}"]), output_dir=run)
    assert _without_timing(read_metrics(run)) == uninterrupted
    log = (run / "train.log").read_text()
    resumed_at = [int(line.split("at iteration ")[1].split()[0]) for line in log.splitlines() if "resuming" in line]
    assert resumed_at == starts


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_at_any_moment_of_a_compiled_run_resumes_exactly(sig, uninterrupted, tmp_path, monkeypatch):
    """In one process (the compiled graphs are shared by its trainings): the signal at the start of
    a collection, of the updates and of an evaluation, each run resumed from its checkpoint."""
    run = tmp_path / "cut"
    stopped, handler = [], signal.getsignal(sig)  # SIG_IGN for SIGINT where the suite runs in the background
    for i, (moment, nth) in enumerate((("collection", 2), ("updates", 3), ("evaluation", 1))):
        cfg = compose_cfg([*RUN, *([f"train.resume={run}"] if i else [])])
        with monkeypatch.context() as patch:
            signal_at(patch.setattr, sig, moment, nth)
            with pytest.raises(TrainingInterrupted) as stop:
                train(cfg, output_dir=run)
        assert stop.value.signum == sig
        stopped.append(stop.value.iteration)
        assert signal.getsignal(sig) == handler  # train()'s handler is gone, the one before it is back
    assert stopped == [2, 5, 6]  # evaluations come at even iterations
    train(compose_cfg([*RUN, f"train.resume={run}"]), output_dir=run)
    assert _without_timing(read_metrics(run)) == uninterrupted
