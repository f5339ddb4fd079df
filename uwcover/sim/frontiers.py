"""A placed robot's frontierPoints (lines 5 and 14-15): which of its Boundary^dc points are open,
the deletion of its neighbours' points its own sphere now holds, and the event every change
emits, which marks in the graph the robots with an open one."""
from __future__ import annotations

from typing import Callable

import numpy as np

from uwcover.algorithm.directions import wall_directions
from uwcover.algorithm.frontier import frontier_mask, outside_spheres
from uwcover.algorithm.graph import TraversableGraph
from uwcover.events import Event, FrontierChanged
from uwcover.sim.body import Body
from uwcover.sim.state import Robot
from uwcover.tol import TOL


def in_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Whether ``points: (..., 3)`` [m] lie in the known workspace box ``lo, hi`` (the robots
    know it; not obstacles), walls included up to rounding (the wall probes lie exactly on
    them): ``(...,) bool``."""
    slack = TOL.boundary * float(np.max(hi - lo))
    return np.all((points >= lo - slack) & (points <= hi + slack), axis=-1)


def probe_directions(dirs: np.ndarray, est: np.ndarray, r_dc: float, lo: np.ndarray, hi: np.ndarray,
                     wall_probes: bool) -> np.ndarray:
    """The scene's Q directions ``dirs: (q, 3)``, plus (with ``wall_probes``) those toward where
    the Boundary^dc of radius ``r_dc`` [m] around ``est`` meets the walls the robot knows
    (:func:`~uwcover.algorithm.directions.wall_directions`), about as far apart as the Q
    boundary points: ``(q', 3)`` unit."""
    if not wall_probes:
        return dirs
    spacing = r_dc * float(np.sqrt(4 * np.pi / len(dirs)))
    extra = wall_directions(est, r_dc, lo, hi, spacing)
    return np.vstack([dirs, extra]) if len(extra) else dirs


def has_room(robot: Robot, lo: np.ndarray, hi: np.ndarray, body: Body, margin: float) -> np.ndarray:
    """Which of ``robot``'s boundary points may be open, ``(q,) bool``: those in the box
    ``lo, hi`` [m] as the robot knows it where the body fits at the target (``margin`` [m]
    inside the robot's reach along the ray, in truth) clear of rock: water thinner than a
    robot is no place to send one."""
    out = in_box(robot.est + robot.r_d * robot.dirs, lo, hi)
    if body.radius > 0 and out.any():
        out[out] = body.fits(robot.pos + (robot.reach - margin) * robot.dirs[out])
    return out


def own_frontier(robot: Robot, room: np.ndarray, nbs: list[Robot], rel: np.ndarray) -> np.ndarray:
    """``robot``'s open frontierPoints, ``(q,) bool``: free rays (``robot.free``) whose
    boundary point (at its sensing range r_d) has ``room`` and lies outside every neighbour's
    sensing sphere (``nbs`` at ``rel: (k, 3)`` [m], in robot's frame)."""
    return frontier_mask(robot.free, robot.r_d * robot.dirs, room, rel, np.array([nb.r_d for nb in nbs]))


def delete_inside(robot: Robot, nbs: list[Robot], rel: np.ndarray) -> list[Robot]:
    """Close the neighbours' frontierPoints inside ``robot``'s sensing sphere (r_d; ``nbs`` at
    ``rel: (k, 3)`` [m], in robot's frame); returns the neighbours whose frontier changed."""
    # Every neighbour's open points in one call of the sphere test (one numpy call for all,
    # not a few per neighbour): row by row the arithmetic one neighbour at a time would do.
    open_nbs, ks, points = [], [], []
    for nb, rel_nb in zip(nbs, rel):
        k = np.flatnonzero(nb.frontier)
        if len(k):
            open_nbs.append(nb)
            ks.append(k)
            points.append(rel_nb + nb.r_d * nb.dirs[k])
    if not open_nbs:
        return []
    inside = ~outside_spheres(np.concatenate(points), np.zeros((1, 3)), np.array([robot.r_d]))
    changed = []
    start = 0
    for nb, k in zip(open_nbs, ks):
        hit = inside[start:start + len(k)]
        start += len(k)
        if hit.any():
            nb.frontier[k[hit]] = False
            changed.append(nb)
    return changed


def frontier_event(t: float, robot: Robot) -> FrontierChanged:
    """The event of ``robot``'s open frontierPoints at ``t`` [s], where the network knows them
    (its estimate plus r_d along each open ray) [m]."""
    return FrontierChanged(t, robot.id, robot.est + robot.r_d * robot.dirs[robot.frontier])


def marking(graph: TraversableGraph, sink: Callable[[Event], None]) -> Callable[[Event], None]:
    """``sink``, marking in ``graph`` the robots with an open frontierPoint from the
    FrontierChanged event every change of a frontier emits (the searches look for marks)."""
    def emit(event: Event) -> None:
        if type(event) is FrontierChanged:
            graph.mark(event.robot, len(event.points) > 0)
        sink(event)
    return emit
