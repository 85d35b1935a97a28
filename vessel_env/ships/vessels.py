"""What the task needs to know about each MSS vessel, in one place: its size, rudder, state layout,
sign conventions, nominal operating point and Nomoto model.

The env speaks one action convention for every vessel: the commanded rudder angle in rad, positive
turns the ship to starboard (psi increases), bounded by the vessel's own rudder limit. The MSS models
differ (their module docstrings): `mariner.m` and `container.m` turn to starboard for a positive
command, `tanker.m` to port (MSS's SIMtanker passes -delta_c), so `command_sign` maps the action to
the model's input. The models' actual rudder angles differ in sign too (the Mariner's settles at
-ui, the others' at +delta_c); `rudder_sign` maps it back to the action's sign.

Nominal operating points (documented choices; `steady_speed` computes the straight-running speed,
v = r = delta = 0, from the model; the tanker, like the Mariner, has a thrust-induced sway force
and yaw moment (YT, NT in tanker.m), so at zero rudder it turns slowly and the speed is approximate):
    mariner    U0 = 7.7175 m/s (15 kn), mariner.m's own nominal speed (its u is a perturbation)
    container  80 rpm -> 8.377 m/s in straight running (Son & Nomoto's ship; 160 rpm is the limit)
    tanker     80 rpm (MSS's nominal propeller speed), 100 m water depth -> 8.125 m/s (design 8.23 m/s)

Nomoto (first-order, r/delta = K / (1 + T s)) per vessel, for the heading autopilot's pole
placement. The Mariner keeps MSS SIMmariner's K = 0.185 1/s, T = 107.3 s (the paper's baseline);
the others are least-squares fits (`vessel_env.task.nomoto`) of a +-2 deg rudder step at the
nominal operating point, 800 s (container) or 1500 s (tanker), the response to -2 deg subtracted and
halved so that any bias cancels. `tests/test_vessels.py` refits them. The same fit gives the Mariner
K = 0.1147 1/s, T = 46.8 s: SIMmariner's values are not a fit of this kind (a 2 deg step of the
nonlinear model), and are kept because they are the paper's baseline.

    vessel     K (1/s)   T (s)   how
    mariner    0.185     107.3   MSS SIMmariner.m (a fit as below: 0.1147, 46.8)
    container  0.1206    56.36   fit_nomoto, +-2 deg, 80 rpm, 800 s
    tanker     0.1371    247.5   fit_nomoto, +-2 deg, 80 rpm, 100 m depth, 1500 s
"""

from __future__ import annotations

from dataclasses import dataclass

from vessel_env.ships import container, mariner, tanker
from vessel_env.ships.wind import BLENDERMANN_1994, BlendermannCoefficients, WindArea


def _wind_area(L_oa: float, beam: float, H_M: float, H_F: float, s_L: float) -> WindArea:
    """Projected areas from stated heights: the lateral area's mean height H_M = A_L / L_oa, the frontal
    area's H_F = A_F / beam, the lateral centroid 0.6 H_M above the waterline and s_L forward of midships."""
    return WindArea(A_F=beam * H_F, A_L=L_oa * H_M, s_H=0.6 * H_M, s_L=s_L, L_oa=L_oa)


@dataclass(frozen=True)
class VesselModel:
    name: str
    source: str  # the MSS file this is a port of
    length: float  # m, L_pp (also the unit of the look-ahead: 3 ship lengths)
    beam: float  # m, for drawing the hull
    delta_max: float  # rad, rudder command saturation
    delta_dot_max: float  # rad/s, rudder rate limit
    command_sign: float  # model rudder input = command_sign * action
    rudder_sign: float  # actual rudder in the action's sign = rudder_sign * state delta
    absolute_surge: bool  # u is the absolute surge speed (else a perturbation about U0, mariner.m)
    shaft_rpm: float | None  # rpm, nominal shaft speed (None: no shaft state)
    shaft_rpm_max: float | None  # rpm
    nomoto_K: float  # 1/s
    nomoto_T: float  # s
    # wind: Blendermann (1994)'s coefficients of the vessel's type and its area above the water
    # (docs/conventions.md gives the heights chosen: MSS's models carry no areas)
    wind_coefficients: BlendermannCoefficients
    wind_area: WindArea


