"""study=disturbances of pipelines/reproduce.py: trained calm or with every disturbance x evaluated on
each condition, beside the tuned guidance (vessel_env.study.robustness)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from test_reproduction import TINY

from vessel_env.study.reproduction import ReproduceConfig, Study, evaluate_study
from vessel_env.study.robustness import (
    DisturbanceStudyConfig,
    condition_env,
    conditions,
    disturbance_variants,
    guidance_controllers,
    ilos_bar,
    seeds_above,
    strongest_guidance,
)
from vessel_env.task.env import OPTIONAL_OBSERVATIONS
from vessel_env.task.sse import SSECompensatedPolicy
from vessel_env.training.config import register_configs
from vessel_env.training.trainer import train

ROOT = Path(__file__).resolve().parents[1]
register_configs()
NO_OPTIONAL = {flag: False for flag, _ in OPTIONAL_OBSERVATIONS}


def test_each_cell_trains_calm_and_with_every_disturbance():
    variants = disturbance_variants(["mariner:line", "tanker:curved"], ["agent=ddpg"])
    assert variants == {
        "mariner_line_calm": ["agent=ddpg", "vessel=mariner", "path=line"],
        "mariner_line_all": ["agent=ddpg", "vessel=mariner", "path=line", "disturbances=all"],
        "tanker_curved_calm": ["agent=ddpg", "vessel=tanker", "path=curved"],
        "tanker_curved_all": ["agent=ddpg", "vessel=tanker", "path=curved", "disturbances=all"],
    }
    study = ReproduceConfig(study="disturbances")
    assert study.study == Study.disturbances and len(study.variants) == 12  # 3 vessels x 2 paths x calm / all
    with pytest.raises(ValueError, match=r"disturbances.cells: 'mariner:zigzag'"):
        DisturbanceStudyConfig(cells=["mariner:zigzag"])
    with pytest.raises(ValueError, match=r"disturbances.episode_length.*-5"):
        DisturbanceStudyConfig(episode_length=-5.0)


def test_every_condition_puts_its_disturbance_on_the_ships():
    cfg = DisturbanceStudyConfig(num_envs=3, compile=False, episode_length=10.0, sub_step=0.5)
    seen = {}
    for name, condition in conditions().items():
        td = condition_env("container:line", condition, NO_OPTIONAL, cfg).reset()
        seen[name] = td
    assert "wind" not in seen["calm"] and "waves" not in seen["calm"]
    assert torch.allclose(seen["wind 20 m/s"]["wind", "V_w_mean"], torch.full((3,), 20.0))
    assert torch.allclose(seen["waves Hs 4 m"]["waves", "Hs"], torch.full((3,), 4.0))
    assert "wind" in seen["all"] and "waves" in seen["all"]
    # the same starts under every condition (the cell's task, drawn with the study's seed)
    for name, td in seen.items():
        assert torch.equal(td["ship", "x"], seen["calm"]["ship", "x"]), name


def test_the_sse_policy_integrates_the_measured_cross_track_error_in_a_sea():
    cfg = DisturbanceStudyConfig(num_envs=2, compile=False, episode_length=10.0, sub_step=0.5)
    env = condition_env("mariner:line", conditions()["waves Hs 4 m"], NO_OPTIONAL, cfg)
    td = env.reset()
    td["is_init"][:] = False
    td["measured", "y_e"] = td["y_e"] + 3.0  # the wave-frequency motion, as the ship measures it
    policy = SSECompensatedPolicy(lambda t: t.set("action", t["observation"][..., :1] * 0), 0.1, 1e3, 1.0)
    out = policy(td.clone())
    assert torch.allclose(out["sse", "y_ss"], 0.1 * 1.0 * (td["y_e"] + 3.0))


@pytest.mark.slow
def test_the_study_reports_every_controller_on_every_condition(tmp_path):
    runs = {}
    for on, extra in (("calm", []), ("all", ["disturbances=all", "guidance.disturbances=calm"])):
        for seed in (0, 1):
            with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
                cfg = compose(config_name="config", overrides=[*TINY, *extra, f"train.seed={seed}"])
            train(cfg, output_dir=tmp_path / "train" / f"mariner_line_{on}" / f"seed_{seed}")
            runs[f"mariner_line_{on}", seed] = tmp_path / "train" / f"mariner_line_{on}" / f"seed_{seed}"
    # an earlier record: its mariner:line is replaced by this run's evaluation, its container:line kept
    committed = json.loads((ROOT / "docs" / "reproduction" / "disturbances" / "metrics.json").read_text())
    earlier = {"mariner:line": {"stale": True}, "container:line": committed["cells"]["container:line"]}
    (tmp_path / "earlier.json").write_text(json.dumps({"conditions": committed["conditions"], "cells": earlier}))
    study = ReproduceConfig(
        study="disturbances",
        seeds=[0, 1],
        disturbances=DisturbanceStudyConfig(
            cells=["mariner:line"],
            num_envs=2,
            compile=False,
            episode_length=6.0,
            sub_step=0.5,
            merge=str(tmp_path / "earlier.json"),
        ),
    )
    report = evaluate_study(study, runs, tmp_path / "out", []).read_text()
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    names = list(conditions())
    assert metrics["conditions"] == names
    assert list(metrics["cells"]) == ["mariner:line", "container:line"]
    assert metrics["cells"]["container:line"] == earlier["container:line"]
    assert "stale" not in metrics["cells"]["mariner:line"] and "The cells container:line were measured" in report
    rows = metrics["cells"]["mariner:line"]["controllers"]
    assert set(rows) == {
        *guidance_controllers("mariner:line"),
        "DRL, trained in calm water",
        "DRL, trained with all",
        "DRL, trained with all + SSE",
    }
    for name, by_condition in rows.items():
        assert list(by_condition) == names, name
        n = 1 if name.endswith("tuned") or "tuned under" in name else 2
        assert all(len(by_condition[c]["per_seed"]) == n for c in names), name
    # the disturbances act: the tuned LOS's ships move otherwise in a 20 m/s wind than in calm water
    los = rows["LOS, tuned"]
    assert los["wind 20 m/s"]["return"]["mean"] != los["calm"]["return"]["mean"] or (
        los["wind 20 m/s"]["steady_abs_y_e"]["mean"] != los["calm"]["steady_abs_y_e"]["mean"]
    )
    lost = metrics["cells"]["mariner:line"]["lost_ilos_kept"]["DRL, trained in calm water"]["all"]
    assert lost["ilos"] == "ILOS, tuned" and len(lost["per_seed"]) == 2
    above = seeds_above(metrics["cells"]["mariner:line"], "DRL, trained with all", "ILOS, tuned")
    assert above is not None and above[1] == 2
    cell = metrics["cells"]["mariner:line"]
    assert cell["rows"]["DRL, trained with all + SSE"] == {"kind": "drl", "trained": "all", "sse": True}
    assert ilos_bar(cell, "DRL, trained in calm water") == "ILOS, tuned"
    assert ilos_bar(cell, "DRL, trained with all") == "ILOS, tuned under all"
    assert "### seeds ending above the bar" in report
    for name in names:
        assert name in report
    assert "DRL, trained with all + SSE" in report and (tmp_path / "out" / "disturbances.png").stat().st_size > 5000


def test_the_bars_are_found_from_what_each_row_is_not_from_its_label():
    row = lambda mean: {"return": {"mean": mean}}  # noqa: E731
    result = {
        "rows": {
            "A": {"kind": "guidance", "controller": "los", "tuned": "all"},
            "B": {"kind": "guidance", "controller": "ilos", "tuned": "calm"},
            "C": {"kind": "guidance", "controller": "ilos", "tuned": "all"},
            "D": {"kind": "drl", "trained": "all", "sse": False},
            "E": {"kind": "drl", "trained": "calm", "sse": False},
        },
        "controllers": {
            "A": {"calm": row(800.0), "all": row(700.0)},
            "B": {"calm": row(790.0), "all": row(710.0)},
            "C": {"calm": row(780.0), "all": row(705.0)},
            "D": {"all": {**row(720.0), "per_seed": [{"return": 715.0}, {"return": 700.0}, {"return": 708.0}]}},
        },
    }
    assert ilos_bar(result, "D") == "C" and ilos_bar(result, "E") == "B" and ilos_bar(result, "A") is None
    assert strongest_guidance(result, "calm") == "A" and strongest_guidance(result, "all") == "B"
    assert seeds_above(result, "D", "C") == (2, 3) and seeds_above(result, "D", "B") == (1, 3)


def test_a_report_grows_from_an_earlier_runs_metrics(tmp_path, monkeypatch):
    """disturbances.merge: the committed study's cells are reported beside this run's (here none), and a
    file that is not the study's metrics, or holds other conditions, is refused naming the key."""
    from vessel_env.study import report as report_module
    from vessel_env.study.robustness import disturbance_study

    committed = ROOT / "docs" / "reproduction" / "disturbances" / "metrics.json"
    stored = json.loads(committed.read_text())["cells"]
    cfg = DisturbanceStudyConfig(merge=str(committed))
    plotted = []  # the figure itself is drawn by the study's test above
    monkeypatch.setattr(
        report_module, "plot_disturbances", lambda results, *a: plotted.append(results) or Path("f.png")
    )
    report = disturbance_study(cfg, {}, tmp_path / "out").read_text()
    assert plotted == [stored]
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["cells"] == stored and stored
    assert "were measured by an earlier run" in report
    for cell in stored:
        assert f"## {cell}" in report
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"conditions": ["calm"], "cells": {}}))
    with pytest.raises(ValueError, match=r"disturbances.merge: .*other.json.*conditions \['calm'\]"):
        DisturbanceStudyConfig(merge=str(other))
    fewer = tmp_path / "fewer.json"
    fewer.write_text(json.dumps({**json.loads(committed.read_text()), "evaluation": {"num_envs": 4, "seed": 2018}}))
    with pytest.raises(ValueError, match=r"disturbances.merge: .*fewer.json.*disturbances.num_envs=4"):
        DisturbanceStudyConfig(merge=str(fewer))
    with pytest.raises(ValueError, match=r"disturbances.merge: cannot read .*missing.json"):
        DisturbanceStudyConfig(merge=str(tmp_path / "missing.json"))
