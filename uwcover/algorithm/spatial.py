"""A uniform hash grid over points with integer keys: which robots can be near a point.

The engine asks, for a robot at ``c``, which placed robots' spheres may overlap a sphere of
radius ``reach`` around ``c``; scanning every robot makes a run quadratic in its robots. The
grid keeps each point in the cubic cell of side ``cell`` that contains it and answers from the
cells around ``c`` only. Answers are a superset: the caller applies its own exact test, so the
grid never changes which robots count, only how many are looked at.
"""
from __future__ import annotations

import math

import numpy as np

#: Added to every query's reach [m], so rounding never drops a robot the exact test keeps.
SLACK = 1e-6
#: A good cell side, in units of the largest radius stored. A query for one robot (reach
#: about that radius) spans four radii plus the radius of what it may meet: with cells of one
#: radius that is 5^3 = 125 cells to look up, one dict lookup each in Python; with cells of two,
#: 3^3 = 27, and the few more points they hold are sifted in one numpy call.
GRID_CELLS_PER_RANGE = 2.0


class HashGrid:
    """Points ``(3,)`` [m] with a radius each, keyed by small non-negative ints (robot ids).

    ``cell`` [m]: the side of a cell; :data:`GRID_CELLS_PER_RANGE` times the largest radius
    stored is a good choice."""

    def __init__(self, cell: float, capacity: int = 0):
        if not cell > 0:
            raise ValueError(f"cell must be > 0, got {cell}")
        self.cell = float(cell)
        self.cells: dict[tuple[int, int, int], list[int]] = {}
        self.where: dict[int, tuple[int, int, int]] = {}
        self.points = np.zeros((max(capacity, 16), 3))
        self.radii = np.zeros(max(capacity, 16))
        self.max_radius = 0.0

    def _cell(self, point) -> tuple[int, int, int]:
        c = self.cell
        return (math.floor(point[0] / c), math.floor(point[1] / c), math.floor(point[2] / c))

    def insert(self, key: int, point: np.ndarray, radius: float = 0.0) -> None:
        if key in self.where:
            self.remove(key)
        if key >= len(self.points):
            grow = max(key + 1, 2 * len(self.points))
            self.points = np.vstack([self.points, np.zeros((grow - len(self.points), 3))])
            self.radii = np.concatenate([self.radii, np.zeros(grow - len(self.radii))])
        self.points[key] = point
        self.radii[key] = radius
        self.max_radius = max(self.max_radius, float(radius))
        cell = self._cell(self.points[key])
        self.cells.setdefault(cell, []).append(key)
        self.where[key] = cell

    def remove(self, key: int) -> None:
        cell = self.where.pop(key, None)
        if cell is None:
            return
        keys = self.cells[cell]
        keys.remove(key)
        if not keys:
            del self.cells[cell]

    def __contains__(self, key: int) -> bool:
        return key in self.where

    def __len__(self) -> int:
        return len(self.where)

    def keys(self) -> list[int]:
        """Every key, sorted."""
        return sorted(self.where)

    def near(self, center: np.ndarray, reach: float) -> list[int]:
        """Sorted keys whose ball (point, radius) may meet the ball of radius ``reach`` [m]
        around ``center: (3,)``: every key with ``|point - center| < radius + reach``, and
        possibly a few more."""
        span = reach + self.max_radius + SLACK
        lo = self._cell([center[0] - span, center[1] - span, center[2] - span])
        hi = self._cell([center[0] + span, center[1] + span, center[2] + span])
        cells = self.cells
        found: list[int] = []
        if (hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1) > 4 * len(cells):
            for cell, keys in cells.items():  # a query wider than the points: scan the cells
                if all(lo[k] <= cell[k] <= hi[k] for k in range(3)):
                    found.extend(keys)
        else:
            for i in range(lo[0], hi[0] + 1):
                for j in range(lo[1], hi[1] + 1):
                    for k in range(lo[2], hi[2] + 1):
                        keys = cells.get((i, j, k))
                        if keys:
                            found.extend(keys)
        if not found:
            return found
        idx = np.array(found)
        d = self.points[idx] - np.asarray(center, dtype=float)
        close = np.sqrt(np.einsum("ij,ij->i", d, d)) < self.radii[idx] + reach + SLACK
        return sorted(idx[close].tolist())
