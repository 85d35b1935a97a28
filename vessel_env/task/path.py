"""Straight-line path through waypoints: path angle, cross-track error and switching.

Martinsen & Lekkas (2018) eqs. 1-2, with MSS's waypoint semantics (`GNC/LOSchi.m`, MODEL.md §2):
segment k runs from waypoint k to waypoint k+1 (0-based); y_e > 0 means the ship is to starboard of
the path; the active segment advances when the along-track distance still to go falls below the
switching radius; after the last waypoint the path carries on along the last segment's bearing.
Positions are NED (x North, y East), in m. Batched over a leading dimension B.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor


def wrap_to_pi(angle: Tensor) -> Tensor:
    """Wrap an angle (rad) to (-pi, pi]."""
    return math.pi - torch.remainder(math.pi - angle, 2.0 * math.pi)


class PathErrors(NamedTuple):
    gamma_p: Tensor  # rad, path angle of the active segment (eq. 1), in (-pi, pi]
    x_e: Tensor  # m, along-track distance from the segment's first waypoint
    y_e: Tensor  # m, cross-track error (eq. 2), positive to starboard of the path
    length: Tensor  # m, length of the active segment


def active_segment(waypoints: Tensor, wp_index: Tensor) -> tuple[Tensor, Tensor]:
    """First and second waypoint of each ship's active segment, each (B, 2).

    waypoints: (B, N, 2) NED positions in m; wp_index: (B,) int64 in [0, N-2]. Selected with a
    mask over the N waypoints rather than a gather: exactly the same values, and a compiled step
    stays a vectorised loop (Inductor's CPU code for a gather is a scalar loop, ~5x slower here).
    """
    k = torch.arange(waypoints.shape[-2], device=waypoints.device)
    first = (k == wp_index.unsqueeze(-1)).unsqueeze(-1)  # (B, N, 1)
    second = (k == wp_index.unsqueeze(-1) + 1).unsqueeze(-1)
    zero = waypoints.new_zeros(())
    return torch.where(first, waypoints, zero).sum(-2), torch.where(second, waypoints, zero).sum(-2)


def path_errors(x: Tensor, y: Tensor, waypoints: Tensor, wp_index: Tensor) -> PathErrors:
    """Path angle, along-track and cross-track errors of positions (x, y), each (B,), in m."""
    p0, p1 = active_segment(waypoints, wp_index)
    dx, dy = p1[:, 0] - p0[:, 0], p1[:, 1] - p0[:, 1]
    gamma_p = torch.atan2(dy, dx)
    c, s = torch.cos(gamma_p), torch.sin(gamma_p)
    ex, ey = x - p0[:, 0], y - p0[:, 1]
    return PathErrors(gamma_p, ex * c + ey * s, -ex * s + ey * c, torch.hypot(dx, dy))


def next_wp_index(errors: PathErrors, wp_index: Tensor, switch_radius: float, n_waypoints: int) -> Tensor:
    """Advance to the next segment when `length - x_e < switch_radius` and one is left (MSS rule)."""
    switch = (errors.length - errors.x_e < switch_radius) & (wp_index < n_waypoints - 2)
    return wp_index + switch.to(wp_index.dtype)


def segment_lengths(waypoints: Tensor) -> Tensor:
    """Lengths (m) of the N-1 segments of (..., N, 2) waypoints."""
    return torch.linalg.vector_norm(waypoints[..., 1:, :] - waypoints[..., :-1, :], dim=-1)
