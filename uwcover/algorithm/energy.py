"""Energy: what a robot spends moving and pinging, against its battery.

A robot with ``energy_j`` E [J] (manifest) spends ``transit_j_per_m`` [J/m] for every metre
it moves through the water and ``ping_j`` [J] for every acoustic ping it sends. In still water
the distance through the water is the path's length; in a current it is the robot's speed
times the leg's time (:func:`uwcover.algorithm.current.leg` gives it as ``water_m``), which is
what its propulsion pays for. A target whose cost exceeds what is left is refused.
"""
from __future__ import annotations

import numpy as np

from uwcover.scene.model import RobotSpec


def path_length_m(path: np.ndarray) -> float:
    """Length [m] of the polyline ``path (k, 3)`` [m] (0 for fewer than two points)."""
    p = np.asarray(path, dtype=float).reshape(-1, 3)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def transit_j(water_m: float, spec: RobotSpec) -> float:
    """Energy [J] to move ``water_m`` [m] through the water."""
    return float(water_m) * spec.transit_j_per_m


def pings_j(pings: int, spec: RobotSpec) -> float:
    """Energy [J] of ``pings`` acoustic pings sent."""
    return int(pings) * spec.ping_j


def used_j(spec: RobotSpec, water_m: float, pings: int = 0) -> float:
    """Energy used [J]: ``transit_j_per_m * water_m + ping_j * pings``."""
    return transit_j(water_m, spec) + pings_j(pings, spec)


def left_j(spec: RobotSpec, used: float) -> float | None:
    """Energy left [J] after ``used`` [J]; ``None`` for a robot with no energy limit."""
    return None if spec.energy_j is None else spec.energy_j - used


def affordable(spec: RobotSpec, used: float, cost: float) -> bool:
    """Whether a robot that has used ``used`` [J] can spend ``cost`` [J] more: always without
    an energy limit; else when ``used + cost <= energy_j``."""
    return spec.energy_j is None or used + cost <= spec.energy_j
