"""Wind loads: Blendermann (1994)'s coefficients against MSS `blendermann94.m` run under Octave
(tests/data/mss/wind), the relative wind, and the symmetry a port-starboard symmetric ship has."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from vessel_env.ships.wind import (
    BLENDERMANN_1994,
    RHO_AIR,
    WindArea,
    blendermann_coefficients,
    relative_wind,
    wind_loads,
)
from vessel_env.task.config import WindConfig

REFS = Path(__file__).parent / "data" / "mss" / "wind"
MSS_NUMBERS = {2: "cargo_vessel_loaded", 4: "container_ship_loaded", 15: "tanker_loaded"}


def _case(number: int):
    rows = (line.split() for line in (REFS / f"blendermann94_vessel{number}_inputs.txt").read_text().splitlines())
    p = {row[0]: float(row[1]) for row in rows}
    area = WindArea(A_F=p["AFw"], A_L=p["ALw"], s_H=p["sH"], s_L=p["sL"], L_oa=p["Loa"])
    ref = np.genfromtxt(REFS / f"blendermann94_vessel{number}.csv", delimiter=",", names=True)
    return p, area, ref


@pytest.mark.parametrize("number", sorted(MSS_NUMBERS))
def test_coefficients_and_loads_are_msss_for_winds_from_starboard_to_port_over_the_bow_to_the_stern(number):
    """gamma in [0, pi]: the range Blendermann's formulas are written for."""
    p, area, ref = _case(number)
    ref = ref[ref["gamma_r_rad"] >= 0]
    gamma = torch.from_numpy(ref["gamma_r_rad"].copy())
    c = BLENDERMANN_1994[MSS_NUMBERS[number]]
    ours = blendermann_coefficients(gamma, c, area)
    for name in ("C_X", "C_Y", "C_K", "C_N"):
        np.testing.assert_allclose(getattr(ours, name).numpy(), ref[name.replace("_", "")], rtol=1e-12, atol=1e-15)
    X, Y, _, N = wind_loads(torch.full_like(gamma, p["V_r"]), gamma, c, area)
    for value, column in ((X, "tau_X_N"), (Y, "tau_Y_N"), (N, "tau_N_Nm")):
        np.testing.assert_allclose(value.numpy(), ref[column], rtol=1e-12, atol=1e-6)


@pytest.mark.parametrize("number", sorted(MSS_NUMBERS))
def test_a_mirrored_wind_mirrors_the_loads_where_mss_does_not(number):
    """The wind at -gamma is the wind at gamma seen in a mirror: the same surge force, the opposite sway
    force and moments. MSS evaluates its C_N formula at negative angles as it stands; where the two
    differ it is MSS's moment that is not mirrored."""
    _, area, ref = _case(number)
    c = BLENDERMANN_1994[MSS_NUMBERS[number]]
    gamma = torch.from_numpy(ref["gamma_r_rad"].copy())
    ours = blendermann_coefficients(gamma, c, area)
    mirrored = blendermann_coefficients(-gamma, c, area)
    torch.testing.assert_close(mirrored.C_X, ours.C_X, rtol=0, atol=1e-15)
    for name in ("C_Y", "C_K", "C_N"):
        torch.testing.assert_close(getattr(mirrored, name), -getattr(ours, name), rtol=0, atol=1e-15)
    negative = ref["gamma_r_rad"] < 0
    np.testing.assert_allclose(ours.C_Y.numpy()[negative], ref["CY"][negative], rtol=1e-12, atol=1e-15)
    mss_mirror = ref["CN"][negative] + ref["CN"][::-1][negative]  # C_N(-g) + C_N(g) in MSS: 0 if mirrored
    assert np.abs(mss_mirror).max() > 0.05


def test_relative_wind_angles_and_speeds():
    """A ship at rest heading North: a wind blowing towards the West comes from starboard (-pi/2) and
    pushes it to port; one blowing towards the South is a head wind; a ship at 5 m/s in calm air
    meets a 5 m/s head wind."""
    zero = torch.zeros(1, dtype=torch.float64)
    V, gamma = relative_wind(zero, zero, zero, zero + 10.0, zero - math.pi / 2)
    assert V.item() == pytest.approx(10.0) and gamma.item() == pytest.approx(-math.pi / 2)
    area = WindArea(A_F=500.0, A_L=2000.0, s_H=10.0, s_L=0.0, L_oa=170.0)
    X, Y, _, _ = wind_loads(V, gamma, BLENDERMANN_1994["cargo_vessel_loaded"], area)
    assert Y.item() < 0 and abs(X.item()) < 1e-6 * abs(Y.item())
    V, gamma = relative_wind(zero, zero, zero + 0.3, zero + 10.0, zero + 0.3 + math.pi)
    assert V.item() == pytest.approx(10.0) and gamma.item() == pytest.approx(0.0, abs=1e-12)
    V, gamma = relative_wind(zero + 5.0, zero, zero, zero, zero)
    assert V.item() == pytest.approx(5.0) and gamma.item() == pytest.approx(0.0)
    X, _, _, _ = wind_loads(V, gamma, BLENDERMANN_1994["cargo_vessel_loaded"], area)
    assert X.item() == pytest.approx(-0.5 * RHO_AIR * 25.0 * 500.0 * 0.65)  # drag astern, C_X = -C_Dl,AF


