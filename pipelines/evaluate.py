"""Evaluate trained policies against LOS / ILOS on scenarios A and B and write the report.

python pipelines/evaluate.py 'runs=[outputs/train/<run-a>,outputs/train/<run-b>]'

Writes to the Hydra run dir: report.md (Table 1, the paper's claims checked, metric tables,
figures), metrics.json, claims.json, fig*.png and scenario_A.rrd / scenario_B.rrd.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from vessel_env.study.reproduction import EvaluateConfig, evaluate_runs, write_report_for

ConfigStore.instance().store(name="evaluate_schema", node=EvaluateConfig)


@hydra.main(config_path="../conf", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    typed: EvaluateConfig = OmegaConf.to_object(cfg)
    out = Path(HydraConfig.get().runtime.output_dir)
    result = evaluate_runs(typed, out)
    report = write_report_for(typed, result, out)
    print(f"report: {report}")


if __name__ == "__main__":
    main()
