"""Seconds per evaluation episode: `run_episode`'s direct stepping against TorchRL's `env.rollout`.

    python benchmarks/evaluation.py [--ships 16] [--repeats 5] [--threads 1] [-- overrides]

One evaluation as the trainer runs it (`eval.num_envs` ships, one `env.episode_length` episode, the
compiled control step), for the trained actor (fresh networks of `--agent`) and the tuned LOS, each
timed both ways in alternating repeats in one process, after one untimed episode of each (the
compiling). The returns are printed beside the seconds: both ways give the same rollout, bit for bit
(tests/test_rollout.py), so the same return.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vessel_env.task import rollout  # noqa: E402
from vessel_env.task.guidance import path_key  # noqa: E402
from vessel_env.training.builders import make_agent, make_env  # noqa: E402
from vessel_env.training.config import register_configs, to_config  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agent", default="ddpg")
    parser.add_argument("--ships", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = to_config(compose(config_name="config", overrides=[f"agent={args.agent}", *args.overrides]))
    env = make_env(cfg, num_envs=args.ships, seed=cfg.eval.seed)
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
    los = cfg.guidance.policy(cfg.vessel.name.value, path_key(cfg.env.path), cfg.env.control_interval)
    direct = rollout.steps_directly
    ways = {"direct": direct, "TorchRL rollout": lambda env: False}

    def episode(policy, way) -> tuple[float, float]:
        rollout.steps_directly = ways[way]
        t0 = time.perf_counter()
        result = rollout.episode_metrics(rollout.run_episode(env, policy, seed=cfg.eval.seed))
        return time.perf_counter() - t0, result["return"]

    print(f"torch {torch.__version__}, {args.threads} thread(s), {platform.processor() or platform.machine()}")
    vessel, path = cfg.vessel.name.value, path_key(cfg.env.path)
    print(f"{args.ships} ships x {cfg.env.steps_per_episode} steps, vessel={vessel}, {path}")
    print(f"{'policy':<8} {'way':<16} {'median s':>9} {'min s':>7}  return")
    for name, policy in (("actor", agent.actor), ("LOS", los)):
        for way in ways:
            episode(policy, way)  # compiles the control step (first call), warms the caches
        seconds = {way: [] for way in ways}
        returns = {}
        for _ in range(args.repeats):
            for way in ways:
                s, returns[way] = episode(policy, way)
                seconds[way].append(s)
        for way in ways:
            median, best = statistics.median(seconds[way]), min(seconds[way])
            print(f"{name:<8} {way:<16} {median:9.2f} {best:7.2f}  {returns[way]:.4f}")
        ratio = statistics.median(seconds["TorchRL rollout"]) / statistics.median(seconds["direct"])
        print(f"{name:<8} {'direct speed-up':<16} {ratio:9.2f}x")
    rollout.steps_directly = direct


if __name__ == "__main__":
    main()
