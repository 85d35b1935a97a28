"""Tune LOS or ILOS for a vessel and path kind with Optuna; the best values become `guidance=tuned`.

python pipelines/tune_los.py vessel=tanker path_kind=line controller=los
python pipelines/tune_los.py vessel=mariner controller=ilos trials=100   # resumes, adds 40 trials
python pipelines/tune_los.py -m vessel=mariner,container,tanker path_kind=line,curved controller=los,ilos

Each study is stored in `storage` (sqlite by default, one file for all), so an interrupted tuning
resumes without repeating finished trials. Writes summary.json to the Hydra run dir and the best
values to vessel_env/task/tuned_guidance.json (write=false leaves it alone). Method and results:
docs/baselines.md.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from vessel_env.study.los_tuning import TuneLOSConfig, tune

ConfigStore.instance().store(name="tune_los_schema", node=TuneLOSConfig)


@hydra.main(config_path="../conf", config_name="tune_los", version_base="1.3")
def main(cfg: DictConfig) -> None:
    typed: TuneLOSConfig = OmegaConf.to_object(cfg)
    summary = tune(typed, Path(HydraConfig.get().runtime.output_dir))
    print(
        f"{typed.study_name}: best objective {summary['objective']:.1f} "
        f"(paper's LOS {summary['paper']['objective']:.1f}) "
        f"after {summary['trials']} trials: look-ahead {summary['lookahead_lengths']:.2f} L, "
        f"omega_n {summary['omega_n']:.4f} rad/s, zeta {summary['zeta']:.2f}, kappa {summary['kappa']:.3f}"
    )


if __name__ == "__main__":
    main()
