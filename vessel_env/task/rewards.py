"""Reward terms of Martinsen & Lekkas (2018), §3.3, each a pure function over (B,) tensors.

All terms are per control step (one decision of the agent). The boundary and Gaussian terms are
gated on the heading error |psi_tilde| < pi/2, so that a ship crossing the path backwards earns
nothing. The paper's eq. 16 prints 2*sigma in the Gaussian's denominator where its eq. 9 has
2*sigma^2; we use 2*sigma^2, the Gaussian, so sigma is a length in metres.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor


def heading_gate(psi_tilde: Tensor) -> Tensor:
    """1 where the ship points along the path, |psi_tilde| < pi/2, else 0."""
    return (psi_tilde.abs() < 0.5 * math.pi).to(psi_tilde.dtype)


def boundary_reward(y_e: Tensor, psi_tilde: Tensor, b: float) -> Tensor:
    """1 inside the band |y_e| < b (m) while heading along the path, else 0 (eq. 8)."""
    return (y_e.abs() < b).to(y_e.dtype) * heading_gate(psi_tilde)


def gaussian_reward(y_e: Tensor, psi_tilde: Tensor, a: float, sigma: float) -> Tensor:
    """a * exp(-y_e^2 / (2 sigma^2)) while heading along the path, else 0 (eq. 9; sigma in m)."""
    return a * torch.exp(-(y_e**2) / (2.0 * sigma**2)) * heading_gate(psi_tilde)


def rudder_rate_penalty(delta_dot_deg: Tensor, c_delta_dot: float) -> Tensor:
    """-c * delta_dot^2, with delta_dot in deg/s: the actual rudder's mean rate over the step, or with
    reward.rudder_rate_on=command the commanded rudder's change over the control interval."""
    return -c_delta_dot * delta_dot_deg**2
