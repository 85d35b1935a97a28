"""The learners' search: pipelines/search.py with the project's Optuna sweeper (hydra/sweeper=study)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.utils import JobReturn, JobStatus
from hydra.errors import ConfigCompositionException
from optuna.trial import TrialState
from test_training import CONF, compose_cfg

from hydra_plugins.vessel_env_sweeper._study_loop import _tell, default_settings, make_pruner, study_settings
from vessel_env.study.search import (
    CENSORED_FACTOR,
    Pruned,
    SearchConfig,
    SearchObjective,
    TrialFailed,
    best_params,
    check_direction,
    check_search_space,
    parse_search_space,
    run_trial,
    seed_score,
    study_table,
    training_config,
)
from vessel_env.study.studies import HEARTBEAT_ATTR, check_study_settings, open_storage
from vessel_env.training.config import register_configs, to_config

ROOT = Path(__file__).resolve().parents[1]
register_configs()
ConfigStore.instance().store(name="search_base_config", node=SearchConfig)


def _search_cfg(overrides=(), hydra: bool = True):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="search", overrides=list(overrides), return_hydra_config=hydra)


def _groups(name: str) -> list:
    defaults = yaml.safe_load((CONF / name).read_text())["defaults"]
    return [d for d in defaults if isinstance(d, dict) and not any(str(k).startswith("override") for k in d)]


def test_the_search_config_has_the_trainings_defaults_and_a_space_per_agent():
    assert _groups("search.yaml")[:-3] == _groups("config.yaml")
    assert _groups("search.yaml")[-3:] == [{"space": "${agent}"}, {"objective": "final_return"}, {"prune": "none"}]
    for agent in ("ddpg", "paper", "paper_nstep", "td3", "sac", "crossq"):
        cfg = _search_cfg([f"agent={agent}"])
        assert cfg.hydra.sweeper.study_name == f"{agent}_mariner_line" and cfg.hydra.sweeper.params
        distributions, _ = parse_search_space([f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()])
        check_search_space(distributions, cfg)  # every agent's space is valid at both ends of each range
    trial = training_config(to_config(_search_cfg(["agent=sac"], hydra=False)), seed=101)
    # 4000 updates at the preset's 500 per iteration, one evaluation at the end on the search's own starts
    assert (trial.train.seed, trial.train.iterations, trial.train.eval_interval, trial.eval.seed) == (101, 8, 8, 7)
    assert not trial.logger.rerun


def test_the_time_to_los_objective_is_minimised_in_its_own_study_with_an_evaluation_per_iteration():
    cfg = _search_cfg(["agent=ddpg", "objective=time_to_los"])
    assert (cfg.hydra.sweeper.direction, cfg.hydra.sweeper.study_name) == ("minimize", "ddpg_mariner_line_time")
    typed = to_config(_search_cfg(["agent=ddpg", "objective=time_to_los"], hydra=False))
    assert typed.search.objective is SearchObjective.time_to_los
    trial = training_config(typed, seed=100)
    # 4000 updates at 1000 per iteration, evaluated after each, stopped at the first above LOS
    assert (trial.train.iterations, trial.train.eval_interval, trial.train.stop_above_los) == (4, 1, True)
    plain = training_config(to_config(_search_cfg(["agent=ddpg"], hydra=False)), seed=100)
    assert (plain.train.eval_interval, plain.train.stop_above_los) == (4, False)
    # a seed's score: its seconds to LOS, or twice its whole training where it never got there, less compiling
    final = {"return": 512.5, "beats_los_wall_time_s": 41.5, "wall_time_s": 60.0, "time_split_s": {"compile": 10.0}}
    assert seed_score(final, SearchObjective.time_to_los) == 31.5
    assert seed_score(final, SearchObjective.final_return) == 512.5
    never = final | {"beats_los_wall_time_s": -1.0}
    assert seed_score(never, SearchObjective.time_to_los) == CENSORED_FACTOR * 50.0 > 50.0


def test_a_direction_that_does_not_fit_the_objective_is_refused_naming_both_keys():
    check_direction(SearchObjective.time_to_los, "minimize")
    check_direction(SearchObjective.final_return, optuna.study.StudyDirection.MAXIMIZE)
    with pytest.raises(ValueError, match=r"search.objective=time_to_los .*hydra.sweeper.direction=maximize"):
        check_direction(SearchObjective.time_to_los, "maximize")
    with pytest.raises(ValueError, match=r"search.objective=final_return .*got hydra.sweeper.direction=minimize"):
        check_direction(SearchObjective.final_return, "MINIMIZE")
    with pytest.raises(ConfigCompositionException, match=r"search.objective=fastest"):
        _search_cfg(["search.objective=fastest"], hydra=False)


def test_a_minimised_study_table_puts_the_lowest_objective_first():
    study = optuna.create_study(direction="minimize")
    tau = {"agent.tau": optuna.distributions.FloatDistribution(0, 1)}
    for value in (50.0, 20.0, 35.0):
        _tell(study, study.ask(tau), _returned(value))
    table = study_table(study)
    assert "Best: trial 1, objective 20.0" in table and "minimised" in table
    rows = [line.split("|")[3].strip() for line in table.splitlines() if line.startswith("| ") and "trial" not in line]
    assert rows == ["20.0", "35.0", "50.0"]


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ([], r"hydra.sweeper.params is empty"),
        (["agent.actor_lrr=interval(1e-4, 1e-3)"], r"params.agent.actor_lrr: the config has no key"),
        (["agent.actor_lr=interval(1e-3, 1e-3)"], r"params.agent.actor_lr: empty or inverted range"),
        (
            ["agent.tau=tag(log, interval(1e-2, 1e-3))"],
            r"params.agent.tau: tag\(log, interval\(1e-2, 1e-3\)\) is refused",
        ),
        (
            ["agent.batch_size=choice(0, 64)"],
            r"params.agent.batch_size: the value 0 is refused: agent.batch_size must be",
        ),
        (["agent.policy_delay=choice(1, 3)"], r"params.agent.policy_delay: the config has no key"),  # agent=ddpg
    ],
)
def test_a_bad_search_space_is_refused_by_key(params, match):
    cfg = _search_cfg()
    with pytest.raises(ValueError, match=match):
        distributions, _ = parse_search_space(params)
        check_search_space(distributions, cfg)


def _returned(value=None, error=None) -> JobReturn:
    ret = JobReturn()
    ret.status, ret._return_value = (JobStatus.FAILED, error) if error else (JobStatus.COMPLETED, value)
    return ret


def test_a_diverged_trial_fails_with_its_reason_and_the_study_goes_on():
    study = optuna.create_study(direction="maximize")
    told = [
        _returned(error=TrialFailed("seed 101: non-finite loss at update 7")),
        _returned(error=FloatingPointError("non-finite loss at update 3")),
        _returned(value=float("nan")),
        _returned(value=512.5),
    ]
    for ret in told:
        assert _tell(study, study.ask(), ret) is None
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.FAIL] * 3 + [TrialState.COMPLETE]
    assert trials[0].user_attrs["failure"] == "TrialFailed: seed 101: non-finite loss at update 7"
    assert "FloatingPointError" in trials[1].user_attrs["failure"] and "non-finite" in trials[2].user_attrs["failure"]
    assert study.best_value == 512.5 and "3 failed" in study_table(study)
    # anything else is a bug, not a trial's outcome: the sweep stops with it
    assert isinstance(_tell(study, study.ask(), _returned(error=KeyError("agent.x"))), KeyError)
    assert study.get_trials()[-1].state == TrialState.FAIL
    # a pruned trial's job returns the pruner's reason: the trial ends PRUNED at its last report
    trial = study.ask()
    trial.report(12.5, step=1000)
    assert _tell(study, trial, _returned(value=Pruned("trial 6 pruned at step 1000"))) is None
    assert study.get_trials()[-1].state == TrialState.PRUNED and study.get_trials()[-1].value == 12.5


TINY_SEARCH = [
    "agent=sac",
    "env.num_envs=2",
    "env.episode_length=40",
    "env.sub_step=0.5",  # RK4 at 0.5 s: the search is under test, not the physics (5x cheaper eager)
    "env.compile=false",
    "train.compile_update=false",
    "train.buffer_size=1000",
    "eval.num_envs=2",
    "search.seeds=[100]",
    "search.updates=4",
]


def test_the_sweep_refuses_a_direction_against_its_objective_before_any_trial(tmp_path):
    db = tmp_path / "studies.db"
    cmd = [sys.executable, "pipelines/search.py", "-m", *TINY_SEARCH, "objective=time_to_los"]
    cmd += [
        "hydra.sweeper.direction=maximize",
        f"hydra.sweeper.storage=sqlite:///{db}",
        f"hydra.sweep.dir={tmp_path}/s",
    ]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert "search.objective=time_to_los is searched with hydra.sweeper.direction=minimize" in done.stderr
    assert not db.exists() and not (tmp_path / "s").exists()  # no study, no job


def _search(storage, sweep: Path, *extra: str, timeout: int = 900) -> subprocess.CompletedProcess:
    where = [f"hydra.sweeper.storage={storage}", f"hydra.sweep.dir={sweep}"]
    cmd = [sys.executable, "pipelines/search.py", "-m", *TINY_SEARCH, *where, *extra]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_a_search_runs_its_trials_records_them_and_resumes_without_repeating(tmp_path):
    db, sweep = tmp_path / "db" / "studies.db", tmp_path / "sweep"

    def search(n_trials: int) -> str:
        # trials one at a time in the search's own process (joblib with n_jobs=1): the study's bookkeeping is
        # under test; the search's default two joblib workers are in the pruned and time-to-LOS searches
        done = _search(f"sqlite:///{db}", sweep, f"hydra.sweeper.n_trials={n_trials}", "hydra.launcher.n_jobs=1")
        assert done.returncode == 0, done.stderr[-3000:]
        return done.stdout + done.stderr

    assert "0 trials held, 1 to go" in search(1)
    storage = open_storage(f"sqlite:///{db}")
    study = optuna.load_study(study_name="sac_mariner_line", storage=storage)
    dist = {"agent.tau": optuna.distributions.FloatDistribution(1e-3, 2e-2, log=True)}
    stale = study.ask(dist)  # a trial whose worker stopped an hour ago (its last heartbeat)
    storage.set_trial_system_attr(stale._trial_id, HEARTBEAT_ATTR, time.time() - 3600)
    known = {"agent.actor_lr": 2e-4, "agent.critic_lr": 1e-3, "agent.alpha_init": 0.05, "agent.tau": 0.01}
    known |= {"agent.batch_size": 64, "agent.n_steps": 10, "agent.updates_per_frame": 0.0625}
    study.enqueue_trial(known)  # a known point, run before the sampler's next
    # resumed: the stale trial failed as interrupted and its point enqueued again; only the missing ones run
    out = search(4)
    assert "1 trials held, 3 to go" in out and "interrupted trials [1] enqueued again" in out
    study = optuna.load_study(study_name="sac_mariner_line", storage=f"sqlite:///{db}")
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.FAIL] + [TrialState.COMPLETE] * 3
    assert trials[1].user_attrs["failure"].startswith("interrupted: no heartbeat for")
    assert trials[2].params == pytest.approx(known)
    assert trials[3].user_attrs["retry_of"] == 1 and trials[3].params["agent.tau"] == trials[1].params["agent.tau"]
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len({tuple(sorted(t.params.items())) for t in complete}) == 4  # the resumed sampler proposed anew
    for t in complete:  # job directories are numbered by trial (the enqueued ones too); each records its training
        record = json.loads((sweep / str(t.number) / "trial.json").read_text())
        assert record["objective"] == pytest.approx(t.value) and record["seeds"] == [100]
        assert record["trial"] == t.number
    assert "5 trials (4 complete, 1 failed)" in (sweep / "study.md").read_text()


@pytest.mark.slow
def test_a_pruned_search_reports_as_it_trains_and_its_pruner_stops_trials(tmp_path):
    """prune=median's path end to end with a pruner that must prune (a threshold above any tiny
    training's return): each trial reports its first evaluation and ends PRUNED, its job recording why,
    in a journal file storage."""
    journal, sweep = tmp_path / "sac.journal", tmp_path / "sweep"
    pruner = "hydra.sweeper.pruner={_target_:optuna.pruners.ThresholdPruner,lower:1000}"
    done = _search(journal, sweep, "hydra.sweeper.n_trials=2", "search.updates=12", pruner)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Error executing job" not in done.stdout + done.stderr  # pruned is an outcome, not an error
    study = optuna.load_study(study_name="sac_mariner_line", storage=open_storage(str(journal)))
    for t in study.get_trials():
        assert t.state == TrialState.PRUNED and len(t.intermediate_values) == 1
        (step,) = t.intermediate_values
        record = json.loads((sweep / str(t.number) / "trial.json").read_text())
        assert record["pruned"].startswith(f"seed 100: trial {t.number} pruned at step {step}")
    assert "2 pruned" in (sweep / "study.md").read_text()


def test_a_trial_reports_the_mean_over_its_seeds_so_far_at_its_updates_so_far(tmp_path):
    reports = []

    class Reporter:
        def report(self, step, value):
            reports.append((step, value))

    cfg = to_config(_search_cfg([*TINY_SEARCH, "search.seeds=[100,101]", "search.updates=6"], hydra=False))
    objective = run_trial(cfg, tmp_path, Reporter())
    record = json.loads((tmp_path / "trial.json").read_text())
    per_seed = training_config(cfg, 100, reporting=True).train
    assert per_seed.eval_interval == 1  # search.report_interval
    rows = {}
    for seed in (100, 101):
        with (tmp_path / f"seed{seed}" / "metrics.csv").open() as f:
            rows[seed] = [r for r in csv.DictReader(f) if r["kind"] == "eval"]
    first = [(int(r["updates"]), float(r["return"])) for r in rows[100]]
    second = [(6 + int(r["updates"]), (record["returns"][0] + float(r["return"])) / 2) for r in rows[101]]
    assert [step for step, _ in reports] == [step for step, _ in first + second]
    assert [value for _, value in reports] == pytest.approx([value for _, value in first + second])
    assert reports[-1][1] == pytest.approx(objective)  # the last report is the trial's objective


def test_bad_pruners_storages_and_study_settings_are_refused_before_any_trial(tmp_path):
    cfg = _search_cfg(["prune=median", "hydra.sweeper.pruner.n_startup_trials=-1"])
    with pytest.raises(ValueError, match=r"hydra.sweeper.pruner=.*n_startup_trials.*-1.* is refused"):
        make_pruner(cfg.hydra.sweeper.pruner, SearchObjective.final_return)
    with pytest.raises(ValueError, match=r"hydra.sweeper.pruner: pruning .* search.objective=time_to_los"):
        make_pruner(_search_cfg(["prune=median"]).hydra.sweeper.pruner, SearchObjective.time_to_los)
    # /proc takes no new files, even for root: a read-only disk
    with pytest.raises(ValueError, match=r"hydra.sweeper.storage=/proc/vessel_env/s.journal: can't be opened"):
        open_storage("/proc/vessel_env/s.journal")
    with pytest.raises(ValueError, match=r"hydra.sweeper.storage=nosuchdb://x: can't be opened"):
        open_storage("nosuchdb://x")
    # a worker whose settings differ from the study's: refused by key, the study's record kept
    study = optuna.create_study(study_name="s", direction="maximize")

    def settings(*overrides):
        cfg = _search_cfg(list(overrides))
        params = [f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()]
        distributions, fixed = parse_search_space(params)
        return study_settings(cfg, distributions, fixed, "maximize", cfg.hydra.sweeper.pruner)

    check_study_settings(study, settings())
    check_study_settings(study, settings("train.num_threads=2", "logger.rerun=true"))  # how it runs: accepted
    with pytest.raises(ValueError, match=r"study_name=s was started with other settings: agent.gamma: 0.99 there, 0.9"):
        check_study_settings(study, settings("agent.gamma=0.9"))
    with pytest.raises(ValueError, match=r"hydra.sweeper.pruner: null there"):
        check_study_settings(study, settings("prune=median"))
    assert study.user_attrs["settings"]["agent.gamma"] == 0.99
    # a study recorded before an option existed ran that option's default: accepted at it, not at another
    older = optuna.create_study(study_name="older", direction="maximize")
    recorded = json.loads(json.dumps(settings(), default=str))  # as check_study_settings records them
    older.set_user_attr("settings", {k: v for k, v in recorded.items() if not k.startswith("wind.")})
    check_study_settings(older, settings(), defaults=default_settings())
    with pytest.raises(ValueError, match=r"wind.kind: \"none\" there, \"constant\" here"):
        check_study_settings(older, settings("wind=constant"), defaults=default_settings())


def test_the_sweep_refuses_a_bad_pruner_before_any_trial(tmp_path):
    done = _search(tmp_path / "s.journal", tmp_path / "s", "prune=median", "hydra.sweeper.pruner.n_warmup_steps=-5")
    assert done.returncode != 0 and "hydra.sweeper.pruner=" in done.stderr and "n_warmup_steps" in done.stderr
    assert not (tmp_path / "s.journal").exists() and not (tmp_path / "s").exists()


@pytest.mark.slow
def test_a_time_to_los_search_minimises_the_seconds_each_trial_records(tmp_path):
    """objective=time_to_los end to end: its own minimised study, one training per seed that stops at
    its first evaluation above LOS, and the trial's value the mean of `seed_score` over what the
    trainings recorded (at 4 updates no seed gets above LOS: censored at twice its training's seconds)."""
    db, sweep = tmp_path / "studies.db", tmp_path / "sweep"
    cmd = [sys.executable, "pipelines/search.py", "-m", *TINY_SEARCH, "objective=time_to_los"]
    cmd += [f"hydra.sweeper.storage=sqlite:///{db}", f"hydra.sweep.dir={sweep}", "hydra.sweeper.n_trials=2"]
    cmd += ["hydra.launcher.n_jobs=1"]  # its trials in the search's process: the pruned search has the workers
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    study = optuna.load_study(study_name="sac_mariner_line_time", storage=f"sqlite:///{db}")
    assert study.direction == optuna.study.StudyDirection.MINIMIZE
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2
    for t in trials:
        record = json.loads((sweep / str(t.number) / "trial.json").read_text())
        assert record["objective_kind"] == "time_to_los" and record["seeds"] == [100]
        final = {
            "beats_los_wall_time_s": record["beats_los_wall_time_s"][0],
            "wall_time_s": record["wall_time_s"][0],
            "time_split_s": {"compile": record["compile_s"][0]},
        }
        assert t.value == pytest.approx(seed_score(final, SearchObjective.time_to_los)) and t.value > 0
        if final["beats_los_wall_time_s"] < 0:
            assert t.value == pytest.approx(CENSORED_FACTOR * final["wall_time_s"])  # eager: nothing compiled
    assert "objective minimised" in (sweep / "study.md").read_text()


@pytest.mark.parametrize(
    ("agent", "study"),
    [
        ("sac", "sac_mariner_line"),
        ("td3", "td3_mariner_line"),
        ("ddpg", "ddpg_mariner_line_time"),
    ],
)
def test_a_searched_preset_is_the_best_trial_of_its_committed_study(agent, study):
    """agent=sac's and agent=td3's defaults are the best trial of `<algorithm>_mariner_line` in
    docs/learners/studies.db (to 3 significant digits), agent=ddpg's (the default) that of the time study
    `ddpg_mariner_line_time`: a study that finds better settings fails this until the preset follows
    it. TD3's and DDPG's trials also set the OU noise, which their presets set beside the agent node."""
    params = best_params(f"sqlite:///{ROOT / 'docs' / 'learners' / 'studies.db'}", study)
    cfg = to_config(compose_cfg([f"agent={agent}"]))
    assert params and all(key.split(".")[0] in ("agent", "exploration") for key in params)
    for key, value in params.items():
        group, name = key.split(".")
        assert getattr(getattr(cfg, group), name) == pytest.approx(value, rel=5e-3), key
