"""The ships in a stationary, irrotational ocean current (Fossen 2021, §10.3 and §6.7).

The current has speed V_c (m/s) and direction beta_c (rad, the direction it flows *towards*,
measured from North to East), constant in NED: v_c^n = V_c [cos beta_c, sin beta_c].
In BODY it is nu_c = R(psi)^T v_c^n = (u_c, v_c, 0), which turns as the ship turns:
d(nu_c)/dt = (r v_c, -r u_c, 0).

The state keeps the ship's velocity over ground nu = (u, v, r) in mariner's layout (u is a
perturbation about U0). The hydrodynamics of `mariner.m` act on the velocity through the water
nu_r = nu - nu_c, whose surge is U0 + u - u_c, so the relative perturbation is u_r = u - u_c:

    d(nu)/dt = f_mariner(nu_r, delta) + d(nu_c)/dt
    d(eta)/dt = R(psi) nu = R(psi) nu_r + v_c^n

With V_c = 0 this is exactly `mariner.m`. External loads (wind: `wind_loads_on`) come as `tau_ext`,
BODY forces and moments in N and N m, and enter each model in its own units (`vessel_env.ships`).
A drifting current (`vessel_env.task.currents`) adds its
own rate to d(nu_c)/dt: -S(r) nu_c + R(psi)^T d(v_c^n)/dt (Fossen 2027, §10.3; MSS `oceanCurrents.m`),
given as `current_rate` = (north_dot, east_dot) in m/s^2; without it the current is stationary in NED.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from vessel_env.ships.container import container_rates
from vessel_env.ships.mariner import hydrodynamic_accelerations, rudder_rate
from vessel_env.ships.tanker import tanker_rates
from vessel_env.ships.vessels import VESSELS
from vessel_env.ships.wind import relative_wind, wind_loads


class ShipState(NamedTuple):
    """One tensor per state variable, each of shape (B,); SI units, MSS signs (see `mariner`)."""

    u: Tensor  # m/s, surge over ground, perturbation about U0
    v: Tensor  # m/s, sway over ground
    r: Tensor  # rad/s, yaw rate
    x: Tensor  # m, North
    y: Tensor  # m, East
    psi: Tensor  # rad, heading (unwrapped)
    delta: Tensor  # rad, actual rudder angle, MSS hydrodynamic sign (steady state delta = -ui)


def current_ned(V_c: Tensor, beta_c: Tensor) -> tuple[Tensor, Tensor]:
    """North and East components (m/s) of a current of speed V_c flowing towards beta_c."""
    return V_c * torch.cos(beta_c), V_c * torch.sin(beta_c)


def _drift(psi: Tensor, current_rate: tuple[Tensor, Tensor]) -> tuple[Tensor, Tensor]:
    """R(psi)^T d(v_c^n)/dt (m/s^2, surge and sway) of a drifting current."""
    c, s = torch.cos(psi), torch.sin(psi)
    north_dot, east_dot = current_rate
    return c * north_dot + s * east_dot, -s * north_dot + c * east_dot


def ship_derivatives(
    s: ShipState,
    ui: Tensor,
    current_north: Tensor,
    current_east: Tensor,
    U0: float,
    current_rate: tuple[Tensor, Tensor] | None = None,
    tau_ext: tuple[Tensor, ...] | None = None,
) -> ShipState:
    """Time derivative of the ship state under rudder command ui (rad) in a NED current (m/s)."""
    c, sn = torch.cos(s.psi), torch.sin(s.psi)
    u_c = c * current_north + sn * current_east
    v_c = -sn * current_north + c * current_east
    u_dot_r, v_dot_r, r_dot, _ = hydrodynamic_accelerations(s.u - u_c, s.v - v_c, s.r, s.delta, U0, tau_ext)
    surge = U0 + s.u
    if current_rate is not None:
        drift_u, drift_v = _drift(s.psi, current_rate)
        u_dot_r, v_dot_r = u_dot_r + drift_u, v_dot_r + drift_v
    return ShipState(
        u=u_dot_r + s.r * v_c,
        v=v_dot_r - s.r * u_c,
        r=r_dot,
        x=c * surge - sn * s.v,
        y=sn * surge + c * s.v,
        psi=s.r,
        delta=rudder_rate(s.delta, ui),
    )


# --- the container ship and the tanker in current ------------------------------------------------
# The same rule as for the Mariner: the MSS model acts on the velocity through the water
# nu_r = nu - nu_c (its u, v replaced by u - u_c, v - v_c); d(nu_c)/dt = psi_dot (v_c, -u_c) is added
# to the surge and sway accelerations and the current's NED velocity to the position rates. With
# V_c = 0 every derivative is the MSS model's own (current_north = current_east = 0 adds exact zeros).


class ContainerState(NamedTuple):
    """`container.m`'s state, one (B,) tensor each; u is the absolute surge over ground (m/s)."""

    u: Tensor
    v: Tensor
    r: Tensor
    x: Tensor
    y: Tensor
    psi: Tensor
    p: Tensor  # rad/s, roll rate
    phi: Tensor  # rad, roll angle
    delta: Tensor  # rad, actual rudder, settles at +delta_c (positive turns to starboard)
    n: Tensor  # rpm, shaft speed