# --- the loads in each MSS model's own units, and the wind in the env -------------------------------


def _one(value: float) -> torch.Tensor:
    return torch.tensor([value], dtype=torch.float64)


def test_an_external_force_enters_each_model_as_force_over_its_mass_and_added_mass():
    """A surge force X (N) changes u_dot by X / (m + added mass) in SI, in each model's units: the
    prime system's 1/2 rho L^3 M11 on mariner.m and container.m, tanker.m's per-unit-mass MASS m11;
    a yaw moment N changes r_dot by N over the yaw inertia the same way."""
    from vessel_env.ships import container, mariner, tanker

    X, N = 2.0e5, 3.0e7
    zero = _one(0.0)
    half_rho_L3 = 0.5 * mariner.RHO_WATER * mariner.L_PP**3
    calm = mariner.hydrodynamic_accelerations(_one(0.1), _one(0.2), _one(0.001), _one(0.05))
    pushed = mariner.hydrodynamic_accelerations(
        _one(0.1), _one(0.2), _one(0.001), _one(0.05), tau_ext=(_one(X), zero, zero)
    )
    assert (pushed[0] - calm[0]).item() * half_rho_L3 * mariner.M11 == pytest.approx(X, rel=1e-9)
    assert torch.equal(pushed[2], calm[2])
    turned = mariner.hydrodynamic_accelerations(
        _one(0.1), _one(0.2), _one(0.001), _one(0.05), tau_ext=(zero, zero, _one(N))
    )
    # r_dot = (M22 N' - M32 Y') ... / det: the moment's share through the inverse mass matrix
    expected = N / (half_rho_L3 * mariner.L_PP**2) * mariner.M22 / mariner.DET_M22
    assert (turned[2] - calm[2]).item() == pytest.approx(expected, rel=1e-9)

    args = (_one(8.0), _one(0.2), _one(0.001), _one(0.0), _one(0.0), _one(0.01), _one(0.05), _one(80.0))
    inputs = (_one(0.05), _one(80.0))
    c_calm = container.container_rates(*args, *inputs)
    c_push = container.container_rates(*args, *inputs, tau_ext=(_one(X), zero, zero, zero))
    half_rho_L3 = 0.5 * container._rho * container.L_PP**3
    assert (c_push[0] - c_calm[0]).item() * half_rho_L3 * container.M11 == pytest.approx(X, rel=1e-9)

    t_args = (_one(8.0), _one(0.2), _one(0.001), _one(0.0), _one(0.05), _one(80.0), _one(0.05), _one(80.0), 100.0)
    t_calm = tanker.tanker_rates(*t_args)
    t_push = tanker.tanker_rates(*t_args, tau_ext=(_one(X), zero, zero))
    z, _ = tanker.depth_ratio(100.0)
    assert (t_push[0] - t_calm[0]).item() * tanker.MASS * (tanker._m11 - tanker.Xudotz * z) == pytest.approx(
        X, rel=1e-9
    )


def _ship(vessel: str, wind: WindConfig | None, **scenario):
    from vessel_env.task.config import CurrentConfig, EnvConfig, PathConfig, VesselConfig
    from vessel_env.task.env import ShipPathEnv

    path = PathConfig(kind="waypoints", waypoints=[[0.0, 0.0], [100_000.0, 0.0]])
    env = ShipPathEnv(
        EnvConfig(num_envs=1, path=path, corridor=1e6, dtype="float64", sub_step=0.5),
        current=CurrentConfig(kind="none"),
        vessel=VesselConfig(name=vessel),
        wind=wind,
        seed=0,
    )
    td = env.reset(env.scenario(x=0.0, y=0.0, psi=0.0, **scenario), set_state=True)
    return env, td


