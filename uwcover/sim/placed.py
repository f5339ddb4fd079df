"""The placed robots, indexed by true and by localized position: who can be near whom."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.spatial import GRID_CELLS_PER_RANGE, HashGrid
from uwcover.sim.state import Robot


class Placed:
    """Placed robots of ``robots`` (all of the run's, by id), in two grids: one by true
    position (physics: who hears whom), one by localized position (what the network knows).
    ``cell`` [m]: the largest range; the grids' cells are twice that
    (:class:`~uwcover.algorithm.spatial.HashGrid`)."""

    def __init__(self, robots: list[Robot], cell: float):
        self.robots = robots
        side = GRID_CELLS_PER_RANGE * cell
        self._at, self._at_est = HashGrid(side, len(robots)), HashGrid(side, len(robots))

    def add(self, robot: Robot) -> None:
        # The larger of its two ranges: near() serves sensing and link queries alike.
        self._at.insert(robot.id, robot.pos, robot.extent)
        self._at_est.insert(robot.id, robot.est, robot.extent)

    def remove(self, rid: int) -> None:
        self._at.remove(rid)
        self._at_est.remove(rid)

    def ids(self) -> list[int]:
        """Placed robots' ids, ascending."""
        return self._at.keys()

    def all(self) -> list[Robot]:
        return [self.robots[i] for i in self._at.keys()]

    def __len__(self) -> int:
        return len(self._at)

    def near(self, point: np.ndarray, reach: float, *, estimate: bool = False) -> list[Robot]:
        """Placed robots, in id order, whose Sphere^dc may reach within ``reach`` [m] of
        ``point`` (true positions, or localized ones with ``estimate``): a superset of those
        with ``|p - point| < max(r_d, r_c) + reach``, for the caller's exact test."""
        grid = self._at_est if estimate else self._at
        return [self.robots[i] for i in grid.near(point, reach)]

    def near_any(self, robots: list[Robot]) -> list[Robot]:
        """Placed robots, in id order, whose Sphere^dc may overlap any of ``robots``' (true
        positions)."""
        ids = set()
        for b in robots:
            ids.update(self._at.near(b.pos, b.extent))
        return [self.robots[i] for i in sorted(ids)]
