"""Where the returns go, ship by ship: trained actors against the tuned LOS on the same starts.

    python benchmarks/per_ship.py outputs/bench_learners/ddpg/container_line/seed_{0,1,2,3,4}
        [--actor actor] [--seed 2018] [--ships 16] [--ship 11]

Every run must be of one vessel and path kind; the env is the first run's (its task, reward and
current, observing every optional entry, of which each actor reads its own), on its evaluation starts
(eval.seed, eval.num_envs) unless --seed/--ships say otherwise. Per policy (the run's guidance, i.e.
the tuned LOS, on curved paths the previewing LOS of the same guidance, then each run's exported
actor, `--actor actor` or `actor_best`) and per ship:

    return   the episode's reward, counted up to the ship's termination (as episode_metrics does)
    first    s to the first step inside the boundary band |y_e| < reward.b
    after    s outside the band after that first entry (overshoot, or drifting out again)
    lost     whether the ship left the corridor (terminated)

and at the end the mean return of taking, on each ship, the best of all these policies: the room above
LOS that these controllers show on this task. On curved paths a second table splits each policy's
seconds (after the first entry, ship alive) by where the ship was: on an arc, on a line within one
yaw time constant T of leaving an arc (the vessel's Nomoto T), and on the other lines, as seconds
out of the band / seconds there, mean per ship. `--ship K` adds one ship's story per policy: its start
(y_e, psi_tilde), the largest commanded and actual rudder angle while it was alive, its peak |y_e|,
and when it left the corridor.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vessel_env.study.scenarios import observation_columns  # noqa: E402
from vessel_env.task.env import OPTIONAL_OBSERVATIONS  # noqa: E402
from vessel_env.task.guidance import path_key  # noqa: E402
from vessel_env.task.rollout import alive_mask, run_episode  # noqa: E402
from vessel_env.training.builders import make_env  # noqa: E402
from vessel_env.training.checkpoint import load_actor  # noqa: E402
from vessel_env.training.run import run_config  # noqa: E402


class Columns(torch.nn.Module):
    """An exported actor reading its own entries of an observation that holds every optional one."""

    def __init__(self, module: torch.nn.Module, columns: list[int]) -> None:
        super().__init__()
        self.module, self.columns = module, columns

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.module(observation[..., self.columns])


def band_steps(rollout, band: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per ship and step: alive, inside the band (and alive), and after the first step inside it; per
    ship the index of that first step (the episode's length if never)."""
    alive = alive_mask(rollout)
    y_e = rollout["next", "y_e"]
    y_e = y_e[..., 0] if y_e.ndim == 3 else y_e
    inside = (y_e.abs() < band) & alive
    steps = inside.shape[-1]
    first = torch.where(inside.any(-1), inside.float().argmax(-1), torch.full(inside.shape[:1], steps))
    return alive, inside, torch.arange(steps).unsqueeze(0) >= first.unsqueeze(-1), first


def per_ship(rollout, band: float, dt: float) -> dict[str, torch.Tensor]:
    alive, inside, after_entry, first = band_steps(rollout, band)
    reward = rollout["next", "reward"][..., 0]
    return {
        "return": (reward * alive).sum(-1),
        "first": first * dt,
        "after": ((~inside) & alive & after_entry).sum(-1) * dt,
        "lost": rollout["next", "terminated"][..., 0].any(-1),
    }


def one_ship(rollout, ship: int, dt: float) -> str:
    """One ship of a rollout in words: start, largest commanded / actual rudder, peak |y_e|, loss."""
    alive = alive_mask(rollout)[ship]
    steps = alive.shape[0]
    y_e = rollout["next", "y_e"][ship].reshape(steps, -1)[alive, 0]
    command = rollout["action"][ship].reshape(steps, -1)[alive, 0].abs().max()
    actual = rollout["next", "ship", "delta"][ship].reshape(steps)[alive].abs().max()
    y_e0 = float(rollout["y_e"][ship].reshape(steps, -1)[0, 0])
    psi_tilde0 = math.degrees(float(rollout["psi_tilde"][ship].reshape(steps)[0]))
    lost = rollout["next", "terminated"][ship].reshape(steps)
    end = f"left the corridor at t = {(int(lost.float().argmax()) + 1) * dt:.0f} s" if lost.any() else "stayed"
    return (
        f"start y_e {y_e0:.1f} m, psi_tilde {psi_tilde0:.1f} deg; rudder up to "
        f"{math.degrees(float(command)):.1f} deg commanded, {math.degrees(float(actual)):.1f} deg actual; "
        f"peak |y_e| {float(y_e.abs().max()):.0f} m; {end}"
    )


