"""The per-setting seed summary of a multirun (mean, CI, DRL vs LOS)."""

from __future__ import annotations

import json

import pytest
import yaml

from vessel_env.study.seeds import seed_table
from vessel_env.study.stats import mean_ci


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


@pytest.mark.slow
def test_committed_seeds_are_redecided_against_the_tuned_los_on_the_same_starts(tmp_path):
    from vessel_env.study.seeds import against_guidance

    short = ("env.episode_length=30", "eval.num_envs=2", "env.compile=false")
    row = {"setting": "path=line vessel=container", "seeds": [0, 1], "return": mean_ci([20.0, 25.0])}
    table = tmp_path / "seeds.json"
    table.write_text(json.dumps([row | {"los_return": 123.0}]))
    with pytest.raises(ValueError, match="not the same evaluation starts"):
        against_guidance(table, tmp_path, short)
    # with the bar the paper's LOS scores on those starts, both LOS are run and the seeds decided
    from vessel_env.task.guidance import los_policy
    from vessel_env.task.rollout import episode_metrics, run_episode
    from vessel_env.training.builders import make_env

    cfg = _compose_setting(short)
    env = make_env(cfg, num_envs=2, seed=cfg.eval.seed)
    bar = episode_metrics(run_episode(env, los_policy(vessel="container"), seed=cfg.eval.seed))["return"]
    table.write_text(json.dumps([row | {"los_return": bar}]))
    (entry,) = against_guidance(table, tmp_path, short)
    assert entry["paper"]["los_return"] == pytest.approx(bar)
    assert entry["tuned"]["seeds_beating_los"] == sum(v > entry["tuned"]["los_return"] for v in (20.0, 25.0))
    assert "| path=line vessel=container | 2 |" in (tmp_path / "against_tuned_los.md").read_text()


def _compose_setting(extra):
    from test_training import compose_cfg

    from vessel_env.training.config import to_config

    return to_config(compose_cfg(["vessel=container", "path=line", *extra]))


def test_the_learner_benchmark_decides_finished_runs_again_against_the_bar_as_it_is_now():
    """benchmarks/learners.py --bars-now: the bar is the highest of the bar's controllers now, the first
    evaluation above it is found again, the bar the run logged is kept; a paper's LOS that scores other
    than it did (other starts) is refused."""
    import runpy
    from pathlib import Path

    rebar = runpy.run_path(str(Path(__file__).resolve().parents[1] / "benchmarks" / "learners.py"))["rebar"]
    evals = [
        {"updates": 1000 * k, "wall_time_s": 10.0 * k, "return": r} for k, r in ((1, 95.0), (2, 105.0), (3, 115.0))
    ]
    run = {"seed": 0, "los": 100.0, "los_paper": 90.0, "los_tuned": 100.0, "los_preview": None, "evals": evals}
    run |= {"beats_los_updates": 2000, "beats_los_wall_s": 20.0}
    now = rebar(run, {"los": 110.0, "los_paper": 90.0}, "cell")
    assert (now["los"], now["los_logged"], now["los_tuned"]) == (110.0, 100.0, 110.0)
    assert (now["beats_los_updates"], now["beats_los_wall_s"]) == (3000, 30.0)
    again = rebar(now, {"los": 120.0, "los_paper": 90.0, "los_preview": 100.0}, "cell")
    assert again["los_logged"] == 100.0 and again["beats_los_updates"] is None and again["los_preview"] == 100.0
    with pytest.raises(ValueError, match=r"cell: the paper's LOS scores 91.0000 now, 90.0000 in the run"):
        rebar(run, {"los": 110.0, "los_paper": 91.0}, "cell")
