"""Train the paper's DDPG agent on the batched Mariner env.

python pipelines/train.py                                   # defaults (conf/config.yaml)
python pipelines/train.py reward=gaussian current=random    # switch config groups
python pipelines/train.py -m reward=gaussian reward.sigma=5,10,20 reward.c_delta_dot=0,0.05
python pipelines/train.py train.resume=outputs/train/<run>  # continue a run
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from vessel_env.training.config import register_configs
from vessel_env.training.trainer import train

register_configs()


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    final = train(cfg)
    print(
        f"final evaluation: return {final['return']:.1f} per ship, RMS y_e {final['rms_y_e']:.2f} m, "
        f"final |y_e| {final['final_abs_y_e']:.2f} m\n"
        f"outputs in {final['run_dir']}: metrics.csv, checkpoints/, recordings/*.rrd, actor/actor.pt"
    )
    return final["return"]


if __name__ == "__main__":
    main()
