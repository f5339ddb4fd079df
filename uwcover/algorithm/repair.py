"""Where to send a robot so it covers a hole point found after a run (the repair loop).

Hosts are the robots the ship's directed search reaches, in search order: ``est: (h, 3)``
localized and ``pos: (h, 3)`` true positions [m], ``span: (h,)`` how far from each a target
may lie (r_dc - margin) [m]. A target is given as an offset from its host, since the robot
steers relative to the host; ``clear(a, b)`` is the robots' line-of-sight test on true
positions, ``(n, 3), (n, 3) -> (n,) bool``. With ``see`` the new robot must also see the point
(line-of-sight holes), not only hold it inside its sphere.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from uwcover.tol import TOL, nearest

Clear = Callable[[np.ndarray, np.ndarray], np.ndarray]


def toward(p: np.ndarray, r_new: float, est: np.ndarray, pos: np.ndarray, span: np.ndarray,
           clear: Clear, see: bool) -> tuple[int, np.ndarray] | None:
    """Straight from a host toward ``p``, stopping half the new range short of it (holes hug
    obstacles; robots should not): the host that leaves ``p`` deepest inside the new sphere."""
    gap = p - est
    dist = np.linalg.norm(gap, axis=1)
    step = np.clip(dist - 0.5 * r_new, 0.0, span)
    offsets = gap * (step / np.maximum(dist, 1e-12))[:, None]
    ok = (dist - step < r_new) & clear(pos, pos + (gap if see else offsets))
    if not ok.any():
        return None
    best = int(np.flatnonzero(ok)[nearest((dist - step)[ok])])
    return best, offsets[best]


def around(p: np.ndarray, r_new: float, est: np.ndarray, pos: np.ndarray, span: np.ndarray,
           dirs: np.ndarray, clear: Clear, see: bool, lo: np.ndarray, hi: np.ndarray
           ) -> tuple[int, np.ndarray] | None:
    """Targets half the new range from ``p`` along ``dirs: (q, 3)``, inside the box [lo, hi]:
    the first host (in search order) that reaches one along a clear line."""
    cand = p + 0.5 * r_new * dirs
    cand = cand[np.all((cand >= lo) & (cand <= hi), axis=1)]
    if see and len(cand):
        cand = cand[clear(cand, np.broadcast_to(p, cand.shape))]
    for k in range(len(est)):
        near = cand[np.linalg.norm(cand - est[k], axis=1) <= span[k]]
        if not len(near):
            continue
        ends = pos[k] + (near - est[k])
        ok = clear(np.broadcast_to(pos[k], ends.shape), ends)
        if ok.any():
            return k, near[np.argmax(ok)] - est[k]
    return None


def advance(p: np.ndarray, est: np.ndarray, pos: np.ndarray, span: np.ndarray, dirs: np.ndarray,
            clear: Clear, lo: np.ndarray, hi: np.ndarray, min_gain: float) -> tuple[int, np.ndarray] | None:
    """No host can cover ``p`` yet: the clear target, at full span from a host along ``dirs``,
    closest to ``p`` and closer than every robot by more than ``min_gain`` [m], so that each
    advance makes progress and the loop ends."""
    best, best_d = None, float(np.min(np.linalg.norm(est - p, axis=1))) - min_gain
    for k in range(len(est)):
        cand = est[k] + span[k] * dirs
        keep = np.all((cand >= lo) & (cand <= hi), axis=1) & (np.linalg.norm(cand - p, axis=1) < best_d)
        if not keep.any():
            continue
        ends = pos[k] + span[k] * dirs[keep]
        ok = clear(np.broadcast_to(pos[k], ends.shape), ends)
        if ok.any():
            d = np.linalg.norm(cand[keep][ok] - p, axis=1)
            j = nearest(d)
            if d[j] < best_d - TOL.tie or best is None:  # a later host must be nearer by a tie bin
                best, best_d = (k, span[k] * dirs[keep][ok][j]), float(d[j])
    return best


def covers(p: np.ndarray, est: np.ndarray, pos: np.ndarray, r_dc: float, clear: Clear, see: bool) -> bool:
    """Whether a robot placed at ``pos`` (localized at ``est``) covers, or with ``see`` sees, ``p``."""
    if np.linalg.norm(p - est) >= r_dc:
        return False
    # Seeing is physics: from where the robot is to the point itself.
    return not see or bool(clear(pos[None], np.asarray(p, dtype=float)[None])[0])
