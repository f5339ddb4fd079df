"""The network the robots form: the paper's directed edges, and who reaches whom.

Robot i links to robot j (i -> j: i senses j and can send to it) when
``||n_i - n_j|| <= r_i^dc`` and the segment between them crosses no obstacle (Section 2.2).
With heterogeneous ranges a link can be one-way: a 100 m robot reaches a 50 m robot 80 m
away, which cannot answer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from uwcover_verify.geometry import Obstacles


@dataclass
class Links:
    """Links among ``n`` robots, as index pairs into the robot arrays.

    ``edges: (e, 2) int``: directed links i -> j. ``blocked: (b, 2) int``: pairs (i < j)
    within range of at least one of them whose segment an obstacle cuts.
    """

    n: int
    edges: np.ndarray
    blocked: np.ndarray

    def one_way(self) -> np.ndarray:
        """Links i -> j with no j -> i, ``(k, 2) int``."""
        if len(self.edges) == 0:
            return self.edges
        return self.edges[~self._reverse_exists()]

    def symmetric(self) -> np.ndarray:
        """Links i -> j whose reverse j -> i also exists, ``(k, 2) int`` (each pair twice)."""
        if len(self.edges) == 0:
            return self.edges
        return self.edges[self._reverse_exists()]

    def _reverse_exists(self) -> np.ndarray:
        """Per edge, whether its reverse is an edge too: ``(e,) bool``."""
        a, b = self.edges[:, 0].astype(np.int64), self.edges[:, 1].astype(np.int64)
        n = max(self.n, 1)
        return np.isin(b * n + a, a * n + b)


def find_links(positions: np.ndarray, radii: np.ndarray, obstacles: Obstacles) -> Links:
    """Every directed link among robots ``positions (n, 3)`` [m] with ranges ``radii (n,)`` [m]."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    n = len(positions)
    empty = np.zeros((0, 2), dtype=np.int64)
    if n < 2:
        return Links(n, empty, empty)
    tree = cKDTree(positions)
    pairs = tree.query_pairs(r=float(radii.max()) * (1 + 1e-9), output_type="ndarray").astype(np.int64)
    if len(pairs) == 0:
        return Links(n, empty, empty)
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(positions[i] - positions[j], axis=1)
    fwd, back = d <= radii[i], d <= radii[j]
    keep = fwd | back
    pairs, fwd, back = pairs[keep], fwd[keep], back[keep]
    cut = obstacles.blocked(positions[pairs[:, 0]], positions[pairs[:, 1]])
    ok = ~cut
    edges = np.concatenate([pairs[ok & fwd], pairs[ok & back][:, ::-1]])
    edges = edges[np.lexsort((edges[:, 1], edges[:, 0]))]
    return Links(n, edges, pairs[cut])


def hops_from(n: int, edges: np.ndarray, roots: np.ndarray, *, reverse: bool = False) -> np.ndarray:
    """Fewest directed hops from any root to each robot (``reverse``: from each robot to any
    root): ``(n,) int``, -1 where there is no directed path."""
    roots = np.asarray(roots, dtype=np.int64)
    if n == 0 or len(roots) == 0:
        return np.full(n, -1, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    a, b = (edges[:, 1], edges[:, 0]) if reverse else (edges[:, 0], edges[:, 1])
    graph = sparse.csr_matrix((np.ones(len(edges)), (a, b)), shape=(n, n))
    dist = csgraph.dijkstra(graph, directed=True, indices=roots, unweighted=True, min_only=True)
    return np.where(np.isfinite(dist), dist, -1).astype(np.int64)
