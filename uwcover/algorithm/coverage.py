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


def wall_hardness(axes: list[np.ndarray], lo: np.ndarray, hi: np.ndarray, radius: float) -> np.ndarray:
    """How hard each lattice cell is to cover from inside the box [lo, hi] [m] by a ball of
    ``radius`` [m]: 1 / (f_x f_y f_z), where f along an axis is the share of the interval
    [c - radius, c + radius] around the cell's coordinate that lies inside the box. 1 deep
    inside, about 2 at a face, 4 at an edge, 8 at a corner: fewer places in the box cover
    such a cell. ``axes``: cell-centre coordinates along x, y, z (:func:`lattice_axes`).
    -> ``(nx, ny, nz) float``."""
    f = [(np.minimum(a + radius, h) - np.maximum(a - radius, l)) / (2.0 * radius)
         for a, l, h in zip(axes, lo, hi)]
    return 1.0 / (f[0][:, None, None] * f[1][None, :, None] * f[2][None, None, :])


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

    def uncovered_in_balls(self, centers: np.ndarray, radius: float, samples: np.ndarray,
                           claimed_c: np.ndarray | None = None, claimed_r: np.ndarray | None = None,
                           weights: np.ndarray | None = None) -> np.ndarray:
        """How many of a ball's sample points fall on counted, uncovered lattice cells, for a
        ball of ``radius`` [m] at each of ``centers: (k, 3)`` [m]; ``samples: (m, 3)`` points of
        the unit ball (:func:`~uwcover.algorithm.frontier.unit_ball_samples`). Samples outside
        the box, or inside a claimed sphere (``claimed_c: (j, 3)``, ``claimed_r: (j,)``: robots
        on their way, whose spheres are as good as covered), gain nothing. -> ``(k,) int``.

        A lookup per sample, not a distance test per sphere: the cost is ``k * m`` whatever the
        number of robots placed."""
        pts = np.asarray(centers, dtype=float)[:, None, :] + radius * samples[None, :, :]  # (k, m, 3)
        lo = np.array([a[0] for a in self.axes]) - 0.5 * self.spacing
        idx = np.floor((pts - lo) / self.spacing).astype(np.int64)
        shape = np.array(self.covered.shape)
        inside = np.all((idx >= 0) & (idx < shape), axis=-1)
        np.clip(idx, 0, shape - 1, out=idx)
        gain = inside & self.free[idx[..., 0], idx[..., 1], idx[..., 2]]
        gain &= ~self.covered[idx[..., 0], idx[..., 1], idx[..., 2]]
        if claimed_c is not None:
            for c, r in zip(claimed_c, claimed_r):
                d = pts - c
                gain &= np.einsum("kmi,kmi->km", d, d) > r * r
        if weights is None:
            return gain.sum(axis=1)
        return (gain * weights[idx[..., 0], idx[..., 1], idx[..., 2]]).sum(axis=1)

