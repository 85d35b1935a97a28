"""What a vessel can do where a curved path's arc begins, for a controller that does not see it coming.

    python benchmarks/arc_entry.py [--vessels mariner container tanker] [--turns 30 60 90]
        [--radius 2000] [--band 10]

`path=curved` rounds each corner with an arc (2 km radius). Eq. 10's observation, with or without the
yaw rate, says nothing about a piece ahead, and neither does LOS's: both can only start turning once
the ship is on the arc. This puts each vessel on the path's line, heading along it with r = 0, no
current, at the first step of the arc, and puts the rudder hard over towards the turn at once, the
fastest any such controller can start turning, until the heading error to the path's tangent closes.
Per vessel and turn it prints:

    band s      how long after the arc's start |y_e| stays inside the band (reward.b); "all" if it
                never leaves it
    r_path      the path's turn rate U / R the ship has to reach (rad/s, U at the start)
    to r_path   s until the ship's yaw rate first reaches it
    peak y_e    the largest |y_e| before the heading error closes (m): a bound on the error that
                any controller starting at the arc suffers (a hard-over rudder turns fastest)

A ship that keeps its heading drifts (U t)^2 / (2 R) off the arc: 10 m after 25 s at 8 m/s.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vessel_env import CurrentConfig, EnvConfig, PathConfig  # noqa: E402
from vessel_env.task.config import VesselConfig  # noqa: E402
from vessel_env.task.control_step import surge_over_ground  # noqa: E402
from vessel_env.task.env import ShipPathEnv  # noqa: E402


def arc_entry(vessel: str, turn_deg: float, radius: float, band: float) -> dict[str, float]:
    turn = math.radians(turn_deg)
    leg = 4 * radius
    waypoints = [[0.0, 0.0], [leg, 0.0], [leg + leg * math.cos(turn), leg * math.sin(turn)]]
    path = PathConfig(kind="waypoints", waypoints=waypoints, turn_radius=radius)
    env_cfg = EnvConfig.for_vessel(vessel, num_envs=1, corridor=1e6, episode_length=3000.0, path=path)
    env = ShipPathEnv(env_cfg, current=CurrentConfig(kind="none"), vessel=VesselConfig(name=vessel), seed=0)
    arc_start = leg - radius * math.tan(turn / 2)
    # one step short of the arc, so that the first command is given on it
    td = env.reset(env.scenario(x=arc_start - 1.0, y=0.0, psi=0.0, r=0.0), set_state=True)
    ship = env.state_type(*(td[k] for k in env.ship_keys))
    u = surge_over_ground(ship, env._control_step_params.U0, vessel)
    speed = math.hypot(float(u), float(td["ship", "v"]))
    r_path = speed / radius
    dt = env_cfg.control_interval
    hard_over = torch.tensor([[env.vessel.delta_max]])
    t, on_arc_since, inside_until, reached, peak = 0.0, None, None, None, 0.0
    while t < 3000.0:
        on_arc = int(td["wp_index"]) == 1
        lagging = float(td["psi_tilde"]) < 0.0
        if on_arc_since is not None and not lagging:
            break
        td = env.step(td.set("action", hard_over if on_arc else torch.zeros(1, 1)))["next"]
        t += dt
        if on_arc and on_arc_since is None:
            on_arc_since = t - dt
        if on_arc_since is None:
            continue
        y_e = abs(float(td["y_e"]))
        peak = max(peak, y_e)
        if inside_until is None and y_e >= band:
            inside_until = t - on_arc_since
        if reached is None and float(td["ship", "r"]) >= r_path:
            reached = t - on_arc_since
    nan = float("nan")
    return {
        "band_s": nan if inside_until is None else inside_until,
        "r_path": r_path,
        "to_r_path_s": nan if reached is None else reached,
        "peak_y_e": peak,
        "speed": speed,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vessels", nargs="+", default=["mariner", "container", "tanker"])
    parser.add_argument("--turns", nargs="+", type=float, default=[30.0, 60.0, 90.0])
    parser.add_argument("--radius", type=float, default=2000.0)
    parser.add_argument("--band", type=float, default=10.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"hard over at the arc's start, radius {args.radius:g} m, band {args.band:g} m\n")
    print("| vessel | turn (deg) | U (m/s) | band s | r_path (rad/s) | to r_path (s) | peak y_e (m) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for vessel in args.vessels:
        for turn in args.turns:
            r = arc_entry(vessel, turn, args.radius, args.band)
            band = "all" if math.isnan(r["band_s"]) else f"{r['band_s']:.0f}"
            print(
                f"| {vessel} | {turn:g} | {r['speed']:.2f} | {band} | {r['r_path']:.4f} | "
                f"{r['to_r_path_s']:.0f} | {r['peak_y_e']:.0f} |"
            )


if __name__ == "__main__":
    main()
