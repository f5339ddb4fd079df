"""``first``: the host's first open frontierPoint in its direction order (the paper's literal
reading of line 10, "choose a frontierPoint")."""
from __future__ import annotations

import numpy as np

from uwcover.sim.policies.base import HostFrontier
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.state import Robot, Ship


class First(HostFrontier):
    def pick(self, view: NetworkView, ship: Ship, r_new: float, m: Robot, targets: np.ndarray) -> int:
        return 0
