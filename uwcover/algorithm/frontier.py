"""frontierPoints (Section 2.2): freePoints on a robot's Boundary^dc outside every other
robot's Sphere^dc, and the policies that choose one as the next target.

Kernels work in one robot's local frame: the robot knows its neighbours only through USBL
relative positions (assumption A1) and their ranges (A2).
"""
from __future__ import annotations

import numpy as np

from uwcover.scene.model import POLICIES
from uwcover.tol import nearest


#: Point-sphere distances :func:`outside_spheres` computes in one numpy call, at most.
OUTSIDE_BLOCK = 1 << 16


def outside_spheres(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether each point lies outside (or on) every sphere.

    ``points: (q, 3)``, ``centers: (k, 3)``, ``radii: (k,)`` [m] -> ``(q,) bool``. A point is
    inside a sphere when strictly closer than its radius, so a point on two boundaries stays.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    out = np.ones(len(points), dtype=bool)
    # All spheres at once, in blocks of about OUTSIDE_BLOCK distances: one numpy call per
    # block instead of one per sphere. The squared distance is the same einsum over the
    # three coordinates as one sphere at a time gives (tests/test_frontier.py checks the bits).
    step = max(1, OUTSIDE_BLOCK // max(1, len(points)))
    for a in range(0, len(centers), step):
        d = points[:, None, :] - centers[None, a:a + step, :]
        r = radii[a:a + step]
        out &= np.all(np.einsum("qki,qki->qk", d, d) >= r * r, axis=1)
    return out


def frontier_mask(free: np.ndarray, boundary: np.ndarray, in_box: np.ndarray,
                  neighbor_rel: np.ndarray, neighbor_r: np.ndarray) -> np.ndarray:
    """A new robot's frontierPoints.

    ``free: (q,) bool`` freePoints from its sonar; ``boundary: (q, 3)`` its Boundary^dc points
    relative to itself; ``in_box: (q,) bool`` inside the known workspace; ``neighbor_rel:
    (k, 3)`` neighbours relative to it; ``neighbor_r: (k,)`` their r_dc. -> ``(q,) bool``.
    """
    mask = free & in_box
    if mask.any() and len(neighbor_r):
        mask[mask] = outside_spheres(boundary[mask], neighbor_rel, neighbor_r)
    return mask


def unit_ball_samples(n_side: int = 10) -> np.ndarray:
    """A fixed cubic lattice of points inside the unit ball, ``(m, 3)``; 10 per side gives
    552 points and none on the symmetry planes. Used to score the new volume a candidate
    sphere would cover."""
    g = (np.arange(n_side) + 0.5) / n_side * 2.0 - 1.0
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return p[np.einsum("ij,ij->i", p, p) <= 1.0]


def new_volume_score(targets: np.ndarray, r_new: float, known_c: np.ndarray, known_r: np.ndarray,
                     lo: np.ndarray, hi: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Fraction of a sphere of radius ``r_new`` at each of ``targets: (k, 3)`` that lies in
    the box [lo, hi] and outside every known sphere (``known_c: (j, 3)``, ``known_r: (j,)``).
    Obstacles are unknown to the robots, so they do not count. -> ``(k,) float`` in [0, 1]."""
    pts = targets[:, None, :] + r_new * samples[None, :, :]          # (k, m, 3)
    ok = np.all((pts >= lo) & (pts <= hi), axis=-1)
    for c, r in zip(known_c, known_r):
        d2 = np.einsum("kmi,kmi->km", pts - c, pts - c)
        ok &= d2 >= r * r
    return ok.mean(axis=1)


#: ``volume_greedy``: where along a host's clear sonar rays its candidates lie, as fractions of
#: its reach (r_dc - margin); 1 is the paper's distance, the others are inside the sphere.
INTERIOR_FRACTIONS = (0.6, 0.8, 1.0)
#: ``volume_greedy``: at most this many of a host's clear rays become candidates.
INTERIOR_RAYS = 96


def interior_targets(center: np.ndarray, reach: float, dirs: np.ndarray, clear: np.ndarray,
                     fractions: tuple[float, ...] = INTERIOR_FRACTIONS, rays: int = INTERIOR_RAYS
                     ) -> np.ndarray:
    """Candidate targets of ``volume_greedy`` around a host at ``center: (3,)`` [m]: points at
    ``fractions`` of ``reach`` [m] along an evenly strided subset (at most ``rays``) of its
    sonar directions ``dirs: (q, 3)`` that came back clear (``clear: (q,) bool``). The host's
    sonar saw each ray free to its full range, so the way from the host to any of these points
    is known to be clear. -> ``(k, 3) float`` [m], fraction-major."""
    ok = np.flatnonzero(clear)
    if len(ok) == 0:
        return np.zeros((0, 3))
    ok = ok[:: max(1, -(-len(ok) // rays))]
    steps = reach * np.asarray(fractions, dtype=float)
    return (center + steps[:, None, None] * dirs[ok][None, :, :]).reshape(-1, 3)


def frontier_held(targets: np.ndarray, reach: float, points: np.ndarray) -> np.ndarray:
    """How many of the open frontierPoints ``points: (p, 3)`` [m] lie strictly within ``reach``
    [m] of each of ``targets: (k, 3)``: with ``reach`` = r_new - margin, the points a robot
    placed there holds despite placement noise. -> ``(k,) int``."""
    if len(points) == 0 or len(targets) == 0:
        return np.zeros(len(targets), dtype=int)
    d = targets[:, None, :] - points[None]
    return (np.einsum("kpi,kpi->kp", d, d) < reach * reach).sum(axis=1)


def choose(policy: str, candidates: np.ndarray, *, rng: np.random.Generator,
           ship: np.ndarray | None = None, scores: np.ndarray | None = None) -> int:
    """Index into ``candidates: (k, 3)`` (target coordinates as the network knows them,
    in the host's direction order) picked by ``policy``.

    ``first``: the first candidate (the paper's literal reading); ``random``: uniform;
    ``nearest_ship``: closest to ``ship`` (lengths within :attr:`~uwcover.tol.Tolerance.tie` are equal); ``max_new_volume``: highest ``scores``. Ties go to
    the lower index, so the choice is deterministic. (``volume_greedy`` is not a choice among
    one host's frontierPoints: the engine's ``_find_target_greedy`` reads it.)
    """
    if policy == "first":
        return 0
    if policy == "random":
        return int(rng.integers(len(candidates)))
    if policy == "nearest_ship":
        return nearest(np.linalg.norm(candidates - ship, axis=1))
    if policy == "max_new_volume":
        return int(np.argmax(scores))
    raise ValueError(f"unknown frontier policy {policy!r}; expected one of {', '.join(POLICIES)}")
