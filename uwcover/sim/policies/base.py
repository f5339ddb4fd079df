"""The placement policy interface: given the network's known state, where the ship's next
robot goes (Algorithm 1, line 10, and the choices beyond the paper)."""
from __future__ import annotations

from typing import ClassVar, NamedTuple, Protocol

import numpy as np

from uwcover.scene import Scene
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.state import Robot, Ship


class Choice(NamedTuple):
    """A policy's answer. ``host``: the robot the new one is sent to; ``path``: robot ids of
    the directed search path from n_1^s to the host; ``offset``: the target relative to the
    host, ``(3,)`` [m] (localized and true frames alike); ``frontier_point``: the
    frontierPoint it answers, in truth ``(3,)`` [m] (for :class:`~uwcover.events.Replaced`)."""

    host: int
    path: list[int]
    offset: np.ndarray
    frontier_point: np.ndarray


class Policy(Protocol):
    """One placement policy; the engine holds one per run and asks it at every drop. Made
    from the scene alone (``cls(scene)``), or, with ``planned``, from the scene and its plan
    (``cls(scene, plan)``, :func:`~uwcover.sim.policies.blueprint.blueprint_of`)."""

    planned: ClassVar[bool]

    def choose(self, view: NetworkView, ship: Ship, r_new: float) -> Choice | None:
        """Where ``ship``'s next robot (sensing range ``r_new`` [m]) goes, or ``None`` when the
        policy finds no target. Draws, if any, come from ``view.rng``."""
        ...


class HostFrontier:
    """The paper's shape of choice (lines 8-10): the directed search from n_1^s finds the
    nearest robot m with an open, unclaimed frontierPoint, and :meth:`pick` picks one of
    m's; the target lies ``margin`` inside m's reach (:attr:`~uwcover.sim.state.Robot.reach`,
    r_dc in the paper's mode) along its ray."""

    planned: ClassVar[bool] = False

    def __init__(self, scene: Scene):
        pass

    def choose(self, view: NetworkView, ship: Ship, r_new: float) -> Choice | None:
        for node, _, path in view.graph.iter_search(ship.root):
            if node not in view.graph.marked:  # no open frontierPoint
                continue
            m = view.robots[node]
            ks, _ = view.open_frontier(m)
            if len(ks) == 0:
                continue
            # The target: ``margin`` inside m's reach (r_dc in the paper; with two ranges
            # min(r_d, r_c), so m's link to the new robot closes when r_c < r_d) along the ray
            # of its frontierPoint, which lies on Boundary^d (r_d).
            targets = m.est + (m.reach - view.margin) * m.dirs[ks]
            k = int(ks[self.pick(view, ship, r_new, m, targets)])
            return Choice(node, path, (m.reach - view.margin) * m.dirs[k], m.pos + m.r_d * m.dirs[k])
        return None

    def pick(self, view: NetworkView, ship: Ship, r_new: float, m: Robot, targets: np.ndarray) -> int:
        """Index into ``targets: (k, 3)`` [m] (m's open targets as the network knows them, in
        m's direction order). Ties go to the lower index, so the choice is deterministic."""
        raise NotImplementedError
