"""Wind loads on a merchant ship: Blendermann (1994)'s coefficients from the relative wind (Fossen 2021, §10.1).

Pure tensor functions over (B,) batches; SI units and radians. The relative wind (Fossen 2021, eqs. 10.8-10.10):
with the wind's speed V_w (m/s) and the direction it blows *towards* beta_w (rad, from North to East,
as the current's beta_c), its BODY components are u_w = V_w cos(beta_w - psi), v_w = V_w sin(beta_w - psi),
and relative to the ship moving at (u, v) over ground

    u_rw = u - u_w,  v_rw = v - v_w,  V_rw = sqrt(u_rw^2 + v_rw^2),  gamma_rw = -atan2(v_rw, u_rw)

so gamma_rw = 0 is a head wind and gamma_rw = -pi/2 a wind from starboard, which pushes the ship to
port (negative Y). The loads, with the air's density rho_a, the frontal and lateral projected areas
A_F, A_L (m^2) and the length overall L_oa (m):

    X_w = q A_F C_X,  Y_w = q A_L C_Y,  K_w = q A_L H_M C_K,  N_w = q A_L L_oa C_N,  q = 1/2 rho_a V_rw^2

and Blendermann's coefficients, for 0 <= gamma <= pi,

    C_X = -C_Dl,AF cos(gamma) / D,  C_Y = C_Dt sin(gamma) / D,  D = 1 - delta/2 (1 - C_Dl / C_Dt) sin^2(2 gamma)
    C_K = kappa (s_H / H_M) C_Y,    C_N = (s_L / L_oa - 0.18 (gamma - pi/2)) C_Y

with C_Dl,AF the bow value for gamma <= pi/2 and the stern value beyond, C_Dl = C_Dl,AF A_F / A_L,
H_M = A_L / L_oa, s_H the height of the lateral area's centroid above the waterline and s_L its
distance forward of the main section. A ship is symmetric port to starboard, so the coefficients at
-gamma are C_X's at gamma and the negatives of C_Y's, C_K's and C_N's. MSS's `blendermann94.m` agrees
with these for gamma in [0, pi] (tested against its Octave output); for negative angles it evaluates
the 0 <= gamma <= pi formula of C_N as it stands, whose moment is then not that of the mirrored wind.
(Its help text calls sH horizontal and sL vertical; its formulas use them as above.)
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor

RHO_AIR = 1.224  # kg/m^3, MSS's `blendermann94.m` value


class BlendermannCoefficients(NamedTuple):
    """One ship type's row of Blendermann (1994)'s table (Fossen 2021, Table 10.2)."""

    CD_t: float  # transverse drag coefficient
    CD_l_bow: float  # longitudinal drag coefficient over A_F, head wind (gamma = 0)
    CD_l_stern: float  # ... and following wind (gamma = pi)
    delta: float  # cross-force parameter
    kappa: float  # rolling-moment factor


# Blendermann (1994), Table 2 (as MSS's blendermann94.m numbers them 1-17)
BLENDERMANN_1994: dict[str, BlendermannCoefficients] = {
    "car_carrier": BlendermannCoefficients(0.95, 0.55, 0.60, 0.80, 1.2),
    "cargo_vessel_loaded": BlendermannCoefficients(0.85, 0.65, 0.55, 0.40, 1.7),
    "cargo_vessel_container_on_deck": BlendermannCoefficients(0.85, 0.55, 0.50, 0.40, 1.4),
    "container_ship_loaded": BlendermannCoefficients(0.90, 0.55, 0.55, 0.40, 1.4),
    "destroyer": BlendermannCoefficients(0.85, 0.60, 0.65, 0.65, 1.1),
    "diving_support_vessel": BlendermannCoefficients(0.90, 0.60, 0.80, 0.55, 1.7),
    "drilling_vessel": BlendermannCoefficients(1.00, 0.85, 0.925, 0.10, 1.7),
    "ferry": BlendermannCoefficients(0.90, 0.45, 0.50, 0.80, 1.1),
    "fishing_vessel": BlendermannCoefficients(0.95, 0.70, 0.70, 0.40, 1.1),
    "lng_tanker": BlendermannCoefficients(0.70, 0.60, 0.65, 0.50, 1.1),
    "offshore_supply_vessel": BlendermannCoefficients(0.90, 0.55, 0.80, 0.55, 1.2),
    "passenger_liner": BlendermannCoefficients(0.90, 0.40, 0.40, 0.80, 1.2),
    "research_vessel": BlendermannCoefficients(0.85, 0.55, 0.65, 0.60, 1.4),
    "speed_boat": BlendermannCoefficients(0.90, 0.55, 0.60, 0.60, 1.1),
    "tanker_loaded": BlendermannCoefficients(0.70, 0.90, 0.55, 0.40, 3.1),
    "tanker_in_ballast": BlendermannCoefficients(0.70, 0.75, 0.55, 0.40, 2.2),
    "tender": BlendermannCoefficients(0.85, 0.55, 0.55, 0.65, 1.1),
}


class WindArea(NamedTuple):
    """A ship above the water: projected areas (m^2), the lateral area's centroid (m) and length (m)."""

    A_F: float  # frontal projected area
    A_L: float  # lateral projected area
    s_H: float  # height of the lateral area's centroid above the waterline
    s_L: float  # distance of the lateral area's centroid forward of the main section
    L_oa: float  # length overall


