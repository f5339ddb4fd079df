"""``volume_greedy``, beyond the paper: the candidate target, anywhere inside a reachable
host's reach along its clear sonar rays, that covers the most of what the network does not
yet cover, cells near the walls counting more (docs/placement.md)."""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from uwcover.algorithm.coverage import wall_hardness
from uwcover.algorithm.frontier import frontier_held, interior_targets
from uwcover.scene import Scene
from uwcover.sim.policies.base import Choice
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.state import Robot, Ship
from uwcover.tol import TOL, nearest, score_key

# The three constants were chosen on paper-open, seeds 0-15 (robots placed until no
# frontierPoint is left), then checked on seeds 0-99; the README gives the figures.
#: How much more a cell near the walls counts: ``wall_hardness ** HARDNESS_POWER``.
HARDNESS_POWER = 1.0
#: The gain counts uncovered cells within this share of the new robot's range: an inner ball
#: (0.5 measured best of 0-0.6) makes spheres overlap and leaves fewer slivers for the end.
GAIN_CORE = 0.5
#: Below this share of its ball left to gain, a candidate is after slivers.
TAIL_SHARE = 0.05


class VolumeGreedy:
    """Over every robot the directed search from n_1^s reaches that still has an open
    frontierPoint, candidate targets lie anywhere inside its reach (min(r_d, r_c) - margin) along its
    clear sonar rays (:func:`~uwcover.algorithm.frontier.interior_targets`), and the paper's
    own targets too. A candidate must hold an open frontierPoint of the network (so the run
    moves on). The winner covers the most of what the network does not yet cover: uncovered
    cells of the coverage estimate's lattice within ``GAIN_CORE`` of its range (an inner
    ball, so spheres overlap rather than touch), each weighted by how hard it is to reach
    (:func:`~uwcover.algorithm.coverage.wall_hardness`: cells near walls, edges and corners
    count more, so they are not left as slivers for the end), robots on their way counted as
    covering. Once no candidate gains ``TAIL_SHARE`` of its ball, what is left are slivers
    the lattice does not see: the candidate holding the most open frontierPoints wins. Ties
    go to the nearer host in search order. Knowledge stays local: the rays are the host's
    own sonar, the lattice is the localized spheres, and obstacles are unknown until a
    robot's sonar meets them."""

    planned: ClassVar[bool] = False

    def __init__(self, scene: Scene):
        radii = [spec.sensing_range for ship in scene.ships for spec in ship.robots]
        self.typical = float(np.median(radii)) if radii else 1.0  # [m], sets the wall band
        self._hardness: np.ndarray | None = None

    def hardness(self, view: NetworkView) -> np.ndarray:
        """The lattice cells' weights, made once (they depend on the box alone)."""
        if self._hardness is None:
            self._hardness = wall_hardness(view.coverage.axes, view.lo, view.hi, self.typical) ** HARDNESS_POWER
        return self._hardness

    def hosts(self, view: NetworkView, ship: Ship) -> list[tuple[Robot, list[int], np.ndarray]]:
        """Every robot the directed search from ``ship``'s n_1^s reaches that has an open,
        unclaimed frontierPoint, in search order: ``(robot, path, direction indices)``."""
        hosts = []
        for node, _, path in view.graph.iter_search(ship.root):
            if node in view.graph.marked:
                ks, _ = view.open_frontier(view.robots[node])
                if len(ks):
                    hosts.append((view.robots[node], path, ks))
        return hosts

    def targets(self, view: NetworkView, m: Robot, ks: np.ndarray) -> np.ndarray:
        """Host ``m``'s candidate targets ``(k, 3)`` [m]: the inner points along its clear rays
        (kept off the walls by the margin), then the paper's targets of its open
        frontierPoints ``ks``."""
        inset = TOL.wall_inset + view.margin  # inner points keep the margin off the walls
        reach = m.reach - view.margin
        inner = interior_targets(m.est, reach, m.dirs, m.free)
        inner = inner[np.all((inner >= view.lo + inset) & (inner <= view.hi - inset), axis=1)]
        return np.vstack([inner, m.est + reach * m.dirs[ks]])

    def choose(self, view: NetworkView, ship: Ship, r_new: float) -> Choice | None:
        hosts = self.hosts(view, ship)
        if not hosts:
            return None
        # Every open frontierPoint, wherever it is: a candidate may hold other robots' too.
        points = np.vstack([view.open_frontier(m)[1] for m, _, _ in hosts])
        _, centres, radii = view.claims
        weights = self.hardness(view)
        best, best_key = None, None
        for m, path, ks in hosts:
            targets = self.targets(view, m, ks)
            held = frontier_held(targets, r_new - view.margin, points)
            if not held.any():
                continue
            targets, held = targets[held > 0], held[held > 0]
            share = view.coverage.uncovered_in_balls(targets, r_new, view.samples, centres, radii)
            gain = score_key(view.coverage.uncovered_in_balls(targets, r_new * GAIN_CORE, view.samples,
                                                              centres, radii, weights=weights))
            tail = share.max() < TAIL_SHARE * len(view.samples)
            first, second = (held, gain) if tail else (gain, held)
            k = int(np.lexsort((-second, -first))[0])
            key = (not tail, float(first[k]), float(second[k]))
            if best_key is None or key > best_key:
                best, best_key = (m, path, targets[k]), key
        if best is None:
            return None
        return answer(*best, points)


def answer(m: Robot, path: list[int], target: np.ndarray, points: np.ndarray) -> Choice:
    """The :class:`Choice` that sends the new robot to ``target: (3,)`` [m] (localized) from
    host ``m`` over ``path``; the frontierPoint it answers (for Replaced) is the nearest of
    the open ones ``points: (p, 3)`` [m], in truth."""
    fp = points[nearest(np.linalg.norm(points - target, axis=1))]
    return Choice(m.id, path, target - m.est, fp + (m.pos - m.est))
