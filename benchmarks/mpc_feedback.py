"""MPC on the paper's scenario B pre-stabilised by the tuned Mariner line LOS with its heading loop as
tuned (a PD) and as a PID (SIMmariner's integral term, T_i = 10 / omega_n): the return and the settled
|y_e| of each, one ship per reward variant, the current known.

With the PID the integral term winds up against the plan's standing correction (inside every prediction
and on the ship) and cancels it within about T_i, so the plan cannot hold the ship on the path against
the current at `mpc.effort`'s price; docs/ceiling.md reports both.

    python benchmarks/mpc_feedback.py [--heading-loop pd pid] [--variants gaussian] [--current known]
"""

from __future__ import annotations

import argparse
import platform
import time

import torch

from vessel_env.compiling import graph_budget
from vessel_env.study.metrics import ship_metrics
from vessel_env.study.optimum import variant_weights
from vessel_env.study.scenarios import VARIANTS, paper_scenario_b, reward_config, run_scenario, scenario_env
from vessel_env.task.guidance import GuidanceConfig
from vessel_env.task.mpc import MPCConfig, MPCController


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--heading-loop", nargs="+", choices=["pd", "pid"], default=["pd", "pid"])
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=["gaussian"])
    parser.add_argument("--current", choices=["known", "estimated"], default="known")
    parser.add_argument("--rudder-penalty", type=float, default=0.01, help="c of the penalised variants")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{platform.processor() or platform.machine()}, torch {torch.__version__}, one thread")
    scenario, cfg = paper_scenario_b(), MPCConfig(current=args.current)
    with graph_budget(16):
        for loop in args.heading_loop:
            env = scenario_env(scenario, reward_config(args.rudder_penalty), num_envs=len(args.variants))
            controller = MPCController(env.base_env, cfg, variant_weights(args.variants))
            guidance = GuidanceConfig(heading_integral=loop == "pid")
            controller.feedback = guidance.policy("mariner", "line", env.base_env.env_cfg.control_interval, "los")
            t0 = time.perf_counter()
            per_ship = ship_metrics(run_scenario(env, scenario, controller))
            wall = time.perf_counter() - t0
            for i, v in enumerate(args.variants):
                ret, settled = per_ship[f"reward[{v}]"][i], per_ship["steady_abs_y_e"][i]
                print(
                    f"scenario B, MPC (current {args.current}) on the tuned LOS with a {loop.upper()} heading loop, "
                    f"{v}: return {ret:.1f}, settled |y_e| {settled:.2f} m"
                )
            print(f"  {wall:.0f} s, compiling included")


if __name__ == "__main__":
    main()
