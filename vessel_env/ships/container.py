"""High-speed container ship (Son & Nomoto 1982), 4-DOF plus rudder and shaft: a batched torch port
of MSS `container.m`.

Source: Fossen's Marine Systems Simulator, `CRAFT/SHIP/models/container.m` (T. Lauvdal 1994,
revised T. I. Fossen 2001), after Son & Nomoto (1982), "On the coupled motion of steering and
rolling of a high speed container ship", J.S.N.A. Japan 150. L = 175 m.

State layout, as in MSS: x = [u, v, r, x_n, y_e, psi, p, phi, delta, n]
    u      m/s    surge velocity, *absolute* (not a perturbation, unlike `mariner`)
    v      m/s    sway velocity
    r      rad/s  yaw rate
    x_n    m      North position
    y_e    m      East position
    psi    rad    heading, never wrapped
    p      rad/s  roll rate
    phi    rad    roll angle
    delta  rad    actual rudder angle; in steady state delta = delta_c
    n      rpm    actual shaft speed
Input ui = [delta_c (rad), n_c (rpm)]; positive delta_c gives positive r (a starboard turn).
Rudder saturated at 10 deg, rate-limited at 5 deg/s; shaft command saturated at 160 rpm.

MSS raises an error for U <= 0 or n <= 0; `container` does the same (`ValueError`). Inside the
env (`container_rates(..., strict=False)`) U is floored at `U_MIN`, n at `N_MIN`, the advance ratio at
`J_MIN` and the rudder inflow at `UR_MIN` instead, so a stopped ship stays finite (documented clamps,
far outside normal running, never NaN).

Elementwise over arbitrary batch shapes, any dtype and device.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

L_PP = 175.0  # m, length between perpendiculars
BEAM = 25.4  # m
DELTA_MAX = math.radians(10.0)  # rad, rudder command saturation
DELTA_DOT_MAX = math.radians(5.0)  # rad/s, rudder rate limit
N_MAX = 160.0  # rpm, shaft command saturation
U_MIN = 0.1  # m/s, speed floor of the env's non-strict model (MSS raises for U <= 0)
N_MIN = 1.0  # rpm, shaft-speed floor of the env's non-strict model (MSS raises for n <= 0)
J_MIN = 1e-3  # advance-ratio floor of the non-strict model (J -> 0 at rest; normal running J ~ 0.5)
UR_MIN = 1e-6  # non-dimensional rudder inflow floor of the non-strict model

# --- Non-dimensional masses and inertias (Son & Nomoto; MSS values) ---------------------------
_m, _mx, _my = 0.00792, 0.000238, 0.007049
_Ix, _alphay, _lx, _ly, _Iz = 0.0000176, 0.05, 0.0313, 0.0313, 0.000456
_Jx, _Jz = 0.0000034, 0.000419
M11 = _m + _mx
M22 = _m + _my
M32 = -_my * _ly
M42 = _my * _alphay
M33 = _Ix + _Jx
M44 = _Iz + _Jz
DET_M = M22 * M33 * M44 - M32**2 * M44 - M42**2 * M33

# --- Main dimensions ----------------------------------------------------------------------------
_g, _nabla, _rho = 9.81, 21222.0, 1025.0  # m/s^2, m^3 displacement, kg/m^3
_AR, _Delta, _D = 33.0376, 1.8219, 6.533  # m^2 rudder area, rudder aspect ratio, m propeller diameter
_GM = 0.3 / L_PP  # metacentric height, non-dimensional
_t = 0.175  # thrust deduction

# --- Hydrodynamic derivatives, non-dimensional ----------------------------------------------------
Xuu, Xvr, Xrr, Xphiphi, Xvv = -0.0004226, -0.00311, 0.00020, -0.00020, -0.00386
# K, Y and N share one polynomial in (v, r, p, phi); coefficients in the order `_lateral` reads them
K_COEFFS = (
    0.0003026, -0.000063, -0.0000075, -0.000021, 0.002843, -0.0000462,
    -0.000588, 0.0010565, -0.0012012, -0.0000793, -0.000243, 0.00003569,
)  # fmt: skip
Y_COEFFS = (
    -0.0116, 0.00242, 0.0, -0.000063, -0.109, 0.00177,
    0.0214, -0.0405, 0.04605, 0.00304, 0.009325, -0.001368,
)  # fmt: skip
N_COEFFS = (
    -0.0038545, -0.00222, 0.000213, -0.0001424, 0.001492, -0.00229,
    -0.0424, 0.00156, -0.019058, -0.0053766, -0.0038592, 0.0024195,
)  # fmt: skip

# --- Propeller and rudder -------------------------------------------------------------------------
_kk, _epsilon, _xR = 0.631, 0.921, -0.5
_wp, _tau, _xp = 0.184, 1.09, -0.526
_cpv, _cpr, _ga = 0.0, 0.0, 0.088
_cRr, _cRrrr, _cRrrv = -0.156, -0.275, 1.96
_cRX, _aH, _zR, _xH = 0.71, 0.237, 0.033, -0.48


def _lateral(c: tuple[float, ...], v, r, p, phi, v2, r2, phi2):
    """Sway force, roll or yaw moment (non-dimensional), hull terms in (v, r, p, phi), given the squares
    v2 = v * v, r2 = r * r, phi2 = phi * phi (shared by the three loads; x * x and x**2 are the same
    number, and x * x * x is x**3)."""
    cv, cr, cp, cphi, vvv, rrr, vvr, vrr, vvphi, vphiphi, rrphi, rphiphi = c
    return (
        cv * v
        + cr * r
        + cp * p
        + cphi * phi
        + vvv * (v2 * v)
        + rrr * (r2 * r)
        + vvr * v2 * r
        + vrr * v * r2
        + vvphi * v2 * phi
        + vphiphi * v * phi2
        + rrphi * r2 * phi
        + rphiphi * r * phi2
    )


def rudder_and_shaft_rates(delta: Tensor, n: Tensor, delta_c: Tensor, n_c: Tensor) -> tuple[Tensor, Tensor]:
    """Rudder servo (1 s lag, saturated, rate-limited) and shaft dynamics: (delta_dot rad/s, n_dot rpm/s)."""
    delta_c = delta_c.clamp(-DELTA_MAX, DELTA_MAX)
    delta_dot = (delta_c - delta).clamp(-DELTA_DOT_MAX, DELTA_DOT_MAX)
    n_c = (n_c / 60.0).clamp(-N_MAX / 60.0, N_MAX / 60.0)  # rps
    n_rps = n / 60.0
    Tm = torch.where(n_rps > 0.3, 5.65 / n_rps, 18.83)  # s, shaft time constant
    return delta_dot, (n_c - n_rps) / Tm * 60.0


def container_rates(
    u: Tensor, v: Tensor, r: Tensor, psi: Tensor, p: Tensor, phi: Tensor, delta: Tensor, n: Tensor,
    delta_c: Tensor, n_c: Tensor, strict: bool = False,
    tau_ext: tuple[Tensor, Tensor, Tensor, Tensor] | None = None,
) -> tuple[Tensor, ...]:  # fmt: skip
    """The ten state derivatives of `container.m` (MSS order, SI units) and U (m/s).

    Arguments are the state variables and inputs in MSS units (module docstring). With
    `strict=False` U and n are floored at U_MIN and N_MIN (MSS would raise). `tau_ext` = (X, Y, K, N),
    external forces (N) and roll and yaw moments (N m) in BODY axes (wind, waves), enter the model in
    its own units, container.m's 1/2 rho L^2 U^2 (forces) and 1/2 rho L^3 U^2 (moments), added to its
    non-dimensional X, Y, K, N before the mass matrix.
    """
    U = torch.sqrt(u * u + v * v)
    n_pos = n
    if not strict:
        U = U.clamp_min(U_MIN)
        n_pos = n.clamp_min(N_MIN)
    L = L_PP
    un, vn = u / U, v / U
    pn, rn = p * L / U, r * L / U
    n_rps = n_pos / 60.0
    U2, vn2, rn2, phi2 = U * U, vn * vn, rn * rn, phi * phi

    W = _rho * _g * _nabla / (_rho * L**2 * U2 / 2)
    vR = _ga * vn + _cRr * rn + _cRrrr * (rn2 * rn) + _cRrrv * rn2 * vn
    wake = vn + _xp * rn
    uP = un * ((1 - _wp) + _tau * (wake * wake + _cpv * vn + _cpr * rn))
    J = uP * U / (n_rps * _D)
    if not strict:  # a ship at rest: J -> 0 and uR -> 0 would make uR and atan(vR / uR) NaN
        J = torch.where(J.abs() < J_MIN, J_MIN, J)
    KT = 0.527 - 0.455 * J
    uR = uP * _epsilon * torch.sqrt(1 + 8 * _kk * KT / (math.pi * (J * J)))
    if not strict:
        uR = torch.where(uR.abs() < UR_MIN, UR_MIN, uR)
    alphaR = delta + torch.atan(vR / uR)
    FN = -((6.13 * _Delta) / (_Delta + 2.25)) * (_AR / L**2) * (uR * uR + vR * vR) * torch.sin(alphaR)
    T = 2 * _rho * _D**4 / (U2 * L**2 * _rho) * KT * n_rps * n_rps.abs()

    cd, sd = torch.cos(delta), torch.sin(delta)
    X = (
        Xuu * (un * un)
        + (1 - _t) * T
        + Xvr * vn * rn
        + Xvv * vn2
        + Xrr * rn2
        + Xphiphi * phi2
        + _cRX * FN * sd
        + (_m + _my) * vn * rn
    )
    hull = (vn, rn, pn, phi, vn2, rn2, phi2)
    Y = _lateral(Y_COEFFS, *hull) + (1 + _aH) * FN * cd - (_m + _mx) * un * rn
    K = _lateral(K_COEFFS, *hull) - (1 + _aH) * _zR * FN * cd + _mx * _lx * un * rn - W * _GM * phi
    N = _lateral(N_COEFFS, *hull) + (_xR + _aH * _xH) * FN * cd
    if tau_ext is not None:
        q = 0.5 * _rho * L**2 * U2
        X, Y = X + tau_ext[0] / q, Y + tau_ext[1] / q
        K, N = K + tau_ext[2] / (q * L), N + tau_ext[3] / (q * L)

    U2_L = U2 / L
    u_dot = X * U2_L / M11
    v_dot = -((-M33 * M44 * Y + M32 * M44 * K + M42 * M33 * N) / DET_M) * U2_L
    r_dot = ((-M42 * M33 * Y + M32 * M42 * K + N * M22 * M33 - N * M32**2) / DET_M) * (U2_L / L)
    p_dot = ((-M32 * M44 * Y + K * M22 * M44 - K * M42**2 + M32 * M42 * N) / DET_M) * (U2_L / L)
    c, s, cphi = torch.cos(psi), torch.sin(psi), torch.cos(phi)
    x_dot = (c * un - s * cphi * vn) * U
    y_dot = (s * un + c * cphi * vn) * U
    psi_dot = cphi * rn * (U / L)
    phi_dot = pn * (U / L)
    delta_dot, n_dot = rudder_and_shaft_rates(delta, n, delta_c, n_c)
    return u_dot, v_dot, r_dot, x_dot, y_dot, psi_dot, p_dot, phi_dot, delta_dot, n_dot, U


def container(x: Tensor, ui: Tensor) -> tuple[Tensor, Tensor]:
    """`[xdot, U] = container(x, ui)` with MSS's interface, batched.

    Args:
        x: state of shape (..., 10), MSS layout [u v r x y psi p phi delta n] (module docstring).
        ui: inputs of shape (..., 2): [delta_c (rad, positive turns to starboard), n_c (rpm)].

    Returns:
        xdot of shape (..., 10) in SI units (n_dot in rpm/s), and U = sqrt(u^2 + v^2), shape (...).

    Raises ValueError, as MSS does, when U <= 0 or n <= 0 anywhere in the batch.
    """
    if x.shape[-1] != 10:
        raise ValueError(f"container: x must have 10 states in its last dimension, got shape {tuple(x.shape)}")
    ui = torch.as_tensor(ui, dtype=x.dtype, device=x.device)
    if ui.shape[-1] != 2:
        raise ValueError(f"container: ui must be [delta_c, n_c] in its last dimension, got shape {tuple(ui.shape)}")
    u, v, r, _, _, psi, p, phi, delta, n = x.unbind(-1)
    if not (u**2 + v**2 > 0).all():
        raise ValueError("container: the ship must have speed U = sqrt(u^2 + v^2) greater than zero")
    if not (n > 0).all():
        raise ValueError("container: the shaft speed n (rpm) must be greater than zero")
    *xdot, U = container_rates(u, v, r, psi, p, phi, delta, n, ui[..., 0], ui[..., 1], strict=True)
    return torch.stack(torch.broadcast_tensors(*xdot), dim=-1), U
