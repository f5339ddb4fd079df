"""Certified coverage: bounds on the sensing-hole volume that do not depend on a resolution.

Two certificates, both pure numpy/scipy on the robots' Sphere^dc (centres and radii):

- :func:`certify` (any workspace, obstacles through a caller's ``classify``): an adaptive
  octree over the workspace box. A cell is *covered* when one sphere holds all 8 corners
  (spheres are convex, so it holds the cell), *solid* when ``classify`` says it lies inside an
  obstacle, a *certain hole* when it is free and misses every sphere; any other cell is split
  in 8 until its edge is <= eps, then it is *undecided*. The true uncovered free volume lies in
  ``[hole_volume_lower, hole_volume_upper]``, whatever eps: eps only sets how tight the bracket
  is. ``passed`` is True exactly when nothing is left but covered and solid cells.
- :func:`power_certificate` (obstacle-free box workspaces): exact. The power (Laguerre) diagram
  of the spheres, clipped to the box, gives every point of the box an owner i that minimises the
  power |x - c_i|^2 - r_i^2; x is covered iff its owner's sphere holds it. A clipped cell is a
  convex polytope, inside a ball iff its vertices are, so the box is covered iff every cell's
  vertices lie in its own sphere. The worst vertex is a witness point when it is not.

Floating point: sphere tests carry a slack of ~100 ulps of the coordinates' magnitude, always
on the side of "not proven" (a cell is covered only if it clears the sphere by the slack, a
hole only if it misses it by the slack); power-cell vertices are trusted to the tolerance
``tol`` (default 1e-9 of the box diagonal).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError, cKDTree

Classify = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

# The coarse grid has about this many cells along the box's longest axis.
_COARSE_DIV = 16
_OFFSETS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64)


def all_free(cell_lo: np.ndarray, cell_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``classify`` of an obstacle-free workspace: every cell free, none solid."""
    m = len(cell_lo)
    return np.ones(m, dtype=bool), np.zeros(m, dtype=bool)


