"""Claims: the spheres of robots on their way, which reserve the frontierPoints inside them.

A target claimed by a moving robot is not handed out again: frontierPoints inside the claimed
sphere ``(target_est, r_dc)`` stay reserved until the robot arrives, when its own sphere
deletes them for good.
"""
from __future__ import annotations

import numpy as np

#: The claims ``(target_est, r)`` of moving robots, in order, with their centres ``(c, 3)``
#: [m] and radii ``(c,)`` [m] as arrays.
Claims = tuple[list, np.ndarray, np.ndarray]


def claim_arrays(claims: dict[int, tuple[np.ndarray, float]]) -> Claims:
    """The claims ``(target_est, r)`` of moving robots, in order, with their centres and radii
    as arrays for :func:`claims_near`."""
    values = list(claims.values())
    return (values, np.array([t for t, _ in values], dtype=float).reshape(-1, 3),
            np.array([r for _, r in values], dtype=float))


def claims_near(claims: Claims, center: np.ndarray, r_dc: float) -> list:
    """The claims whose sphere may hold a point of the Boundary^dc of radius ``r_dc`` [m]
    around ``center``; the others keep every such point (the caller's test, skipped)."""
    values, centres, radii = claims
    if not values:
        return values
    d = centres - center
    near = np.sqrt(np.einsum("ij,ij->i", d, d)) < radii + r_dc + 1e-6 * (1.0 + r_dc)
    return [values[k] for k in np.flatnonzero(near)]


def unclaimed(points: np.ndarray, near: list) -> np.ndarray:
    """Which of ``points: (k, 3)`` [m] lie in none of the claimed spheres ``near`` (from
    :func:`claims_near`): ``(k,) bool``."""
    keep = np.ones(len(points), dtype=bool)
    for target_est, r in near:
        keep &= np.einsum("ij,ij->i", points - target_est, points - target_est) >= r * r
    return keep
