"""Which ships an arrival wakes (line 19, with several ships).

A ship that finds no target waits: a robot still moving, or a ship still deciding, may open new
frontierPoints for it. An arrival wakes the waiting ships it may give a target, each at the place
among the ships deciding at that instant that its first wake-up of the instant would have had.
Without the test every arrival woke every waiting ship, whose search found nothing: ship
decisions grew with robots squared.
"""
from __future__ import annotations

from typing import Callable

from uwcover.algorithm.graph import TraversableGraph
from uwcover.sim.claims import Claim
from uwcover.sim.placed import Placed
from uwcover.sim.schedule import READY, Schedule
from uwcover.sim.state import Robot, Ship


class WakeUps:
    """The waiting ships of ``ships`` and when an arrival wakes them (READY events pushed on
    ``schedule``), read from ``graph``'s reach bits and the ``placed`` robots' index."""

    def __init__(self, ships: list[Ship], graph: TraversableGraph, placed: Placed, schedule: Schedule):
        self.ships, self.graph, self.placed, self.schedule = ships, graph, placed, schedule
        # The ships with ``waiting`` set, by index: an arrival looks at these, not at every
        # ship (a scan of every ship per arrival grew with robots times ships).
        self.waiting: set[int] = set()
        # Ships whose last search found no open unclaimed frontierPoint in their reach (no
        # repair pending, no target held for a refusal): only an arrival that changes that can
        # give them a target, so only such an arrival wakes them (see woken_by). The
        # searches record it (:class:`~uwcover.sim.trips.Planner`).
        self.blocked: set[int] = set()
        self._skipped: dict[int, tuple[float, int]] = {}  # ship -> (t, place) of a wake-up left out

    def wait(self, ship: Ship) -> None:
        ship.waiting = True
        self.waiting.add(ship.idx)

    def ready(self, ship: Ship) -> None:
        ship.waiting = False
        self.waiting.discard(ship.idx)

    def give_up(self) -> None:
        """Nothing is left that could open a frontierPoint: the waiting ships are done."""
        for ship in self.ships:
            if ship.waiting:
                ship.waiting, ship.done = False, True
        self.waiting.clear()

    def wake_all(self, t: float) -> None:
        """Every ship decides again at ``t`` [s] (after failures, or with repairs to send)."""
        for ship in self.ships:
            ship.done = ship.waiting = False
            self.schedule.push(t, READY, ship.idx)
        self.waiting.clear()

    def arrived(self, robot: Robot, claim: Claim, t: float) -> None:
        """``robot``, which claimed ``claim``, arrived at ``t`` [s]: wake the waiting ships it
        may give a target, in ship order."""
        waiting = [self.ships[i] for i in sorted(self.waiting)]  # in ship order
        if not waiting:
            return
        woken = self.woken_by(robot, claim)
        for other in waiting:
            place = self.schedule.reserve()
            if woken(other):
                # Woken later in an instant, a ship decides where its first wake-up of the
                # instant would have put it among the ships deciding then.
                first = self._skipped.pop(other.idx, None)
                if first is not None and first[0] == t:
                    place = first[1]
                self.schedule.push_at(t, READY, place, other.idx)
            elif self._skipped.get(other.idx, (None,))[0] != t:
                self._skipped[other.idx] = (t, place)

    def woken_by(self, robot: Robot, claim: Claim) -> Callable[[Ship], bool]:
        """Whether ``robot``'s arrival may give a waiting ship a target: a blocked ship (no
        open unclaimed frontierPoint in its reach) stays blocked unless its root now reaches
        ``robot`` (new edges reach new nodes only through it) or reaches a marked robot whose
        boundary the arrived robot's claim, now lifted, may have held. Marks only turn off
        meanwhile, and other claims only reserve more."""
        centre, r = claim
        bits = self.graph.reach_mask(robot.id)
        for m in self.placed.near(centre, r, estimate=True):
            if m.id in self.graph.marked:
                bits |= self.graph.reach_mask(m.id)

        def woken(ship: Ship) -> bool:
            if ship.idx not in self.blocked or ship.root is None:
                return True
            bit = self.graph.root_bit(ship.root)
            return bit is None or bool(bits >> bit & 1)
        return woken
