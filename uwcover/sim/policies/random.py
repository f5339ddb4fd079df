"""``random``: one of the host's open frontierPoints, uniformly, from the run's generator."""
from __future__ import annotations

import numpy as np

from uwcover.sim.policies.base import HostFrontier
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.state import Robot, Ship


class Random(HostFrontier):
    def pick(self, view: NetworkView, ship: Ship, r_new: float, m: Robot, targets: np.ndarray) -> int:
        return int(view.rng.integers(len(targets)))
