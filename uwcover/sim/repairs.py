"""Hole points handed to the engine after a run (the repair loop), and how to reach them.

The targets themselves come from the kernels in :mod:`uwcover.algorithm.repair`; this queue
keeps the points still to serve and answers, for one ship, where its next robot should go.
"""
from __future__ import annotations

import numpy as np

from uwcover.algorithm import repair
from uwcover.algorithm.directions import fibonacci_directions

REPAIR_DIRECTIONS = 4096  # about 3 degrees apart: the repair loop's search for a way through
GREEDY_DIRS = 256  # candidate directions around each host for line-of-sight repair


class RepairQueue:
    """Pending hole points ``(3,)`` [m]; with ``see``, a robot must also see its point."""

    def __init__(self) -> None:
        self.points: list[np.ndarray] = []
        self.see = False
        self.rounds = 0
        self.unserved = 0
        self._fine: np.ndarray | None = None
        self._ring: np.ndarray | None = None

    def reset(self, points: np.ndarray, see: bool) -> None:
        self.points = [np.asarray(p, dtype=float) for p in np.asarray(points).reshape(-1, 3)]
        self.see = see
        self.rounds += 1

    def extend(self, points: np.ndarray) -> None:
        """Add points to serve with the current ``see`` (the engine's own re-linking)."""
        self.points.extend(np.asarray(p, dtype=float) for p in np.asarray(points).reshape(-1, 3))

    def __bool__(self) -> bool:
        return bool(self.points)

    def find(self, r_new: float, hosts: list, paths: list[list[int]], claims, dirs: np.ndarray,
             clear, lo: np.ndarray, hi: np.ndarray, margin: float):
        """The first pending point no moving robot will cover, and how to reach it: straight
        toward it, else from around it, else a step closer (the point then stays pending).
        Points no robot can approach are dropped. ``hosts``: robots the ship's search
        reaches (with ``est``, ``pos``, ``r_dc``, ``id``), ``paths`` their search paths,
        ``claims``: ``(target_est, r)`` of moving robots. Returns (host id, path, offset, the
        point) or ``None``."""
        if not self.points:
            return None
        if self._fine is None:
            self._fine = fibonacci_directions(REPAIR_DIRECTIONS)
        est = np.array([h.est for h in hosts])
        pos = np.array([h.pos for h in hosts])
        span = np.array([h.r_dc for h in hosts]) - margin
        if self.see and len(self.points) > 1:
            found = self._greedy(r_new, est, pos, span, claims, clear, lo, hi, margin)
            if found is not None:
                k, best, offset = found
                return hosts[best].id, paths[best], offset, self.points.pop(k)
        k = 0
        while k < len(self.points):
            p = self.points[k]
            if any(np.linalg.norm(p - t) < r for t, r in claims):
                k += 1  # a moving robot will cover it, or it stays pending for the next one
                continue
            found = (repair.toward(p, r_new, est, pos, span, clear, self.see)
                     or repair.around(p, r_new, est, pos, span, dirs, clear, self.see, lo, hi))
            if found is None:
                found = repair.advance(p, est, pos, span, self._fine, clear, lo, hi, max(margin, 1.0))
                if found is None:
                    self.points.pop(k)
                    self.unserved += 1
                    continue
            else:
                self.points.pop(k)
            best, offset = found
            return hosts[best].id, paths[best], offset, p
        return None

    def _greedy(self, r_new: float, est: np.ndarray, pos: np.ndarray, span: np.ndarray, claims,
                clear, lo: np.ndarray, hi: np.ndarray, margin: float) -> tuple[int, int, np.ndarray] | None:
        """Line-of-sight holes: of candidate targets around the reachable hosts (``GREEDY_DIRS``
        directions at full and half span, on a clear line from the host), the one that sees
        the most pending points (greedy set cover: one robot serves as much shadow as it can),
        seen robustly: from the target and from points ``margin`` around it.
        Returns (index of a point it sees, host index, offset) or ``None`` when no candidate
        sees any point."""
        open_ = [k for k, p in enumerate(self.points)
                 if not any(np.linalg.norm(p - t) < r for t, r in claims)]
        if not open_:
            return None
        if self._ring is None:
            self._ring = fibonacci_directions(GREEDY_DIRS)
        pts = np.array([self.points[k] for k in open_])
        host = np.repeat(np.arange(len(est)), 2 * len(self._ring))
        reach = np.concatenate([np.concatenate([s * self._ring, 0.5 * s * self._ring]) for s in span])
        c_est = est[host] + reach
        keep = np.all((c_est >= lo) & (c_est <= hi), axis=1)
        d = np.linalg.norm(c_est[:, None, :] - pts[None, :, :], axis=2)      # (c, p)
        keep &= (d < r_new).any(axis=1)
        host, reach, c_est, d = host[keep], reach[keep], c_est[keep], d[keep]
        if not len(host):
            return None
        c_pos = pos[host] + reach
        ok = clear(pos[host], c_pos)
        host, reach, c_est, c_pos, d = host[ok], reach[ok], c_est[ok], c_pos[ok], d[ok]
        ci, pi = np.nonzero(d < r_new)
        if not len(ci):
            return None
        # A robot lands up to about the margin from its target (placement noise): a point
        # counts as seen only if it is seen from the target and from six points a margin away.
        # Seeing is physics: the true target against the hole point (the verifier's truth).
        seen = np.ones(len(ci), dtype=bool)
        for shift in np.vstack([np.zeros(3), np.eye(3), -np.eye(3)]) * margin:
            seen &= clear(c_pos[ci] + shift, pts[pi])
        score = np.bincount(ci[seen], minlength=len(host))
        best = int(np.argmax(score))
        if score[best] == 0:
            return None
        first = int(pi[seen & (ci == best)][0])
        return open_[first], int(host[best]), reach[best]

    def served_by(self, est: np.ndarray, pos: np.ndarray, r_dc: float, clear) -> None:
        """Drop the points a robot that just arrived covers (or sees)."""
        if self.points:
            self.points = [p for p in self.points
                           if not repair.covers(p, est, pos, r_dc, clear, self.see)]
