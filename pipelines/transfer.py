"""Transfer trained policies between vessels and path kinds, zero-shot and after short fine-tuning.

python pipelines/transfer.py 'runs=[outputs/train/<mariner-run>]'

Writes transfer.md (tables: return, settled |y_e|, rudder rate, left-corridor fraction), transfer.json
and transfer.png (return above LOS) to the Hydra run dir; fine-tuning runs go to finetune_root and
are skipped when finished, so an interrupted study resumes.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from vessel_env.study.transfer import TransferConfig, transfer_study

ConfigStore.instance().store(name="transfer_schema", node=TransferConfig)


@hydra.main(config_path="../conf", config_name="transfer", version_base="1.3")
def main(cfg: DictConfig) -> None:
    typed: TransferConfig = OmegaConf.to_object(cfg)
    out = Path(HydraConfig.get().runtime.output_dir)
    transfer_study(typed, out)
    print(f"report: {out / 'transfer.md'}")


if __name__ == "__main__":
    main()
