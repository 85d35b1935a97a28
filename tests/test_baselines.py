"""The guidance a run compares with (`guidance=paper|tuned`) and the Optuna tuning of LOS / ILOS."""

from __future__ import annotations

import json
import math

import optuna
import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from test_training import CONF, TINY, read_metrics

from vessel_env.study.los_tuning import (
    SearchSpace,
    TuneLOSConfig,
    searched_space,
    tune,
    tuned_table_markdown,
    tuning_env,
    write_tuned,
)
from vessel_env.task import guidance as guidance_module
from vessel_env.task.config import VESSEL_TASKS
from vessel_env.task.guidance import (
    PAPER_GUIDANCE,
    GuidanceConfig,
    GuidanceKind,
    LOSAutopilot,
    LOSConfig,
    los_policy,
    tuned_guidance,
)
from vessel_env.training.config import register_configs, to_config
from vessel_env.training.trainer import train

VESSEL_PATHS = [(v, p) for v in ("mariner", "container", "tanker") for p in ("line", "curved")]


def _compose(overrides):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def test_paper_guidance_is_the_los_the_project_always_ran():
    """guidance=paper is 3 ship lengths with SIMmariner's pole placement: los_policy's LOS and ILOS."""
    for vessel in ("mariner", "container", "tanker"):
        for controller, kappa in (("los", 0.0), ("ilos", 1.0)):
            ours = GuidanceConfig(kind=GuidanceKind.paper).los_config(vessel, "line", controller)
            assert ours == los_policy(kappa=kappa, vessel=vessel).cfg


@pytest.mark.parametrize(("vessel", "path"), VESSEL_PATHS)
def test_every_vessel_and_path_has_a_tuned_los_and_ilos_from_a_finished_study(vessel, path):
    table = tuned_guidance()
    for controller in ("los", "ilos"):
        entry = table[vessel][path][controller]
        assert entry["trials"] >= 40 and entry["tuning_seed"] != 2018  # not the training's evaluation seed
        for key in ("lookahead_lengths", "omega_n", "zeta", "kappa"):
            if controller == "los" and key == "kappa":
                assert entry[key] == 0.0
                continue
            low, high = entry["space"][key]
            assert low <= entry[key] <= high, (controller, key)
        # tuned on the vessel's own task (start distribution, corridor, episode length)
        assert entry.get("task", VESSEL_TASKS["mariner"].env_values()) == VESSEL_TASKS[vessel].env_values()
        assert entry["episode_length_s"] == VESSEL_TASKS[vessel].episode_length
        # the tuned controller is at least as good as the paper's on the tuning episodes it was chosen on
        assert entry["objective"] >= entry["paper"]["objective"] - 1e-6
        cfg = GuidanceConfig().los_config(vessel, path, controller)
        assert math.isclose(cfg.lookahead, entry["lookahead_lengths"] * guidance_module.VESSELS[vessel].length)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"lookahead_lengths": 0.0}, r"guidance\.lookahead_lengths must be finite and > 0, got 0\.0"),
        ({"lookahead_lengths": -3.0}, r"guidance\.lookahead_lengths"),
        ({"omega_n": -0.05}, r"guidance\.omega_n must be finite and > 0"),
        ({"zeta": 0.0}, r"guidance\.zeta"),
        ({"ilos_kappa": -1.0}, r"guidance\.ilos_kappa must be finite and >= 0, got -1\.0"),
        ({"omega_n": math.nan}, r"guidance\.omega_n"),
        ({"preview_lengths": -1.0}, r"guidance\.preview_lengths must be finite and > 0, got -1\.0"),
        ({"kind": "best"}, r"guidance\.kind must be one of \['paper', 'tuned'\], got 'best'"),
    ],
)
def test_guidance_outside_its_physical_range_is_refused_by_name(values, match):
    with pytest.raises(ValueError, match=match):
        GuidanceConfig(**values)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"lookahead": 0.0}, r"los\.lookahead must be > 0"),
        ({"omega_n": -0.1}, r"los\.omega_n must be > 0"),
        ({"zeta": -1.0}, r"los\.zeta must be > 0"),
        ({"kappa": -0.5}, r"los\.kappa must be >= 0, got -0\.5"),
        ({"nomoto_T": math.inf}, r"los\.nomoto_T must be finite"),
        ({"omega_n": 0.001, "zeta": 1.0}, r"negative"),  # 2 zeta omega_n < 1/T: a negative derivative time
        ({"preview": -100.0}, r"los\.preview must be >= 0 m, got -100\.0"),
        ({"preview": 900.0, "reference_model": True}, r"los\.preview needs the plain heading loop"),
    ],
)
def test_los_gains_outside_their_range_are_refused(values, match):
    with pytest.raises(ValueError, match=match):
        LOSConfig(**values)


