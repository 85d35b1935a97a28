"""Train a DDPG agent (the default: the paper's DDPG with searched settings) on the batched ship env.

python pipelines/train.py                                   # defaults (conf/config.yaml)
python pipelines/train.py reward=gaussian current=random    # switch config groups
python pipelines/train.py -m reward=gaussian reward.sigma=5,10,20 reward.c_delta_dot=0,0.05
python pipelines/train.py train.resume=outputs/train/<run>  # continue a run

Ctrl-C or SIGTERM stops at the end of the iteration in progress, with a checkpoint that
train.resume continues (exit status 130 / 143); a second one stops at once.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from vessel_env.study.recording import evaluation_recorder
from vessel_env.training.config import check_removed_choices, register_configs, to_config
from vessel_env.training.run import TrainingInterrupted
from vessel_env.training.trainer import train

register_configs()


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    try:
        check_removed_choices(HydraConfig.get().runtime.choices)
        checked = to_config(cfg)  # every value checked before anything is written
    except (ValueError, KeyError, TypeError):
        _remove_if_untouched(Path(HydraConfig.get().runtime.output_dir))
        raise
    try:
        final = train(checked, on_evaluate=evaluation_recorder(checked))
    except TrainingInterrupted as stop:
        run_dir = stop.checkpoint.parent.parent
        print(f"{stop}\ncontinue with: .venv/bin/python pipelines/train.py train.resume={run_dir} <same overrides>")
        if os.environ.get("SLURM_JOB_ID"):
            print("(a requeued SLURM job continues from that checkpoint by itself)")
        sys.exit(128 + stop.signum)
    beat = final["beats_los_wall_time_s"]
    recordings = sorted(Path(final["run_dir"]).glob("recordings/*.rrd"))
    watch = f".venv/bin/rerun {recordings[-1]}  |  " if recordings else ""
    split = ", ".join(f"{name} {seconds:.0f} s" for name, seconds in final["time_split_s"].items())
    print(
        f"final evaluation: return {final['return']:.1f} per ship (LOS {final['los_return']:.1f}), "
        f"best {final['best_return']:.1f} at iteration {final['best_iteration']}, "
        f"RMS y_e {final['rms_y_e']:.2f} m, final |y_e| {final['final_abs_y_e']:.2f} m\n"
        f"{'beat LOS after ' + format(beat, '.0f') + ' s of training' if beat >= 0 else 'never beat LOS'}; "
        f"{final['wall_time_s']:.0f} s in all ({split})\n"
        f"outputs in {final['run_dir']}: metrics.csv, checkpoints/, recordings/*.rrd, actor/actor.pt2, actor_best/\n"
        f"next: {watch}.venv/bin/python pipelines/evaluate.py 'runs=[{final['run_dir']}]'"
    )
    return final["return"]


def _remove_if_untouched(run_dir: Path) -> None:
    """A run that failed validation leaves no directory behind (Hydra made it before the check)."""
    if run_dir.is_dir() and {p.name for p in run_dir.iterdir()} <= {".hydra", "train.log"}:
        shutil.rmtree(run_dir)


if __name__ == "__main__":
    main()
