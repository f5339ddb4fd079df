"""Where to send a robot so it covers a hole point found after a run (the repair loop).

Hosts are the robots the ship's directed search reaches, in search order: ``est: (h, 3)``
localized and ``pos: (h, 3)`` true positions [m], ``span: (h,)`` how far from each a target
may lie (r_dc - margin) [m]. A target is given as an offset from its host, since the robot
steers relative to the host; ``clear(a, b)`` is the robots' line-of-sight test on true
positions, ``(n, 3), (n, 3) -> (n,) bool``. With ``see`` the new robot must also see the point
(line-of-sight holes), not only hold it inside its sphere.
"""
from __future__ import annotations

from dataclasses import dataclass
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


# -- planned repair: targets anywhere in the water, set cover, relays ----------------------------


@dataclass(frozen=True)
class Water:
    """Points of reachable water near the holes, ``points (m, 3)`` [m], and ``pairs (e, 2)
    int`` of them the water joins (a way between them a robot can travel, not necessarily a
    straight one): what the repair knows of the water, from outside the engine. ``trace(a,
    b)``, when given: a way through the water between two of the points that ``pairs``
    joins, ``(3,), (3,) -> (m, 3)`` [m] points from ``a`` to ``b`` a step apart (empty when
    it knows none), for relays that must round a bend the straight segments between the
    points do not."""

    points: np.ndarray
    pairs: np.ndarray
    trace: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    def graph(self):
        """The pairs as a symmetric ``scipy.sparse`` matrix of lengths [m]."""
        from scipy import sparse

        n = len(self.points)
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        d = np.maximum(np.linalg.norm(self.points[i] - self.points[j], axis=1), 1e-9)
        return sparse.coo_matrix((np.concatenate([d, d]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                                 shape=(n, n)).tocsr()


def ray_candidates(points: np.ndarray, dirs: np.ndarray, dists: np.ndarray, clear: Clear,
                   lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Targets from which a robot sees a point: ``p + s u`` for every point ``p`` of
    ``points (k, 3)``, direction ``u`` of ``dirs (q, 3)`` and distance ``s`` of ``dists (d,)``
    [m], kept when inside the box [lo, hi] and on a clear segment from ``p`` (seeing is
    symmetric). Returns ``(targets (m, 3), owner (m,) int)``, ``owner`` the index of the
    point each was cast from, in the order point, distance, direction."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    steps = (np.asarray(dists, dtype=float)[:, None, None] * dirs[None, :, :]).reshape(-1, 3)
    cand = (points[:, None, :] + steps[None, :, :]).reshape(-1, 3)
    owner = np.repeat(np.arange(len(points)), len(steps))
    keep = np.all((cand >= lo) & (cand <= hi), axis=1)
    cand, owner = cand[keep], owner[keep]
    if len(cand):
        ok = clear(points[owner], cand)
        cand, owner = cand[ok], owner[ok]
    return cand, owner


def roadmap(nodes: np.ndarray, length: float, clear: Clear, k: int = 24, hubs: int | None = None):
    """The water as a graph: ``nodes (n, 3)`` [m], each joined to up to ``k`` nearest *hubs*
    (the first ``hubs`` nodes, default all: an even spread such as a lattice, so that a dense
    cluster of nodes is not joined only to itself) within ``length`` [m] along a clear
    segment. Returns a symmetric ``scipy.sparse`` matrix of edge lengths [m] (a link a robot
    can host: range and a clear segment)."""
    from scipy import sparse
    from scipy.spatial import cKDTree

    n = len(nodes)
    m = n if hubs is None else int(hubs)
    if n < 2 or m < 1:
        return sparse.csr_matrix((n, n))
    d, j = cKDTree(nodes[:m]).query(nodes, k=min(k + 1, m), distance_upper_bound=length)
    d, j = d.reshape(n, -1), j.reshape(n, -1)
    i = np.repeat(np.arange(n), d.shape[1]).reshape(d.shape)
    keep = np.isfinite(d) & (j != i) & (j < m)
    i, j, d = i[keep], j[keep], d[keep]
    i, j = np.minimum(i, j), np.maximum(i, j)
    pairs, at = np.unique(np.stack([i, j], axis=1), axis=0, return_index=True)
    i, j, d = pairs[:, 0], pairs[:, 1], d[at]
    ok = clear(nodes[i], nodes[j]) if len(i) else np.zeros(0, dtype=bool)
    i, j, d = i[ok], j[ok], np.maximum(d[ok], 1e-9)
    return sparse.coo_matrix((np.concatenate([d, d]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                             shape=(n, n)).tocsr()


def water_distance(graph, sources: np.ndarray) -> np.ndarray:
    """Length [m] of the shortest way through ``graph`` (:func:`roadmap`) from each node to
    the nearest of ``sources (s,) int``: ``(n,) float``, ``inf`` where none leads."""
    from scipy.sparse import csgraph

    n = graph.shape[0]
    if not len(sources):
        return np.full(n, np.inf)
    return csgraph.dijkstra(graph, directed=False, indices=np.asarray(sources, dtype=np.int64), min_only=True)


def water_distances(graph, sources: np.ndarray, routes: bool = False):
    """:func:`water_distance` from each of ``sources (s,) int`` on its own: ``(s, n) float``;
    with ``routes`` also ``(s, n) int``, each node's next node on its way to the source
    (-9999 at the source and where none leads: scipy's predecessors)."""
    from scipy.sparse import csgraph

    n = graph.shape[0]
    if not len(sources):
        empty = np.zeros((0, n))
        return (empty, np.zeros((0, n), dtype=np.int64)) if routes else empty
    out = csgraph.dijkstra(graph, directed=False, indices=np.asarray(sources, dtype=np.int64),
                           return_predecessors=routes)
    if routes:
        return out[0].reshape(len(sources), -1), out[1].reshape(len(sources), -1)
    return out.reshape(len(sources), -1)


def observable(points: np.ndarray, positions: np.ndarray, r: float, clear: Clear, chunk: int = 256) -> np.ndarray:
    """The engine's side of the rule the verifier also applies (each in its own code): a point
    is *observable* when some reachable position within ``r`` [m] (the fleet's largest range)
    has a clear segment to it. ``points (k, 3)``, ``positions (m, 3)`` [m] (the reachable
    positions known: the water handed to the repair) -> ``(k,) bool``. Exhaustive over the
    positions given, nearest first, stopping at the first clear segment."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    out = np.zeros(len(points), dtype=bool)
    for k, p in enumerate(points):
        d = np.linalg.norm(positions - p, axis=1)
        near = np.flatnonzero(d <= r)
        near = near[np.argsort(d[near], kind="stable")]
        for s0 in range(0, len(near), chunk):
            part = positions[near[s0:s0 + chunk]]
            if clear(part, np.broadcast_to(p, part.shape)).any():
                out[k] = True
                break
    return out
