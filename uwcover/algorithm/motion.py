"""Robot motion in discrete time (Section 4, eqs. 10-13).

Each step moves a robot U*dt along its path (eq. 11) and lands exactly on the final target
when it is within U*dt (eqs. 12-13). At an intermediate waypoint the rest of the step goes on
along the next segment, so the robot never leaves the safe segments of the path; the literal
rule (turn toward the next waypoint from wherever the robot is) cuts corners by up to U*dt,
which near an obstacle is not safe.
"""
from __future__ import annotations

import numpy as np


def path_length(waypoints: np.ndarray) -> float:
    """Length [m] of the polyline ``waypoints: (k, 3)``."""
    return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())


def trajectory(waypoints: np.ndarray, speed: float, dt: float) -> np.ndarray:
    """Positions after each dt step along ``waypoints: (k, 3)`` at ``speed`` [m/s].

    Returns ``(m, 3) float`` with m = ceil(length / (speed*dt)) rows; the last row is exactly
    ``waypoints[-1]`` (eq. 13). A path of zero length gives no steps.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    stride = speed * dt
    if total <= 0.0:
        return np.zeros((0, 3))
    n = max(1, int(np.ceil(total / stride - 1e-12)))  # the slack absorbs rounding of exact multiples
    s = np.minimum(stride * np.arange(1, n + 1), total)
    keep = np.concatenate([[True], seg > 0])  # np.interp needs increasing abscissae
    out = np.column_stack([np.interp(s, cum[keep], waypoints[keep, k]) for k in range(3)])
    out[-1] = waypoints[-1]
    return out