# ---------------------------------------------------------------------------------------------
# Octree certificate
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Certificate:
    """What :func:`certify` proved. Volumes in [m^3], lengths in [m].

    The leaves of the octree partition the box, so
    ``box_volume = covered_free_volume + covered_mixed_volume + solid_volume
    + hole_volume_lower + undecided_volume`` (up to rounding).

    - ``covered_free_volume``: cells held by one sphere that ``classify`` called free. A lower
      bound on the covered free volume.
    - ``covered_mixed_volume``: cells held by one sphere that ``classify`` called neither free
      nor solid. No hole can be there, but their free part is unknown and they are not split
      further: the true covered free volume lies in
      ``[covered_free_volume, covered_free_volume + covered_mixed_volume]``.
    - ``solid_volume``: cells inside an obstacle (covered or not): no free space, no hole.
    - ``hole_volume_lower``: free cells that miss every sphere (the certain holes).
    - ``hole_volume_upper``: everything not proven covered and not solid
      (= ``hole_volume_lower + undecided_volume``).
    - ``free_volume_lower`` / ``free_volume_upper``: free cells of any class / box minus solid.
    - ``hole_lo``, ``hole_hi``: (k, 3) corners of the certain-hole cells; ``undecided_lo``,
      ``undecided_hi``: (u, 3) corners of the undecided cells (edge <= eps).
    """

    passed: bool
    eps: float
    box_lo: np.ndarray
    box_hi: np.ndarray
    box_volume: float
    covered_free_volume: float
    covered_mixed_volume: float
    solid_volume: float
    hole_volume_lower: float
    hole_volume_upper: float
    undecided_volume: float
    free_volume_lower: float
    free_volume_upper: float
    n_covered_free: int
    n_covered_mixed: int
    n_solid: int
    n_hole: int
    n_undecided: int
    levels: int                 # octree levels processed (coarse grid = level 0)
    coarse_shape: tuple[int, int, int]
    finest_edge: np.ndarray     # (3,) cell edge of the last level processed [m]; <= eps when
                                # the octree went down to eps (always, if any cell is undecided)
    max_level_cells: int        # the most cells one level held
    hole_lo: np.ndarray = field(repr=False)
    hole_hi: np.ndarray = field(repr=False)
    undecided_lo: np.ndarray = field(repr=False)
    undecided_hi: np.ndarray = field(repr=False)

    @property
    def coverage_fraction_bounds(self) -> tuple[float, float]:
        """Bounds on covered free volume / free volume, from the certified volumes."""
        if self.free_volume_upper <= 0.0:
            return 1.0, 1.0
        low = self.covered_free_volume / self.free_volume_upper
        high = 1.0 - self.hole_volume_lower / self.free_volume_upper
        return low, high

    def to_json(self, max_boxes: int | None = 1000) -> dict[str, Any]:
        """A JSON-ready dict. Hole and undecided cells are listed largest first (ties in
        position order), at most ``max_boxes`` of each (None: all); ``*_listed`` says how many."""

        def boxes(lo: np.ndarray, hi: np.ndarray) -> dict[str, Any]:
            vol = np.prod(hi - lo, axis=1)
            order = np.lexsort((lo[:, 2], lo[:, 1], lo[:, 0], -vol))
            if max_boxes is not None:
                order = order[:max_boxes]
            return {"count": int(len(lo)), "listed": int(len(order)),
                    "lo": lo[order].tolist(), "hi": hi[order].tolist()}

        low, high = self.coverage_fraction_bounds
        return {
            "passed": bool(self.passed),
            "eps": float(self.eps),
            "box": {"lo": self.box_lo.tolist(), "hi": self.box_hi.tolist()},
            "box_volume": float(self.box_volume),
            "covered_free_volume": float(self.covered_free_volume),
            "covered_mixed_volume": float(self.covered_mixed_volume),
            "solid_volume": float(self.solid_volume),
            "hole_volume_lower": float(self.hole_volume_lower),
            "hole_volume_upper": float(self.hole_volume_upper),
            "undecided_volume": float(self.undecided_volume),
            "free_volume_lower": float(self.free_volume_lower),
            "free_volume_upper": float(self.free_volume_upper),
            "coverage_fraction_lower": float(low),
            "coverage_fraction_upper": float(high),
            "cells": {"covered_free": self.n_covered_free, "covered_mixed": self.n_covered_mixed,
                      "solid": self.n_solid, "hole": self.n_hole,
                      "undecided": self.n_undecided},
            "levels": self.levels,
            "coarse_shape": list(self.coarse_shape),
            "finest_edge": self.finest_edge.tolist(),
            "max_level_cells": self.max_level_cells,
            "holes": boxes(self.hole_lo, self.hole_hi),
            "undecided": boxes(self.undecided_lo, self.undecided_hi),
        }


