"""What the ceiling costs: seconds per Adam step of the clairvoyant optimum over a whole episode, and
seconds per episode of MPC, on the paper's scenario A.

The optimum: one batch of --ships ships (one per reward variant in the study) on scenario A, 1000
control steps through the compiled control step forward and backward (RK4 at 0.1 s), timed after the
first step (which compiles); the median over --repeats. MPC: one episode of scenario A with the
default `MPCConfig` (--current known or estimated), compiling included, and again with the graphs
warm.

    python benchmarks/ceiling.py [--ships 4] [--repeats 3] [--current known] [--mpc-duration 1000]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch

from vessel_env.study.optimum import variant_weights
from vessel_env.study.scenarios import (
    VARIANTS,
    paper_scenario_a,
    reward_config,
    run_scenario,
    scenario_env,
    scenario_start,
)
from vessel_env.task.guidance import GuidanceConfig
from vessel_env.task.mpc import MPCConfig, MPCController
from vessel_env.task.planning import optimise_commands, plan_start


def optimum_step_s(ships: int, repeats: int) -> tuple[float, float]:
    scenario = paper_scenario_a()
    env = scenario_env(scenario, reward_config(0.01), num_envs=ships, compile=True)
    base = env.base_env
    first = env.reset(scenario_start(base, scenario), set_state=True)
    los = GuidanceConfig().policy("mariner", "line", 1.0, "los")
    weights = variant_weights([list(VARIANTS)[i % 4] for i in range(ships)]).to(base.dtype)

    def run(iterations: int) -> float:
        t0 = time.perf_counter()
        optimise_commands(
            base._control_step_params,
            plan_start(base, first),
            torch.zeros(ships, 1000),
            base.vessel.delta_max,
            steps=1000,
            iterations=iterations,
            lr=0.01,
            feedback=los,
            first=first,
            weights=weights,
        )
        return time.perf_counter() - t0

    first_s = run(0)  # one forward and backward: compiles
    times = [run(1) - run(0) for _ in range(repeats)]
    return first_s, statistics.median(times)


def mpc_episode_s(current: str, duration: float) -> tuple[float, float, float]:
    scenario = paper_scenario_a()
    scenario.duration = duration
    env = scenario_env(scenario, reward_config(0.01), num_envs=1, compile=True)
    controller = MPCController(env.base_env, MPCConfig(current=current), variant_weights(["boundary"]))
    t0 = time.perf_counter()
    episode = run_scenario(env, scenario, controller)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_scenario(env, scenario, controller)
    return cold, time.perf_counter() - t0, float(episode["next", "reward_terms", "boundary"].sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ships", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--current", default="known", choices=["known", "estimated"])
    parser.add_argument("--mpc-duration", type=float, default=1000.0, help="s of scenario A the MPC sails")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, {platform.processor() or platform.machine()}, 1 thread")
    compile_s, step_s = optimum_step_s(args.ships, args.repeats)
    print(
        f"optimum, scenario A, {args.ships} ships x 1000 steps: first step (compiling) {compile_s:.1f} s, "
        f"then {step_s:.2f} s per Adam step (forward, backward, scoring)"
    )
    cold, warm, value = mpc_episode_s(args.current)
    print(
        f"MPC (current {args.current}), scenario A, 1000 s: {cold:.0f} s compiling included, {warm:.0f} s warm "
        f"(boundary return {value:.1f})"
    )


if __name__ == "__main__":
    main()
