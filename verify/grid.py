"""The voxel grid the verifier judges on: the workspace box cut into equal cells.

Each axis of the workspace ``[lo, hi]`` is cut into ``n = ceil((hi - lo) / h)`` cells, so the
cells tile the box exactly and the spacing on that axis is ``(hi - lo) / n <= h``. A voxel
stands for its centre: a voxel is free, covered or seen when its centre is. Arrays over the
grid have shape ``(nx, ny, nz)`` in C order (x slowest).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Beyond this the label arrays alone need several GB: refuse rather than swap.
MAX_VOXELS = 200_000_000


@dataclass(frozen=True)
class Grid:
    """Voxel grid over the box ``lo``..``hi`` [m] with ``shape`` cells per axis."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    shape: tuple[int, int, int]

    @property
    def spacing(self) -> np.ndarray:
        """Cell size per axis, ``(3,) float`` [m]."""
        return (np.asarray(self.hi) - np.asarray(self.lo)) / np.asarray(self.shape)

    @property
    def voxel_volume(self) -> float:
        """Volume of one cell [m^3]."""
        return float(np.prod(self.spacing))

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def axis(self, a: int) -> np.ndarray:
        """Centres of the cells along axis ``a``, ``(shape[a],) float64`` [m]."""
        return self.lo[a] + (np.arange(self.shape[a]) + 0.5) * self.spacing[a]

    def centres(self, idx: np.ndarray) -> np.ndarray:
        """Centres of the cells ``idx: (m, 3) int`` -> ``(m, 3) float64`` [m]."""
        idx = np.asarray(idx).reshape(-1, 3)
        return np.asarray(self.lo) + (idx + 0.5) * self.spacing

    def all_centres(self) -> np.ndarray:
        """Every centre, ``(nx*ny*nz, 3) float64`` [m], in C order (for tests and small grids)."""
        ax = [self.axis(a) for a in range(3)]
        mesh = np.meshgrid(*ax, indexing="ij")
        return np.stack(mesh, axis=-1).reshape(-1, 3)

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """Index of the cell holding each point, clipped into the grid. ``(m, 3) float`` ->
        ``(m, 3) int64``."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        idx = np.floor((points - np.asarray(self.lo)) / self.spacing).astype(np.int64)
        return np.clip(idx, 0, np.asarray(self.shape) - 1)

    def index_range(self, a: int, lo: float, hi: float) -> tuple[int, int]:
        """Cells along axis ``a`` whose centres may lie in ``[lo, hi]``: ``(first, last)``,
        inclusive, widened by one cell so float rounding never drops one; ``first > last``
        when none."""
        s = self.spacing[a]
        first = max(0, int(math.floor((lo - self.lo[a]) / s - 0.5)) - 1)
        last = min(self.shape[a] - 1, int(math.ceil((hi - self.lo[a]) / s - 0.5)) + 1)
        return first, last


def make_grid(lo, hi, resolution: float) -> Grid:
    """The grid of cells at most ``resolution`` [m] wide over the box ``lo``..``hi`` [m].

    Raises ``ValueError`` when the resolution is not positive or the grid would exceed
    :data:`MAX_VOXELS`.
    """
    if not (resolution > 0 and math.isfinite(resolution)):
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    lo = tuple(float(v) for v in lo)
    hi = tuple(float(v) for v in hi)
    # The small slack keeps 200 / 1.0 from becoming 201 cells through rounding.
    shape = tuple(max(1, math.ceil((h - l) / resolution - 1e-9)) for l, h in zip(lo, hi))
    n = math.prod(shape)
    if n > MAX_VOXELS:
        raise ValueError(f"resolution {resolution:g} m gives {n:,} voxels "
                         f"({shape[0]} x {shape[1]} x {shape[2]}), more than the {MAX_VOXELS:,} limit")
    return Grid(lo=lo, hi=hi, shape=shape)
