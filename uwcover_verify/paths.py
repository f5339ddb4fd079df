"""Safe travel: every segment a robot travelled misses every obstacle and stays in the workspace.

A robot's route is its ``path`` waypoints, then its final ``position``; segment ``k`` runs
from point ``k`` to point ``k + 1`` of that list. The workspace box is convex, so a segment is
inside it when both ends are. A segment is unsafe when it crosses an obstacle surface or an
end lies inside a solid (a segment wholly inside a rock crosses no surface).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwcover_verify.geometry import Obstacles

# Points this close outside the workspace box still count as in it [m]: ships sit on z = 0.
WORKSPACE_SLACK = 1e-6


@dataclass(frozen=True)
class PathFailure:
    """``segment``: index into the robot's route, ``None`` for its final position."""

    robot: int
    segment: int | None
    problem: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]

    def to_json(self) -> dict:
        return {"robot": self.robot, "segment": self.segment, "problem": self.problem,
                "start": list(self.start), "end": list(self.end)}


def in_box(points: np.ndarray, lo, hi) -> np.ndarray:
    """Whether each point ``(n, 3)`` [m] lies in the box, within :data:`WORKSPACE_SLACK`."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return np.all((points >= np.asarray(lo) - WORKSPACE_SLACK) & (points <= np.asarray(hi) + WORKSPACE_SLACK), axis=1)


def path_failures(routes: list[tuple[int, np.ndarray]], obstacles: Obstacles, lo, hi) -> list[PathFailure]:
    """Every unsafe segment and final position.

    ``routes``: ``(robot id, points (m, 3) [m])`` per robot, the last point its final position.
    Failures come ordered by robot, then segment, final position last.
    """
    starts, ends, owner, seg = [], [], [], []
    for rid, pts in routes:
        pts = np.asarray(pts, dtype=float).reshape(-1, 3)
        if len(pts) >= 2:
            starts.append(pts[:-1])
            ends.append(pts[1:])
            owner.append(np.full(len(pts) - 1, rid))
            seg.append(np.arange(len(pts) - 1))
    out: list[PathFailure] = []
    if starts:
        a, b = np.concatenate(starts), np.concatenate(ends)
        owner_a, seg_a = np.concatenate(owner), np.concatenate(seg)
        outside = ~(in_box(a, lo, hi) & in_box(b, lo, hi))
        crosses = obstacles.blocked(a, b) | obstacles.contains(a) | obstacles.contains(b)
        for k in np.flatnonzero(outside | crosses):
            problem = "leaves the workspace" if outside[k] else "crosses an obstacle"
            if outside[k] and crosses[k]:
                problem = "leaves the workspace and crosses an obstacle"
            out.append(PathFailure(int(owner_a[k]), int(seg_a[k]), problem,
                                   tuple(float(v) for v in a[k]), tuple(float(v) for v in b[k])))
    finals = [(rid, np.asarray(pts, dtype=float).reshape(-1, 3)[-1]) for rid, pts in routes if len(pts)]
    if finals:
        fp = np.array([p for _, p in finals])
        outside = ~in_box(fp, lo, hi)
        inside = obstacles.contains(fp)
        for k in np.flatnonzero(outside | inside):
            problem = "final position outside the workspace" if outside[k] else "final position inside an obstacle"
            p = tuple(float(v) for v in fp[k])
            out.append(PathFailure(int(finals[k][0]), None, problem, p, p))
    return sorted(out, key=lambda f: (f.robot, f.segment is None, f.segment or 0))
