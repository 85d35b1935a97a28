"""Search an agent's hyperparameters with the project's Optuna sweeper (one Optuna trial per job).

python pipelines/search.py -m agent=sac                       # conf/space/sac.yaml, 24 trials, 2 at a time
python pipelines/search.py -m agent=td3 vessel=tanker path=curved hydra.sweeper.n_trials=32
python pipelines/search.py -m agent=sac prune=median          # stop the trials that are clearly behind
python pipelines/search.py -m agent=sac hydra/launcher=submitit_slurm   # trials as SLURM jobs
python pipelines/search_workers.py --workers 4 --slurm -- agent=sac hydra.sweeper.storage=outputs/search/sac.journal

A trial trains search.seeds (100-102) for search.updates (4000) updates each and scores the mean final
evaluation return on evaluation starts of seed search.eval_seed (7). The study lives in
outputs/search/studies.db (sqlite; a journal file for workers on several machines): the same command
resumes it, running only the trials it lacks, and several such commands (workers) share it; the sweep
directory gets study.md (every trial, best first). Browse it with optuna-dashboard (docs/learners.md).
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig

from vessel_env.study.search import Pruned, SearchConfig, run_trial
from vessel_env.training.config import register_configs

register_configs()
ConfigStore.instance().store(name="search_base_config", node=SearchConfig)


@hydra.main(config_path="../conf", config_name="search", version_base="1.3")
def main(cfg: DictConfig) -> float | Pruned:
    hydra_cfg = HydraConfig.get()
    sweeper = hydra_cfg.sweeper
    if cfg.search.trial is None or sweeper.get("pruner") is None:
        return run_trial(cfg, Path(hydra_cfg.runtime.output_dir))
    import optuna

    from vessel_env.study.studies import TrialReporter

    reporter = TrialReporter(sweeper.storage, sweeper.study_name, cfg.search.trial, instantiate(sweeper.pruner))
    try:
        return run_trial(cfg, Path(hydra_cfg.runtime.output_dir), reporter)
    except optuna.TrialPruned as err:
        return Pruned(str(err))


if __name__ == "__main__":
    main()
