"""Env throughput with the disturbances on and off: compiled env steps per second at a batch size.

For each vessel, current kind (the stationary `random`, the drifting `gauss_markov`), wind (`none`,
`constant` at 15 m/s, `gusty` about 15 m/s) and sea (`none`, `jonswap` of Hs 2 m and T_p 9 s), the TorchRL
env's `step` compiled (`env.compile`), RK4 at 0.1 s inside a 1 s control interval, after a warm-up;
the median over --repeats timings of --steps steps. Run it from another checkout (PYTHONPATH) to
compare versions: kinds that checkout lacks are skipped.

    python benchmarks/disturbances.py [--ships 16384] [--steps 20] [--repeats 5] [--vessels mariner]
        [--currents random gauss_markov] [--winds none constant gusty] [--waves none jonswap]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch

from vessel_env import CurrentConfig, EnvConfig, PathConfig, ShipPathEnv, VesselConfig

try:
    from vessel_env import WindConfig
except ImportError:  # a checkout without wind
    WindConfig = None
try:
    from vessel_env import WavesConfig
except ImportError:  # a checkout without waves
    WavesConfig = None
from vessel_env.task.config import CurrentKind


def steps_per_s(vessel: str, current: str, wind: str, waves: str, ships: int, steps: int, repeats: int) -> float:
    cfg = EnvConfig(num_envs=ships, compile=True, corridor=1e9, episode_length=1e6, path=PathConfig(length=1e7))
    extra = {} if wind == "none" else {"wind": WindConfig(kind=wind, speed_min=15.0, speed_max=15.0)}
    if waves != "none":
        extra["waves"] = WavesConfig(kind=waves, Hs_min=2.0, Hs_max=2.0)
    env = ShipPathEnv(cfg, current=CurrentConfig(kind=current), vessel=VesselConfig(name=vessel), seed=0, **extra)
    action = torch.full((ships, 1), 0.05, dtype=env.dtype)
    td = env.reset()
    for _ in range(3):  # compile and warm up
        td = env.step(td.set("action", action))["next"]
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            td = env.step(td.set("action", action))["next"]
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ships", type=int, default=16384)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--vessels", nargs="+", default=["mariner", "container", "tanker"])
    parser.add_argument("--currents", nargs="+", default=["random", "gauss_markov"])
    parser.add_argument("--winds", nargs="+", default=["none", "constant", "gusty"])
    parser.add_argument("--waves", nargs="+", default=["none", "jonswap"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    known = {k.value for k in CurrentKind}
    try:
        from vessel_env.task.config import WindKind

        winds_known = {k.value for k in WindKind}
    except ImportError:  # a checkout without wind
        winds_known = {"none"}
    waves_known = {"none", "jonswap"} if WavesConfig is not None else {"none"}
    print(f"# {platform.processor() or platform.machine()}, torch {torch.__version__}, {args.threads} thread(s)")
    print(f"# {args.ships} ships, median of {args.repeats} x {args.steps} compiled steps")
    print("| vessel | current | wind | waves | env steps/s | ship-steps/s |")
    print("|---|---|---|---|---:|---:|")
    for vessel in args.vessels:
        for current in args.currents:
            for wind in args.winds:
                for waves in args.waves:
                    row = f"| {vessel} | {current} | {wind} | {waves} |"
                    if current not in known or wind not in winds_known or waves not in waves_known:
                        print(f"{row} (not in this checkout) | |")
                        continue
                    rate = steps_per_s(vessel, current, wind, waves, args.ships, args.steps, args.repeats)
                    print(f"{row} {rate:.1f} | {rate * args.ships:,.0f} |", flush=True)


if __name__ == "__main__":
    main()
