"""Where an arriving robot ends up: the arrival correction (``policy.correct_arrival``)."""
from __future__ import annotations

import numpy as np

from uwcover.sim.sensors import Sensors
from uwcover.sim.state import Robot
from uwcover.tol import TOL


def corrected(robot: Robot, host: Robot, sensors: Sensors, range_sigma: float) -> np.ndarray:
    """Where ``robot`` (settled at ``robot.pos``, aiming at ``robot.target``) moves to, ``(3,)``
    [m]. Placement noise may leave it beyond its host's range, or behind an obstacle from it,
    so the host's edge to it fails. The robot measures its range to the host (USBL, noise
    ``range_sigma`` [m]) and hears whether the host's ping came through: out of range, it
    moves back toward the host until it measures a range ``guard`` inside; out of sight, it
    returns to the target it aimed at (on the host's clear sonar ray)."""
    measured = sensors.usbl(robot.pos, host.pos)[1]  # drawn first: the run's draws keep their order
    guard = 3.0 * range_sigma + TOL.link
    if not sensors.line_of_sight(host.pos[None], robot.pos[None])[0]:
        return robot.target.copy()
    if measured > host.r_c - guard:  # the host's link range (r_dc in the paper's mode)
        back = host.pos - robot.pos
        return robot.pos + back * min(1.0, (measured - (host.r_c - guard)) / np.linalg.norm(back))
    return robot.pos
