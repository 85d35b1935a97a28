"""Steady-state-error compensation of Martinsen & Lekkas (2018), §3.5, eqs. 17-18.

A policy trained without current keeps a constant cross-track offset under current. The
compensation integrates the cross-track error, y_ss = k_i * integral(y_e dt), and feeds the
policy y_e + y_ss in place of y_e, so the policy steers until the *true* y_e integrates to zero.
The paper names an "integration strategy with anti-windup" that reduces overshoot but does not
give it; the one here has three parts (docs/reproduction.md):
  - conditional integration: y_e is integrated only near a steady state, while |y_e| < band (m)
    and |y_e_dot| < rate_band (m/s), so the approach to a path (100 m off at the start of scenario
    A, ~50 m after a waypoint switch) does not wind the integral up: integrating the whole
    approach drove a 10 m clamp to saturation on every leg and made the policy overshoot by ~10 m,
    and integrating inside a 20 m band alone still overshot by 1.5-3 m after each approach;
  - a clamp of y_ss to +-limit (m);
  - a reset at a waypoint switch (the along-path current component and the offset it causes change
    with the leg's direction), and with the episode.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor


def integrate_steady_state_error(
    y_ss: Tensor,
    y_e: Tensor,
    dt: float,
    k_i: float,
    limit: float,
    band: float = math.inf,
    reset: Tensor | None = None,
    y_e_dot: Tensor | None = None,
    rate_band: float = math.inf,
) -> Tensor:
    """One Euler step of y_ss = k_i * integral(y_e dt) over dt (s), clamped to +-limit (m), taken
    only where |y_e| < band (m) and |y_e_dot| < rate_band (m/s); where `reset` is set (a waypoint
    switch) the integral starts from 0."""
    if reset is not None:
        y_ss = torch.where(reset, torch.zeros_like(y_ss), y_ss)
    stepped = (y_ss + k_i * dt * y_e).clamp(-limit, limit)
    inside = y_e.abs() < band
    if y_e_dot is not None:
        inside = inside & (y_e_dot.abs() < rate_band)
    return torch.where(inside, stepped, y_ss)


def episode_starts(td: TensorDictBase, controller: object) -> torch.Tensor:
    """The TensorDict's "is_init": where a controller with state of its own starts afresh.

    Refused when absent: a bare env's TensorDict carries no episode starts, and taking every step
    for one would silently clear the controller's integral states at every step."""
    fresh = td.get("is_init", None)
    if fresh is None:
        raise KeyError(
            f"{type(controller).__name__} needs 'is_init' (where an episode starts) to carry its state from "
            "step to step: step the env behind an InitTracker (vessel_env.training.builders.make_env, "
            "TransformedEnv(env, InitTracker())), or set 'is_init' yourself"
        )
    return fresh


class SSECompensatedPolicy(TensorDictModuleBase):
    """A trained policy with steady-state-error compensation added at evaluation time (eq. 18).

    Each call integrates y_ss from the env's cross-track error (in a sea the measured one, which carries
    the wave-frequency motion, as LOS reads it) by the rule of
    `integrate_steady_state_error` (band, clamp, reset where the env's `wp_index` changed) and
    hands the wrapped policy the observation with y_e + y_ss in place of y_e; it writes only
    "action" and its state ("sse", "y_ss" | "wp_index"), cleared where `is_init` is set. Use it with
    an env whose own `sse` integrator is off (the paper trains without it); with the same settings
    it equals that integrator (tested).
    """

    def __init__(
        self,
        policy,
        k_i: float,
        limit: float,
        control_interval: float,
        band: float = math.inf,
        reset_on_switch: bool = False,
        rate_band: float = math.inf,
    ) -> None:
        super().__init__()
        if k_i < 0 or limit < 0 or control_interval <= 0 or not band > 0 or not rate_band > 0:
            raise ValueError(
                f"SSE needs k_i >= 0, limit >= 0, control_interval > 0, band > 0 and rate_band > 0, got {k_i}, "
                f"{limit}, {control_interval}, {band}, {rate_band}"
            )
        self.policy = policy
        self.k_i, self.limit, self.h = k_i, limit, control_interval
        self.band, self.rate_band, self.reset_on_switch = band, rate_band, reset_on_switch
        self.in_keys = ["observation", "y_e", "wp_index", "is_init", ("sse", "y_ss"), ("sse", "wp_index")]
        self.out_keys = ["action", ("sse", "y_ss"), ("sse", "wp_index")]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        # in a sea the measured cross-track error, which carries the wave-frequency motion, as LOS reads it
        seen = td.get("measured", None)
        y_e, wp_index = (td if seen is None else seen).get("y_e"), td.get("wp_index")
        fresh = episode_starts(td, self).reshape(y_e.shape)
        y_ss = torch.where(fresh, torch.zeros_like(y_e), td.get(("sse", "y_ss"), torch.zeros_like(y_e)))
        switched = None
        if self.reset_on_switch:
            switched = ~fresh & (wp_index != td.get(("sse", "wp_index"), wp_index))
        # at an episode start the observation is uncompensated, as the env's own integrator does
        y_e_dot = td.get("observation")[..., 1]  # the observation's cross-track rate (eq. 10)
        stepped = integrate_steady_state_error(
            y_ss, y_e, self.h, self.k_i, self.limit, self.band, switched, y_e_dot, self.rate_band
        )
        y_ss = torch.where(fresh, y_ss, stepped)
        observation = td.get("observation").clone()
        observation[..., 0] = observation[..., 0] + y_ss
        action = self.policy(td.empty().set("observation", observation)).get("action")
        td.set("action", action)
        td.set(("sse", "y_ss"), y_ss)
        td.set(("sse", "wp_index"), wp_index.clone())
        return td
