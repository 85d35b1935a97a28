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
    lines = [f"Overrides of every job: {' '.join(shared) or 'none'}", "", "| " + " | ".join(fields) + " |"]
    lines.append("|" + "---|" * len(fields))
    for row in rows:
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values()]
        lines.append("| " + " | ".join(cells) + " |")
    (sweep_dir / "summary.md").write_text("\n".join(lines) + "\n")
    _plot(rows, swept, sweep_dir / "summary.png")
    return rows


def _plot(rows: list[dict], swept: list[str], path: Path) -> None:
    """Final and best evaluation return per job, labelled by its swept values, with LOS's return."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r['job']}: " + ", ".join(f"{k.split('.')[-1]}={r[k]}" for k in swept) for r in rows]
    x = range(len(rows))
    fig, ax = plt.subplots(figsize=(max(6, 0.5 * len(rows) + 3), 4.5))
    ax.bar([i - 0.2 for i in x], [r["return"] or 0 for r in rows], 0.4, label="final evaluation")
    ax.bar([i + 0.2 for i in x], [r["best_return"] or 0 for r in rows], 0.4, label="best evaluation")
    los = [r["los_return"] for r in rows if r["los_return"] is not None]
    if los:
        ax.axhline(los[0], color="k", ls="--", lw=1, label=f"LOS ({los[0]:.1f})")
    ax.set_xticks(list(x), labels, rotation=60, ha="right", fontsize=7)
    ax.set(ylabel="return per ship (evaluation scenarios)", title="sweep")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


class SweepSummary(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows = summarize_sweep(sweep_dir)
        if rows:
            print(f"sweep summary of {len(rows)} jobs: {sweep_dir / 'summary.md'} (plot: summary.png)")
