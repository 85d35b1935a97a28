"""First-order Nomoto models of the vessels, fitted to the MSS models' own rudder-step responses.

r / delta = K / (1 + T s) (Fossen 2021, §7.2): the heading autopilot's gains are placed on it
(`vessel_env.task.guidance`). `fit_nomoto` simulates the env's ship (no current, straight running at
the nominal operating point) under a small rudder step of each sign, takes the antisymmetric part
r = (r(+delta) - r(-delta)) / 2 of the yaw rate so that a bias (the Mariner's propeller asymmetry)
cancels, and fits K and T by least squares to the response of the Nomoto model driven by the
*actual* (rate-limited) rudder angle. The values in `vessel_env.ships.vessels` come from it.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from vessel_env.task.config import CurrentConfig, EnvConfig, PathConfig, VesselConfig

FIT_DURATION = {"mariner": 800.0, "container": 800.0, "tanker": 1500.0}  # s, long enough for r to settle


def step_response(
    vessel: VesselConfig, delta_deg: float, duration: float, sub_step: float = 0.1
) -> tuple[np.ndarray, ...]:
    """t (s), yaw rate r (rad/s) and the actual rudder (rad, command sign) of the ship under a held
    rudder command of +-delta_deg (rows 0 and 1), float64, control interval 1 s, RK4 at `sub_step` s
    (the env's default 0.1 s)."""
    from vessel_env.task.env import ShipPathEnv

    cfg = EnvConfig(
        num_envs=2,
        dtype="float64",
        episode_length=duration,
        corridor=1e12,
        sub_step=sub_step,
        path=PathConfig(length=1e7),
    )
    env = ShipPathEnv(cfg, current=CurrentConfig(kind="none"), vessel=vessel)
    td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0, waypoints=[[0.0, 0.0], [1e7, 0.0]]), set_state=True)
    action = torch.tensor([[math.radians(delta_deg)], [-math.radians(delta_deg)]], dtype=torch.float64)
    t, r, rudder = [0.0], [td["ship", "r"].numpy().copy()], [np.zeros(2)]
    sign = env.vessel.rudder_sign
    for _ in range(round(duration)):
        td = env.step(td.set("action", action))["next"]
        t.append(float(td["t"][0]))
        r.append(td["ship", "r"].numpy().copy())
        rudder.append(sign * td["ship", "delta"].numpy())
    return np.array(t), np.array(r), np.array(rudder)


def fit_nomoto(
    vessel: VesselConfig, delta_deg: float = 2.0, duration: float | None = None, sub_step: float = 0.1
) -> tuple[float, float]:
    """(K 1/s, T s) of the first-order Nomoto model fitted to the vessel's +-delta_deg rudder steps,
    simulated with RK4 at `sub_step` s."""
    from scipy.optimize import least_squares

    duration = FIT_DURATION[vessel.name.value] if duration is None else duration
    t, r, rudder = step_response(vessel, delta_deg, duration, sub_step)
    r_anti = (r[:, 0] - r[:, 1]) / 2
    delta = (rudder[:, 0] - rudder[:, 1]) / 2
    h = t[1] - t[0]

    def residual(params: np.ndarray) -> np.ndarray:
        K, T = params
        # the exact discretisation of T r' + r = K delta, delta held over each interval
        a = math.exp(-h / T)
        model = np.zeros_like(r_anti)
        for k in range(1, len(t)):
            model[k] = a * model[k - 1] + (1 - a) * K * delta[k - 1]
        return (model - r_anti) / max(np.abs(r_anti).max(), 1e-12)

    fit = least_squares(residual, x0=[0.1, 100.0], bounds=([1e-6, 1.0], [10.0, 5000.0]))
    return float(fit.x[0]), float(fit.x[1])