def certify(
    centers: np.ndarray,
    radii: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    eps: float,
    classify: Classify = all_free,
    *,
    max_cells: int = 4_000_000,
    chunk: int = 1 << 16,
) -> Certificate:
    """Certify coverage of the free space of the box ``[lo, hi]`` by the spheres.

    Parameters
    ----------
    centers : (n, 3) float [m], the spheres' centres (n may be 0).
    radii : (n,) float [m], >= 0.
    lo, hi : (3,) float [m], the workspace box, lo < hi.
    eps : float [m], > 0: cells are split until every edge is <= eps.
    classify : ``classify(cell_lo (m, 3), cell_hi (m, 3)) -> (free (m,) bool, solid (m,) bool)``:
        free = the cell certainly misses every obstacle, solid = it lies certainly inside one;
        neither = mixed (or unknown). Never both. Default :func:`all_free`. Called once per
        chunk on every cell of every level (the covered ones too, to split their volume into
        free and mixed).
    max_cells : the most cells one octree level may hold; beyond it a ValueError says to raise
        eps. Memory is about 200 bytes per cell plus the pairs of one chunk.
    chunk : cells tested against the spheres (and passed to ``classify``) at a time.

    Returns
    -------
    :class:`Certificate`.
    """
    centers, radii, lo, hi = _check(centers, radii, lo, hi)
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0.0):
        raise ValueError(f"certify: eps must be a positive number of metres, got {eps!r}")
    if max_cells < 1 or chunk < 1:
        raise ValueError("certify: max_cells and chunk must be positive")
    extent = hi - lo
    levels, n_axis = _plan(extent, eps)
    total = n_axis.prod()
    if total > max_cells:
        raise ValueError(f"certify: the coarse grid holds {total} cells > max_cells={max_cells}; "
                         f"raise eps (now {eps} m) or max_cells")
    tree = cKDTree(centers) if len(centers) else None
    slack = _slack(centers, radii, lo, hi)

    idx = np.indices(tuple(n_axis), dtype=np.int64).reshape(3, -1).T
    vols = dict(covered_free=0.0, covered_mixed=0.0, solid=0.0, hole=0.0, undecided=0.0, free=0.0)
    counts = dict(covered_free=0, covered_mixed=0, solid=0, hole=0, undecided=0)
    holes: list[tuple[np.ndarray, np.ndarray]] = []
    undecided: list[tuple[np.ndarray, np.ndarray]] = []
    max_level = len(idx)
    h = extent / n_axis
    for level in range(levels + 1):
        n_level = n_axis << level
        h = extent / n_level
        cell_vol = float(np.prod(h))
        finest = level == levels
        split: list[np.ndarray] = []
        n_split = 0
        # Counted per level, so the volumes do not depend on the chunking.
        level_counts = dict.fromkeys(vols, 0)
        for s in range(0, len(idx), chunk):
            ids = idx[s:s + chunk]
            c_lo = lo + ids * h
            # The last cell on an axis ends exactly on the box face.
            c_hi = np.where(ids + 1 == n_level, hi, lo + (ids + 1) * h)
            covered, touched = _sphere_tests(c_lo, c_hi, centers, radii, tree, slack)
            free, solid = _classify(classify, c_lo, c_hi)
            cov = covered & ~solid
            hole = free & ~touched & ~covered
            rest = ~(solid | cov | hole)
            und = rest if finest else np.zeros_like(rest)
            for name, mask in (("covered_free", cov & free), ("covered_mixed", cov & ~free),
                               ("solid", solid), ("hole", hole), ("undecided", und),
                               ("free", free & ~(rest & ~und))):
                level_counts[name] += int(mask.sum())
            if hole.any():
                holes.append((c_lo[hole], c_hi[hole]))
            if und.any():
                undecided.append((c_lo[und], c_hi[und]))
            if not finest and rest.any():
                n_split += 8 * int(rest.sum())
                if n_split > max_cells:
                    raise ValueError(
                        f"certify: octree level {level + 1} needs more than max_cells={max_cells} "
                        f"cells (edge {_fmt(h / 2)} m); raise eps (now {eps} m) or max_cells")
                split.append(ids[rest])
        for name, k in level_counts.items():
            vols[name] += k * cell_vol
            if name in counts:
                counts[name] += k
        if finest or not split:
            break
        parents = np.concatenate(split)
        idx = ((2 * parents)[:, None, :] + _OFFSETS[None, :, :]).reshape(-1, 3)
        max_level = max(max_level, len(idx))

    box_volume = float(np.prod(extent))
    hole_lo, hole_hi = _stack(holes)
    und_lo, und_hi = _stack(undecided)
    return Certificate(
        passed=counts["hole"] == 0 and counts["undecided"] == 0,
        eps=eps, box_lo=lo, box_hi=hi, box_volume=box_volume,
        covered_free_volume=vols["covered_free"], covered_mixed_volume=vols["covered_mixed"],
        solid_volume=vols["solid"], hole_volume_lower=vols["hole"],
        hole_volume_upper=vols["hole"] + vols["undecided"], undecided_volume=vols["undecided"],
        free_volume_lower=min(vols["free"], box_volume - vols["solid"]),
        free_volume_upper=max(0.0, box_volume - vols["solid"]),
        n_covered_free=counts["covered_free"], n_covered_mixed=counts["covered_mixed"],
        n_solid=counts["solid"], n_hole=counts["hole"], n_undecided=counts["undecided"],
        levels=level + 1, coarse_shape=tuple(int(v) for v in n_axis), finest_edge=h,
        max_level_cells=int(max_level),
        hole_lo=hole_lo, hole_hi=hole_hi, undecided_lo=und_lo, undecided_hi=und_hi,
    )


def _plan(extent: np.ndarray, eps: float) -> tuple[int, np.ndarray]:
    """Number of split levels and coarse cells per axis, so the finest edges are in (eps/2, eps]
    along the longest axis (the finest edge is coarse edge / 2^levels, coarse edge <= eps 2^L)."""
    levels = max(0, math.ceil(math.log2(float(extent.max()) / (_COARSE_DIV * eps))))
    h0 = eps * 2.0 ** levels
    n_axis = np.maximum(1, np.ceil(extent / h0)).astype(np.int64)
    return levels, n_axis


