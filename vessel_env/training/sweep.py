"""Hydra callback that leaves a summary (CSV, markdown and a plot) at the end of a multirun.

One row per finished job, in job order (0, 1, 2, ..., 10, not as strings): one column per swept
key (the overrides that differ between jobs, each its own column), then the final evaluation,
the best evaluation, LOS's return on the same scenarios, when LOS was beaten and the wall time.
Overrides shared by every job are listed above the table.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

SUMMARY_METRICS = (
    "return",
    "best_return",
    "los_return",
    "beats_los_wall_time_s",
    "rms_y_e",
    "steady_abs_y_e",
    "mean_abs_delta_dot",
    "wall_time_s",
)


def _overrides(job_dir: Path) -> dict[str, str]:
    path = job_dir / ".hydra" / "overrides.yaml"
    items = OmegaConf.to_container(OmegaConf.load(path)) if path.exists() else []
    return dict(item.split("=", 1) if "=" in item else (item, "") for item in items)


def _job_number(job_dir: Path) -> tuple:
    return (0, int(job_dir.name)) if job_dir.name.isdigit() else (1, job_dir.name)


def summarize_sweep(sweep_dir: Path) -> list[dict]:
    """One row per finished job under `sweep_dir`; writes summary.csv, summary.md and summary.png."""
    jobs = sorted((p.parent for p in sweep_dir.glob("*/final_metrics.json")), key=_job_number)
    overrides = {job: _overrides(job) for job in jobs}
    keys = list(dict.fromkeys(k for o in overrides.values() for k in o))
    swept = [k for k in keys if len({o.get(k) for o in overrides.values()}) > 1]
    shared = [f"{k}={v}" for k, v in (overrides[jobs[0]] if jobs else {}).items() if k not in swept]
    rows = []
    for job in jobs:
        final = json.loads((job / "final_metrics.json").read_text())
        rows.append(
            {"job": job.name}
            | {k: overrides[job].get(k, "") for k in swept}
            | {k: final.get(k) for k in SUMMARY_METRICS}
        )
    if not rows:
        return rows
    fields = list(rows[0])
    with (sweep_dir / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    lines = [f"Overrides of every job: {' '.join(shared) or 'none'}", ""]
    if any(k.startswith("reward") for k in swept):
        lines += [
            "Note: the jobs train and evaluate under different reward settings, so their returns are not "
            "comparable across rows (compare within one reward setting, or the cross-track metrics).",
            "",
        ]
    lines += ["| " + " | ".join(fields) + " |"]
    lines.append("|" + "---|" * len(fields))
    for row in rows:
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values()]
        lines.append("| " + " | ".join(cells) + " |")
    (sweep_dir / "summary.md").write_text("\n".join(lines) + "\n")
    _plot(rows, swept, sweep_dir / "summary.png")
    return rows


def _value(v: str):
    try:
        return float(v)
    except ValueError:
        return v


def _plot(rows: list[dict], swept: list[str], path: Path) -> None:
    """The final evaluation return against the swept settings, LOS as a line; `train.seed`, when
    swept, makes repetitions (mean over seeds, seeds as a band). One swept key: a line over its
    values; two: a heatmap of the mean; otherwise one bar per job."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    keys = [k for k in swept if k != "train.seed"]
    los = next((r["los_return"] for r in rows if r["los_return"] is not None), None)
    groups: dict[tuple, list[float]] = {}
    for r in rows:
        groups.setdefault(tuple(_value(r[k]) for k in keys), []).append(float(r["return"] or 0.0))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if len(keys) == 1:
        settings = sorted(groups, key=lambda g: (isinstance(g[0], str), g[0]))
        x = [g[0] for g in settings] if all(not isinstance(g[0], str) for g in settings) else list(range(len(settings)))
        mean = np.array([np.mean(groups[g]) for g in settings])
        lo, hi = (np.array([f(groups[g]) for g in settings]) for f in (np.min, np.max))
        ax.plot(
            x,
            mean,
            "o-",
            label="final evaluation" + (" (mean over seeds, band: min-max)" if "train.seed" in swept else ""),
        )
        ax.fill_between(x, lo, hi, alpha=0.2)
        if isinstance(settings[0][0], str):
            ax.set_xticks(x, [str(g[0]) for g in settings])
        ax.set(xlabel=keys[0])
    elif len(keys) == 2:
        xs = sorted({g[0] for g in groups}, key=str)
        ys = sorted({g[1] for g in groups}, key=str)
        grid = np.full((len(ys), len(xs)), np.nan)
        for (a, b), values in groups.items():
            grid[ys.index(b), xs.index(a)] = np.mean(values)
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, "" if np.isnan(v) else f"{v:.0f}", ha="center", va="center", color="w", fontsize=8)
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [str(v) for v in ys])
        ax.set(xlabel=keys[0], ylabel=keys[1])
        fig.colorbar(
            image, ax=ax, label="final evaluation return" + (" (mean over seeds)" if "train.seed" in swept else "")
        )
        los = None  # a line has no place on a heatmap; LOS is in the table
    else:
        labels = [f"{r['job']}: " + ", ".join(f"{k.split('.')[-1]}={r[k]}" for k in swept) for r in rows]
        ax.bar(range(len(rows)), [r["return"] or 0 for r in rows], label="final evaluation")
        ax.set_xticks(range(len(rows)), labels, rotation=60, ha="right", fontsize=7)
    if los is not None:
        ax.axhline(los, color="k", ls="--", lw=1, label=f"LOS ({los:.1f})")
        ax.legend(fontsize=7)
    if len(keys) != 2:
        ax.set_ylabel("return per ship (evaluation scenarios)")
        ax.grid(alpha=0.3)
    title = "sweep"
    if any(k.startswith("reward") for k in swept):
        title += ": returns under different reward settings are not comparable"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


class SweepSummary(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows = summarize_sweep(sweep_dir)
        if rows:
            print(f"sweep summary of {len(rows)} jobs: {sweep_dir / 'summary.md'} (plot: summary.png)")
