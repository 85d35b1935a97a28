"""The ceiling of the paper's scenarios: the clairvoyant optimum and MPC beside LOS, ILOS and DRL.

python pipelines/ceiling.py                       # scenarios A and B, Table 1's four reward variants
python pipelines/ceiling.py optimum.iterations=150 mpc.horizon=200 'mpc_current=[known]'

Writes ceiling.md and ceiling.json to the Hydra run dir. The optimum and MPC of each scenario are
cached under cache_dir, keyed by everything that sets them, so a stopped study resumes.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from vessel_env.study.ceiling import CeilingConfig, ceiling_study

ConfigStore.instance().store(name="ceiling_schema", node=CeilingConfig)


@hydra.main(config_path="../conf", config_name="ceiling", version_base="1.3")
def main(cfg: DictConfig) -> None:
    typed: CeilingConfig = OmegaConf.to_object(cfg)
    torch.set_num_threads(1)
    out = Path(HydraConfig.get().runtime.output_dir)
    ceiling_study(typed, out)
    print(f"report: {out / 'ceiling.md'}")


if __name__ == "__main__":
    main()
