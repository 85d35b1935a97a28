"""Hull outlines of the MSS vessels for drawing: a polygon of the ship's length and beam.

Map (view) coordinates are (east, -north) in metres, so that North is up and East to the right in
rerun's 2D view and in matplotlib with an inverted y axis.
"""

from __future__ import annotations

import math

import numpy as np

from vessel_env.ships.vessels import VESSELS


def hull_shape(vessel: str = "mariner") -> np.ndarray:
    """The vessel's hull outline in BODY axes (x forward, y starboard), m: its length and beam, with a
    pointed bow over the last 15 % of L."""
    L, B = VESSELS[vessel].length, VESSELS[vessel].beam
    return np.array(
        [[L / 2, 0.0], [0.35 * L, B / 2], [-L / 2, B / 2], [-L / 2, -B / 2], [0.35 * L, -B / 2], [L / 2, 0.0]]
    )


def to_view(north: np.ndarray, east: np.ndarray) -> np.ndarray:
    """NED positions (m) as map view coordinates (east, -north)."""
    return np.stack([east, -north], axis=-1)


def hull_outline(x: float, y: float, psi: float, vessel: str = "mariner", scale: float = 1.0) -> np.ndarray:
    """The vessel's hull polygon at NED position (x, y) m and heading psi rad, in view coordinates
    (`scale` times its size: an animation draws it larger to be seen at map scale)."""
    hull = scale * hull_shape(vessel)
    c, s = math.cos(psi), math.sin(psi)
    north = x + c * hull[:, 0] - s * hull[:, 1]
    east = y + s * hull[:, 0] + c * hull[:, 1]
    return to_view(north, east)
