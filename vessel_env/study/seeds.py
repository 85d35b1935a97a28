"""A multirun over `train.seed` summarised per setting: mean and 95 % bootstrap CI over seeds, and
whether DRL beats LOS by the project's rule (`vessel_env.study.stats.RULE`).

    python pipelines/train.py -m vessel=container,tanker path=line,curved train.seed=0,1,2
    python -m vessel_env.study.seeds <sweep dir> [--out DIR]
    python -m vessel_env.study.seeds docs/vessels/seeds.json --against-guidance   # the tuned LOS as the bar

Writes seeds.md (one row per setting) and seeds.json (the per-seed values behind every interval).
LOS is deterministic and evaluated on the same starts for every seed (eval.seed), so it is a point.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from omegaconf import OmegaConf

from vessel_env.study.stats import RULE, compare, mean_ci

METRICS = ("return", "steady_abs_y_e", "mean_abs_delta_dot", "beats_los_wall_time_s", "wall_time_s")


def _overrides(job: Path) -> dict[str, str]:
    items = OmegaConf.to_container(OmegaConf.load(job / ".hydra" / "overrides.yaml"))
    return dict(item.split("=", 1) for item in items if "=" in item)


def seed_table(sweep_dir: Path, out_dir: Path | None = None) -> list[dict]:
    """Group the sweep's finished jobs by their overrides other than train.seed; one row per group."""
    out_dir = sweep_dir if out_dir is None else out_dir
    jobs = {path.parent: _overrides(path.parent) for path in sorted(sweep_dir.glob("*/final_metrics.json"))}
    keys = {k for o in jobs.values() for k in o} - {"train.seed"}
    varying = sorted(k for k in keys if len({o.get(k) for o in jobs.values()}) > 1)
    shared = sorted(f"{k}={v}" for k, v in next(iter(jobs.values()), {}).items() if k in keys - set(varying))
    groups: dict[tuple, list[dict]] = {}
    for job, overrides in jobs.items():
        setting = tuple((k, overrides.get(k, "")) for k in varying)
        seed = int(overrides.get("train.seed", 0))
        groups.setdefault(setting, []).append({"seed": seed} | json.loads((job / "final_metrics.json").read_text()))
    rows = []
    for setting, runs in groups.items():
        runs.sort(key=lambda r: r["seed"])
        row = {"setting": " ".join(f"{k}={v}" for k, v in setting) or "(defaults)", "seeds": [r["seed"] for r in runs]}
        for key in METRICS:
            row[key] = mean_ci([float(r.get(key) if r.get(key) is not None else float("nan")) for r in runs])
        los = sorted({round(float(r["los_return"]), 6) for r in runs})
        row["los_return"] = los[0] if len(los) == 1 else float("nan")
        point = {"mean": row["los_return"], "lo": row["los_return"], "hi": row["los_return"]}
        row["beats_los"] = compare(row["return"], point, "above")
        row["seeds_beating_los"] = sum(float(r["return"]) > row["los_return"] for r in runs)
        # where the bar was the tuned LOS, the paper's (3 ship lengths) on the same starts
        paper = sorted({round(float(r["los_paper_return"]), 6) for r in runs if r.get("los_paper_return") is not None})
        row["los_paper_return"] = paper[0] if len(paper) == 1 else float("nan")
        if paper:
            point = {"mean": row["los_paper_return"], "lo": row["los_paper_return"], "hi": row["los_paper_return"]}
            row["beats_los_paper"] = compare(row["return"], point, "above")
            row["seeds_beating_los_paper"] = sum(float(r["return"]) > row["los_paper_return"] for r in runs)
        rows.append(row)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "seeds.json").write_text(json.dumps(rows, indent=2))
    lines = [
        f"# {sweep_dir.name}: per setting over seeds",
        "",
        f"Overrides of every job: {' '.join(shared) or 'none'}.",
        "",
        "Mean [95 % bootstrap CI] over the seeds listed; LOS on the same evaluation starts (a point). Rule: "
        + RULE
        + ".",
        "",
        "| setting | seeds | DRL return | LOS return (the run's bar) | DRL above LOS | seeds above LOS "
        "| the paper's LOS (3 L) | DRL above it | seeds above it | settled abs(y_e) (m) "
        "| rudder rate (deg/s) | wall time (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def paper_cells(r: dict) -> str:
        if "beats_los_paper" not in r:
            return "— | — | —"
        return (
            f"{r['los_paper_return']:.1f} | {r['beats_los_paper']} | {r['seeds_beating_los_paper']}/{len(r['seeds'])}"
        )

    def ci(x: dict, digits: int = 1) -> str:
        return f"{x['mean']:.{digits}f} [{x['lo']:.{digits}f}, {x['hi']:.{digits}f}]"

    for r in rows:
        lines.append(
            f"| {r['setting']} | {len(r['seeds'])} | {ci(r['return'])} | {r['los_return']:.1f} | {r['beats_los']} "
            f"| {r['seeds_beating_los']}/{len(r['seeds'])} | {paper_cells(r)} | {ci(r['steady_abs_y_e'], 2)} "
            f"| {ci(r['mean_abs_delta_dot'], 3)} | {ci(r['wall_time_s'], 0)} |"
        )
    (out_dir / "seeds.md").write_text("\n".join(lines) + "\n")
    return rows


def _setting_config(setting: str, overrides: tuple[str, ...] = ()):
    """The training config of a seeds row's setting: conf/config.yaml with the row's overrides."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from vessel_env.training.config import register_configs, to_config

    register_configs()
    conf = Path(__file__).resolve().parents[2] / "conf"
    overrides = [*setting.split(), *overrides]
    if GlobalHydra.instance().is_initialized():  # inside a pipeline's @hydra.main, whose search path is conf/
        return to_config(compose(config_name="config", overrides=overrides))
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return to_config(compose(config_name="config", overrides=overrides))


def against_guidance(seeds_json: Path, out_dir: Path, overrides: tuple[str, ...] = ()) -> list[dict]:
    """Re-decide a committed seeds table's DRL returns against the tuned LOS and the paper's LOS, both run
    now on the same evaluation starts as the trainings' bar (the training's eval env and seed). The paper's
    LOS must reproduce the bar recorded in the table (else the starts differ and nothing is decided)."""
    from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, path_key
    from vessel_env.task.rollout import episode_metrics, run_episode
    from vessel_env.training.builders import make_env

    rows = json.loads(seeds_json.read_text())
    out = []
    for row in rows:
        cfg = _setting_config(row["setting"], overrides)
        env = make_env(cfg, num_envs=cfg.eval.num_envs, seed=cfg.eval.seed)
        bars = {}
        for kind in GuidanceKind:
            los = GuidanceConfig(kind=kind).policy(cfg.vessel.name.value, path_key(cfg.env.path), 1.0)
            bars[kind.value] = episode_metrics(run_episode(env, los, seed=cfg.eval.seed))["return"]
        if abs(bars["paper"] - row["los_return"]) > 1e-3:
            raise ValueError(
                f"{row['setting']}: the paper's LOS scores {bars['paper']} now, {row['los_return']} in {seeds_json}: "
                "not the same evaluation starts"
            )
        drl = row["return"]
        entry = {"setting": row["setting"], "seeds": row["seeds"], "return": drl}
        for kind, value in bars.items():
            point = {"mean": value, "lo": value, "hi": value}
            entry[kind] = {
                "los_return": value,
                "beats_los": compare(drl, point, "above"),
                "seeds_beating_los": sum(float(v) > value for v in drl["values"]),
            }
        out.append(entry)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "against_tuned_los.json").write_text(json.dumps(out, indent=2))
    lines = [
        f"# {seeds_json.parent.name}: the trained seeds against the tuned LOS and the paper's",
        "",
        f"DRL returns as committed in `{seeds_json.name}` (mean [95 % bootstrap CI] over the seeds listed); the "
        "tuned LOS (`guidance=tuned`, docs/baselines.md) and the paper's LOS (3 ship lengths) run on the same "
        "evaluation starts (the paper's reproduces the recorded bar exactly). Rule: " + RULE + ".",
        "",
        "| setting | seeds | DRL return | tuned LOS | DRL above it | seeds above it | paper's LOS | DRL above it "
        "| seeds above it |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in out:
        d, t, p = e["return"], e["tuned"], e["paper"]
        n = len(e["seeds"])
        lines.append(
            f"| {e['setting']} | {n} | {d['mean']:.1f} [{d['lo']:.1f}, {d['hi']:.1f}] | {t['los_return']:.1f} | "
            f"{t['beats_los']} | {t['seeds_beating_los']}/{n} | {p['los_return']:.1f} | {p['beats_los']} | "
            f"{p['seeds_beating_los']}/{n} |"
        )
    (out_dir / "against_tuned_los.md").write_text("\n".join(lines) + "\n")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep_dir", type=Path, help="a multirun directory, or with --against-guidance a seeds.json")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument(
        "--against-guidance",
        action="store_true",
        help="re-decide a seeds.json's DRL returns against the tuned and the paper's LOS on the same starts",
    )
    args = parser.parse_args()
    if args.against_guidance:
        against_guidance(args.sweep_dir, args.out or args.sweep_dir.parent)
        print(f"wrote {(args.out or args.sweep_dir.parent) / 'against_tuned_los.md'}")
        return
    seed_table(args.sweep_dir, args.out)
    print(f"wrote {(args.out or args.sweep_dir) / 'seeds.md'}")


if __name__ == "__main__":
    main()
