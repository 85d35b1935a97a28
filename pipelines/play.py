"""Run one saved actor of a training run on that run's own evaluation scenarios, beside LOS.

python pipelines/play.py run=outputs/train/<run>                 # the final actor (actor/)
python pipelines/play.py run=outputs/train/<run> actor=best      # the best evaluated one (actor_best/)
python pipelines/play.py run=outputs/train/<run> ships=4 seed=7  # other starts, fewer ships
python pipelines/play.py run=outputs/train/<run> scenario=A      # the paper's scenario A (or B)

Prints return, cross-track and rudder metrics of the actor and of LOS on the same starts, and writes
<run>/play/<actor>_<scenario>.rrd (open it with `.venv/bin/rerun <file>`), a PNG of y_e and the
rudder, and a metrics JSON beside them (animation=gif: also a GIF of the map; mp4 with ffmpeg).
scenario=eval is the run's own env (config_resolved.yaml:
reward, current, observation) with the starts of `seed` (default: the run's eval.seed, the
scenarios its evaluations used); A and B are the reproduction's fixed one-ship scenarios.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import hydra
import numpy as np
from hydra.core.config_store import ConfigStore
from matplotlib.animation import writers
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModule

from vessel_env.ships.vessels import VESSELS
from vessel_env.study.recording import ANIMATION_WRITERS, animate_rollouts, record_rollouts
from vessel_env.study.reproduction import EvaluateConfig, baselines
from vessel_env.study.scenarios import SeedActors, observation_columns, reward_config, run_scenario, scenario_env
from vessel_env.task.config import _require
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, path_key
from vessel_env.task.rollout import episode_metrics, run_episode
from vessel_env.training.builders import make_env
from vessel_env.training.checkpoint import actor_file, load_actor
from vessel_env.training.run import run_config

ACTORS = {"final": "actor", "best": "actor_best"}


@dataclass
class PlayConfig:
    run: str = "???"  # a training run directory
    actor: str = "final"  # final | best
    scenario: str = "eval"  # eval (the run's evaluation starts) | A | B (vessel_env.study.reproduction)
    ships: int | None = None  # default: the run's eval.num_envs
    seed: int | None = None  # default: the run's eval.seed
    compile: bool = True  # compile the env step (~10 s once; 1000 s episodes then take ~1 s)
    animation: str = "none"  # none | gif | mp4 (mp4 needs ffmpeg): the map, one frame per 10 s

    def __post_init__(self) -> None:
        _require(self.actor in ACTORS, "actor", f"must be one of {list(ACTORS)}", self.actor)
        _require(self.scenario in ("eval", "A", "B"), "scenario", "must be one of ['eval', 'A', 'B']", self.scenario)
        _require(self.ships is None or self.ships >= 1, "ships", "must be >= 1", self.ships)
        _require(
            self.animation in ("none", *ANIMATION_WRITERS), "animation", "must be one of none, gif, mp4", self.animation
        )
        if self.animation != "none" and not writers.is_available(ANIMATION_WRITERS[self.animation]):
            raise ValueError(
                f"animation={self.animation} needs matplotlib's {ANIMATION_WRITERS[self.animation]!r} "
                "writer, which is not available here (mp4: install ffmpeg)"
            )


ConfigStore.instance().store(name="play_schema", node=PlayConfig)


@hydra.main(config_path="../conf", config_name="play", version_base="1.3")
def main(cfg_in: DictConfig) -> None:
    cfg: PlayConfig = OmegaConf.to_object(cfg_in)
    run = Path(cfg.run)
    if actor_file(run / ACTORS[cfg.actor]) is None:
        raise FileNotFoundError(f"run={run}: no exported actor in {ACTORS[cfg.actor]}/ (actor={cfg.actor})")
    train_cfg = run_config(run)
    module = load_actor(run / ACTORS[cfg.actor])
    name = f"DRL ({cfg.actor})"
    if cfg.scenario == "eval":
        train_cfg.env.compile = cfg.compile
        train_cfg.train.device = "cpu"
        seed = train_cfg.eval.seed if cfg.seed is None else cfg.seed
        env = make_env(train_cfg, num_envs=cfg.ships or train_cfg.eval.num_envs, seed=seed)
        actor = TensorDictModule(module, in_keys=["observation"], out_keys=["action"])
        rollouts = {name: run_episode(env, actor, seed=seed)}
        for kind in GuidanceKind:  # the tuned LOS and the paper's, for the run's vessel and path
            los = GuidanceConfig(kind=kind).policy(
                train_cfg.vessel.name.value, path_key(train_cfg.env.path), train_cfg.env.control_interval
            )
            rollouts[f"LOS, {kind.value}"] = run_episode(env, los, seed=seed)
        stem, where = f"{cfg.actor}_seed{seed}", f"starts of seed {seed}"
    else:
        evaluation = EvaluateConfig()
        scenario = evaluation.scenario_a if cfg.scenario == "A" else evaluation.scenario_b
        env = scenario_env(scenario, reward_config(evaluation.rudder_penalty), compile=cfg.compile)
        columns = observation_columns(train_cfg.env)
        actor = TensorDictModule(SeedActors([module], [columns]), in_keys=["observation"], out_keys=["action"])
        rollouts = {name: run_scenario(env, scenario, actor)}
        for label in ("LOS, tuned", "LOS"):
            rollouts[label] = run_scenario(env, scenario, baselines(evaluation)[label])
        stem, where = f"{cfg.actor}_{cfg.scenario}", f"scenario {cfg.scenario}"
    metrics = {n: episode_metrics(r) for n, r in rollouts.items()}
    out = run / "play"
    out.mkdir(exist_ok=True)
    ships = env.batch_size[0]
    vessel = train_cfg.vessel.name.value if cfg.scenario == "eval" else "mariner"
    record_rollouts(rollouts, out / f"{stem}.rrd", title=stem, ships=ships, vessel=vessel)
    (out / f"{stem}.json").write_text(json.dumps(metrics, indent=2))
    _plot(rollouts, out / f"{stem}.png", f"{run.name}: {where}", VESSELS[vessel].rudder_sign)
    animation = None
    if cfg.animation != "none":
        animation = out / f"{stem}.{cfg.animation}"
        animate_rollouts(rollouts, animation, title=f"{run.name}: {where}", ships=min(ships, 4), vessel=vessel)
    keys = ("return", "rms_y_e", "steady_abs_y_e", "rudder_total_variation", "terminated_fraction")
    task = f"{train_cfg.reward.kind} reward, {train_cfg.current.kind} current (trained)"
    print(f"{ships} ship(s), {where}, actor trained with {task}")
    print("controller       " + "".join(f"{k:>24}" for k in keys))
    for n, m in metrics.items():
        print(f"{n:<17}" + "".join(f"{m[k]:>24.2f}" for k in keys))
    print(f"recording: {out / (stem + '.rrd')}  (open with .venv/bin/rerun), plot: {out / (stem + '.png')}")
    if animation is not None:
        print(f"animation: {animation}")


def _plot(rollouts: dict, path: Path, title: str, rudder_sign: float) -> None:
    """y_e and the actual rudder (in the command's sign) of every ship against time, one colour per
    controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for (n, roll), c in zip(rollouts.items(), ("tab:blue", "black"), strict=False):
        t = roll["next", "t"][0].numpy()
        for i in range(roll.shape[0]):
            label = n if i == 0 else None
            axes[0].plot(t, roll["next", "y_e"][i].numpy(), color=c, lw=0.8, alpha=0.7, label=label)
            delta = rudder_sign * np.degrees(roll["next", "ship", "delta"][i].numpy())
            axes[1].plot(t, delta, color=c, lw=0.8, alpha=0.7)
    axes[0].set(ylabel="y_e (m)", title=title)
    axes[1].set(ylabel="actual rudder δ (deg)", xlabel="time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
