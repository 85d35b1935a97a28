"""Hydra callback that leaves one summary table (CSV and markdown) at the end of a multirun."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

SUMMARY_METRICS = ("return", "rms_y_e", "final_abs_y_e", "steady_abs_y_e", "mean_abs_delta_dot", "wall_time_s")


def summarize_sweep(sweep_dir: Path) -> list[dict]:
    """One row per finished job under `sweep_dir`: its overrides and final evaluation metrics."""
    rows = []
    for metrics_file in sorted(sweep_dir.glob("*/final_metrics.json")):
        job_dir = metrics_file.parent
        overrides_file = job_dir / ".hydra" / "overrides.yaml"
        overrides = OmegaConf.to_container(OmegaConf.load(overrides_file)) if overrides_file.exists() else []
        final = json.loads(metrics_file.read_text())
        rows.append(
            {"job": job_dir.name, "overrides": " ".join(overrides)} | {k: final.get(k) for k in SUMMARY_METRICS}
        )
    if not rows:
        return rows
    fields = list(rows[0])
    with (sweep_dir / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| " + " | ".join(fields) + " |", "|" + "---|" * len(fields)]
    for row in rows:
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values()]
        lines.append("| " + " | ".join(cells) + " |")
    (sweep_dir / "summary.md").write_text("\n".join(lines) + "\n")
    return rows


class SweepSummary(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows = summarize_sweep(sweep_dir)
        if rows:
            print(f"sweep summary of {len(rows)} jobs: {sweep_dir / 'summary.md'}")
