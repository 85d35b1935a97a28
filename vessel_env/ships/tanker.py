"""Esso 190,000 dwt tanker (van Berlekom & Goddard 1972), 3-DOF plus rudder and shaft, in finite
water depth: a batched torch port of MSS `tanker.m`.

Source: Fossen's Marine Systems Simulator, `CRAFT/SHIP/models/tanker.m` (T. Lauvdal 1994; revised
2001, 2005 for the corrected c = sqrt(cun u n + cnn n^2), 2024), after W. B. van Berlekom and
T. A. Goddard (1972), "Maneuvering of large tankers", Trans. SNAME 80:264-298. L = 304.8 m.

State layout, as in MSS: x = [u, v, r, x_n, y_e, psi, delta, n]
    u      m/s    surge velocity, *absolute*, must be positive (design speed 8.23 m/s)
    v      m/s    sway velocity
    r      rad/s  yaw rate
    x_n    m      North position
    y_e    m      East position
    psi    rad    heading, never wrapped
    delta  rad    actual rudder angle; in steady state delta = delta_c
    n      rpm    actual shaft speed (nominal 80 rpm)
Input ui = [delta_c (rad), n_c (rpm), h (water depth, m)]. **Positive delta_c gives negative r** (a
port turn): MSS's `SIMtanker.m` passes -delta_c. Rudder saturated at 10 deg, rate-limited at
2.33 deg/s; shaft command saturated at 80 rpm; h must be at least 18.5 m (draft 18.46 m).

MSS raises an error for u <= 0 and h < 18.5 m; `tanker` does the same (`ValueError`). Inside the
env (`tanker_rates(..., strict=False)`) u is floored at `U_MIN` for the hydrodynamics (sideslip,
propeller inflow) instead, a documented clamp, never NaN; the depth is checked at configuration.

Elementwise over arbitrary batch shapes, any dtype and device.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

L_PP = 304.8  # m
# The model's forces are per unit mass (Van Berlekom & Goddard 1972); an external force enters as
# force / MASS. MASS = rho C_B L B T of the Esso Osaka's hull (B 47.17 m, T 18.46 m, C_B 0.831; ours,
# from the ship's published particulars: tanker.m carries none)
BEAM = 47.17  # m (Esso Osaka), for drawing and the wind's areas
DRAFT = 18.46  # m
MASS = 1025.0 * 0.831 * L_PP * BEAM * DRAFT  # kg, ~2.26e8
DEPTH_MIN = 18.5  # m, MSS's check on the water depth
DELTA_MAX = math.radians(10.0)  # rad
DELTA_DOT_MAX = math.radians(2.33)  # rad/s
N_MAX = 80.0  # rpm
U_MIN = 0.1  # m/s, surge floor of the env's non-strict model (MSS raises for u <= 0)

_t, _Tm = 0.22, 50.0  # thrust deduction; s, shaft time constant
_cun, _cnn = 0.605, 38.2
_Tuu, _Tun, _Tnn = -0.00695, -0.00063, 0.0000354
_m11, _m22, _m33 = 1.050, 2.020, 0.1232  # 1 - Xudot, 1 - Yvdot, kz^2 - Nrdot
_d11, _d22, _d33 = 2.020, -0.752, -0.231  # 1 + Xvr, Yur - 1, Nur - xG
YT, NT = 0.04, -0.02
Xuu, Xvv, Xccdd, Xccbd = -0.0377, 0.3, -0.093, 0.152
Yvv, Yuv, Yccd, Yccbbd = -2.400, -1.205, 0.208, -2.16
Nvr, Nuv, Nccd, Nccbbd = -0.300, -0.451, -0.098, 0.688
# shallow-water terms, multiplied by z = T / (h - T)
Xuuz, Xudotz, Xvrz, Xvvzz = -0.0061, -0.05, 0.387, 0.0125
Yvdotz, Yurz, Yvvz, Yuvz_deep, Yccbbdz = -0.387, 0.182, -1.5, 0.0, -0.191
Nrdotz, Nurz, Nvrz, Nuvz, Nccbbdz = -0.0045, -0.047, -0.120, -0.241, 0.344


def depth_ratio(h: float | Tensor) -> tuple[float | Tensor, float | Tensor]:
    """z = T / (h - T) and the shallow-water Yuvz (-0.85 (1 - 0.8 / z) once z >= 0.8, else 0)."""
    z = DRAFT / (h - DRAFT)
    if isinstance(z, Tensor):
        return z, torch.where(z >= 0.8, -0.85 * (1 - 0.8 / z), Yuvz_deep)
    return z, (-0.85 * (1 - 0.8 / z) if z >= 0.8 else Yuvz_deep)


def tanker_rates(
    u: Tensor, v: Tensor, r: Tensor, psi: Tensor, delta: Tensor, n: Tensor,
    delta_c: Tensor, n_c: Tensor, h: float | Tensor, strict: bool = False,
    tau_ext: tuple[Tensor, Tensor, Tensor] | None = None,
) -> tuple[Tensor, ...]:  # fmt: skip
    """The eight state derivatives of `tanker.m` (MSS order, SI units; n_dot in rpm/s) and U (m/s).

    With `strict=False` the hydrodynamics see u floored at U_MIN (MSS would raise). `tau_ext` =
    (X, Y, N), external forces (N) and yaw moment (N m) in BODY axes (wind, waves), enter the model in
    its own units: per unit mass, X / MASS added to its X force and N / MASS to its N before the mass
    ratios m11, m22, m33.
    """
    L = L_PP
    U = torch.sqrt(u * u + v * v)  # squares as products: the same numbers as x**2, without its Python wrapper
    uh = u if strict else u.clamp_min(U_MIN)
    uh2, v2 = uh * uh, v * v
    n_rps = n / 60.0
    z, Yuvz = depth_ratio(h)

    delta_c = delta_c.clamp(-DELTA_MAX, DELTA_MAX)
    delta_dot = (delta_c - delta).clamp(-DELTA_DOT_MAX, DELTA_DOT_MAX)
    n_c = (n_c / 60.0).clamp(-N_MAX / 60.0, N_MAX / 60.0)
    n_dot = 1 / _Tm * (n_c - n_rps) * 60.0

    beta = torch.atan(v / uh)
    gT = 1 / L * _Tuu * uh2 + _Tun * uh * n_rps + L * _Tnn * n_rps.abs() * n_rps
    c = torch.sqrt(_cun * uh * n_rps + _cnn * (n_rps * n_rps))
    cc = c.abs() * c
    bb = beta.abs() * beta * delta.abs()

    gX = (1 / L) * (
        Xuu * uh2
        + L * _d11 * v * r
        + Xvv * v2
        + Xccdd * cc * (delta * delta)
        + Xccbd * cc * beta * delta
        + L * gT * (1 - _t)
        + Xuuz * uh2 * z
        + L * Xvrz * v * r * z
        + Xvvzz * v2 * (z * z)
    )
    gY = (1 / L) * (
        Yuv * uh * v
        + Yvv * v.abs() * v
        + Yccd * cc * delta
        + L * _d22 * uh * r
        + Yccbbd * cc * bb
        + YT * gT * L
        + L * Yurz * uh * r * z
        + Yuvz * uh * v * z
        + Yvvz * v.abs() * v * z
        + Yccbbdz * cc * bb * z
    )
    gLN = (
        Nuv * uh * v
        + L * Nvr * v.abs() * r
        + Nccd * cc * delta
        + L * _d33 * uh * r
        + Nccbbd * cc * bb
        + L * NT * gT
        + L * Nurz * uh * r * z
        + Nuvz * uh * v * z
        + L * Nvrz * v.abs() * r * z
        + Nccbbdz * cc * bb * z
    )
    if tau_ext is not None:
        gX, gY, gLN = gX + tau_ext[0] / MASS, gY + tau_ext[1] / MASS, gLN + tau_ext[2] / MASS
    m11 = _m11 - Xudotz * z
    m22 = _m22 - Yvdotz * z
    m33 = _m33 - Nrdotz * z
    cp, sp = torch.cos(psi), torch.sin(psi)
    return (
        gX / m11,
        gY / m22,
        gLN / (L**2 * m33),
        cp * u - sp * v,
        sp * u + cp * v,
        r,
        delta_dot,
        n_dot,
        U,
    )


def tanker(x: Tensor, ui: Tensor) -> tuple[Tensor, Tensor]:
    """`[xdot, U] = tanker(x, ui)` with MSS's interface, batched.

    Args:
        x: state of shape (..., 8), MSS layout [u v r x y psi delta n] (module docstring).
        ui: inputs of shape (..., 3): [delta_c (rad; positive turns to *port*), n_c (rpm), h (m)].

    Returns:
        xdot of shape (..., 8) in SI units (n_dot in rpm/s), and U = sqrt(u^2 + v^2), shape (...).

    Raises ValueError, as MSS does, when u <= 0 or h < 18.5 m anywhere in the batch.
    """
    if x.shape[-1] != 8:
        raise ValueError(f"tanker: x must have 8 states in its last dimension, got shape {tuple(x.shape)}")
    ui = torch.as_tensor(ui, dtype=x.dtype, device=x.device)
    if ui.shape[-1] != 3:
        raise ValueError(f"tanker: ui must be [delta_c, n_c, h] in its last dimension, got shape {tuple(ui.shape)}")
    u, v, r, _, _, psi, delta, n = x.unbind(-1)
    h = ui[..., 2]
    if not (h >= DEPTH_MIN).all():
        raise ValueError(f"tanker: the water depth h must be at least {DEPTH_MIN} m (draft {DRAFT} m), got {h.min()}")
    if not (u > 0).all():
        raise ValueError("tanker: the surge speed u must be greater than zero")
    *xdot, U = tanker_rates(u, v, r, psi, delta, n, ui[..., 0], ui[..., 1], h, strict=True)
    return torch.stack(torch.broadcast_tensors(*xdot), dim=-1), U
