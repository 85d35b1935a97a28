"""Can a vessel recover from its task's starts? The measurement behind each vessel's task (VESSEL_TASKS).

    python -m vessel_env.study.recovery [--out docs/vessels/task.md]

For a vessel and a task (start distribution, corridor, episode length), two things, with that
vessel's LOS (tuned and the paper's) on a straight line without current:

- the *worst starts*: the four corners of the start distribution (largest offset, largest heading
  error, each sign), run with no corridor for three episode lengths. Their peak |y_e| against the
  corridor, and their settling time (the last time |y_e| is at least the boundary reward's 10 m)
  against the episode length: the task's two margins;
- the *lost ships*: the fraction of 64 random starts of the task (tuning seed 7) that leave the
  corridor within an episode.

The Mariner's task, the paper's, leaves a margin of about 1.6 on the corridor and 3.6 on the
episode from its worst start. A vessel keeps that task where its worst starts stay inside the
corridor; otherwise its task is the Mariner's in its own units (VesselTask).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch
from torchrl.envs import InitTracker, TransformedEnv

from vessel_env.task.config import (
    VESSEL_TASKS,
    CurrentConfig,
    CurrentKind,
    EnvConfig,
    PathConfig,
    VesselConfig,
    VesselTask,
)
from vessel_env.task.env import ShipPathEnv
from vessel_env.task.guidance import GuidanceConfig, GuidanceKind, LOSAutopilot
from vessel_env.task.rollout import episode_metrics, run_episode

BAND = 10.0  # m, |y_e| below which a ship counts as settled (the boundary reward's band)


def _ships(cfg: EnvConfig, vessel: str) -> TransformedEnv:
    """The ships in still water behind an InitTracker: LOS's integral states start afresh at an
    episode's start only ("is_init"; without it every step would be a start)."""
    bare = ShipPathEnv(cfg, current=CurrentConfig(kind=CurrentKind.none), vessel=VesselConfig(name=vessel), seed=0)
    return TransformedEnv(bare, InitTracker())


def worst_starts(vessel: str, task: VesselTask, guidance: GuidanceConfig, compile: bool = True) -> dict[str, float]:
    """Peak |y_e| and settling time of LOS from the four corners of the task's start distribution."""
    cfg = EnvConfig(
        num_envs=4,
        compile=compile,
        start_cross_track_max=task.start_cross_track_max,
        start_heading_error_max_deg=task.start_heading_error_max_deg,
        corridor=1e6,
        episode_length=3 * task.episode_length,
        path=PathConfig(length=1e7),
    )
    env = _ships(cfg, vessel)
    y0, h0 = task.start_cross_track_max, math.radians(task.start_heading_error_max_deg)
    start = env.base_env.scenario(
        x=0.0,
        y=torch.tensor([y0, y0, -y0, -y0]),
        psi=torch.tensor([h0, -h0, h0, -h0]),
        r=0.0,
        waypoints=[[0.0, 0.0], [1e7, 0.0]],
    )
    rollout = run_episode(env, LOSAutopilot(guidance.los_config(vessel, "line"), cfg.control_interval), scenario=start)
    abs_y = rollout["next", "y_e"].abs()
    t = rollout["next", "t"]
    outside = abs_y >= BAND
    # the last time outside the band (0 if always inside), per ship
    last = torch.where(outside, t, torch.zeros_like(t)).amax(-1) - float(rollout["t"][0, 0])
    return {"peak_abs_y_e": float(abs_y.amax()), "settling_time": float(last.amax())}


def lost_fraction(vessel: str, task: VesselTask, guidance: GuidanceConfig, compile: bool = True) -> float:
    """Fraction of 64 random starts of the task (seed 7) that leave the corridor within an episode."""
    cfg = EnvConfig(num_envs=64, compile=compile, **task.env_values())
    env = _ships(cfg, vessel)
    policy = LOSAutopilot(guidance.los_config(vessel, "line"), cfg.control_interval)
    return episode_metrics(run_episode(env, policy, seed=7))["terminated_fraction"]


def measure(vessel: str, task: VesselTask, compile: bool = True) -> dict:
    row = {"vessel": vessel, "task": task.env_values()}
    for kind in GuidanceKind:
        guidance = GuidanceConfig(kind=kind)
        worst = worst_starts(vessel, task, guidance, compile)
        row[kind.value] = {
            **worst,
            "corridor_margin": task.corridor / worst["peak_abs_y_e"],
            "episode_margin": task.episode_length / max(worst["settling_time"], 1.0),
            "lost_fraction": lost_fraction(vessel, task, guidance, compile),
        }
    return row


def table(rows: list[dict]) -> str:
    lines = [
        "| vessel | task: start abs(y_e), abs(heading error), corridor, episode | LOS | worst start: peak abs(y_e) "
        "| corridor / peak | settling time | episode / settling | lost ships (64 starts) |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        t = row["task"]
        task = (
            f"{t['start_cross_track_max']:g} m, {t['start_heading_error_max_deg']:g} deg, {t['corridor']:g} m, "
            f"{t['episode_length']:g} s"
        )
        for kind in GuidanceKind:
            m = row[kind.value]
            lines.append(
                f"| {row['vessel']} | {task} | {kind.value} | {m['peak_abs_y_e']:.0f} m | {m['corridor_margin']:.2f} | "
                f"{m['settling_time']:.0f} s | {m['episode_margin']:.2f} | {100 * m['lost_fraction']:.0f} % |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=None, help="write the table to this markdown file")
    parser.add_argument("--eager", action="store_true", help="do not compile the env step (slower)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    cases = [(name, task) for name, task in VESSEL_TASKS.items()]
    cases.insert(2, ("tanker", VESSEL_TASKS["mariner"]))  # the tanker under the Mariner's task
    rows = []
    for vessel, task in cases:
        rows.append(measure(vessel, task, compile=not args.eager))
        print("\n".join(table(rows[-1:]).splitlines()[2:]), flush=True)
    text = table(rows)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
