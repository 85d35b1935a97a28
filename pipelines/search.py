"""Search an agent's hyperparameters with Hydra's Optuna sweeper (one Optuna trial per job).

python pipelines/search.py -m agent=sac                       # conf/space/sac.yaml, 24 trials, 2 at a time
python pipelines/search.py -m agent=td3 vessel=tanker path=curved hydra.sweeper.n_trials=32
python pipelines/search.py -m agent=sac hydra/launcher=submitit_slurm   # trials as SLURM jobs

A trial trains search.seeds (100-102) for search.updates (4000) updates each and scores the mean final
evaluation return on evaluation starts of seed search.eval_seed (7). The study lives in
outputs/search/studies.db (sqlite): the same command resumes it, running only the trials it lacks; the
sweep directory gets study.md (every trial, best first). Browse it with optuna-dashboard (docs/learners.md).
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from vessel_env.study.search import SearchConfig, run_trial
from vessel_env.training.config import register_configs

register_configs()
ConfigStore.instance().store(name="search_base_config", node=SearchConfig)


@hydra.main(config_path="../conf", config_name="search", version_base="1.3")
def main(cfg: DictConfig) -> float:
    return run_trial(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()