@pytest.mark.parametrize("vessel", ["mariner", "container", "tanker"])
def test_a_beam_wind_pushes_the_ship_to_leeward_and_a_head_wind_slows_it(vessel):
    """Heading North at its speed through the water, rudder amidships: a 20 m/s wind blowing towards the
    West (from starboard) gives it a sway to port within the first seconds, one blowing towards the South
    a lower surge than in calm air. (Over minutes the yaw moments of wind and hull turn the ship too.)"""
    from conftest import constant_policy

    runs = {}
    for name, beta_w in (("calm", None), ("beam", -math.pi / 2), ("head", math.pi)):
        wind = None if beta_w is None else WindConfig(kind="constant")
        env, td = _ship(vessel, wind, **({} if beta_w is None else {"V_w": 20.0, "beta_w": beta_w}))
        runs[name] = env.rollout(10, constant_policy(0.0), tensordict=td, auto_reset=False)["next"]
    calm, beam, head = (runs[k]["ship"] for k in ("calm", "beam", "head"))
    assert (beam["v"] < calm["v"]).all() and beam["y"][0, -1] < calm["y"][0, -1]
    assert (head["u"] < calm["u"]).all() and head["x"][0, -1] < calm["x"][0, -1]
    assert runs["beam"]["wind", "V_w"][0, -1].item() == 20.0  # a steady wind stays as it was drawn


def test_the_wind_keys_exist_only_where_a_wind_blows_and_its_draws_span_the_config():
    from torchrl.envs.utils import check_env_specs

    from vessel_env.task.config import EnvConfig
    from vessel_env.task.env import ShipPathEnv

    assert "wind" not in ShipPathEnv(EnvConfig(num_envs=2)).state_spec
    windy = WindConfig(kind="constant", speed_min=5.0, speed_max=15.0, direction_deg=90.0, direction_spread_deg=30.0)
    env = ShipPathEnv(EnvConfig(num_envs=2048), wind=windy)
    check_env_specs(ShipPathEnv(EnvConfig(num_envs=3), wind=windy))
    td = env.reset()
    V, beta = td["wind", "V_w"], td["wind", "beta_w"]
    assert 5.0 <= V.min() < 5.2 and 14.8 < V.max() <= 15.0
    assert math.radians(60) <= beta.min() < math.radians(61) and math.radians(119) < beta.max() <= math.radians(120)


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"speed_min": -1.0}, "wind.speed_min must be >= 0 m/s, got -1.0"),
        ({"speed_min": 10.0, "speed_max": 5.0}, "wind.speed_max must be >= wind.speed_min, got 5.0"),
        ({"speed_max": float("inf")}, "wind.speed_max must be finite"),
        ({"direction_spread_deg": 190.0}, r"wind.direction_spread_deg must be in \[0, 180\] deg, got 190.0"),
        ({"kind": "hurricane"}, r"wind.kind must be one of \['none', 'constant', 'gusty'\], got 'hurricane'"),
    ],
)
def test_bad_wind_settings_are_refused_naming_the_key(override, match):
    with pytest.raises(ValueError, match=match):
        WindConfig(**{"kind": "constant", **override})


def test_gusts_move_on_by_the_envs_draws_within_their_limits_and_without_diffusion_are_the_steady_wind():
    from conftest import constant_policy

    from vessel_env.task.config import EnvConfig
    from vessel_env.task.env import ShipPathEnv

    gusty = WindConfig(kind="gusty", speed_min=5.0, speed_max=15.0, gust_speed_deviation_max=3.0)
    env = ShipPathEnv(EnvConfig(num_envs=128, dtype="float64", sub_step=1.0, integrator="euler"), wind=gusty)
    ro = env.rollout(120, constant_policy(0.0))
    V, mean = ro["wind", "V_w"], ro["wind", "V_w_mean"]
    assert torch.equal(ro["next", "wind", "V_w"], ro["wind", "V_w_next"])  # a step ends at the next sample
    assert torch.equal(mean, mean[:, :1].expand_as(mean)) and mean.min() >= 5.0 and mean.max() <= 15.0
    assert ((V - mean).abs() <= 3.0 + 1e-12).all() and (V - mean).abs().max() > 2.0
    assert (ro["wind", "beta_w"] - ro["wind", "beta_w_mean"]).std() > math.radians(3)  # the direction gusts too
    steady = {}
    for kind in ("constant", "gusty"):
        wind = WindConfig(kind=kind, gust_speed_diffusion=0.0, gust_direction_diffusion_deg=0.0)
        env, td = _ship("mariner", wind, V_w=15.0, beta_w=-1.0)
        steady[kind] = env.rollout(60, constant_policy(0.1), tensordict=td, auto_reset=False)["next", "ship"]
    for name in ("u", "v", "r", "x", "y", "psi"):
        torch.testing.assert_close(steady["gusty"][name], steady["constant"][name], rtol=0, atol=1e-9)
