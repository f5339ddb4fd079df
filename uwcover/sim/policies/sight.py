"""What the network knows of the rock and of the water it sees, from its sonar echoes alone
(the ``shadow_greedy`` policy, docs/shadows.md).

Two boolean grids on the coverage estimate's lattice (localized coordinates):

- ``solid``: cells the network knows to be rock, or too close to rock to see past. Every
  sonar ray that came back short met rock at its echo range; the rock around that point
  is known out to a footprint, a share of the spacing between neighbouring rays at that
  range (rays this far apart leave no gap a sight line slips through).
- ``seen``: cells some placed robot sees, by its own echoes: a cell lies nearer to the robot
  than the echoes of the robot's sonar rays closest to its direction (``r_d`` for a clear ray).
- ``dark``: cells some placed robot's echoes put behind rock (farther than an echo that
  met it). Unless seen by another robot, such a cell is shadow or the rock's inside: the
  network cannot tell.

A candidate's sight lines are then marched through ``solid``: rock no echo met is not there
for the policy. Nothing here reads the true map.
"""
from __future__ import annotations

import numpy as np

#: A sonar hit stands for the rock within this share of the spacing between neighbouring
#: rays at its range (and at least one lattice cell): 0.5 would just close the gaps of a
#: surface met head-on; more, so oblique sight lines do not slip between hits.
FOOTPRINT = 0.6
#: A cell is seen by a robot when each of this many of its sonar rays nearest to the cell's
#: direction reaches past it.
SEEN_RAYS = 4
#: An echo shorter than this share of r_d met rock (the rest came back clear).
HIT_SHARE = 1.0 - 1e-9


def ray_spacing(q: int) -> float:
    """The angle [rad] between neighbouring rays of ``q`` directions spread over the sphere:
    the side of the solid angle 4 pi / q each one stands for."""
    return float(np.sqrt(4.0 * np.pi / max(q, 1)))