MARINER = VesselModel(
    name="mariner",
    source="MSS CRAFT/SHIP/models/mariner.m",
    length=mariner.L_PP,
    beam=23.17,
    delta_max=mariner.DELTA_MAX,
    delta_dot_max=mariner.DELTA_DOT_MAX,
    command_sign=1.0,
    rudder_sign=-1.0,
    absolute_surge=False,
    shaft_rpm=None,
    shaft_rpm_max=None,
    nomoto_K=0.185,  # MSS SIMmariner.m (MODEL.md §1.9)
    nomoto_T=107.3,
    wind_coefficients=BLENDERMANN_1994["cargo_vessel_loaded"],
    wind_area=_wind_area(L_oa=171.8, beam=23.17, H_M=10.0, H_F=16.0, s_L=0.0),
)
CONTAINER = VesselModel(
    name="container",
    source="MSS CRAFT/SHIP/models/container.m",
    length=container.L_PP,
    beam=container.BEAM,
    delta_max=container.DELTA_MAX,
    delta_dot_max=container.DELTA_DOT_MAX,
    command_sign=1.0,
    rudder_sign=1.0,
    absolute_surge=True,
    shaft_rpm=80.0,
    shaft_rpm_max=container.N_MAX,
    nomoto_K=0.1206,  # vessel_env.task.nomoto.fit_nomoto (module docstring)
    nomoto_T=56.36,
    wind_coefficients=BLENDERMANN_1994["container_ship_loaded"],
    wind_area=_wind_area(L_oa=1.04 * container.L_PP, beam=container.BEAM, H_M=14.0, H_F=22.0, s_L=0.0),
)
TANKER = VesselModel(
    name="tanker",
    source="MSS CRAFT/SHIP/models/tanker.m",
    length=tanker.L_PP,
    beam=tanker.BEAM,
    delta_max=tanker.DELTA_MAX,
    delta_dot_max=tanker.DELTA_DOT_MAX,
    command_sign=-1.0,
    rudder_sign=-1.0,
    absolute_surge=True,
    shaft_rpm=80.0,
    shaft_rpm_max=tanker.N_MAX,
    nomoto_K=0.1371,
    nomoto_T=247.5,
    wind_coefficients=BLENDERMANN_1994["tanker_loaded"],
    wind_area=_wind_area(L_oa=325.0, beam=tanker.BEAM, H_M=8.0, H_F=16.0, s_L=-0.15 * 325.0),
)

VESSELS: dict[str, VesselModel] = {v.name: v for v in (MARINER, CONTAINER, TANKER)}


def steady_speed(name: str, shaft_rpm: float | None = None, depth: float = 100.0, U0: float | None = None) -> float:
    """Straight-running surge speed (m/s) of a vessel at a shaft speed (rpm): the root of u_dot(u) = 0
    with v = r = delta = 0 and n = shaft_rpm (float64). The Mariner runs at its U0 (default 7.7175 m/s)."""
    import torch
    from scipy.optimize import brentq

    vessel = VESSELS[name]
    if vessel.shaft_rpm is None:
        return mariner.U0_NOMINAL if U0 is None else U0
    rpm = vessel.shaft_rpm if shaft_rpm is None else shaft_rpm
    z = torch.zeros((), dtype=torch.float64)
    n = torch.tensor(float(rpm), dtype=torch.float64)

    def u_dot(u: float) -> float:
        u_ = torch.tensor(u, dtype=torch.float64)
        if name == "container":
            return float(container.container_rates(u_, z, z, z, z, z, z, n, z, n, strict=True)[0])
        return float(tanker.tanker_rates(u_, z, z, z, z, n, z, n, depth, strict=True)[0])

    return brentq(u_dot, 0.05, 40.0, xtol=1e-12)