def test_a_bad_guidance_override_fails_at_composition_naming_it():
    with pytest.raises(ValueError, match=r"guidance\.omega_n"):
        to_config(_compose([*TINY, "guidance.omega_n=-0.1"]))
    cfg = to_config(_compose([*TINY, "guidance=paper", "guidance.lookahead_lengths=2"]))
    assert cfg.guidance.los_config("mariner", "line").lookahead == pytest.approx(2 * 160.93)


def test_tuned_guidance_without_an_entry_names_the_command_that_makes_it(tmp_path, monkeypatch):
    monkeypatch.setattr(guidance_module, "TUNED_FILE", tmp_path / "none.json")
    with pytest.raises(ValueError, match=r"no tuned LOS for vessel=tanker path=curved.*tune_los\.py vessel=tanker"):
        GuidanceConfig(kind=GuidanceKind.tuned).los_config("tanker", "curved")
    assert GuidanceConfig(kind=GuidanceKind.paper).values("tanker", "curved") == PAPER_GUIDANCE["los"]


@pytest.mark.slow
def test_training_logs_the_tuned_bar_and_the_papers_beside_it(tmp_path):
    final = train(_compose(TINY), tmp_path / "tuned")
    rows = read_metrics(tmp_path / "tuned")
    kinds = [r["kind"] for r in rows]
    assert kinds.count("los") == 1 and kinds.count("los_paper") == 1 and kinds.count("los_preview") == 0
    # the bar is the stronger of the two on the same starts
    assert final["los_return"] == max(float(r["return"]) for r in rows if r["kind"] in ("los", "los_paper"))
    train(_compose([*TINY, "guidance=paper"]), tmp_path / "paper")
    paper_rows = read_metrics(tmp_path / "paper")
    assert [r["kind"] for r in paper_rows].count("los_paper") == 0
    # the same evaluation starts: the paper-guidance run's bar is the tuned run's los_paper row
    paper_bar = next(r for r in paper_rows if r["kind"] == "los")["return"]
    assert next(r for r in rows if r["kind"] == "los_paper")["return"] == paper_bar
    # and the training itself does not depend on the bar
    train_rows = [r for r in rows if r["kind"] == "train"]
    assert [r["loss_value"] for r in train_rows] == [r["loss_value"] for r in paper_rows if r["kind"] == "train"]
    # an agent that observes the path ahead on a curved path gets the previewing LOS beside LOS
    # (path=curved observes it), and its bar is the stronger of the two
    final = train(_compose([*TINY, "guidance=paper", "path=curved"]), tmp_path / "preview")
    preview_rows = read_metrics(tmp_path / "preview")
    assert [r["kind"] for r in preview_rows].count("los_preview") == 1
    assert final["los_return"] == max(float(r["return"]) for r in preview_rows if r["kind"].startswith("los"))


def _tiny(tmp_path, **values) -> TuneLOSConfig:
    base = dict(ships=2, episode_length=30.0, compile=False, write=False, storage=f"sqlite:///{tmp_path}/s.db")
    return TuneLOSConfig(**{**base, **values})


@pytest.mark.slow
def test_an_interrupted_tuning_resumes_without_repeating_finished_trials(tmp_path):
    first = tune(_tiny(tmp_path, trials=2), tmp_path / "a")
    assert first["trials"] == 2
    storage = f"sqlite:///{tmp_path}/s.db"
    study = optuna.load_study(study_name="los:mariner:line", storage=storage)
    before = [(t.number, t.params, t.value) for t in study.trials]
    second = tune(_tiny(tmp_path, trials=3), tmp_path / "b")
    after = optuna.load_study(study_name="los:mariner:line", storage=storage).trials
    assert second["trials"] == 3 and len(after) == 3  # one trial more, not three
    assert [(t.number, t.params, t.value) for t in after[:2]] == before  # the finished ones untouched
    assert after[2].params != after[0].params  # the resumed sampler does not replay the first suggestion
    # a study started with other settings is not extended with incomparable trials
    with pytest.raises(ValueError, match=r"started with ships=2, not ships=3"):
        tune(_tiny(tmp_path, trials=4, ships=3), tmp_path / "c")
    assert len(optuna.load_study(study_name="los:mariner:line", storage=storage).trials) == 3