def echo_points(est: np.ndarray, dirs: np.ndarray, echo: np.ndarray, r_d: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """The rock a robot's sonar met: for each ray that came back short, the point at its echo
    range ``(h, 3)`` [m] (in the frame of ``est: (3,)``) and that range ``(h,)`` [m].
    ``dirs: (q, 3)`` unit, ``echo: (q,)`` [m]."""
    hit = echo < HIT_SHARE * r_d
    return est + echo[hit, None] * dirs[hit], echo[hit]


class SensedWater:
    """The ``solid`` and ``seen`` grids (module docstring) over the lattice with cell centres
    ``axes`` (x, y, z, [m]) and ``spacing: (3,)`` [m]
    (:func:`~uwcover.algorithm.coverage.lattice_axes`), grown one placed robot at a time."""

    def __init__(self, axes: list[np.ndarray], spacing: np.ndarray):
        self.axes = [np.asarray(a, dtype=float) for a in axes]
        self.spacing = np.asarray(spacing, dtype=float)
        self.edge = np.array([a[0] for a in self.axes]) - 0.5 * self.spacing  # the box's low corner
        self.shape = np.array([len(a) for a in self.axes])
        self.solid = np.zeros(tuple(self.shape), dtype=bool)
        self.seen = np.zeros(tuple(self.shape), dtype=bool)
        self.dark = np.zeros(tuple(self.shape), dtype=bool)
        self.members: set[int] = set()  # robots whose echoes are in

    def cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lattice indices of ``points: (..., 3)`` [m], clipped into the grid, ``(..., 3) int``,
        and whether each point lies in the box, ``(...,) bool``."""
        idx = np.floor((points - self.edge) / self.spacing).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < self.shape), axis=-1)
        np.clip(idx, 0, self.shape - 1, out=idx)
        return idx, inside

    def _ball(self, center: np.ndarray, radius: float) -> tuple[tuple[slice, ...], np.ndarray]:
        """The grid's cells within ``radius`` [m] of ``center``: the slices of their bounding
        box and the mask over it."""
        box = tuple(slice(int(np.searchsorted(a, c - radius, "left")), int(np.searchsorted(a, c + radius, "right")))
                    for a, c in zip(self.axes, center))
        g = [a[s] - c for a, s, c in zip(self.axes, box, center)]
        d2 = g[0][:, None, None] ** 2 + g[1][None, :, None] ** 2 + g[2][None, None, :] ** 2
        return box, d2 <= radius * radius

    def add(self, rid: int, est: np.ndarray, dirs: np.ndarray, echo: np.ndarray, r_d: float) -> None:
        """Take in robot ``rid``'s echoes: ``est: (3,)`` [m] where the network has it,
        ``dirs: (q, 3)`` its sonar directions, ``echo: (q,)`` [m] their ranges, ``r_d`` [m]."""
        self.members.add(rid)
        floor = float(self.spacing.max())
        spread = FOOTPRINT * ray_spacing(len(dirs))
        for p, e in zip(*echo_points(est, dirs, echo, r_d)):
            box, mask = self._ball(p, max(floor, spread * float(e)))
            self.solid[box] |= mask
        self.see(est, dirs, echo, r_d)

    def see(self, est: np.ndarray, dirs: np.ndarray, echo: np.ndarray, r_d: float) -> None:
        """Mark the cells a robot at ``est`` sees by its own echoes (module docstring)."""
        box, mask = self._ball(est, r_d)
        if not mask.any():
            return
        g = np.stack(np.meshgrid(*[a[s] for a, s in zip(self.axes, box)], indexing="ij"), axis=-1)[mask] - est
        dist = np.linalg.norm(g, axis=1)
        from scipy.spatial import cKDTree  # here: importing the engine loads no scipy

        # The rays nearest in direction (nearest on the unit sphere is nearest in angle): a
        # cell counts as seen only if every one of them reaches past it, so a cell just
        # behind the rim of the rock, between a ray that met it and one that passed, is not.
        _, k = cKDTree(dirs).query(g / np.maximum(dist, 1e-12)[:, None], k=SEEN_RAYS)
        reach = echo[k].reshape(len(dist), -1).min(axis=1)
        ok = dist <= reach
        sub = self.seen[box]
        sub[mask] |= ok
        self.seen[box] = sub
        sub = self.dark[box]
        sub[mask] |= ~ok & (reach < HIT_SHARE * r_d)  # behind rock this robot met
        self.dark[box] = sub

    def clear(self) -> None:
        """Forget every robot's echoes (a robot broke: what it saw is no longer seen)."""
        self.solid[:] = False
        self.seen[:] = False
        self.dark[:] = False
        self.members.clear()

    def visible(self, origins: np.ndarray, points: np.ndarray, band: float = np.inf,
                step: float | None = None) -> np.ndarray:
        """Whether each sight line from ``origins: (n, 3)`` to ``points: (n, 3)`` [m] misses
        every ``solid`` cell and crosses no more than ``band`` [m] in a row of ``dark`` cells
        nobody has seen (behind rock: past that, more rock may stand in the way), marched every
        ``step`` [m] at most (default half the finest spacing). The first cell's length at
        the origin is not tested (a target beside the rock sits in its footprint), nor the
        last half cell (the point's own cell). -> ``(n,) bool``."""
        step = 0.5 * float(self.spacing.min()) if step is None else step
        d = points - origins
        length = np.linalg.norm(d, axis=-1)
        n = max(1, int(np.ceil(length.max() / step))) if length.size else 1
        clear = np.ones(len(points), dtype=bool)
        dark = np.zeros(len(points))  # unseen water crossed in a row [m]
        skip, tail = float(self.spacing.max()), 0.5 * float(self.spacing.max())
        for i in range(1, n):
            at = (i / n) * length
            live = np.flatnonzero(clear & (at > skip) & (at < length - tail))
            if not len(live):
                continue
            idx, _ = self.cells(origins[live] + (i / n) * d[live])
            ix, iy, iz = idx[:, 0], idx[:, 1], idx[:, 2]
            unknown = self.dark[ix, iy, iz] & ~self.seen[ix, iy, iz]
            dark[live] = np.where(unknown, dark[live] + length[live] / n, 0.0)
            clear[live] = ~self.solid[ix, iy, iz] & (dark[live] <= band)
        return clear
