"""Mariner-class cargo vessel, 3-DOF plus rudder servo: a batched torch port of MSS `mariner.m`.

Source: Fossen's Marine Systems Simulator, `CRAFT/SHIP/models/mariner.m` (T. Lauvdal 1994, after
Chislett & Strom-Tejsen 1965, Hy-5, Lyngby). `../shared/refs/mss/MODEL.md` §1 describes exactly what
that file computes; section numbers below refer to it.

State layout, as in MSS (§1.1): x = [u, v, r, x_n, y_e, psi, delta]
    u      m/s    surge velocity *perturbation* about U0 (surge speed = U0 + u)
    v      m/s    sway velocity
    r      rad/s  yaw rate
    x_n    m      North position
    y_e    m      East position
    psi    rad    heading, never wrapped
    delta  rad    actual rudder angle, hydrodynamic sign: in steady state delta = -ui
Input ui (rad): commanded rudder angle, positive ui gives positive r (turn to starboard).

Every function here is elementwise over arbitrary batch shapes, so it runs for one ship or for a
million ships, in float32 or float64, on any device.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

# --- Main particulars (§1.1, §1.2) -----------------------------------------------------------
U0_NOMINAL = 7.7175  # m/s, nominal service speed (15 kn)
L_PP = 160.93  # m, length between perpendiculars, the prime-system length scale
RHO_WATER = 1025.0  # kg/m^3, sea water: the prime system's 1/2 rho L^2 U^2 for external forces (SNAME 1950)
DELTA_MAX = math.radians(40.0)  # rad, rudder command saturation
DELTA_DOT_MAX = math.radians(5.0)  # rad/s, rudder rate limit
# The servo delta_dot = delta_c - delta has an implicit 1 s time constant (§1.6).

# --- Mass and inertia, non-dimensional, prime system (§1.3) ------------------------------------
_m, _Iz, _xG = 798e-5, 39.2e-5, -0.023
_Xudot, _Yvdot, _Yrdot, _Nvdot, _Nrdot = -42e-5, -748e-5, -9.354e-5, 4.646e-5, -43.8e-5
M11 = _m - _Xudot
M22 = _m - _Yvdot
M23 = _m * _xG - _Yrdot
M32 = _m * _xG - _Nvdot
M33 = _Iz - _Nrdot
DET_M22 = M22 * M33 - M23 * M32  # the mass matrix is deliberately non-symmetric (M23 != M32)

# --- Hydrodynamic coefficients, non-dimensional (§1.4) -----------------------------------------
Xu, Xuu, Xuuu, Xvv, Xrr = -184e-5, -110e-5, -215e-5, -899e-5, 18e-5
Xdd, Xudd, Xrv, Xvd, Xuvd = -95e-5, -190e-5, 798e-5, 93e-5, 93e-5

Yv, Yr, Yvvv, Yvvr, Yvu, Yru = -1160e-5, -499e-5, -8078e-5, 15356e-5, -1160e-5, -499e-5
Yd, Yddd, Yud, Yuud, Yvdd, Yvvd = 278e-5, -90e-5, 556e-5, 278e-5, -4e-5, 1190e-5
Y0, Y0u, Y0uu = -4e-5, -8e-5, -4e-5  # propeller asymmetry bias (§1.8)

Nv, Nr, Nvvv, Nvvr, Nvu, Nru = -264e-5, -166e-5, 1636e-5, -5483e-5, -264e-5, -166e-5
Nd, Nddd, Nud, Nuud, Nvdd, Nvvd = -139e-5, 45e-5, -278e-5, -139e-5, 13e-5, -489e-5
N0, N0u, N0uu = 3e-5, 6e-5, 3e-5  # propeller asymmetry bias (§1.8)

# Y and N share one polynomial form (§1.5); the coefficients in the order `_lateral` reads them
Y_COEFFS = (Yv, Yr, Yvvv, Yvvr, Yvu, Yru, Yd, Yddd, Yud, Yuud, Yvdd, Yvvd, Y0, Y0u, Y0uu)
N_COEFFS = (Nv, Nr, Nvvv, Nvvr, Nvu, Nru, Nd, Nddd, Nud, Nuud, Nvdd, Nvvd, N0, N0u, N0uu)


def _lateral(c: tuple[float, ...], up, vp, rp, d, d2, up2, vp2):
    """Sway force Y or yaw moment N (non-dimensional) of §1.5, with the bias block last, given the squares
    up2 = up * up and vp2 = vp * vp (shared by both loads; x * x and x**2 are the same number, and
    x * x * x is x**3)."""
    v_, r_, vvv, vvr, vu, ru, d_, ddd, ud, uud, vdd, vvd, b0, b0u, b0uu = c
    return (
        v_ * vp
        + r_ * rp
        + vvv * (vp2 * vp)
        + vvr * vp2 * rp
        + vu * vp * up
        + ru * rp * up
        + d_ * d
        + ddd * d * d2
        + ud * up * d
        + uud * up2 * d
        + vdd * vp * d2
        + vvd * vp2 * d
        + (b0 + b0u * up + b0uu * up2)
    )


def rudder_rate(delta: Tensor, ui: Tensor) -> Tensor:
    """Rudder servo of §1.6: rate of the actual rudder angle, rad/s.

    `delta` is the actual rudder (MSS sign, rad) and `ui` the command (rad, positive = starboard).
    The command is saturated at +-40 deg, the servo is a 1 s first-order lag, rate-limited at 5 deg/s.
    """
    delta_c = (-ui).clamp(-DELTA_MAX, DELTA_MAX)
    return (delta_c - delta).clamp(-DELTA_DOT_MAX, DELTA_DOT_MAX)


def hydrodynamic_accelerations(
    u: Tensor,
    v: Tensor,
    r: Tensor,
    delta: Tensor,
    U0: float = U0_NOMINAL,
    tau_ext: tuple[Tensor, Tensor, Tensor] | None = None,
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Surge, sway and yaw accelerations of the Mariner (§1.5, §1.7), and the total speed U.

    Args: u (m/s, perturbation about U0), v (m/s), r (rad/s) are velocities *through the water*
    (tensors of any shape, or Python floats);
    delta is the actual rudder angle (rad, MSS sign). Returns (u_dot m/s^2, v_dot m/s^2,
    r_dot rad/s^2, U m/s). The instantaneous speed U, not U0, is the prime-system scale (§1.2).
    `tau_ext` = (X, Y, N), external forces (N) and yaw moment (N m) in BODY axes (wind, waves), enter
    the model in its own units: X' = X / (1/2 rho L^2 U^2), N' = N / (1/2 rho L^3 U^2), added to its
    non-dimensional X, Y, N before the mass matrix.
    """
    U = ((U0 + u) ** 2 + v**2) ** 0.5  # plain arithmetic: also runs on Python floats (benchmarks)
    up = u / U
    vp = v / U
    rp = r * L_PP / U
    d = delta
    d2 = d * d
    up2, vp2 = up * up, vp * vp

    X = (
        Xu * up
        + Xuu * up2
        + Xuuu * (up2 * up)
        + Xvv * vp2
        + Xrr * (rp * rp)
        + Xrv * rp * vp
        + Xdd * d2
        + Xudd * up * d2
        + Xvd * vp * d
        + Xuvd * up * vp * d
    )
    Y = _lateral(Y_COEFFS, up, vp, rp, d, d2, up2, vp2)
    N = _lateral(N_COEFFS, up, vp, rp, d, d2, up2, vp2)
    if tau_ext is not None:
        q = 0.5 * RHO_WATER * L_PP**2 * U * U
        X, Y, N = X + tau_ext[0] / q, Y + tau_ext[1] / q, N + tau_ext[2] / (q * L_PP)
    U2_L = U * U / L_PP
    u_dot = X * U2_L / M11
    v_dot = (M33 * Y - M23 * N) * U2_L / DET_M22
    r_dot = (M22 * N - M32 * Y) * (U2_L / L_PP) / DET_M22
    return u_dot, v_dot, r_dot, U


