"""``nearest_ship``: the host's open target closest to the ship (lengths within
:attr:`~uwcover.tol.Tolerance.tie` are equal; then the lower index)."""
from __future__ import annotations

import numpy as np

from uwcover.sim.policies.base import HostFrontier
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.state import Robot, Ship
from uwcover.tol import nearest


class NearestShip(HostFrontier):
    def pick(self, view: NetworkView, ship: Ship, r_new: float, m: Robot, targets: np.ndarray) -> int:
        return nearest(np.linalg.norm(targets - ship.position, axis=1))