class TankerState(NamedTuple):
    """`tanker.m`'s state, one (B,) tensor each; u is the absolute surge over ground (m/s)."""

    u: Tensor
    v: Tensor
    r: Tensor
    x: Tensor
    y: Tensor
    psi: Tensor
    delta: Tensor  # rad, actual rudder, settles at +delta_c (positive delta_c turns to *port*)
    n: Tensor  # rpm, shaft speed


def _body_current(psi: Tensor, current_north: Tensor, current_east: Tensor) -> tuple[Tensor, Tensor]:
    c, s = torch.cos(psi), torch.sin(psi)
    return c * current_north + s * current_east, -s * current_north + c * current_east


def container_derivatives(
    s: ContainerState,
    delta_c: Tensor,
    current_north: Tensor,
    current_east: Tensor,
    shaft_rpm: float,
    current_rate: tuple[Tensor, Tensor] | None = None,
    tau_ext: tuple[Tensor, ...] | None = None,
) -> ContainerState:
    """Time derivative of the container ship under rudder command delta_c (rad, MSS sign) in a NED current."""
    u_c, v_c = _body_current(s.psi, current_north, current_east)
    n_c = torch.full_like(s.n, shaft_rpm)
    d = container_rates(s.u - u_c, s.v - v_c, s.r, s.psi, s.p, s.phi, s.delta, s.n, delta_c, n_c, tau_ext=tau_ext)
    psi_dot = d[5]
    u_dot, v_dot = d[0], d[1]
    if current_rate is not None:
        drift_u, drift_v = _drift(s.psi, current_rate)
        u_dot, v_dot = u_dot + drift_u, v_dot + drift_v
    return ContainerState(
        u_dot + psi_dot * v_c, v_dot - psi_dot * u_c, d[2], d[3] + current_north, d[4] + current_east, *d[5:10]
    )


def tanker_derivatives(
    s: TankerState,
    delta_c: Tensor,
    current_north: Tensor,
    current_east: Tensor,
    shaft_rpm: float,
    depth: float,
    current_rate: tuple[Tensor, Tensor] | None = None,
    tau_ext: tuple[Tensor, ...] | None = None,
) -> TankerState:
    """Time derivative of the tanker under rudder command delta_c (rad, MSS sign) in a NED current."""
    u_c, v_c = _body_current(s.psi, current_north, current_east)
    n_c = torch.full_like(s.n, shaft_rpm)
    d = tanker_rates(s.u - u_c, s.v - v_c, s.r, s.psi, s.delta, s.n, delta_c, n_c, depth, tau_ext=tau_ext)
    u_dot, v_dot = d[0], d[1]
    if current_rate is not None:
        drift_u, drift_v = _drift(s.psi, current_rate)
        u_dot, v_dot = u_dot + drift_u, v_dot + drift_v
    return TankerState(u_dot + s.r * v_c, v_dot - s.r * u_c, d[2], d[3] + current_north, d[4] + current_east, *d[5:8])


def wind_loads_on(vessel: str, s, U0: float, V_w: Tensor, beta_w: Tensor) -> tuple[Tensor, ...]:
    """The wind's BODY loads on `vessel` in state `s` (its velocity over ground): (X, Y, N) in N and N m,
    and for the container ship, which rolls, (X, Y, K, N). Blendermann (1994), `vessel_env.ships.wind`."""
    model = VESSELS[vessel]
    surge = U0 + s.u if vessel == "mariner" else s.u
    V_rw, gamma_rw = relative_wind(surge, s.v, s.psi, V_w, beta_w)
    X, Y, K, N = wind_loads(V_rw, gamma_rw, model.wind_coefficients, model.wind_area)
    return (X, Y, K, N) if vessel == "container" else (X, Y, N)


STATE_TYPES: dict[str, type] = {"mariner": ShipState, "container": ContainerState, "tanker": TankerState}
