"""The drifting ocean current: a bounded Gauss-Markov speed and direction (Fossen 2027, §10.3.2).

MSS's `oceanCurrents.m`, model 'stochastic', on batches of ships (pure tensor functions over (B,)).
Each of the current's speed V_c (m/s) and direction beta_c (rad, the direction it flows towards,
from North to East) follows

    dX = -(X - mean) / T dt + sigma dW

discretised exactly over the sample time h and then saturated at its limits:

    X_{k+1} = clamp(mean + exp(-h/T) (X_k - mean) + sigma sqrt(-T/2 expm1(-2h/T)) w_k, min, max)

with w_k ~ N(0, 1). Between samples X is linear in time, so over a sample interval its rate is
(X_{k+1} - X_k) / h; the NED current v_c^n = V_c (cos beta_c, sin beta_c) then has the rate
J (V_c_dot, beta_c_dot), J its Jacobian, and in BODY axes the current nu_c = R(psi)^T v_c^n changes as

    d(nu_c)/dt = -S(r) nu_c + R(psi)^T d(v_c^n)/dt = (r v_c + R^T v_c_dot^n, -r u_c + ...)

which is what enters the relative-velocity dynamics (`vessel_env.task.dynamics`). The elevation of
MSS's 3-D current is zero for a ship on the surface and is not modelled. The first sample is the
initial value with its direction taken about the mean (ssa) and clamped to the limits, as MSS does.

Units: SI and radians; T in s, sigma in (m/s)/sqrt(s) for the speed and rad/sqrt(s) for the direction.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor


class GaussMarkov(NamedTuple):
    """One Gauss-Markov component's constants: its mean and limits per ship ((B,) or scalars), its
    time constant T (s) and diffusion sigma (per sqrt(s))."""

    mean: Tensor | float
    T: float
    sigma: float
    low: Tensor | float
    high: Tensor | float


def _clamp(x: Tensor, low: Tensor | float, high: Tensor | float) -> Tensor:
    # MSS's min(max, max(min, x)); the limits may differ per ship
    return torch.minimum(_like(high, x), torch.maximum(x, _like(low, x)))


def _like(value: Tensor | float, x: Tensor) -> Tensor:
    return torch.as_tensor(value, dtype=x.dtype, device=x.device)


def gauss_markov_step(x: Tensor, c: GaussMarkov, h: float, w: Tensor) -> Tensor:
    """The next sample X_{k+1} from X_k = x over the sample time h (s), given the standard normal draw w."""
    decay = math.exp(-h / c.T)
    noise_std = c.sigma * math.sqrt(-(c.T / 2) * math.expm1(-2 * h / c.T))
    return _clamp(c.mean + decay * (x - c.mean) + noise_std * w, c.low, c.high)


def ssa(angle: Tensor) -> Tensor:
    """ssa: the angle in [-pi, pi) (MSS's mod(angle + pi, 2 pi) - pi)."""
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


def first_direction_sample(beta0: Tensor, c: GaussMarkov) -> Tensor:
    """The first direction sample: beta0 taken within pi of the mean (ssa), clamped to the limits."""
    return _clamp(c.mean + ssa(beta0 - c.mean), c.low, c.high)


def first_speed_sample(V0: Tensor, c: GaussMarkov) -> Tensor:
    """The first speed sample: V0 clamped to the limits."""
    return _clamp(V0, c.low, c.high)


def interpolate(x_k: Tensor, x_next: Tensor, fraction: Tensor | float) -> Tensor:
    """X at `fraction` (in [0, 1]) of the way from sample x_k to x_next."""
    return (1 - fraction) * x_k + fraction * x_next


class NedCurrent(NamedTuple):
    """The current in NED (m/s) and its rate (m/s^2), each (B,)."""

    north: Tensor
    east: Tensor
    north_dot: Tensor
    east_dot: Tensor


def ned_current(V_c: Tensor, beta_c: Tensor, V_c_dot: Tensor, beta_c_dot: Tensor) -> NedCurrent:
    """v_c^n = V_c (cos beta_c, sin beta_c) and its rate J (V_c_dot, beta_c_dot)."""
    c, s = torch.cos(beta_c), torch.sin(beta_c)
    return NedCurrent(V_c * c, V_c * s, c * V_c_dot - V_c * s * beta_c_dot, s * V_c_dot + V_c * c * beta_c_dot)


def body_current(psi: Tensor, r: Tensor, current: NedCurrent) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """nu_c = R(psi)^T v_c^n = (u_c, v_c) and d(nu_c)/dt = -S(r) nu_c + R(psi)^T d(v_c^n)/dt, for a
    ship at heading psi (rad) turning at r (rad/s), level (no roll or pitch)."""
    c, s = torch.cos(psi), torch.sin(psi)
    u_c = c * current.north + s * current.east
    v_c = -s * current.north + c * current.east
    u_c_dot = r * v_c + c * current.north_dot + s * current.east_dot
    v_c_dot = -r * u_c - s * current.north_dot + c * current.east_dot
    return u_c, v_c, u_c_dot, v_c_dot
