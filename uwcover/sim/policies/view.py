"""What a placement policy may read of the network: a read-only view the engine hands it."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from uwcover.algorithm.coverage import LatticeCoverage
from uwcover.algorithm.graph import TraversableGraph
from uwcover.sim.claims import Claims, claims_near, unclaimed
from uwcover.sim.state import Robot


@dataclass(frozen=True)
class NetworkView:
    """The network's known state at one decision. Policies read it and change nothing.

    ``robots``: every robot by id (placed ones carry ``est``, ``r_d``, ``r_c``, ``dirs``, ``free``,
    ``frontier``); ``graph``: the traversable graph I, robots with an open frontierPoint
    marked; ``claims``: the spheres of moving robots (:mod:`uwcover.sim.claims`); ``lo, hi``:
    the workspace box ``(3,)`` [m]; ``margin`` [m]: targets lie this far inside the host's
    Boundary^dc; ``coverage``: the lattice estimate of what the localized spheres cover;
    ``samples``: ``(s, 3)`` points in the unit ball, for volume estimates; ``rng``: the run's
    one generator; ``placed_near(point, reach, estimate=...)``: placed robots whose sphere may
    reach within ``reach`` [m] of ``point`` (a superset, in id order); ``line_of_sight(a, b)``:
    whether the acoustic paths ``(n, 3) -> (n, 3)`` are clear (the truth: for links, not for
    a policy's idea of the rock); ``echoes``: for a policy that asks for them (``echoes =
    True`` on its class), every placed robot's sonar ranges by id, ``(q,) float`` [m] in its
    ``dirs`` order, ``r_d`` where the ray came back clear (:meth:`~uwcover.sim.sensors.Sensors.sonar_ranges`);
    else empty. What the network knows of the rock is what these echoes met.
    """

    robots: list[Robot]
    graph: TraversableGraph
    claims: Claims
    lo: np.ndarray
    hi: np.ndarray
    margin: float
    coverage: LatticeCoverage
    samples: np.ndarray
    rng: np.random.Generator
    placed_near: Callable[..., list[Robot]]
    line_of_sight: Callable[[np.ndarray, np.ndarray], np.ndarray]
    echoes: Mapping[int, np.ndarray] = field(default_factory=dict)

    def open_frontier(self, m: Robot) -> tuple[np.ndarray, np.ndarray]:
        """``m``'s open frontierPoints no moving robot claims: their direction indices and
        where the network knows them to be, ``(k,) int`` and ``(k, 3) float`` [m]."""
        ks = np.flatnonzero(m.frontier)
        fp_est = m.est + m.r_d * m.dirs[ks]
        keep = unclaimed(fp_est, claims_near(self.claims, m.est, m.r_d))
        return ks[keep], fp_est[keep]

    def any_open(self, root: int) -> bool:
        """Whether some robot the directed search from ``root`` reaches has an open
        frontierPoint no moving robot claims: without one, no policy finds a target."""
        return any(len(self.open_frontier(self.robots[rid])[0])
                   for rid in self.graph.marked_reachable(root))