def where_out_of_band(rollout, band: float, dt: float, nomoto_T: float) -> dict[str, tuple[float, float]]:
    """Curved paths: mean per ship of (s out of the band, s there) after the first entry into the band,
    on arcs, on lines within `nomoto_T` s of an arc's end, and on the other lines."""
    alive, inside, after_entry, _ = band_steps(rollout, band)
    counted = alive & after_entry
    steps = inside.shape[-1]
    index = rollout["next", "wp_index"]
    pieces = rollout["next", "path_pieces"]  # (B, steps, P, 5): x0, y0, gamma0, kappa, length
    kappa = pieces[..., 3].gather(-1, index.unsqueeze(-1))[..., 0]
    on_arc = kappa != 0
    # steps since the ship last left an arc (a large number before the first arc)
    last_arc = torch.where(on_arc, torch.arange(steps).expand_as(on_arc), torch.full_like(index, -(10**9)))
    since_arc = (torch.arange(steps) - last_arc.cummax(-1).values) * dt
    after_arc = ~on_arc & (since_arc <= nomoto_T)
    parts = {"arc": on_arc, f"line <= {nomoto_T:.0f} s after an arc": after_arc, "other line": ~on_arc & ~after_arc}
    return {
        name: (
            float(((~inside) & counted & where).sum(-1).float().mean() * dt),
            float((counted & where).sum(-1).float().mean() * dt),
        )
        for name, where in parts.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--actor", choices=("actor", "actor_best"), default="actor")
    parser.add_argument("--seed", type=int, default=None, help="the starts' seed (default: the run's eval.seed)")
    parser.add_argument("--ships", type=int, default=None, help="how many starts (default: eval.num_envs)")
    parser.add_argument("--ship", type=int, default=None, help="also describe this ship (0-based) per policy")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = run_config(args.runs[0])
    cfg.train.device = "cpu"
    task = (cfg.vessel.name, path_key(cfg.env.path))
    for run in args.runs[1:]:
        other = run_config(run)
        if (other.vessel.name, path_key(other.env.path)) != task:
            parser.error(
                f"{run} is of {other.vessel.name.value}:{path_key(other.env.path)}, not {task[0].value}:{task[1]}"
            )
    seed = cfg.eval.seed if args.seed is None else args.seed
    for flag, _ in OPTIONAL_OBSERVATIONS:  # each actor reads its own entries (runs may differ in layout)
        setattr(cfg.env, flag, True)
    n_ships = args.ships or cfg.eval.num_envs
    if args.ship is not None and not 0 <= args.ship < n_ships:
        parser.error(f"--ship {args.ship}: the starts are ships 0 to {n_ships - 1}")
    env = make_env(cfg, num_envs=n_ships, seed=seed)
    h = cfg.env.control_interval
    policies = {"LOS (" + cfg.guidance.label() + ")": cfg.guidance.policy(task[0].value, task[1], h)}
    if task[1] == "curved":  # the previewing LOS: what env.observe_path_preview shows a learner
        policies["PLOS (" + cfg.guidance.label("plos") + ")"] = cfg.guidance.policy(task[0].value, task[1], h, "plos")
    for run in args.runs:
        module = Columns(load_actor(run / args.actor), observation_columns(run_config(run).env))
        policies[f"{run.parent.parent.name}/{run.parent.name}/{run.name}"] = TensorDictModule(
            module, in_keys=["observation"], out_keys=["action"]
        )
    band, dt = cfg.reward.b, cfg.env.control_interval
    print(f"{task[0].value}:{task[1]}, starts seed {seed}, band |y_e| < {band:g} m; s per ship\n")
    print(
        "| policy | return | lost | first in band, mean | out of band after, mean | per ship: return (first / after) |"
    )
    print("|---|---:|---:|---:|---:|---|")
    results, where, stories = {}, {}, {}
    curved = env.base_env.curved
    for name, policy in policies.items():
        rollout = run_episode(env, policy, seed=seed)
        r = results[name] = per_ship(rollout, band, dt)
        if args.ship is not None:
            stories[name] = one_ship(rollout, args.ship, dt)
        if curved:
            where[name] = where_out_of_band(rollout, band, dt, env.base_env.vessel.nomoto_T)
        ships = " ".join(
            f"{float(x):.0f}({float(f):.0f}/{float(a):.0f})"
            for x, f, a in zip(r["return"], r["first"], r["after"], strict=True)
        )
        print(
            f"| {name} | {float(r['return'].float().mean()):.1f} | {int(r['lost'].sum())} | "
            f"{float(r['first'].float().mean()):.0f} | {float(r['after'].float().mean()):.0f} | {ships} |"
        )
    best = torch.stack([r["return"].float() for r in results.values()]).max(0).values
    los = next(iter(results.values()))["return"].float()
    print(
        f"\nbest of these {len(results)} policies on each ship: {float(best.mean()):.1f}; LOS {float(los.mean()):.1f}; "
        f"room above LOS {float(best.mean() - los.mean()):.1f} per ship"
    )
    if stories:
        print(f"\nship {args.ship}:")
        for name, story in stories.items():
            print(f"- {name}: {story}")
    if where:
        names = list(next(iter(where.values())))
        print("\nwhere, after the first entry: s out of band / s there, mean per ship\n")
        print("| policy | " + " | ".join(names) + " |")
        print("|---|" + "---:|" * len(names))
        for name, parts in where.items():
            print(f"| {name} | " + " | ".join(f"{out:.0f} / {there:.0f}" for out, there in parts.values()) + " |")


if __name__ == "__main__":
    main()
