"""Paths through waypoints: straight lines with switching, or lines joined by circular arcs.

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
    # 1/m, d(gamma_p)/ds at the ship's closest point (signed, positive turning to starboard); the
    # float 0.0 on straight-line paths, so their observation is computed exactly as before
    curvature: Tensor | float = 0.0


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


# --- curved paths: straight lines joined by circular arcs --------------------------------------
# A curved path is a chain of pieces of constant curvature, each (x0, y0, gamma0, kappa, length):
# start point (m), tangent angle there (rad), curvature (1/m, > 0 turning to starboard, 0 for a
# line) and arc length (m). `fillet_pieces` builds it from waypoints by rounding every corner with
# an arc of the turn radius tangent to both legs, so the tangent angle is continuous. The ship's
# errors are to the closest point of the active piece (Breivik & Fossen 2004, path-tangential
# frame); the next piece becomes active once the along-track distance passes the piece's end.
PIECE_FIELDS = ("x0", "y0", "gamma0", "kappa", "length")


def fillet_pieces(waypoints: Tensor, turn_radius: float) -> Tensor:
    """(B, 2N-3, 5) pieces of the path through (B, N, 2) waypoints with corners rounded at `turn_radius`.

    Line k runs along segment k between the arcs at its ends; arc j turns from segment j-1 to
    segment j at waypoint j. A corner without a turn gives a zero-length line piece.
    """
    d = waypoints[..., 1:, :] - waypoints[..., :-1, :]  # (B, N-1, 2)
    gamma = torch.atan2(d[..., 1], d[..., 0])
    seg = torch.linalg.vector_norm(d, dim=-1)
    turn = wrap_to_pi(gamma[..., 1:] - gamma[..., :-1])  # (B, N-2)
    cut = turn_radius * torch.tan(turn.abs() / 2)  # distance from the corner to each arc end
    zero = cut[..., :1] * 0
    cut_start = torch.cat([zero, cut], -1)  # (B, N-1): cut at each segment's start ...
    cut_end = torch.cat([cut, zero], -1)  # ... and at its end
    tangent = torch.stack([torch.cos(gamma), torch.sin(gamma)], -1)
    line_start = waypoints[..., :-1, :] + cut_start.unsqueeze(-1) * tangent
    lines = torch.cat(
        [
            line_start,
            gamma.unsqueeze(-1),
            torch.zeros_like(seg).unsqueeze(-1),
            (seg - cut_start - cut_end).unsqueeze(-1),
        ],
        -1,
    )
    arc_start = waypoints[..., 1:-1, :] - cut.unsqueeze(-1) * tangent[..., :-1, :]
    kappa = torch.sign(turn) / turn_radius
    arcs = torch.cat(
        [arc_start, gamma[..., :-1].unsqueeze(-1), kappa.unsqueeze(-1), (turn_radius * turn.abs()).unsqueeze(-1)], -1
    )
    # interleave line 0, arc 1, line 1, ..., line N-2
    pieces = torch.stack([lines[..., :-1, :], arcs], -2).flatten(-3, -2)
    return torch.cat([pieces, lines[..., -1:, :]], -2)


def piece_at(pieces: Tensor, index: Tensor) -> Tensor:
    """Each ship's piece number `index` (B,) of its (B, P, 5) pieces, (B, 5); zeros where index >= P.

    A mask-sum over the pieces rather than a gather, for the reason `active_segment` gives.
    """
    k = torch.arange(pieces.shape[-2], device=pieces.device)
    return torch.where((k == index.unsqueeze(-1)).unsqueeze(-1), pieces, pieces.new_zeros(())).sum(-2)


def piece_errors(x: Tensor, y: Tensor, pieces: Tensor, index: Tensor) -> PathErrors:
    """Errors of positions (x, y), each (B,), to the closest point of each ship's active piece."""
    x0, y0, gamma0, kappa, length = piece_at(pieces, index).unbind(-1)
    c, s = torch.cos(gamma0), torch.sin(gamma0)
    ex, ey = x - x0, y - y0
    is_arc = kappa != 0
    sign = torch.where(kappa < 0, -1.0, 1.0)
    radius = 1.0 / torch.where(is_arc, kappa.abs(), 1.0)
    # the arc's centre lies at radius R on the side it turns to
    wx, wy = ex + sign * radius * s, ey - sign * radius * c
    rho = torch.hypot(wx, wy)
    theta = torch.atan2(sign * wx, -sign * wy)  # tangent angle at the closest point of the circle
    gamma_p = torch.where(is_arc, wrap_to_pi(theta), wrap_to_pi(gamma0))
    x_e = torch.where(is_arc, sign * wrap_to_pi(theta - gamma0) * radius, ex * c + ey * s)
    y_e = torch.where(is_arc, sign * (radius - rho), -ex * s + ey * c)
    curvature = torch.where(is_arc, sign / rho.clamp_min(1e-6), 0.0)
    return PathErrors(gamma_p, x_e, y_e, length, curvature)


def next_piece_index(errors: PathErrors, index: Tensor, n_pieces: int) -> Tensor:
    """Advance to the next piece once the along-track distance passes the active piece's end."""
    switch = (errors.x_e >= errors.length) & (index < n_pieces - 1)
    return index + switch.to(index.dtype)
