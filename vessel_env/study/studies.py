"""Optuna studies shared by workers: the storage, the settings a study was started with, the workers'
heartbeats and the trials a stopped worker left, and a trial's reports from the job that runs it.

A study lives in an Optuna storage named by one string (`hydra.sweeper.storage` of the learners' search,
`storage` of the LOS tuning): an RDB URL (`sqlite:///outputs/search/studies.db`, the default, or a
database server's `postgresql://...`), or the path of a journal file (`outputs/search/sac.journal`,
Optuna's `JournalFileBackend`: an append-only log with a lock that works on a shared disk, the storage
for workers on several machines). optuna-dashboard opens either string as it is.

Workers are processes, on one machine or as SLURM jobs, that run the same search against one study.
Each asks for its trials under a file lock (`ask_lock`), so that together they run the study's
`n_trials` and no more, and records a heartbeat on each trial it runs (`Heartbeat`); a running trial
whose heartbeat is older than the grace period was left by a worker that stopped, and the next worker
fails it ("interrupted") and enqueues its parameters again, once (`fail_stale_trials`).

    open_storage         the storage a string names; a clear error naming the key where it can't be opened
    ask_lock             the file lock the workers of one study take to count and ask
    check_study_settings record a new study's settings; refuse a worker whose settings differ, by key
    Heartbeat            a thread that stamps the running trials of a worker
    fail_stale_trials    fail (and enqueue again) the running trials no live worker stamps
    counted_trials       the trials that count towards n_trials
    TrialReporter        a job's link to its trial: intermediate values, and the pruner's verdict
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

HEARTBEAT_ATTR = "heartbeat"  # trial system attribute: the last time.time() a live worker stamped it
INTERRUPTED = "interrupted"  # the start of a trial's `failure` user attribute when its worker stopped
RETRY_OF = "retry_of"  # user attribute of a trial that reruns an interrupted one (its number)


def is_rdb_url(storage: str) -> bool:
    return "://" in storage


def open_storage(storage: str, key: str = "hydra.sweeper.storage"):
    """The Optuna storage `storage` names: an RDB URL, or a journal file's path (its directory made).
    Refuses, naming `key`, a URL that can't be opened and a journal file that can't be written."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if not isinstance(storage, str) or not storage.strip():
        raise ValueError(f"{key}={storage!r}: give an RDB URL (sqlite:///path.db) or a journal file's path")
    try:
        if is_rdb_url(storage):
            if storage.startswith("sqlite:///"):
                Path(storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
            return optuna.storages.RDBStorage(storage)
        path = Path(storage)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("ab"):  # a read-only disk or directory fails here, before any trial
            pass
        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    except Exception as err:  # SQLAlchemy's, the OS's, Optuna's schema check: all mean "not this storage"
        raise ValueError(f"{key}={storage}: can't be opened ({type(err).__name__}: {err})") from err


def ask_lock(storage: str, sweep_dir: str | Path, timeout: float = 600.0):
    """The file lock the workers of one study hold while they count its trials and ask new ones:
    beside the storage's file (sqlite, journal), else in the sweep directory they share."""
    from filelock import FileLock

    if storage.startswith("sqlite:///"):
        path = Path(storage.removeprefix("sqlite:///") + ".ask.lock")
    elif not is_rdb_url(storage):
        path = Path(str(storage) + ".ask.lock")
    else:
        path = Path(sweep_dir) / ".ask.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    return FileLock(str(path), timeout=timeout)


def check_study_settings(
    study, settings: dict[str, Any], key: str = "hydra.sweeper.study_name", defaults: dict[str, Any] | None = None
) -> None:
    """Record `settings` with a study that has none; refuse one started with other settings, naming the
    keys that differ (a worker must run the trials its study's other trials ran). A key the stored
    settings lack (an option of a later version) counts as having had its value in `defaults`."""
    wanted = json.loads(json.dumps(settings, default=str))
    stored = study.user_attrs.get("settings")
    if stored is None:
        study.set_user_attr("settings", wanted)
        return
    defaults = defaults or {}
    older = json.loads(json.dumps({k: defaults[k] for k in wanted if k not in stored and k in defaults}, default=str))
    stored = {**older, **stored}
    differ = [k for k in sorted(set(stored) | set(wanted)) if stored.get(k) != wanted.get(k)]
    if differ:
        shown = "; ".join(f"{k}: {_short(stored.get(k))} there, {_short(wanted.get(k))} here" for k in differ[:6])
        more = f" (and {len(differ) - 6} more)" if len(differ) > 6 else ""
        raise ValueError(
            f"{key}={study.study_name} was started with other settings: {shown}{more}. Run it with its own "
            "settings, or give this search another study_name or storage"
        )


def _short(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 120 else text[:117] + "..."


def flat_settings(container: dict, skip: Iterable[str] = ()) -> dict[str, Any]:
    """A nested config as {dotted.key: value}, leaving out keys under any prefix in `skip`."""
    flat: dict[str, Any] = {}

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, dict) and node:
            for k, v in node.items():
                walk(v, f"{prefix}{k}.")
        else:
            name = prefix[:-1]
            if not any(name == s or name.startswith(s.rstrip(".") + ".") for s in skip):
                flat[name] = node

    walk(container, "")
    return flat


class Heartbeat:
    """A thread that stamps `trial_ids` (HEARTBEAT_ATTR) every `interval` seconds while a worker runs
    them; a context manager, stamping once at the start."""

    def __init__(self, storage, trial_ids: list[int], interval: float) -> None:
        self.storage, self.trial_ids, self.interval = storage, list(trial_ids), interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="study-heartbeat", daemon=True)

    def stamp(self) -> None:
        now = time.time()
        for trial_id in self.trial_ids:
            # a finished trial (told by another process) or a busy database: the next beat
            with contextlib.suppress(Exception):
                self.storage.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, now)

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            self.stamp()

    def __enter__(self) -> Heartbeat:
        self.stamp()
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def fail_stale_trials(study, grace_period: float, now: float | None = None) -> list[int]:
    """Fail, as interrupted, every running trial whose last heartbeat (or start, if it has none) is
    older than `grace_period` seconds, and enqueue its parameters again unless it is itself a rerun.
    Returns the failed trials' numbers. Hold the study's ask lock around it."""
    from optuna.trial import TrialState

    now = time.time() if now is None else now
    failed = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        beat = t.system_attrs.get(HEARTBEAT_ATTR)
        if beat is None:
            beat = t.datetime_start.timestamp() if t.datetime_start is not None else now
        if now - float(beat) <= grace_period:
            continue
        storage = study._storage
        reason = f"{INTERRUPTED}: no heartbeat for {now - float(beat):.0f} s (its worker stopped)"
        try:
            storage.set_trial_user_attr(t._trial_id, "failure", reason)
            if not storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL):
                continue
        except Exception:  # another worker failed it first
            continue
        failed.append(t.number)
        if RETRY_OF not in t.user_attrs and t.params:
            study.enqueue_trial(dict(t.params), user_attrs={RETRY_OF: t.number}, skip_if_exists=False)
    return failed


