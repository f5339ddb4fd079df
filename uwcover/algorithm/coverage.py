"""The coverage estimate: the share of a cell-centred lattice of points inside some sphere.

One definition, used wherever a run reports coverage before (or without) the verifier: the
engine's running estimate over the workspace box around the localized positions (what the
network believes it covers, obstacles unknown), and the figure's curve over the free lattice
points around the true positions. It is an estimate: a lattice of ``COVERAGE_LATTICE`` points
along the longest side misses slivers, so it may say 100 % where the verifier's voxels find a
hole. The verifier's figure is the one that passes or fails a deployment.
"""
from __future__ import annotations

import numpy as np

COVERAGE_LATTICE = 64  # lattice points along the workspace's longest side


def lattice_axes(lo: np.ndarray, hi: np.ndarray, points_on_longest: int = COVERAGE_LATTICE
                 ) -> tuple[list[np.ndarray], np.ndarray]:
    """Cell-centre coordinates along x, y, z of a lattice tiling the box [lo, hi] [m] with
    nearly cubic cells, ``points_on_longest`` along its longest side, and the ``(3,)``
    spacing [m]."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    extent = hi - lo
    counts = np.maximum(1, np.ceil(extent / (extent.max() / points_on_longest)).astype(int))
    spacing = extent / counts
    return [lo[k] + spacing[k] * (np.arange(counts[k]) + 0.5) for k in range(3)], spacing


def lattice(lo: np.ndarray, hi: np.ndarray, points_on_longest: int = COVERAGE_LATTICE
            ) -> tuple[np.ndarray, np.ndarray]:
    """The lattice of :func:`lattice_axes` as ``(n, 3) float`` points (x slowest) and the
    ``(3,)`` spacing [m]."""
    axes, spacing = lattice_axes(lo, hi, points_on_longest)
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3), spacing


def in_sphere(points: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """Whether each of ``points: (n, 3)`` [m] lies in the closed sphere. -> ``(n,) bool``."""
    d = points - np.asarray(center, dtype=float)
    return np.einsum("ij,ij->i", d, d) <= radius * radius


class LatticeCoverage:
    """The covered lattice points of a box as spheres are added one by one.

    Each :meth:`add` touches only the lattice points in the sphere's bounding box, so its
    cost grows with the sphere, not with the site. ``free``: ``(nx, ny, nz) bool`` points
    that count (default all: the engine does not know the obstacles).
    """

    def __init__(self, lo: np.ndarray, hi: np.ndarray, points_on_longest: int = COVERAGE_LATTICE,
                 free: np.ndarray | None = None):
        self.axes, self.spacing = lattice_axes(lo, hi, points_on_longest)
        shape = tuple(len(a) for a in self.axes)
        self.covered = np.zeros(shape, dtype=bool)
        self.free = np.ones(shape, dtype=bool) if free is None else free.reshape(shape)
        self._free_count = int(self.free.sum())

    def add(self, center: np.ndarray, radius: float) -> None:
        """Mark the points in the closed sphere (``center: (3,)`` [m], ``radius`` [m])."""
        box = []
        for axis, c in zip(self.axes, center):
            box.append(slice(int(np.searchsorted(axis, c - radius, "left")),
                             int(np.searchsorted(axis, c + radius, "right"))))
        if any(s.start >= s.stop for s in box):
            return
        gx, gy, gz = (axis[s] - c for axis, s, c in zip(self.axes, box, center))
        d2 = gx[:, None, None] ** 2 + gy[None, :, None] ** 2 + gz[None, None, :] ** 2
        self.covered[tuple(box)] |= d2 <= radius * radius

    def fraction(self) -> float:
        """Share of the counted points covered (0 when none count)."""
        if self._free_count == 0:
            return 0.0
        return float(np.count_nonzero(self.covered & self.free)) / self._free_count