@pytest.mark.slow
def test_ilos_tuning_searches_kappa_and_stores_its_entry(tmp_path):
    summary = tune(_tiny(tmp_path, trials=2, controller="ilos", vessel="tanker"), tmp_path / "run")
    assert summary["current"] == "random 0-2 m/s" and summary["kappa"] > 0
    table_file = tmp_path / "tuned.json"
    table_file.write_text(json.dumps({"mariner": {"line": {"los": {"kept": True}}}}))
    write_tuned(summary, table_file)
    table = json.loads(table_file.read_text())
    assert table["mariner"]["line"]["los"] == {"kept": True}  # other entries stay
    assert table["tanker"]["line"]["ilos"]["kappa"] == summary["kappa"]


def test_a_tuning_under_every_disturbance_is_its_own_study_and_entry(tmp_path, monkeypatch):
    """disturbances=all: the tuning ships meet train.py's disturbances=all (a drifting current, gusts, a
    sea); the study and the table's entry ("los@all") are apart from the calm ones, and guidance with
    disturbances=all (which train.py's disturbances=all sets) reads that entry, or names the command."""
    summary = tune(_tiny(tmp_path, trials=1, disturbances="all"), tmp_path / "run")
    assert summary["disturbances"] == "all" and summary["entry"] == "los@all"
    storage = f"sqlite:///{tmp_path}/s.db"
    assert [s.study_name for s in optuna.get_all_study_summaries(storage)] == ["los:mariner:line:all"]
    env = tuning_env(_tiny(tmp_path, disturbances="all")).base_env
    assert env.wavy and env.gusts and env.drifts
    table_file = tmp_path / "tuned.json"
    table_file.write_text(json.dumps({"mariner": {"line": {"los": {"kept": True}}}}))
    write_tuned(summary, table_file)
    monkeypatch.setattr(guidance_module, "TUNED_FILE", table_file)
    table = json.loads(table_file.read_text())
    assert table["mariner"]["line"]["los"] == {"kept": True} and "disturbances" in table["mariner"]["line"]["los@all"]
    disturbed = GuidanceConfig(disturbances="all").values("mariner", "line")
    assert disturbed["lookahead_lengths"] == summary["lookahead_lengths"]
    with pytest.raises(ValueError, match=r"no tuned ILOS .* under disturbances=all.*controller=ilos disturbances=all"):
        GuidanceConfig(disturbances="all").values("mariner", "line", "ilos")
    with pytest.raises(ValueError, match=r"guidance.disturbances must be one of \['calm', 'all'\], got 'rough'"):
        GuidanceConfig(disturbances="rough")


def test_the_tuning_episodes_carry_los_integral_states_from_step_to_step(tmp_path):
    """The tuning ships are behind an InitTracker, as every evaluation env: ILOS's y_int and the heading
    PID's integral start afresh at an episode's start only, so ILOS's gain changes the tuning objective
    (without "is_init" every step was a start: ILOS scored as LOS, whatever its kappa)."""
    from vessel_env.study.los_tuning import score

    cfg = _tiny(tmp_path, controller="ilos", episode_length=120.0)
    env = tuning_env(cfg)
    plain = score(env, GuidanceConfig(kind=GuidanceKind.paper, ilos_kappa=0.0), cfg)["objective"]
    integral = score(env, GuidanceConfig(kind=GuidanceKind.paper, ilos_kappa=1.0), cfg)["objective"]
    assert integral != plain