def is_interrupted(trial) -> bool:
    return str(trial.user_attrs.get("failure", "")).startswith(INTERRUPTED)


def counted_trials(study) -> int:
    """The trials that count towards a study's n_trials: all but the waiting (enqueued, not yet asked)
    and the interrupted ones (whose parameters were enqueued again)."""
    from optuna.trial import TrialState

    return sum(t.state != TrialState.WAITING and not is_interrupted(t) for t in study.get_trials(deepcopy=False))


class TrialReporter:
    """A job's link to the trial it runs: `report(step, value)` stores an intermediate value and raises
    `optuna.TrialPruned` when the study's pruner says the trial is behind."""

    def __init__(self, storage: str, study_name: str, trial_number: int, pruner) -> None:
        import optuna

        self.study = optuna.load_study(study_name=study_name, storage=open_storage(storage), pruner=pruner)
        backend = self.study._storage
        trial_id = backend.get_trial_id_from_study_id_trial_number(
            backend.get_study_id_from_name(study_name), trial_number
        )
        self.trial = optuna.Trial(self.study, trial_id)
        self.number = trial_number

    def report(self, step: int, value: float) -> None:
        import optuna

        self.trial.report(value, step)
        if self.trial.should_prune():
            raise optuna.TrialPruned(f"trial {self.number} pruned at step {step} (intermediate value {value:.1f})")


def worker_label() -> str:
    """Who runs a trial: the host and process, after the SLURM job (array task) where there is one."""
    here = f"{os.uname().nodename}:{os.getpid()}"
    job = os.environ.get("SLURM_ARRAY_JOB_ID") or os.environ.get("SLURM_JOB_ID")
    if job:
        task = os.environ.get("SLURM_ARRAY_TASK_ID")
        return f"slurm:{job}" + (f"_{task}" if task else "") + f" {here}"
    return here
