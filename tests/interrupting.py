"""A training that sends itself one signal at a chosen moment of an iteration (for the resume tests).

    python tests/interrupting.py <SIGKILL|SIGINT|SIGTERM> <collection|updates|evaluation> <n> <train.py overrides>

runs `pipelines/train.py` with the overrides; the signal arrives as this process's n-th collection,
update phase or evaluation begins. SIGKILL ends the process there (kill -9: nothing is cleaned up);
SIGINT (Ctrl-C) and SIGTERM let the iteration finish and stop with a checkpoint. In-process tests use
`signal_at` with pytest's monkeypatch.setattr, so the patch is undone after each training.
"""

from __future__ import annotations

import os
import runpy
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from vessel_env.training import trainer
from vessel_env.training.collection import FusedCollector

ROOT = Path(__file__).resolve().parents[1]
# where each moment begins: the call that starts it
MOMENTS = {
    "collection": (FusedCollector, "collect"),
    "updates": (trainer, "_update"),
    "evaluation": (trainer, "evaluate"),
}


def signal_at(setattr_: Callable, sig: signal.Signals, moment: str, nth: int) -> None:
    """Patch the call that begins `moment` (with `setattr_`) to send `sig` to this process on its n-th call."""
    owner, name = MOMENTS[moment]
    original, calls = getattr(owner, name), []

    def signalling(*args, **kwargs):
        calls.append(1)
        if len(calls) == nth:
            os.kill(os.getpid(), sig)
        return original(*args, **kwargs)

    setattr_(owner, name, signalling)


if __name__ == "__main__":
    sig, moment, nth, *overrides = sys.argv[1:]
    signal_at(setattr, signal.Signals[sig], moment, int(nth))
    script = ROOT / "pipelines" / "train.py"
    sys.argv = [str(script), *overrides]
    runpy.run_path(str(script), run_name="__main__")
