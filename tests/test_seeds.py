"""The per-setting seed summary of a multirun (mean, CI, DRL vs LOS)."""

from __future__ import annotations

import json

import pytest
import yaml

from vessel_env.study.seeds import seed_table


def _job(root, n, overrides, final):
    job = root / str(n)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (job / "final_metrics.json").write_text(json.dumps(final))


def test_seeds_group_by_setting_and_decide_against_los(tmp_path):
    base = {"steady_abs_y_e": 1.0, "mean_abs_delta_dot": 0.1, "beats_los_wall_time_s": None, "wall_time_s": 100.0}
    for n, (vessel, seed, ret) in enumerate(
        [("tanker", 0, 300.0), ("tanker", 1, 320.0), ("container", 0, 700.0), ("container", 1, 720.0)]
    ):
        _job(tmp_path, n, [f"vessel={vessel}", f"train.seed={seed}"], base | {"return": ret, "los_return": 450.0})
    rows = {r["setting"]: r for r in seed_table(tmp_path)}
    assert set(rows) == {"vessel=tanker", "vessel=container"}
    assert rows["vessel=container"]["return"]["mean"] == pytest.approx(710.0)
    assert rows["vessel=container"]["beats_los"] == "holds"
    assert rows["vessel=tanker"]["beats_los"] == "does not hold"
    assert rows["vessel=tanker"]["seeds_beating_los"] == 0 and rows["vessel=tanker"]["seeds"] == [0, 1]
    assert (
        "| vessel=container | 2 | 710.0 [700.0, 720.0] | 450.0 | holds | 2/2 |" in (tmp_path / "seeds.md").read_text()
    )
    saved = json.loads((tmp_path / "seeds.json").read_text())
    assert saved[0]["return"]["values"]  # the per-seed values behind every interval


def test_a_tuned_bar_is_shown_beside_the_papers_los(tmp_path):
    base = {"steady_abs_y_e": 1.0, "mean_abs_delta_dot": 0.1, "beats_los_wall_time_s": None, "wall_time_s": 100.0}
    bars = {"return": 0.0, "los_return": 740.0, "los_paper_return": 650.0}
    for n, (seed, ret) in enumerate([(0, 700.0), (1, 720.0)]):
        _job(tmp_path, n, ["vessel=container", f"train.seed={seed}"], base | bars | {"return": ret})
    (row,) = seed_table(tmp_path)
    assert row["beats_los"] == "does not hold" and row["seeds_beating_los"] == 0  # below the tuned bar
    assert row["beats_los_paper"] == "holds" and row["seeds_beating_los_paper"] == 2  # above the paper's
    assert "| 740.0 | does not hold | 0/2 | 650.0 | holds | 2/2 |" in (tmp_path / "seeds.md").read_text()
