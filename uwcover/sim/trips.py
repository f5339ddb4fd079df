"""Where a ship's next robot goes (lines 8-12): the policy's target, else a repair point's; where
the robot stops in truth; the path and trajectory there; and the trips refused.

Beyond the paper (docs/physics.md): a target the robot cannot reach against the ``[current]``,
or whose transit and arrival pings its battery cannot pay for, is refused
(:attr:`Planner.refused`) and held as claimed while the policy is asked again, up to
:data:`REFUSE_TRIES` times. A robot refused every target for its battery stays aboard behind
the others (:func:`pass_over`).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from uwcover.algorithm import current as water
from uwcover.algorithm.coverage import LatticeCoverage
from uwcover.algorithm.energy import affordable, pings_j, transit_j
from uwcover.algorithm.frontier import unit_ball_samples
from uwcover.algorithm.graph import TraversableGraph
from uwcover.algorithm.motion import trajectory
from uwcover.events import Event
from uwcover.scene import Scene
from uwcover.sim.body import Body
from uwcover.sim.claims import ClaimIndex
from uwcover.sim.frontiers import frontier_event
from uwcover.sim.placed import Placed
from uwcover.sim.policies import Choice, NetworkView, Policy
from uwcover.sim.repairs import RepairQueue
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import Robot, Ship

#: Targets refused in a row for one robot (a current it cannot make headway against, a
#: battery it would empty) before its ship waits for the network to change.
REFUSE_TRIES = 8

#: A refusal: ``(t [s], robot id, "current" | "energy", reason)``.
Refusal = tuple[float, int, str, str]


class Trip(NamedTuple):
    """A trip planned for a ship's next robot: the policy's ``choice`` (or a repair point's,
    the same four fields: host, search path, offset, frontierPoint), whether it is a repair,
    where the robot stops in truth ``target: (3,)`` [m], its ``path`` (waypoints [m]), its
    trajectory ``traj: (m, 3)`` [m] and the trip's :class:`~uwcover.algorithm.current.Leg`
    (time, water distance)."""

    choice: Choice
    repairing: bool
    target: np.ndarray
    path: list[np.ndarray]
    traj: np.ndarray
    leg: water.Leg


def travel(path: list[np.ndarray], speed: float, dt: float, field: water.Field | None
           ) -> tuple[np.ndarray, water.Leg]:
    """The trajectory ``(m, 3)`` [m] along the waypoints ``path`` [m] at ``speed`` [m/s] in
    steps of ``dt`` [s], and its :class:`~uwcover.algorithm.current.Leg`: in still water
    (``field`` None) or holding the track through the current."""
    if field is None:
        return trajectory(np.array(path), speed, dt), water.path_time(np.array(path), speed, None)
    return water.trajectory(np.array(path), speed, dt, field)


def refusal(robot: Robot, leg: water.Leg, target: np.ndarray, placed: Placed) -> tuple[str, str] | None:
    """Why ``robot`` cannot take a trip ending at ``target: (3,)`` [m] (``(kind, reason)``), or
    ``None``: the current (``leg.reason``), or a battery that cannot pay its transit and the
    pings of its arrival (5 per placed robot it may link to, its broadcast and its report's
    first hop; counted over the placed robots whose ranges may reach it, an upper bound)."""
    if leg.reason is not None:
        return "current", leg.reason
    spec = robot.spec
    if spec is None or spec.energy_j is None:
        return None
    pings = 5 * len(placed.near(target, robot.extent)) + 2
    cost = transit_j(leg.water_m, spec) + pings_j(pings, spec)
    if affordable(spec, robot.used_j, cost):
        return None
    return "energy", (f"the trip needs {cost:,.1f} J (transit {leg.water_m:,.1f} m through "
                      f"the water and up to {pings} pings); {spec.energy_j - robot.used_j:,.1f} J left")


def pass_over(ship: Ship, refusals: list[Refusal]) -> bool:
    """After the ship's next robot was refused every target (``refusals``, this decision's):
    when its battery was the reason, keep it aboard behind the robots still to go, so that
    the ship decides again for the next one, once for each robot aboard. Returns whether it
    did."""
    kinds = {kind for _, _, kind, _ in refusals}
    aboard = len(ship.robots) - ship.dropped
    if "energy" not in kinds or ship.passed + 1 >= aboard:
        return False
    ship.robots.append(ship.robots.pop(ship.dropped))
    ship.passed += 1
    return True


def refused_counts(refused: list[Refusal]) -> dict[str, int]:
    """``refused_current`` and ``refused_energy``, each only when some trips were refused for
    it (for the Finished event: paper runs keep their events as they were)."""
    out = {}
    for kind in ("current", "energy"):
        n = sum(1 for _, _, k, _ in refused if k == kind)
        if n:
            out[f"refused_{kind}"] = n
    return out


class Planner:
    """Plans each ship's next trip on the network as it stands, asking the policy
    (:mod:`uwcover.sim.policies`) through a read-only :class:`NetworkView`, else the repair
    queue. ``blocked``: the wake-ups' set of ships whose last search found no open unclaimed
    frontierPoint in reach; every search records its answer there. ``emit`` carries the
    frontierPoints it closes."""

    def __init__(self, scene: Scene, robots: list[Robot], graph: TraversableGraph, placed: Placed,
                 claims: ClaimIndex, repairs: RepairQueue, *, sensors: Sensors, body: Body, policy: Policy,
                 coverage: LatticeCoverage, echoes: dict[int, np.ndarray] | None, dirs: np.ndarray,
                 lo: np.ndarray, hi: np.ndarray, blocked: set[int], emit: Callable[[Event], None]):
        self.robots, self.graph, self.placed, self.claims, self.repairs = robots, graph, placed, claims, repairs
        self.sensors, self.body, self.policy, self.coverage = sensors, body, policy, coverage
        self.echoes, self.dirs, self.lo, self.hi = echoes, dirs, lo, hi
        self.blocked, self.emit = blocked, emit
        self.margin = scene.policy.margin
        self.dt = scene.dt
        self.field = water.field_of(scene.current, scene.path or "<scene>")  # None: still water
        self.samples = unit_ball_samples()
        #: Targets refused, in order (:data:`Refusal`).
        self.refused: list[Refusal] = []

    def plan(self, ship: Ship, t: float) -> Trip | None:
        """The ship's next robot's trip at ``t`` [s], or ``None``. A refused target is recorded
        (:attr:`refused`) and held as claimed while the policy is asked again, up to
        :data:`REFUSE_TRIES` times."""
        robot = self.robots[ship.robots[ship.dropped]]
        with self.claims.holding() as hold:
            for _ in range(REFUSE_TRIES):
                found, repairing = self.choice(ship, t)
                if found is None:
                    return None
                trip = self.trip(robot, found, repairing)
                why = refusal(robot, trip.leg, trip.target, self.placed)
                if why is None:
                    return trip
                self.refused.append((t, robot.id, *why))
                if repairing:  # the queue handed the point out: it stays pending for others
                    self.repairs.give_back(found[3])
                m = self.robots[found[0]]
                hold((m.est + (trip.target - m.pos), robot.r_d))  # as if a robot were on its way
        return None

    def trip(self, robot: Robot, found: Choice, repairing: bool) -> Trip:
        """``robot``'s trip to ``found``'s target, from the drop point along the search path."""
        host, search, offset, _ = found
        m = self.robots[host]
        # The target passed the workspace test in localized coordinates; in truth it may lie a
        # localization error outside the box, where the robot stops.
        target = self.sensors.geofence(m.pos, m.pos + offset)
        if repairing:  # a repair target may hug rock or lie past a slit: where the body stops
            target = self.body.stop(m.pos, target)
        # search[0] is n_1^s, which sits at the drop point.
        path = [self.robots[p].pos.copy() for p in search] + [target]
        traj, leg = travel(path, robot.speed, self.dt, self.field)
        return Trip(found, repairing, target, path, traj, leg)

    def choice(self, ship: Ship, t: float) -> tuple[Choice | None, bool]:
        """The policy's answer for the ship's next robot, else a repair point's; and whether
        it is a repair."""
        found = self.find_target(ship)
        while found is not None:
            # A frontierPoint whose target the box stops the robot far short of, within a
            # quarter of the way (inside the box as the host knows it, outside in truth: the
            # host stands at a wall), would be offered again after every robot sent, each one
            # stopped beside the host: it is closed instead.
            m, offset = self.robots[found[0]], found[2]
            stop = self.sensors.geofence(m.pos, m.pos + offset)
            if np.linalg.norm(stop - m.pos) >= 0.25 * np.linalg.norm(offset):
                break
            k = int(np.argmin(np.linalg.norm(m.pos + m.r_d * m.dirs - found[3], axis=1)))
            m.frontier[k] = False
            self.emit(frontier_event(t, m))
            found = self.find_target(ship)
        if found is not None:
            return found, False
        return self.find_repair(ship), True

    def find_target(self, ship: Ship) -> Choice | None:
        """Lines 8-10: the policy's target for the ship's next robot, among what the directed
        search from n_1^s reaches, or None."""
        view = NetworkView(self.robots, self.graph, self.claims.view(), self.lo, self.hi, self.margin,
                           self.coverage, self.samples, self.sensors.rng, self.placed.near,
                           self.sensors.line_of_sight, self.echoes if self.echoes is not None else {})
        if not view.any_open(ship.root):
            if not self.claims.holds_refusal():  # no target held for a refusal
                self.blocked.add(ship.idx)
            return None
        self.blocked.discard(ship.idx)
        return self.policy.choose(view, ship, self.robots[ship.robots[ship.dropped]].r_d)

    def find_repair(self, ship: Ship) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """A pending repair point and how to reach it, where a body fits
        (:meth:`~uwcover.sim.repairs.RepairQueue.find_fitting`), or None."""
        if not self.repairs:
            return None
        reach = self.graph.search(ship.root)
        return self.repairs.find_fitting(self.body, self.sensors.geofence, self.robots[ship.robots[ship.dropped]].r_d,
                                         [self.robots[node] for node, _, _ in reach], [p for _, _, p in reach],
                                         list(self.claims.values()), self.dirs, self.sensors.line_of_sight,
                                         self.lo, self.hi, self.margin)