class WindCoefficients(NamedTuple):
    C_X: Tensor
    C_Y: Tensor
    C_K: Tensor
    C_N: Tensor


def relative_wind(u: Tensor, v: Tensor, psi: Tensor, V_w: Tensor, beta_w: Tensor) -> tuple[Tensor, Tensor]:
    """V_rw (m/s) and gamma_rw (rad, 0 head wind, -pi/2 from starboard) of a wind of speed V_w blowing
    towards beta_w, seen from a ship at heading psi moving at surge u and sway v (m/s, over ground)."""
    u_rw = u - V_w * torch.cos(beta_w - psi)
    v_rw = v - V_w * torch.sin(beta_w - psi)
    return torch.hypot(u_rw, v_rw), -torch.atan2(v_rw, u_rw)


def blendermann_coefficients(gamma_rw: Tensor, c: BlendermannCoefficients, area: WindArea) -> WindCoefficients:
    """C_X, C_Y, C_K, C_N at the relative wind angle gamma_rw (rad, in [-pi, pi]), mirrored for negative angles."""
    gamma = gamma_rw.abs()
    side = torch.where(gamma_rw < 0, -torch.ones_like(gamma), torch.ones_like(gamma))
    CD_l_AF = torch.where(
        gamma <= math.pi / 2, torch.full_like(gamma, c.CD_l_bow), torch.full_like(gamma, c.CD_l_stern)
    )
    CD_l = CD_l_AF * area.A_F / area.A_L
    den = 1 - 0.5 * c.delta * (1 - CD_l / c.CD_t) * torch.sin(2 * gamma) ** 2
    C_X = -CD_l_AF * torch.cos(gamma) / den
    C_Y = c.CD_t * torch.sin(gamma) / den
    H_M = area.A_L / area.L_oa
    C_K = c.kappa * (area.s_H / H_M) * C_Y
    C_N = (area.s_L / area.L_oa - 0.18 * (gamma - math.pi / 2)) * C_Y
    return WindCoefficients(C_X, side * C_Y, side * C_K, side * C_N)


def wind_loads(
    V_rw: Tensor, gamma_rw: Tensor, c: BlendermannCoefficients, area: WindArea
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The wind's surge force X_w (N), sway force Y_w (N), roll moment K_w and yaw moment N_w (N m)."""
    coeffs = blendermann_coefficients(gamma_rw, c, area)
    q = 0.5 * RHO_AIR * V_rw**2
    return (
        q * coeffs.C_X * area.A_F,
        q * coeffs.C_Y * area.A_L,
        q * coeffs.C_K * area.A_L * (area.A_L / area.L_oa),  # over the mean height H_M
        q * coeffs.C_N * area.A_L * area.L_oa,
    )