def _sphere_tests(c_lo: np.ndarray, c_hi: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                  tree: cKDTree | None, slack: float) -> tuple[np.ndarray, np.ndarray]:
    """(covered (m,), touched (m,)) for cells (m, 3): covered = one sphere holds the whole cell,
    touched = some sphere may meet it. Both err on the side of "not proven": covered needs a
    clearance of ``slack`` [m], untouched a gap of ``slack``."""
    m = len(c_lo)
    covered = np.zeros(m, dtype=bool)
    touched = np.zeros(m, dtype=bool)
    if tree is None:
        return covered, touched
    mid = 0.5 * (c_lo + c_hi)
    half_diag = float(np.linalg.norm(c_hi - c_lo, axis=1).max()) * 0.5
    # Any sphere meeting a cell has its centre within half_diag + r of the cell's centre.
    reach = (half_diag + float(radii.max())) * (1.0 + 1e-9) + 2.0 * slack
    pairs = cKDTree(mid).sparse_distance_matrix(tree, reach, output_type="ndarray")
    if len(pairs) == 0:
        return covered, touched
    ci = pairs["i"].astype(np.intp)
    sj = pairs["j"].astype(np.intp)
    c = centers[sj]
    a = c_lo[ci]
    b = c_hi[ci]
    r = radii[sj]
    # Exact point-to-box distance, and distance to the farthest corner.
    near2 = np.square(np.maximum(np.maximum(a - c, c - b), 0.0)).sum(axis=1)
    far2 = np.maximum(np.square(c - a), np.square(c - b)).sum(axis=1)
    r_in = np.maximum(r - slack, 0.0)
    contain = (far2 <= r_in * r_in) & (r > slack)
    touch = near2 <= np.square(r + slack)
    covered[ci[contain]] = True
    touched[ci[touch]] = True
    return covered, touched


