"""Env throughput: simulated ship-seconds per wall-second and env steps per second.

For batch sizes 1 to 131072, eager and compiled (`env.compile`), through the TorchRL env's
`step` (RK4 at 0.1 s inside a 1 s control interval, random current, SSE off), next to
- a plain-Python one-ship RK4 loop of the same model (the "x plain" column: per-ship-step
  throughput against that loop), and
- the bare kernel: one RK4 sub-step of `dynamics.ship_derivatives`, compiled alone and called
  once per sub-step (ten calls per control step), nothing else: no path, rewards, TensorDict or
  TorchRL. "of bare" is the compiled env step's rate as a fraction of it (target >= 80 % at 16384).

For every vessel (--vessels), with the error of the default 0.1 s RK4 sub-step on a hard-over turn
(whether the container's roll needs a smaller one).

    python benchmarks/env_throughput.py [--sizes 1 16 1024 16384 131072] [--steps 20] [--threads 1]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import torch

from vessel_env import CurrentConfig, EnvConfig, PathConfig, ShipPathEnv, VesselConfig
from vessel_env.ships.mariner import DELTA_DOT_MAX, DELTA_MAX, U0_NOMINAL, hydrodynamic_accelerations
from vessel_env.task.dynamics import STATE_TYPES, container_derivatives, ship_derivatives, tanker_derivatives
from vessel_env.task.integrators import rk4_step

SIZES = (1, 16, 1024, 16384, 131072)


def plain_python_control_steps_per_s(seconds: float = 2.0, h: float = 0.1, substeps: int = 10) -> float:
    """One ship, Python floats, RK4 with the command held: control steps (of `substeps`) per second."""

    def f(x, ui):
        u, v, r, _, _, psi, delta = x
        u_dot, v_dot, r_dot, _ = hydrodynamic_accelerations(u, v, r, delta, U0_NOMINAL)
        delta_c = max(-DELTA_MAX, min(DELTA_MAX, -ui))
        delta_dot = max(-DELTA_DOT_MAX, min(DELTA_DOT_MAX, delta_c - delta))
        c, s = math.cos(psi), math.sin(psi)
        return (u_dot, v_dot, r_dot, c * (U0_NOMINAL + u) - s * v, s * (U0_NOMINAL + u) + c * v, r, delta_dot)

    x = (0.0,) * 7
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(substeps):
            k1 = f(x, 0.1)
            k2 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k1, strict=True)), 0.1)
            k3 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k2, strict=True)), 0.1)
            k4 = f(tuple(a + h * b for a, b in zip(x, k3, strict=True)), 0.1)
            x = tuple(a + h / 6 * (p + 2 * q + 2 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True))
        n += 1
    return n / (time.perf_counter() - t0)


def _derivatives(vessel: str):
    """The vessel's derivative function in current, as the env's control step calls it."""
    if vessel == "mariner":
        return lambda s, ui, north, east: ship_derivatives(s, ui, north, east, U0_NOMINAL)
    if vessel == "container":
        return lambda s, ui, north, east: container_derivatives(s, ui, north, east, 80.0)
    return lambda s, ui, north, east: tanker_derivatives(s, -ui, north, east, 80.0, 100.0)


def _start_state(vessel: str, num_envs: int) -> tuple:
    """Distinct tensors (no aliasing), at a plausible running state of the vessel."""
    names = STATE_TYPES[vessel]._fields
    values = {"u": 0.01 if vessel == "mariner" else 8.0, "n": 80.0}
    return tuple(torch.full((num_envs,), values.get(name, 0.01 * k)) for k, name in enumerate(names))


def bare_kernel_steps_per_s(
    num_envs: int, steps: int, substeps: int = 10, h: float = 0.1, vessel: str = "mariner"
) -> float:
    """Control steps/s of `substeps` calls of one compiled RK4 sub-step of the vessel's derivatives."""
    derivatives, state_type = _derivatives(vessel), STATE_TYPES[vessel]

    def substep(ship: tuple, ui, current_north, current_east) -> tuple:
        def f(x: tuple) -> tuple:
            return tuple(derivatives(state_type(*x), ui, current_north, current_east))

        return rk4_step(f, ship, h)

    kernel = torch.compile(substep, dynamic=False, fullgraph=True)
    ship = _start_state(vessel, num_envs)
    ui, north, east = (torch.full((num_envs,), value) for value in (0.05, 0.5, 0.3))
    state = ship
    for _ in range(2 * substeps):
        state = kernel(state, ui, north, east)
    n = max(3, steps if num_envs <= 16384 else steps // 4)
    t0 = time.perf_counter()
    for _ in range(n):
        state = ship
        for _ in range(substeps):
            state = kernel(state, ui, north, east)
    return n / (time.perf_counter() - t0)


def env_steps_per_s(
    num_envs: int, compile_step: bool, steps: int, vessel: str = "mariner", sub_step: float = 0.1
) -> tuple[float, float]:
    """(env steps per second, seconds spent compiling and warming up)."""
    env = ShipPathEnv(
        EnvConfig(num_envs=num_envs, compile=compile_step, validate_actions=False, sub_step=sub_step),
        current=CurrentConfig(),
        vessel=VesselConfig(name=vessel),
    )
    td = env.reset()
    td["action"] = torch.full((num_envs, 1), 0.05)
    t0 = time.perf_counter()
    for _ in range(3):
        env.step(td)
    warmup = time.perf_counter() - t0
    n = max(3, steps if num_envs <= 16384 else steps // 4)
    t0 = time.perf_counter()
    for _ in range(n):
        env.step(td)
    return n / (time.perf_counter() - t0), warmup


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--steps", type=int, default=20, help="timed env steps per configuration")
    parser.add_argument("--no-compile", action="store_true")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (0: torch's default)")
    parser.add_argument("--vessels", nargs="+", default=["mariner", "container", "tanker"])
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    # every batch size is its own graph of the same functions: allow one per size
    torch._dynamo.config.recompile_limit = 4 * len(args.sizes)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {platform.processor() or platform.machine()}")
    plain = plain_python_control_steps_per_s()
    print(f"plain-Python one-ship RK4 loop: {plain:,.0f} control steps/s = {plain:,.0f} ship-s per wall-s\n")
    header = (
        f"{'ships':>7} {'mode':>8} {'env steps/s':>12} {'ship-s/wall-s':>14} {'x plain':>8} "
        f"{'bare steps/s':>12} {'of bare':>8} {'warm-up s':>9}"
    )
    for vessel in args.vessels:
        print(f"\n{vessel} (RK4 at 0.1 s): {sub_step_error(vessel)}")
        print(header)
        print("-" * len(header))
        for compiled in (False, True) if not args.no_compile else (False,):
            for n in args.sizes:
                sps, warm = env_steps_per_s(n, compiled, args.steps, vessel)
                ship_seconds = sps * n * 1.0  # control interval 1 s
                mode = "compiled" if compiled else "eager"
                bare = f"{'':>12} {'':>8}"
                if compiled:
                    kernel = bare_kernel_steps_per_s(n, args.steps, vessel=vessel)
                    bare = f"{kernel:>12,.1f} {sps / kernel:>8.0%}"
                rates = f"{sps:>12,.1f} {ship_seconds:>14,.0f} {ship_seconds / plain:>8,.1f}"
                print(f"{n:>7} {mode:>8} {rates} {bare} {warm:>9.1f}")


def sub_step_error(vessel: str, duration: float = 600.0) -> str:
    """Integration error of the env's default 0.1 s RK4 sub-step: a 600 s hard-over turn (the vessel's
    rudder limit), position and roll against RK4 at 0.01 s (float64, one ship)."""
    finals = {}
    for h in (0.1, 0.01):
        cfg = EnvConfig(num_envs=1, dtype="float64", sub_step=h, episode_length=1e4, path=PathConfig(length=1e6))
        env = ShipPathEnv(cfg, current=CurrentConfig(kind="none"), vessel=VesselConfig(name=vessel))
        td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0, waypoints=[[0.0, 0.0], [1e6, 0.0]]), set_state=True)
        action = torch.full((1, 1), env.vessel.delta_max, dtype=torch.float64)
        for _ in range(round(duration)):
            td = env.step(td.set("action", action))["next"]
        finals[h] = td["ship"]
    pos = float(torch.hypot(finals[0.1]["x"] - finals[0.01]["x"], finals[0.1]["y"] - finals[0.01]["y"])[0])
    text = f"position error after {duration:.0f} s hard over vs 0.01 s: {pos:.2e} m"
    if "phi" in finals[0.1].keys():  # noqa: SIM118 (a TensorDict has no __contains__)
        roll = math.degrees(float((finals[0.1]["phi"] - finals[0.01]["phi"]).abs()[0]))
        text += f", roll {roll:.2e} deg"
    return text


if __name__ == "__main__":
    main()
