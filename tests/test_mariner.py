"""The ship model against MSS reference output and the Mariner's known facts (MODEL.md §1)."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest
import torch
from conftest import STATE_COLUMNS, load_reference

from vessel_env import mariner
from vessel_env.task.dynamics import ShipState, ship_derivatives
from vessel_env.task.integrators import euler_step, rk4_step


def _simulate(x0: torch.Tensor, ui: torch.Tensor | float, h: float, steps: int, step=rk4_step) -> torch.Tensor:
    """States after each step of mariner under a held command, shape (steps + 1, ..., 7)."""
    f = partial(lambda s, ui: (mariner(s[0], ui)[0],), ui=ui)
    out = [x0]
    x = (x0,)
    for _ in range(steps):
        x = step(f, x, h)
        out.append(x[0])
    return torch.stack(out)


class TestReferenceData:
    def test_derivatives_match_mss_to_round_off(self):
        d = load_reference("deriv_checks_sample.csv")
        x = torch.tensor(np.stack([d[c] for c in STATE_COLUMNS], -1), dtype=torch.float64)
        xdot, U = mariner(x, torch.tensor(d["delta_c_rad"]), float(d["U0_mps"][0]))
        ref = np.stack([d[c] for c in ("udot", "vdot", "rdot", "xdot", "ydot", "psidot", "deltadot")], -1)
        np.testing.assert_allclose(xdot.numpy(), ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(U.numpy(), d["U_mps"], rtol=1e-14)

    def test_rk4_trajectories_match_mss(self):
        """In float64, to round-off; float32 (the env's default) over the same manoeuvre is
        tests/test_env.py's TestReferenceThroughEnv, through the env's step."""
        dtype = torch.float64
        cases = {"traj_a_const_plus10_rk4.csv": 10.0, "traj_x0_const_zero_rk4.csv": 0.0}
        ui = torch.tensor(list(cases.values()), dtype=dtype).deg2rad()
        states = _simulate(torch.zeros(2, 7, dtype=dtype), ui, 0.1, 6000)[::10].double().numpy()
        for i, name in enumerate(cases):
            d = load_reference(name)
            ref = np.stack([d[c] for c in STATE_COLUMNS], -1)
            pos_err = np.hypot(*(states[:, i, 3:5] - ref[:, 3:5]).T).max()
            psi_err_deg = np.degrees(np.abs(states[:, i, 5] - ref[:, 5]).max())
            assert pos_err < 1e-6, name
            assert psi_err_deg < 1e-8, name

    def test_euler_converges_to_rk4(self):
        x0 = torch.zeros(7, dtype=torch.float64)
        ui = math.radians(10.0)
        ref = _simulate(x0, ui, 0.1, 1000)[-1]
        err = [(_simulate(x0, ui, h, round(100 / h), euler_step)[-1] - ref)[3:5].norm() for h in (0.1, 0.05)]
        assert err[1] < 0.6 * err[0]  # first order: halving h roughly halves the error


class TestKnownFacts:
    def test_zero_rudder_turns_to_starboard(self):
        xdot, U = mariner(torch.zeros(7, dtype=torch.float64), 0.0)
        assert xdot[2] > 0  # r_dot > 0 from the propeller bias
        assert xdot[1] == pytest.approx(-8.811e-4, rel=1e-3)
        assert xdot[2] == pytest.approx(8.161e-5, rel=1e-3)
        assert pytest.approx(7.7175) == U.item()

    def test_straight_course_trim_is_about_minus_1_108_deg(self):
        ui = torch.tensor([-1.00, -1.1078, -1.20], dtype=torch.float64).deg2rad()
        # the equilibrium of f is a fixed point of RK4 at any stable step: 3000 s at 1 s settle it as at 0.5 s
        final = _simulate(torch.zeros(3, 7, dtype=torch.float64), ui, 1.0, 3000)[-1]
        r_deg = final[:, 2].rad2deg()
        assert r_deg[0] > 1e-3 and r_deg[2] < -1e-3  # the trim lies between -1.0 and -1.2 deg
        assert abs(r_deg[1]) < 2e-4
        assert final[1, 6].rad2deg() == pytest.approx(1.1078, abs=1e-3)  # x7 -> -ui at rest

    def test_hard_over_turn_rates_and_asymmetry(self):
        ui = torch.tensor([35.0, -35.0], dtype=torch.float64).deg2rad()
        # u, v, r and the rudder do not depend on the position or heading: the steady turn is a fixed
        # point of their RK4 map at any stable step, as the trim above
        final = _simulate(torch.zeros(2, 7, dtype=torch.float64), ui, 1.0, 1500)[-1]
        r_deg = final[:, 2].rad2deg()
        assert r_deg[0] == pytest.approx(0.6195, abs=2e-3)
        assert r_deg[1] == pytest.approx(-0.6011, abs=2e-3)

    def test_rudder_saturates_and_rate_limits(self):
        x = torch.zeros(7, dtype=torch.float64)
        xdot, _ = mariner(x, math.radians(60.0))
        assert xdot[6] == pytest.approx(-math.radians(5.0))  # rate limit, opposite sign to ui
        x[6] = -math.radians(39.0)
        xdot, _ = mariner(x, math.radians(60.0))
        assert xdot[6] == pytest.approx(-math.radians(1.0))  # command saturated at 40 deg, 1 s lag

    def test_batched_equals_one_by_one(self):
        gen = torch.Generator().manual_seed(0)
        x = torch.randn(5, 7, generator=gen, dtype=torch.float64) * torch.tensor([1, 0.5, 0.01, 1e3, 1e3, 3, 0.5])
        ui = torch.randn(5, generator=gen, dtype=torch.float64) * 0.3
        batched, _ = mariner(x, ui)
        for i in range(5):
            single, _ = mariner(x[i], ui[i])
            torch.testing.assert_close(batched[i], single, rtol=0, atol=0)

    def test_rejects_wrong_state_size(self):
        with pytest.raises(ValueError, match="7 states"):
            mariner(torch.zeros(6), 0.0)


class TestCurrent:
    def test_no_current_is_exactly_mariner(self):
        gen = torch.Generator().manual_seed(1)
        x = torch.randn(4, 7, generator=gen, dtype=torch.float64) * 0.3
        ui = torch.randn(4, generator=gen, dtype=torch.float64) * 0.3
        ref, _ = mariner(x, ui)
        zero = torch.zeros(4, dtype=torch.float64)
        got = ship_derivatives(ShipState(*x.unbind(-1)), ui, zero, zero, 7.7175)
        torch.testing.assert_close(torch.stack(tuple(got), -1), ref, rtol=1e-14, atol=1e-15)

    def test_hydrodynamics_see_relative_velocity(self):
        # a ship moving with the water at U0 + current: the hydrodynamics see a ship at rest in
        # the water at U0, so accelerations match mariner at the zero state
        V, beta = 1.3, math.radians(30.0)
        psi = torch.tensor([0.4], dtype=torch.float64)
        u_c = V * math.cos(beta - psi.item())
        v_c = V * math.sin(beta - psi.item())
        s = ShipState(*(torch.tensor([val], dtype=torch.float64) for val in (u_c, v_c, 0.0, 0.0, 0.0, psi.item(), 0.0)))
        n = torch.tensor([V * math.cos(beta)], dtype=torch.float64)
        e = torch.tensor([V * math.sin(beta)], dtype=torch.float64)
        got = ship_derivatives(s, torch.zeros(1, dtype=torch.float64), n, e, 7.7175)
        ref, _ = mariner(torch.tensor([0, 0, 0, 0, 0, psi.item(), 0], dtype=torch.float64), 0.0)
        torch.testing.assert_close(torch.stack([got.u, got.v, got.r])[:, 0], ref[:3], rtol=1e-12, atol=1e-15)
