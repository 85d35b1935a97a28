"""Steady-state-error compensation of Martinsen & Lekkas (2018), §3.5, eqs. 17-18.

A policy trained without current keeps a constant cross-track offset under current. The
compensation integrates the cross-track error, y_ss = k_i * integral(y_e dt), and feeds the
policy y_e + y_ss in place of y_e, so the policy steers until the *true* y_e integrates to zero.
Anti-windup clamps y_ss to +-limit (m). The state is not reset on waypoint switching (as MSS's
ILOS integral state) and is reset with the episode.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor


def integrate_steady_state_error(y_ss: Tensor, y_e: Tensor, dt: float, k_i: float, limit: float) -> Tensor:
    """One Euler step of y_ss = k_i * integral(y_e dt) over dt (s), clamped to +-limit (m)."""
    return (y_ss + k_i * dt * y_e).clamp(-limit, limit)


class SSECompensatedPolicy(TensorDictModuleBase):
    """A trained policy with steady-state-error compensation added at evaluation time (eq. 18).

    Each call integrates y_ss <- clamp(y_ss + k_i * dt * y_e, +-limit) from the env's true
    cross-track error and hands the wrapped policy the observation with y_e + y_ss in place of y_e;
    it writes only "action" and its state ("sse", "y_ss"), which is cleared where `is_init` is set.
    Use it with an env whose own `sse` integrator is off (the paper trains without it).
    """

    def __init__(self, policy, k_i: float, limit: float, control_interval: float) -> None:
        super().__init__()
        if k_i < 0 or limit < 0 or control_interval <= 0:
            raise ValueError(
                f"SSE needs k_i >= 0, limit >= 0 and control_interval > 0, got {k_i}, {limit}, {control_interval}"
            )
        self.policy = policy
        self.k_i, self.limit, self.h = k_i, limit, control_interval
        self.in_keys = ["observation", "y_e", "is_init", ("sse", "y_ss")]
        self.out_keys = ["action", ("sse", "y_ss")]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        y_e = td.get("y_e")
        fresh = td.get("is_init", None)
        fresh = fresh.reshape(y_e.shape) if fresh is not None else torch.ones_like(y_e, dtype=torch.bool)
        y_ss = torch.where(fresh, torch.zeros_like(y_e), td.get(("sse", "y_ss"), torch.zeros_like(y_e)))
        # at an episode start the observation is uncompensated, as the env's own integrator does
        y_ss = torch.where(fresh, y_ss, integrate_steady_state_error(y_ss, y_e, self.h, self.k_i, self.limit))
        observation = td.get("observation").clone()
        observation[..., 0] = observation[..., 0] + y_ss
        action = self.policy(td.empty().set("observation", observation)).get("action")
        td.set("action", action)
        td.set(("sse", "y_ss"), y_ss)
        return td