def test_the_previewing_los_is_los_with_a_preview_distance():
    """controller=plos: the paper's gains with one look-ahead of preview, or its tuned entry; a preview
    given on the command line replaces the entry's; LOS and ILOS have none."""
    paper = GuidanceConfig(kind=GuidanceKind.paper)
    for vessel in ("mariner", "tanker"):
        plos, los = paper.los_config(vessel, "curved", "plos"), paper.los_config(vessel, "curved", "los")
        length = guidance_module.VESSELS[vessel].length
        assert plos.preview == pytest.approx(3 * length) and plos.lookahead == los.lookahead and los.preview == 0
        assert plos.nominal_speed == pytest.approx(guidance_module.steady_speed(vessel))
    given = GuidanceConfig(kind=GuidanceKind.paper, preview_lengths=0.5)
    tanker_length = guidance_module.VESSELS["tanker"].length
    assert given.los_config("tanker", "curved", "plos").preview == pytest.approx(0.5 * tanker_length)
    assert given.los_config("tanker", "curved", "los").preview == 0.0
    for vessel in ("mariner", "container", "tanker"):  # every curved path has a tuned PLOS
        entry = tuned_guidance()[vessel]["curved"]["plos"]
        tuned = GuidanceConfig().los_config(vessel, "curved", "plos")
        length = guidance_module.VESSELS[vessel].length
        assert tuned.preview == pytest.approx(entry["preview_lengths"] * length)
        assert entry["trials"] >= 40 and entry["objective"] >= entry["paper"]["objective"]


@pytest.mark.slow
def test_plos_tuning_searches_the_preview_and_stores_it(tmp_path):
    summary = tune(_tiny(tmp_path, trials=2, controller="plos", path_kind="curved", vessel="tanker"), tmp_path / "run")
    low, high = summary["space"]["preview_lengths"]
    assert low <= summary["preview_lengths"] <= high and summary["current"] == "none"
    los = tune(_tiny(tmp_path, trials=1, path_kind="curved", vessel="tanker"), tmp_path / "los")
    assert "preview_lengths" not in los and "preview_lengths" not in los["space"]


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"space": {"omega_n": [0.2, 0.01]}}, r"space\.omega_n is empty or inverted"),
        ({"space": {"zeta": [1.0, 1.0]}}, r"space\.zeta is empty or inverted"),
        ({"space": {"lookahead_lengths": [0.0, 3.0]}}, r"space\.lookahead_lengths must have a low end > 0"),
        ({"space": {"kappa": [0.1]}}, r"space\.kappa must be \[low, high\]"),
        ({"seed": 2018}, r"seed must differ from the training evaluation's seed 2018"),
        ({"trials": 0}, r"trials must be >= 1"),
        ({"controller": "pid"}, r"controller must be one of \['los', 'ilos', 'plos'\], got 'pid'"),
        ({"controller": "plos"}, r"path_kind must be curved for controller=plos"),
        ({"space": {"preview_lengths": [2.0, 1.0]}}, r"space\.preview_lengths is empty or inverted"),
        ({"space": {"heading_integral": [True, True]}}, r"space\.heading_integral must be a list of distinct booleans"),
        ({"space": {"heading_integral": []}}, r"space\.heading_integral must be a list of distinct booleans"),
    ],
)
def test_a_bad_tuning_setting_is_refused_before_any_trial(values, match):
    with pytest.raises(ValueError, match=match):
        if "space" in values:
            values = {**values, "space": SearchSpace(**values["space"])}
        TuneLOSConfig(**values)


def test_controllers_with_state_refuse_a_tensordict_without_episode_starts():
    """LOS and the SSE wrapper carry integral states from step to step, cleared where "is_init" is set:
    a bare env's TensorDict, which has no "is_init", is refused naming the key, never taken for a start
    at every step (which silently made ILOS a LOS)."""
    from torchrl.envs import InitTracker, TransformedEnv
    from torchrl.envs.utils import step_mdp

    from vessel_env.task.config import EnvConfig
    from vessel_env.task.env import ShipPathEnv
    from vessel_env.task.sse import SSECompensatedPolicy

    env = ShipPathEnv(EnvConfig(num_envs=2), seed=0)
    los = los_policy(kappa=0.5)
    sse = SSECompensatedPolicy(los_policy(), k_i=0.01, limit=50.0, control_interval=1.0)
    for controller, name in ((los, "LOSAutopilot"), (sse, "SSECompensatedPolicy")):
        with pytest.raises(KeyError, match=f"{name} needs 'is_init'"):
            controller(env.reset())
    tracked = TransformedEnv(env, InitTracker())
    nxt = step_mdp(tracked.step(los(tracked.reset())), keep_other=True)
    assert not nxt["is_init"].any()
    carried = los(nxt.clone())["los", "y_int"]
    restarted = los(nxt.clone().set("is_init", torch.ones_like(nxt["is_init"])))["los", "y_int"]
    assert (carried != restarted).all()  # the second step integrates on from the first's y_int


