"""The network the robots form: the paper's directed edges, and who reaches whom.

Robot i links to robot j (i -> j: i senses j and can send to it) when
``||n_i - n_j|| <= r_i^dc`` and the segment between them crosses no obstacle (Section 2.2).
With heterogeneous ranges a link can be one-way: a 100 m robot reaches a 50 m robot 80 m
away, which cannot answer.

A record that keeps the ranges apart (``r_c`` per robot) is judged with r_c in place of r_dc
(``Deployment.link_radii``). A scene with an ``[acoustics]`` table also needs the link
budget to close: margin ``SL - TL - NL - DT >= 0`` dB (:mod:`verify.acoustics`); pairs in
range on a clear segment whose budget fails are ``faint``, no link.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from uwcover_verify.acoustics import link_margins
from uwcover_verify.geometry import Obstacles

if TYPE_CHECKING:  # for the annotations only
    from uwcover_verify.verdict import CheckResult

#: Margins listed in the link-budget check's figures, smallest first.
SMALLEST_MARGINS = 10


@dataclass
class Links:
    """Links among ``n`` robots, as index pairs into the robot arrays.

    ``edges: (e, 2) int``: directed links i -> j. ``blocked: (b, 2) int``: pairs (i < j)
    within range of at least one of them whose segment an obstacle cuts. ``faint: (f, 2)
    int``: pairs (i < j) in range of one of them on a clear segment whose acoustic budget
    fails (margin < 0 dB; empty without a budget).
    """

    n: int
    edges: np.ndarray
    blocked: np.ndarray
    faint: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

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


def find_links(positions: np.ndarray, radii: np.ndarray, obstacles: Obstacles,
               acoustics: Any = None) -> Links:
    """Every directed link among robots ``positions (n, 3)`` [m] with ranges ``radii (n,)`` [m]
    (r_c, or r_dc for a record with one range). ``acoustics``: the scene's ``[acoustics]``
    (``scene.acoustics``), whose budget a link must close too; ``None``: range and a clear
    segment suffice."""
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
    faint = np.zeros(len(pairs), dtype=bool)
    if acoustics is not None:  # one budget for every robot: the margin is the same both ways
        faint = ok & (link_margins(acoustics, positions[pairs[:, 0]], positions[pairs[:, 1]]) < 0.0)
        ok &= ~faint
    edges = np.concatenate([pairs[ok & fwd], pairs[ok & back][:, ::-1]])
    edges = edges[np.lexsort((edges[:, 1], edges[:, 0]))]
    return Links(n, edges, pairs[cut], pairs[faint])


def record_pairs(edges: list[list[float]], ids: np.ndarray) -> tuple[np.ndarray, int]:
    """The record's edges ``[from_id, to_id, weight]`` between robots of ``ids (n,)`` (the
    placed ones) as index pairs ``(e, 2) int`` into ``ids``, and how many edges were left out
    (an end not placed: ``consistency`` judges those)."""
    at = {int(i): k for k, i in enumerate(ids)}
    pairs = [(at[int(a)], at[int(b)]) for a, b, _ in edges if int(a) in at and int(b) in at]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2), len(edges) - len(pairs)


def link_budget_check(acoustics: Any, pairs: np.ndarray, ids: np.ndarray, positions: np.ndarray,
                      source: str = "record") -> CheckResult:
    """The ``link_budget`` check: the margin [dB] of every link ``pairs (e, 2)`` (indices into
    ``ids (n,)`` and ``positions (n, 3)`` [m]) in the scene's budget ``acoustics``; fails when
    one is below 0 dB. ``source`` says whose links they are (``"record"``: the deployment's
    edges; ``"verifier"``: the verifier's own, for a record without edges). Figures: the
    count, the smallest margin, the failing count and the :data:`SMALLEST_MARGINS` smallest
    (``from``, ``to``, ``distance_m``, ``margin_db``); ``where``: the failing links, smallest
    margin first. ``not_applicable`` without ``[acoustics]``."""
    from uwcover_verify.verdict import CheckResult  # verdict imports this module

    if acoustics is None:
        return CheckResult("link_budget", "not_applicable",
                           note="the scene has no [acoustics] table: links need range and a clear line")
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    a, b = positions[pairs[:, 0]], positions[pairs[:, 1]]
    margins = link_margins(acoustics, a, b)
    dist = np.linalg.norm(b - a, axis=1)
    order = np.argsort(margins, kind="stable")

    def row(k: int) -> dict[str, Any]:
        return {"from": int(ids[pairs[k, 0]]), "to": int(ids[pairs[k, 1]]),
                "distance_m": float(dist[k]), "margin_db": float(margins[k])}

    failing = [row(int(k)) for k in order if margins[k] < 0.0]
    figures = {"links": int(len(pairs)), "source": source,
               "min_margin_db": float(margins[order[0]]) if len(pairs) else None,
               "failing": len(failing),
               "smallest": [row(int(k)) for k in order[:SMALLEST_MARGINS]]}
    if not len(pairs):
        note = f"no {source} links to judge"
    else:
        w = figures["smallest"][0]
        note = (f"{len(pairs)} {source} links; smallest margin {w['margin_db']:.2f} dB "
                f"({w['from']} -> {w['to']}, {w['distance_m']:.1f} m)")
        if failing:
            note += f"; {len(failing)} below 0 dB"
    return CheckResult("link_budget", "fail" if failing else "pass", figures, failing, note=note)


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