def mariner(x: Tensor, ui: Tensor | float, U0: float = U0_NOMINAL) -> tuple[Tensor, Tensor]:
    """`[xdot, U] = mariner(x, ui, U0)` with MSS's exact interface, batched.

    Args:
        x: state of shape (..., 7) in MSS layout [u v r x y psi delta] (see module docstring).
        ui: commanded rudder angle in rad, shape (...) (broadcast against x[..., 0]); positive
            ui turns the ship to starboard.
        U0: nominal speed, m/s (MSS default 7.7175 m/s).

    Returns:
        xdot of shape (..., 7) in SI units, and U = sqrt((U0 + u)^2 + v^2) of shape (...), m/s.
    """
    if x.shape[-1] != 7:
        raise ValueError(f"mariner: x must have 7 states in its last dimension, got shape {tuple(x.shape)}")
    ui = torch.as_tensor(ui, dtype=x.dtype, device=x.device)
    u, v, r, _, _, psi, delta = x.unbind(-1)
    u_dot, v_dot, r_dot, U = hydrodynamic_accelerations(u, v, r, delta, U0)
    c, s = torch.cos(psi), torch.sin(psi)
    x_dot = c * (U0 + u) - s * v
    y_dot = s * (U0 + u) + c * v
    delta_dot = rudder_rate(delta, ui)
    xdot = torch.stack(torch.broadcast_tensors(u_dot, v_dot, r_dot, x_dot, y_dot, r, delta_dot), dim=-1)
    return xdot, U
