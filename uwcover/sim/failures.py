"""Section 3.2: robots that break (``[faults]`` in a scene).

A broken robot leaves the graph and the index; its neighbours regenerate the frontierPoints its
sphere held, and the ships send replacements through the same loop, each answering the broken
robot whose sphere held its frontierPoint. A robot whose only in-links came from broken ones is
cut off; re-linking sends a robot to cover it, a few rounds at most.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from uwcover.algorithm.faults import choose_broken
from uwcover.algorithm.graph import TraversableGraph
from uwcover.events import Broken, Event
from uwcover.scene import Faults
from uwcover.sim.body import Body
from uwcover.sim.frontiers import frontier_event, has_room, own_frontier
from uwcover.sim.links import known_neighbours, links, orphans
from uwcover.sim.placed import Placed
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import FixLog, Robot, Ship

RELINK_ROUNDS = 3  # re-link attempts after failures; each one that adds no link ends the tries


class Failures:
    """The run's failures, from the scene's ``faults``, on its ``robots``, ``ships``, their
    ``placed`` index and ``graph``; neighbours re-measure through ``sensors`` (fixes logged in
    ``fixes``, pings counted in ``pings["repair"]``) and regenerate their frontierPoints in the
    box ``lo, hi`` [m] where the ``body`` fits (the arrival's rule, ``margin`` [m] inside the
    reach); ``emit`` carries the Broken and FrontierChanged events."""

    def __init__(self, faults: Faults, robots: list[Robot], ships: list[Ship], placed: Placed,
                 graph: TraversableGraph, *, sensors: Sensors, fixes: FixLog, pings: dict[str, int],
                 lo: np.ndarray, hi: np.ndarray, body: Body, margin: float, emit: Callable[[Event], None]):
        self.faults, self.robots, self.ships, self.placed, self.graph = faults, robots, ships, placed, graph
        self.body, self.margin = body, margin
        self.sensors, self.fixes, self.pings, self.lo, self.hi, self.emit = sensors, fixes, pings, lo, hi, emit
        #: Whether robots break once the ships stop (line 19)...
        self.due = bool(faults.break_count or faults.break_ids)
        #: ...or at this time during the deployment [s].
        self.at_s: float | None = None
        if self.due and faults.at_s is not None:
            self.due, self.at_s = False, faults.at_s
        self.open: list[int] = []  # broken robots no replacement has answered yet
        self.relinks_left = 0  # re-link rounds still allowed after failures

    def inject(self, t: float, rng: np.random.Generator, where: str | Path) -> bool:
        """Break the robots the scene's faults choose (``rng`` draws them; ``where`` names the
        scene in errors) at ``t`` [s]. Returns whether replacements are sent; with
        ``faults.relink`` re-linking rounds are allowed from now on."""
        self.break_robots(choose_broken(self.placed.ids(), {s.root for s in self.ships}, self.faults, rng, where),
                          t)
        if self.faults.replace and self.faults.relink:
            self.relinks_left = RELINK_ROUNDS
        return self.faults.replace

    def break_robots(self, ids: list[int], t: float) -> None:
        """Robots ``ids`` break at ``t`` [s]: out of the index and the graph; a broken first
        robot's ship sends its next robot in its place; the neighbours whose spheres overlap a
        broken one's re-measure their links and regenerate their frontierPoints."""
        for rid in ids:
            robot = self.robots[rid]
            robot.status = "broken"
            self.placed.remove(rid)
            self.graph.mark(rid, False)
            self.graph.remove_node(rid)
            self.open.append(rid)
            self.emit(Broken(t, rid))
        for ship in self.ships:  # a broken first robot: the ship's next robot takes its place
            if ship.root in ids:
                ship.root = None
        broken = [self.robots[i] for i in ids]
        for robot in self.placed.near_any(broken):
            if not any(np.linalg.norm(robot.pos - b.pos) < robot.r_d + b.r_d for b in broken):
                continue
            near, out_ok, in_ok = links(robot, self.placed.near(robot.pos, robot.extent), self.sensors.line_of_sight)
            self.pings["repair"] += 5 * int((out_ok | in_ok).sum())
            robot.pay_pings(5 * int((out_ok | in_ok).sum()))
            neighbors, rel = known_neighbours(robot, near, out_ok | in_ok, self.sensors, self.fixes)
            # The arrival's rule: water thinner than a robot is no frontier after a break either.
            room = has_room(robot, self.lo, self.hi, self.body, self.margin)
            robot.frontier = own_frontier(robot, room, neighbors, rel)
            self.emit(frontier_event(t, robot))

    def replaced_by(self, frontier_point: np.ndarray) -> int | None:
        """The open broken robot whose sphere held this frontierPoint [m], if any; a robot
        sent there answers it, so it is open no more."""
        for rid in self.open:
            b = self.robots[rid]
            if np.linalg.norm(frontier_point - b.pos) < b.r_d:
                self.open.remove(rid)
                return rid
        return None

    def cut_off(self) -> np.ndarray | None:
        """Where the robots the breaks cut off are thought to be, ``(k, 3)`` [m], to cover
        again (one re-link round used), or ``None``: no rounds left, or none cut off."""
        if not self.relinks_left:
            return None
        cut = orphans(self.graph, self.ships, self.robots, self.placed.all())
        if not cut:
            return None
        # Theorem 3 needs every robot reachable from a first robot; a robot whose only
        # in-links came from broken ones is cut off. A new robot sent to cover it stops
        # within its range and links to it (the repair targets' rule).
        self.relinks_left -= 1
        return np.array([self.robots[i].est for i in cut])
