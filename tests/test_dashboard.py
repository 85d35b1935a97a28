"""optuna-dashboard (the `dashboard` extra, in the test extra too) opens every study the project keeps:
the committed learners' studies (sqlite) and a journal-file study, each with all its trials."""

from __future__ import annotations

import json
from pathlib import Path
from wsgiref.util import setup_testing_defaults

import optuna
import optuna_dashboard
import pytest

from vessel_env.study.studies import open_storage

ROOT = Path(__file__).resolve().parents[1]


def _get(app, path: str) -> dict:
    environ, status = {}, []
    setup_testing_defaults(environ)
    environ["PATH_INFO"] = path
    body = b"".join(app(environ, lambda s, headers, exc_info=None: status.append(s)))
    assert status[0].startswith("200"), (path, status, body[:500])
    return json.loads(body)


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_optuna_dashboard_opens_every_study_with_all_its_trials(kind, tmp_path):
    if kind == "sqlite":
        storage = f"sqlite:///{ROOT / 'docs' / 'learners' / 'studies.db'}"
    else:
        storage = str(tmp_path / "s.journal")
        study = optuna.create_study(study_name="journal_study", storage=open_storage(storage), direction="maximize")
        study.optimize(lambda t: t.suggest_float("agent.tau", 1e-3, 1e-2, log=True), n_trials=3)
    backend = open_storage(storage)
    app = optuna_dashboard.wsgi(backend)
    listed = {s["study_name"]: s["study_id"] for s in _get(app, "/api/studies")["study_summaries"]}
    names = optuna.get_all_study_names(storage=backend)
    assert sorted(listed) == sorted(names) and names
    for name in names:
        shown = _get(app, f"/api/studies/{listed[name]}")
        assert shown["name"] == name
        assert len(shown["trials"]) == len(optuna.load_study(study_name=name, storage=backend).trials)
