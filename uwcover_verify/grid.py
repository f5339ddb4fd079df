"""The voxel grid the verifier judges on: the workspace box cut into equal cells.

Each axis of the workspace ``[lo, hi]`` is cut into ``n = ceil((hi - lo) / h)`` cells, so the
cells tile the box exactly and the spacing on that axis is ``(hi - lo) / n <= h``. A voxel
stands for its centre: a voxel is free, covered or seen when its centre is. Arrays over the
grid have shape ``(nx, ny, nz)`` in C order (x slowest).

A :class:`Window` is a box of whole z columns of a grid (the blocked verifier's slab). It
answers the kernels' questions (``shape``, ``axis``, ``index_range``, ``spacing``) with the
parent's own numbers, sliced: a centre has the same float64 coordinates in every window that
holds it, so every per-voxel answer is the same as on the whole grid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

# The verifier works in blocks (verify.blocks), so memory does not grow with the grid; past
# this many voxels the run would take hours: refuse instead. Indices stay far inside int64.
MAX_VOXELS = 4_000_000_000


@dataclass(frozen=True)
class Grid:
    """Voxel grid over the box ``lo``..``hi`` [m] with ``shape`` cells per axis."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    shape: tuple[int, int, int]

    @cached_property
    def spacing(self) -> np.ndarray:
        """Cell size per axis, ``(3,) float`` [m] (read-only: kernels ask for it per sphere)."""
        out = (np.asarray(self.hi) - np.asarray(self.lo)) / np.asarray(self.shape)
        out.flags.writeable = False
        return out

    @property
    def voxel_volume(self) -> float:
        """Volume of one cell [m^3]."""
        return float(np.prod(self.spacing))

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def axis(self, a: int) -> np.ndarray:
        """Centres of the cells along axis ``a``, ``(shape[a],) float64`` [m] (read-only)."""
        return self._axes[a]

    @cached_property
    def _axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        axes = tuple(self.lo[a] + (np.arange(self.shape[a]) + 0.5) * self.spacing[a] for a in range(3))
        for ax in axes:
            ax.flags.writeable = False
        return axes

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

    def window(self, x0: int, x1: int, y0: int = 0, y1: int | None = None) -> "Window":
        """The cells ``[x0, x1) x [y0, y1) x all z`` as a :class:`Window`."""
        return Window(self, x0, x1, y0, self.shape[1] if y1 is None else y1)


@dataclass(frozen=True)
class Window:
    """Cells ``[x0, x1) x [y0, y1) x [0, nz)`` of ``parent``, indexed from 0 on each axis."""

    parent: Grid
    x0: int
    x1: int
    y0: int
    y1: int

    def __post_init__(self):
        nx, ny, _ = self.parent.shape
        if not (0 <= self.x0 < self.x1 <= nx and 0 <= self.y0 < self.y1 <= ny):
            raise ValueError(f"window [{self.x0}, {self.x1}) x [{self.y0}, {self.y1}) is not inside "
                             f"a grid of {nx} x {ny} columns")

    @property
    def offset(self) -> np.ndarray:
        """Index of this window's cell 0 in the parent, ``(3,) int64``."""
        return np.array([self.x0, self.y0, 0], dtype=np.int64)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.x1 - self.x0, self.y1 - self.y0, self.parent.shape[2])

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def spacing(self) -> np.ndarray:
        return self.parent.spacing

    @property
    def voxel_volume(self) -> float:
        return self.parent.voxel_volume

    @property
    def lo(self) -> tuple[float, float, float]:
        """Lower corner of cell 0 [m]; z is the parent's own (whole columns)."""
        s = self.parent.spacing
        return (self.parent.lo[0] + self.x0 * s[0], self.parent.lo[1] + self.y0 * s[1], self.parent.lo[2])

    def axis(self, a: int) -> np.ndarray:
        """The parent's centres along axis ``a``, sliced to this window [m]."""
        first = (self.x0, self.y0, 0)[a]
        return self.parent.axis(a)[first:first + self.shape[a]]

    def centres(self, idx: np.ndarray) -> np.ndarray:
        """Centres of the window cells ``idx: (m, 3) int`` -> ``(m, 3) float64`` [m]."""
        return self.parent.centres(np.asarray(idx).reshape(-1, 3) + self.offset)

    def index_range(self, a: int, lo: float, hi: float) -> tuple[int, int]:
        """:meth:`Grid.index_range` of the parent, clipped to the window and shifted to its
        indices (so it is as wide as the parent's, never narrower)."""
        first, last = self.parent.index_range(a, lo, hi)
        start = (self.x0, self.y0, 0)[a]
        return max(first - start, 0), min(last - start, self.shape[a] - 1)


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