def test_the_heading_loop_is_a_pid_or_a_pd_and_the_tuning_chooses_for_los_and_plos(tmp_path):
    """heading_integral=false drops the PID's integral term (T_i infinite: the action does not depend on
    e_int); the tuning searches the choice for LOS and PLOS (ILOS keeps the PID), stores it with the entry,
    and guidance=tuned reads it back (an entry without it has the integral term); by hand it overrides."""
    pid, pd = LOSConfig.for_vessel("mariner"), LOSConfig.for_vessel("mariner", heading_integral=False)
    assert pd.gains[:2] == pid.gains[:2] and pd.gains[2] == math.inf and math.isfinite(pid.gains[2])
    td = TensorDict(
        {"y_e": torch.tensor([30.0]), "gamma_p": torch.zeros(1), "psi_tilde": torch.tensor([0.2])}, batch_size=[1]
    )
    td.set("observation", torch.zeros(1, 6)).set("is_init", torch.zeros(1, 1, dtype=torch.bool))
    actions = {}
    for name, cfg in (("pid", pid), ("pd", pd)):
        for e_int in (0.0, 50.0):
            step = td.clone().set(("los", "e_int"), torch.tensor([e_int])).set(("los", "y_int"), torch.zeros(1))
            actions[name, e_int] = float(LOSAutopilot(cfg, 1.0)(step)["action"])
    assert actions["pd", 0.0] == actions["pd", 50.0] and actions["pid", 0.0] != actions["pid", 50.0]
    los, ilos = _tiny(tmp_path, trials=3), _tiny(tmp_path, controller="ilos")
    assert searched_space(los)["heading_integral"] == [True, False] and "heading_integral" not in searched_space(ilos)
    summary = tune(los, tmp_path / "los")
    stored = optuna.load_study(study_name="los:mariner:line", storage=los.storage).best_trial.params
    assert summary["heading_integral"] == stored["heading_integral"]
    table = tmp_path / "tuned.json"
    write_tuned(summary, table)
    entry = json.loads(table.read_text())["mariner"]["line"]["los"]
    assert entry["heading_integral"] == summary["heading_integral"]
    (row,) = [line for line in tuned_table_markdown(json.loads(table.read_text())).splitlines() if "| LOS |" in line]
    assert f"| {'PID' if entry['heading_integral'] else 'PD'} |" in row
    values = GuidanceConfig().values("mariner", "line", "los")
    assert values["heading_integral"] == tuned_guidance()["mariner"]["line"]["los"].get("heading_integral", True)
    by_hand = GuidanceConfig(heading_integral=False).los_config("mariner", "line", "ilos")
    assert not by_hand.heading_integral and GuidanceConfig().los_config("mariner", "line", "ilos").heading_integral


def test_a_new_study_starts_from_the_committed_values_with_either_heading_loop(tmp_path):
    """A study ends at least where the committed entry scores: its first trials are that entry's values,
    with the PID and with the PD heading loop for LOS (one trial for ILOS, which has no such choice)."""
    summary = tune(_tiny(tmp_path, trials=2), tmp_path / "los")
    trials = optuna.load_study(study_name="los:mariner:line", storage=f"sqlite:///{tmp_path}/s.db").trials
    entry = tuned_guidance()["mariner"]["line"]["los"]
    for trial, loop in zip(trials, (True, False), strict=True):
        assert trial.params == pytest.approx(
            {k: entry[k] for k in ("lookahead_lengths", "omega_n", "zeta")} | {"heading_integral": loop}
        )
    assert summary["objective"] == max(t.value for t in trials)
    ilos = _tiny(tmp_path, controller="ilos")
    from vessel_env.study.los_tuning import warm_start

    (point,) = warm_start(ilos)
    assert point["kappa"] == pytest.approx(tuned_guidance()["mariner"]["line"]["ilos"]["kappa"])
