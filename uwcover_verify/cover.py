"""Which voxel centres the robots' Sphere^dc hold (Theorem 4's geometric coverage).

The inclusion rule, exactly: a centre ``p`` is in robot ``c``'s sphere of radius ``r`` when
``dx*dx + dy*dy + dz*dz <= r*r`` in float64, ``d = p - c``, summed in that order. Per sphere
the kernel finds, for every (x, y) column of cells, the interval of z cells inside (one
square root), then corrects the ends of each interval with the exact rule, so the result
equals the brute-force test on every centre (the property tests check this). Intervals are
written as +1/-1 marks and summed along z: memory and time scale with columns, not voxels.

The radii are the robots' sensing ranges: r_d where the record keeps the ranges apart, else
r_dc (``Deployment.sensing_radii``); links use r_c (:mod:`verify.links`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwcover_verify.grid import Grid, Window

# Column intervals buffered before they are written into the marks (16 B each).
MARKS_PER_FLUSH = 4_000_000


@dataclass(frozen=True)
class Columns:
    """One sphere on the grid: cells ``[i0, i0 + ni) x [j0, j0 + nj)`` in x, y, and for each
    such column the inclusive z-cell interval ``klo..khi`` inside the sphere (empty when
    ``klo > khi``). ``klo, khi: (ni, nj) int64``."""

    i0: int
    j0: int
    klo: np.ndarray
    khi: np.ndarray

    @property
    def kmin(self) -> int:
        return int(self.klo.min())

    @property
    def kmax(self) -> int:
        return int(self.khi.max())

    def empty(self) -> bool:
        return not bool(np.any(self.klo <= self.khi))

    def box(self) -> tuple[slice, slice, slice]:
        """The sub-box of the grid holding every cell of the sphere."""
        ni, nj = self.klo.shape
        return (slice(self.i0, self.i0 + ni), slice(self.j0, self.j0 + nj),
                slice(self.kmin, self.kmax + 1))

    def mask(self) -> np.ndarray:
        """Inside-sphere mask over :meth:`box`, ``(ni, nj, kmax - kmin + 1) bool``."""
        k = np.arange(self.kmin, self.kmax + 1, dtype=np.int32)
        klo = self.klo.astype(np.int32)[:, :, None]
        khi = self.khi.astype(np.int32)[:, :, None]
        return (k >= klo) & (k <= khi)


def sphere_columns(grid: Grid | Window, center, radius: float) -> Columns | None:
    """The cells of ``grid`` whose centres lie in the ball ``center (3,)``, ``radius`` [m];
    ``None`` when it holds none."""
    cx, cy, cz = (float(v) for v in center)
    r = float(radius)
    i0, i1 = grid.index_range(0, cx - r, cx + r)
    j0, j1 = grid.index_range(1, cy - r, cy + r)
    if i0 > i1 or j0 > j1:
        return None
    dx = grid.axis(0)[i0:i1 + 1] - cx
    dy = grid.axis(1)[j0:j1 + 1] - cy
    a = (dx * dx)[:, None] + (dy * dy)[None, :]
    r2 = r * r
    z = grid.axis(2)
    nz = len(z)
    s = r2 - a
    reach = np.sqrt(np.maximum(s, 0.0))
    hz, z0 = grid.spacing[2], grid.lo[2]
    klo = np.ceil((cz - reach - z0) / hz - 0.5)
    khi = np.floor((cz + reach - z0) / hz - 0.5)
    klo = np.clip(klo, 0, nz).astype(np.int64)
    khi = np.clip(khi, -1, nz - 1).astype(np.int64)

    def inside(k: np.ndarray) -> np.ndarray:
        kc = np.clip(k, 0, nz - 1)
        d = z[kc] - cz
        return (a + d * d <= r2) & (k >= 0) & (k < nz)

    # sqrt and the division are each off by at most a rounding: two passes settle the ends
    # (a pass that moves nothing would move nothing the second time: stop there).
    for _ in range(2):
        before = (klo.copy(), khi.copy())
        klo -= inside(klo - 1)
        klo += ~inside(klo) & (klo <= khi)
        khi += inside(khi + 1)
        khi -= ~inside(khi) & (khi >= klo)
        if np.array_equal(before[0], klo) and np.array_equal(before[1], khi):
            break
    outside = s < 0  # a > r*r: no z can bring the sum back under r*r
    klo[outside] = nz
    khi[outside] = -1
    cols = Columns(i0=i0, j0=j0, klo=klo, khi=khi)
    return None if cols.empty() else cols


def covered_mask(grid: Grid | Window, centers: np.ndarray, radii: np.ndarray,
                 columns: dict[int, Columns | None] | None = None) -> np.ndarray:
    """Voxels whose centres lie in at least one sphere: ``grid.shape`` bool.

    ``centers: (n, 3) float`` [m], ``radii: (n,) float`` [m]. On a :class:`Window` the
    answer is the whole grid's, cut to the window (each column is decided on its own).
    ``columns``: sphere index -> :func:`sphere_columns` on ``grid``, for the spheres whose
    columns are already known (the others are worked out one at a time).
    """
    nx, ny, nz = grid.shape
    marks = np.zeros((nx, ny, nz + 1), dtype=np.int32)
    flat = marks.reshape(-1)
    starts, ends, pending = [], [], 0
    for k, (c, r) in enumerate(zip(np.asarray(centers, dtype=float).reshape(-1, 3),
                                   np.asarray(radii, dtype=float).reshape(-1))):
        cols = columns[k] if columns is not None and k in columns else sphere_columns(grid, c, r)
        if cols is None:
            continue
        ni, nj = cols.klo.shape
        keep = cols.klo <= cols.khi
        ii, jj = np.nonzero(keep)
        base = ((cols.i0 + ii) * ny + (cols.j0 + jj)) * (nz + 1)
        starts.append(base + cols.klo[keep])
        ends.append(base + cols.khi[keep] + 1)
        pending += len(base)
        if pending >= MARKS_PER_FLUSH:  # bounds the buffered marks, whatever the robot count
            add_marks(flat, starts, ends)
            starts, ends, pending = [], [], 0
    add_marks(flat, starts, ends)
    np.cumsum(marks, axis=2, out=marks)
    return marks[:, :, :nz] > 0


def add_marks(flat: np.ndarray, starts: list[np.ndarray], ends: list[np.ndarray]) -> None:
    """``flat[s] += 1`` for every start and ``flat[e] -= 1`` for every end (repeats add up).

    ``flat: int32``. The values go in as an int32 array: ``np.add.at`` with a Python scalar
    takes a slow path, about ten times slower."""
    if not starts:
        return
    s = np.concatenate(starts)
    e = np.concatenate(ends)
    np.add.at(flat, s, np.ones(len(s), dtype=flat.dtype))
    np.add.at(flat, e, np.full(len(e), -1, dtype=flat.dtype))
