"""Run one saved actor of a training run on that run's own evaluation scenarios, beside LOS.

python pipelines/play.py run=outputs/train/<run>                 # the final actor (actor/)
python pipelines/play.py run=outputs/train/<run> actor=best      # the best evaluated one (actor_best/)
python pipelines/play.py run=outputs/train/<run> ships=4 seed=7  # other starts, fewer ships

Prints return, cross-track and rudder metrics of the actor and of LOS on the same starts, and writes
<run>/play/<actor>_seed<seed>.rrd (open it with `.venv/bin/rerun <file>`) and a metrics JSON beside
it. The env is the run's own (config_resolved.yaml: reward, current, observation); `seed` picks the
starts (default: the run's eval.seed, the scenarios its evaluations used).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import hydra
import yaml
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModule

from vessel_env.config import _require
from vessel_env.evaluation import episode_metrics, run_episode
from vessel_env.guidance import los_policy
from vessel_env.recording import record_rollouts
from vessel_env.training.builders import make_env
from vessel_env.training.checkpoint import actor_file, load_actor
from vessel_env.training.config import Config, to_config

ACTORS = {"final": "actor", "best": "actor_best"}


@dataclass
class PlayConfig:
    run: str = "???"  # a training run directory
    actor: str = "final"  # final | best
    ships: int | None = None  # default: the run's eval.num_envs
    seed: int | None = None  # default: the run's eval.seed
    compile: bool = True  # compile the env step (~10 s once; 1000 s episodes then take ~1 s)

    def __post_init__(self) -> None:
        _require(self.actor in ACTORS, "actor", f"must be one of {list(ACTORS)}", self.actor)
        _require(self.ships is None or self.ships >= 1, "ships", "must be >= 1", self.ships)


ConfigStore.instance().store(name="play_schema", node=PlayConfig)


def run_config(run: Path) -> Config:
    path = run / "config_resolved.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"run={run}: no config_resolved.yaml (is it a training run directory?)")
    saved = yaml.safe_load(path.read_text())
    if not isinstance(saved, dict):
        raise ValueError(f"{path} is not a training run's resolved config (empty or damaged)")
    merged = OmegaConf.merge(OmegaConf.structured(Config), saved)
    return to_config(merged)


@hydra.main(config_path="../conf", config_name="play", version_base="1.3")
def main(cfg_in: DictConfig) -> None:
    cfg: PlayConfig = OmegaConf.to_object(cfg_in)
    run = Path(cfg.run)
    if actor_file(run / ACTORS[cfg.actor]) is None:
        raise FileNotFoundError(f"run={run}: no exported actor in {ACTORS[cfg.actor]}/ (actor={cfg.actor})")
    train_cfg = run_config(run)
    train_cfg.env.compile = cfg.compile
    train_cfg.train.device = "cpu"
    seed = train_cfg.eval.seed if cfg.seed is None else cfg.seed
    env = make_env(train_cfg, num_envs=cfg.ships or train_cfg.eval.num_envs, seed=seed)
    module = load_actor(run / ACTORS[cfg.actor])
    actor = TensorDictModule(module, in_keys=["observation"], out_keys=["action"])
    rollouts = {
        f"DRL ({cfg.actor})": run_episode(env, actor, seed=seed),
        "LOS": run_episode(env, los_policy(control_interval=train_cfg.env.control_interval), seed=seed),
    }
    metrics = {name: episode_metrics(r) for name, r in rollouts.items()}
    out = run / "play"
    out.mkdir(exist_ok=True)
    stem = f"{cfg.actor}_seed{seed}"
    record_rollouts(rollouts, out / f"{stem}.rrd", title=stem, ships=env.batch_size[0])
    (out / f"{stem}.json").write_text(json.dumps(metrics, indent=2))
    keys = ("return", "rms_y_e", "steady_abs_y_e", "rudder_total_variation", "terminated_fraction")
    task = f"{train_cfg.reward.kind} reward, {train_cfg.current.kind} current"
    print(f"{env.batch_size[0]} ships, starts of seed {seed}, {task}")
    print("controller       " + "".join(f"{k:>24}" for k in keys))
    for name, m in metrics.items():
        print(f"{name:<17}" + "".join(f"{m[k]:>24.2f}" for k in keys))
    print(f"recording: {out / (stem + '.rrd')}  (open with .venv/bin/rerun)")


if __name__ == "__main__":
    main()