def _classify(classify: Classify, c_lo: np.ndarray, c_hi: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    m = len(c_lo)
    free, solid = classify(c_lo.copy(), c_hi.copy())
    free = np.asarray(free)
    solid = np.asarray(solid)
    if free.shape != (m,) or solid.shape != (m,) or free.dtype != bool or solid.dtype != bool:
        raise ValueError(f"certify: classify must return two ({m},) bool arrays, got "
                         f"{free.dtype}{free.shape} and {solid.dtype}{solid.shape}")
    if (free & solid).any():
        raise ValueError("certify: classify called a cell both free and solid")
    return free, solid


def _stack(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _fmt(v: np.ndarray) -> str:
    return "x".join(f"{x:.3g}" for x in v)


# ---------------------------------------------------------------------------------------------
# Power-diagram certificate
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PowerCertificate:
    """What :func:`power_certificate` found. Lengths [m], volumes [m^3].

    - ``covered``: every power cell's vertices lie in its own sphere (to ``tol``), so the box is
      covered by the union of the spheres.
    - ``cell_excess``: (n,) max over the cell's vertices of |v - c_i| - r_i; NaN for a sphere
      that owns no cell (duplicate, swallowed, or outside the box's diagram).
    - ``cell_volume``: (n,) volume of each clipped cell (0 for none); they sum to the box.
    - ``worst_cell``, ``worst_excess``, ``witness``: the cell and vertex where the excess is
      largest (-1, -inf, box centre when no sphere owns a cell, i.e. n = 0).
    - ``witness_clearance``: min over all spheres j of |witness - c_j| - r_j, checked by brute
      force; > 0 means the witness is a point of the box outside every sphere.
    """

    covered: bool
    tol: float
    box_lo: np.ndarray
    box_hi: np.ndarray
    box_volume: float
    volume_sum: float
    volume_rel_error: float
    cell_excess: np.ndarray = field(repr=False)
    cell_volume: np.ndarray = field(repr=False)
    n_cells: int = 0            # spheres that own a cell of positive volume
    n_empty: int = 0
    worst_cell: int = -1
    worst_excess: float = -math.inf
    witness: np.ndarray = field(default_factory=lambda: np.zeros(3))
    witness_clearance: float = math.inf
    rounds: int = 0             # halfspace intersections: one per cell plus one per refinement
    lp_solves: int = 0          # Chebyshev LPs (when the sphere centre is no good interior point)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (no NaN or infinity: those become null)."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "covered": bool(self.covered),
            "tol": float(self.tol),
            "box": {"lo": self.box_lo.tolist(), "hi": self.box_hi.tolist()},
            "box_volume": float(self.box_volume),
            "volume_sum": float(self.volume_sum),
            "volume_rel_error": float(self.volume_rel_error),
            "n_cells": self.n_cells,
            "n_empty": self.n_empty,
            "worst_cell": self.worst_cell,
            "worst_excess": num(self.worst_excess),
            "witness": self.witness.tolist(),
            "witness_clearance": num(self.witness_clearance),
            "cell_excess": [num(x) for x in self.cell_excess],
            "cell_volume": [float(x) for x in self.cell_volume],
        }


def power_certificate(
    centers: np.ndarray,
    radii: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    tol: float | None = None,
    neighbours: int | None = 32,
) -> PowerCertificate:
    """Exact coverage certificate of the obstacle-free box ``[lo, hi]`` by the spheres.

    Parameters
    ----------
    centers : (n, 3) float [m]; radii : (n,) float [m], >= 0; lo, hi : (3,) float [m].
    tol : [m] vertex excesses up to tol count as covered (floating-point vertices); default
        1e-9 of the box diagonal.
    neighbours : each cell starts from the bisectors of this many nearest centres and adds any
        sphere whose power beats the owner's at a vertex, until none does (then the cell is
        exact: linear constraints that hold at the vertices hold on the polytope). None: use
        every sphere from the start.
    """
    centers, radii, lo, hi = _check(centers, radii, lo, hi)
    n = len(centers)
    diag = float(np.linalg.norm(hi - lo))
    tol = 1e-9 * diag if tol is None else float(tol)
    box_volume = float(np.prod(hi - lo))
    excess = np.full(n, np.nan)
    volume = np.zeros(n)
    best = (-math.inf, -1, 0.5 * (lo + hi))
    owner = _owners(centers, radii)
    tree = cKDTree(centers) if n else None
    k0 = n - 1 if neighbours is None else min(n - 1, int(neighbours))
    rounds = lp_solves = 0
    for i in range(n):
        if owner[i] != i:
            continue
        verts, r_i, lp_i = _power_cell(i, centers, radii, lo, hi, owner, tree, k0, diag)
        rounds += r_i
        lp_solves += lp_i
        if verts is None:
            continue
        volume[i] = ConvexHull(verts).volume
        ex = np.linalg.norm(verts - centers[i], axis=1) - radii[i]
        j = int(np.argmax(ex))
        excess[i] = ex[j]
        if ex[j] > best[0]:
            best = (float(ex[j]), i, verts[j])
    worst_excess, worst_cell, witness = best
    witness = np.clip(witness, lo, hi)
    clearance = (float((np.linalg.norm(centers - witness, axis=1) - radii).min())
                 if n else math.inf)
    volume_sum = float(volume.sum())
    n_cells = int((volume > 0).sum())
    return PowerCertificate(
        covered=n > 0 and worst_excess <= tol, tol=tol, box_lo=lo, box_hi=hi,
        box_volume=box_volume, volume_sum=volume_sum,
        volume_rel_error=abs(volume_sum - box_volume) / box_volume,
        cell_excess=excess, cell_volume=volume, n_cells=n_cells, n_empty=n - n_cells,
        worst_cell=worst_cell, worst_excess=worst_excess, witness=witness,
        witness_clearance=clearance, rounds=rounds, lp_solves=lp_solves,
    )


def _owners(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(n,) int: for each sphere, the sphere that owns its power cell among those with the same
    centre: the largest radius, first index on ties. Concentric spheres have parallel (null)
    bisectors, so the smaller ones own nothing."""
    n = len(centers)
    owner = np.arange(n)
    if n == 0:
        return owner
    order = np.lexsort((np.arange(n), -radii, centers[:, 2], centers[:, 1], centers[:, 0]))
    c = centers[order]
    new_group = np.ones(n, dtype=bool)
    new_group[1:] = (c[1:] != c[:-1]).any(axis=1)
    first = order[np.maximum.accumulate(np.where(new_group, np.arange(n), 0))]
    owner[order] = first
    return owner


def _power_cell(i: int, centers: np.ndarray, radii: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                owner: np.ndarray, tree: cKDTree, k0: int, diag: float
                ) -> tuple[np.ndarray | None, int, int]:
    """Vertices (V, 3) of sphere i's power cell clipped to the box, or None when the cell has
    no interior; the number of rounds and of LPs solved."""
    n = len(centers)
    others = (owner == np.arange(n)) & (np.arange(n) != i)   # cell owners, i excluded
    if k0 > 0:
        _, near = tree.query(centers[i], k=min(n, k0 + 1))
        cand = np.zeros(n, dtype=bool)
        cand[np.atleast_1d(near)] = True
        cand &= others
    else:
        cand = others.copy()
    c_i = centers[i]
    p_i = radii[i] ** 2
    box = np.array([[1, 0, 0, -hi[0]], [0, 1, 0, -hi[1]], [0, 0, 1, -hi[2]],
                    [-1, 0, 0, lo[0]], [0, -1, 0, lo[1]], [0, 0, -1, lo[2]]], dtype=float)
    rounds = solves = 0
    point = c_i
    while True:
        j = np.flatnonzero(cand)
        a = 2.0 * (centers[j] - c_i)
        b = -(np.square(centers[j]).sum(axis=1) - radii[j] ** 2 - c_i @ c_i + p_i)
        norm = np.linalg.norm(a, axis=1)
        halfspaces = np.vstack([box, np.column_stack([a, b]) / norm[:, None]])
        rounds += 1
        # Qhull wants a point well inside: the last one (the sphere centre at first) when it
        # is deep enough, else the Chebyshev centre.
        depth = -float((halfspaces[:, :3] @ point + halfspaces[:, 3]).max())
        if depth < 1e-3 * diag:
            solves += 1
            point, depth = _chebyshev(halfspaces)
            if point is None or depth <= 1e-9 * diag:
                return None, rounds, solves
        try:
            verts = HalfspaceIntersection(halfspaces, point).intersections
        except QhullError:
            # A nearly flat cell: it has (numerically) no interior worth certifying.
            return None, rounds, solves
        # Exactness check: no sphere may have lower power than i at a vertex.
        power = np.square(verts[:, None, :] - centers[None, :, :]).sum(axis=2) - radii ** 2
        own = np.square(verts - c_i).sum(axis=1) - p_i
        beats = ((power < own[:, None] - 1e-12 * diag * diag).any(axis=0)) & others & ~cand
        if not beats.any():
            return verts, rounds, solves
        cand |= beats


def _chebyshev(halfspaces: np.ndarray) -> tuple[np.ndarray | None, float]:
    """Centre and radius of the largest ball inside {x : A x + b <= 0}, rows of unit normals."""
    a = halfspaces[:, :3]
    b = halfspaces[:, 3]
    c = np.array([0.0, 0.0, 0.0, -1.0])
    a_ub = np.column_stack([a, np.ones(len(a))])
    res = linprog(c, A_ub=a_ub, b_ub=-b, bounds=[(None, None)] * 3 + [(0.0, None)],
                  method="highs")
    if res.status != 0:
        return None, 0.0
    return res.x[:3], float(res.x[3])


# ---------------------------------------------------------------------------------------------


def _check(centers: Any, radii: Any, lo: Any, hi: Any
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    lo = np.asarray(lo, dtype=float).reshape(3)
    hi = np.asarray(hi, dtype=float).reshape(3)
    if len(centers) != len(radii):
        raise ValueError(f"{len(centers)} centres but {len(radii)} radii")
    if not (np.isfinite(centers).all() and np.isfinite(radii).all()):
        raise ValueError("centres and radii must be finite")
    if (radii < 0).any():
        raise ValueError("radii must be >= 0")
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo < hi).all()):
        raise ValueError(f"the box needs finite lo < hi on every axis, got lo={lo}, hi={hi}")
    return centers, radii, lo, hi


def _slack(centers: np.ndarray, radii: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """A distance [m] well above the rounding of the sphere tests: ~100 ulps of the largest
    coordinate or radius in play."""
    scale = max(float(np.abs(lo).max()), float(np.abs(hi).max()),
                float(np.abs(centers).max()) if len(centers) else 0.0,
                float(radii.max()) if len(radii) else 0.0)
    return 128.0 * np.finfo(float).eps * scale
