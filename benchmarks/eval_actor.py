"""The online actor against the target actor (eval.actor) of finished DDPG/TD3 trainings, at their last
checkpoint, on the evaluation scenarios and on held-out ones.

    python benchmarks/eval_actor.py outputs/bench_learners/ddpg/tanker_line [more cells or runs]
        [--held-out-seed 12345] [--held-out-ships 64] [--out docs/learners/eval_actor.json]
    python benchmarks/eval_actor.py --summary docs/learners/eval_actor.json   (the table of every cell)

A cell is a directory of seed_* runs (or one run directory). Each run's last checkpoint holds both
actors: the online one the optimiser steps, and the target one, the Polyak average SoftUpdate keeps
(rate agent.tau per actor update). Both run the run's own evaluation (eval.seed: the scenarios every
evaluation of the training saw, eval.num_envs ships) and a held-out draw of --held-out-ships starts
from the same distribution (--held-out-seed), beside the run's LOS bar (its `guidance`) on the same
starts. A ship lost out of the corridor costs the rest of its episode, so on 16 starts one ship moves
the mean return by up to 1/16 of an episode; the held-out draw is larger to resolve the difference. Training is not
repeated: the collection and updates of an eval.actor=target run are the online run's, so the final
numbers here are the ones `eval.actor=target` gives at the same seed. Prints one table per cell.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vessel_env.study.stats import fmt_ci, mean_ci  # noqa: E402
from vessel_env.task.guidance import path_key  # noqa: E402
from vessel_env.task.rollout import episode_metrics, run_episode  # noqa: E402
from vessel_env.training.builders import make_agent, make_env  # noqa: E402
from vessel_env.training.checkpoint import load_checkpoint  # noqa: E402
from vessel_env.training.config import has_target_actor  # noqa: E402
from vessel_env.training.run import run_config  # noqa: E402


def compare_run(run: Path, held_out_seed: int, held_out_ships: int) -> dict:
    """Return per ship of the online actor, the target actor and LOS, on the eval and held-out starts."""
    cfg = run_config(run)
    if not has_target_actor(cfg.agent):
        raise ValueError(f"{run}: its agent keeps no target actor")
    cfg.train.device, cfg.train.compile_update = "cpu", False
    env = make_env(cfg)
    agent = make_agent(cfg, env.action_spec_unbatched, env.fake_tensordict())
    agent.loss.load_state_dict(load_checkpoint(run)["loss"])
    los = cfg.guidance.policy(cfg.vessel.name.value, path_key(cfg.env.path), cfg.env.control_interval)
    result = {}
    for name, seed, ships in (("eval", cfg.eval.seed, cfg.eval.num_envs), ("held_out", held_out_seed, held_out_ships)):
        eval_env = make_env(cfg, num_envs=ships, seed=seed)
        returns = {"online": episode_metrics(run_episode(eval_env, agent.actor, seed=seed))["return"]}
        with agent.loss.target_actor_network_params.to_module(agent.actor):
            returns["target"] = episode_metrics(run_episode(eval_env, agent.actor, seed=seed))["return"]
        returns["los"] = episode_metrics(run_episode(eval_env, los, seed=seed))["return"]
        result[name] = returns
    return result


def table(cell: str, runs: dict[str, dict]) -> str:
    lines = [
        f"{cell}",
        "",
        "| run | eval: online | eval: target | eval: LOS | held-out: online | held-out: target | held-out: LOS |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in runs.items():
        cols = [f"{r[s][k]:.1f}" for s in ("eval", "held_out") for k in ("online", "target", "los")]
        lines.append(f"| {name} | " + " | ".join(cols) + " |")
    counts = []
    for s in ("eval", "held_out"):
        for k in ("online", "target"):
            above = sum(r[s][k] > r[s]["los"] for r in runs.values())
            counts.append(f"{above} of {len(runs)}")
    lines.append(f"| above LOS | {counts[0]} | {counts[1]} | | {counts[2]} | {counts[3]} | |")
    gains = [fmt_ci(mean_ci([r[s]["target"] - r[s]["online"] for r in runs.values()]), 1) for s in ("eval", "held_out")]
    lines.append(f"| target - online | | {gains[0]} | | | {gains[1]} | |")
    return "\n".join(lines) + "\n"


def summary(cells: dict[str, dict], held_out_ships: int) -> str:
    """One row per cell: mean returns over seeds, the seeds above LOS, and the paired difference."""
    lines = [
        "| cell | starts | LOS | online | target | above LOS: online, target | target - online |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for cell, runs in cells.items():
        for s, starts in (("eval", "evaluation"), ("held_out", f"held-out ({held_out_ships})")):
            rows = list(runs.values())
            mean = {k: sum(r[s][k] for r in rows) / len(rows) for k in ("online", "target", "los")}
            above = [sum(r[s][k] > r[s]["los"] for r in rows) for k in ("online", "target")]
            gain = fmt_ci(mean_ci([r[s]["target"] - r[s]["online"] for r in rows]), 1)
            name = "/".join(Path(cell).parts[-2:])
            means = " | ".join(f"{mean[k]:.1f}" for k in ("los", "online", "target"))
            lines.append(f"| {name} | {starts} | {means} | {above[0]}, {above[1]} of {len(rows)} | {gain} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("cells", nargs="+", type=Path)
    parser.add_argument("--held-out-seed", type=int, default=12345)
    parser.add_argument("--held-out-ships", type=int, default=64)
    parser.add_argument("--out", type=Path, default=None, help="write every number as JSON here")
    parser.add_argument("--summary", action="store_true", help="the cells are JSON files of earlier runs: summarise")
    args = parser.parse_args()
    if args.summary:
        saved = [json.loads(path.read_text()) for path in args.cells]
        print(summary({k: v for s in saved for k, v in s["cells"].items()}, saved[0]["held_out_ships"]))
        return
    torch.set_num_threads(1)
    # two compiled env steps per run and cell kind (its vessel, path kind and ship count), more in one
    # process than dynamo's default limit of 8 graphs of one function
    torch._dynamo.config.recompile_limit = 64
    results = {}
    for cell in args.cells:
        runs = sorted(cell.glob("seed_*")) or [cell]
        results[str(cell)] = {run.name: compare_run(run, args.held_out_seed, args.held_out_ships) for run in runs}
        print(table(str(cell), results[str(cell)]), flush=True)
        if args.out is not None:  # after every cell
            args.out.parent.mkdir(parents=True, exist_ok=True)
            held_out = {"held_out_seed": args.held_out_seed, "held_out_ships": args.held_out_ships}
            args.out.write_text(json.dumps(held_out | {"cells": results}, indent=2))
    print(summary(results, args.held_out_ships))


if __name__ == "__main__":
    main()
