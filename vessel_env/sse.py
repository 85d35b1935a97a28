"""Steady-state-error compensation of Martinsen & Lekkas (2018), §3.5, eqs. 17-18.

A policy trained without current keeps a constant cross-track offset under current. The
compensation integrates the cross-track error, y_ss = k_i * integral(y_e dt), and feeds the
policy y_e + y_ss in place of y_e, so the policy steers until the *true* y_e integrates to zero.
Anti-windup clamps y_ss to +-limit (m). The state is not reset on waypoint switching (as MSS's
ILOS integral state) and is reset with the episode.
"""

from __future__ import annotations

from torch import Tensor


def integrate_steady_state_error(y_ss: Tensor, y_e: Tensor, dt: float, k_i: float, limit: float) -> Tensor:
    """One Euler step of y_ss = k_i * integral(y_e dt) over dt (s), clamped to +-limit (m)."""
    return (y_ss + k_i * dt * y_e).clamp(-limit, limit)
