"""Algorithm 1 (Kim 2021) for S ships at once, as an event loop in simulated time.

Read top to bottom:

1. Every ship drops its first robot n_1^s, which stays at the ship, is localized by the ship's
   GPS, runs its sonar and generates frontierPoints (lines 1-5).
2. Whenever a ship is ready, a directed breadth-first search over the traversable graph from
   n_1^s finds the nearest robot m with an open frontierPoint; the policy picks one
   (:mod:`uwcover.sim.policies`, one module each), the ship drops its next robot, which
   travels the search path and then to the target (lines 8-12, planned in :mod:`.trips`).
   The target lies ``margin`` inside m's Boundary^dc (its reach, min(r_d, r_c), when the
   scene keeps two ranges), so placement noise does not break m's edge to it. A target
   claimed by a moving robot is not handed out again: frontierPoints inside the claimed
   sphere are reserved until the robot arrives.
3. On arrival (lines 13-16) the robot settles with placement noise, is localized from m through
   USBL (Theorem 2), runs its sonar, exchanges positions and ranges with its neighbours
   (5|N(n)| pings), deletes their frontierPoints inside its sphere and broadcasts (|V(I^s)|
   pings), adds its directed edges, and reports to its ship over the graph (one ping a hop).
   The ship is ready again after the report's delay.
4. A ship stops when it is empty or finds no frontierPoint while nothing else can change the
   network (line 19; until then it waits for an arrival, :mod:`.wakeups`). Then robots may
   break (Section 3.2, :mod:`.failures`): their neighbours regenerate frontierPoints and the
   ships send replacements through the same loop.

Beyond the paper (docs/physics.md), each only when the scene sets it: sensing uses each
robot's r_d and links its r_c (``sensing.ranges = "separate"``), r_c capped where the
``[acoustics]`` budget stops closing; robots cross a ``[current]`` holding their tracks; robots
with a battery pay for transit and pings. A target a robot cannot reach against the current or
pay for is refused and the policy asked again (:class:`~.trips.Planner`, :attr:`Engine.refused`).

The engine touches the world only through :class:`~uwcover.sim.sensors.Sensors` and emits
:mod:`uwcover.events` to one callback; it never logs or plots. What is not the loop lives
beside it: the trips (:mod:`.trips`), the wake-ups (:mod:`.wakeups`), failures
(:mod:`.failures`), the robot's body (:mod:`.body`), links and edges (:mod:`.links`),
frontierPoints (:mod:`.frontiers`), claims (:mod:`.claims`), the placed robots' index
(:mod:`.placed`), the arrival correction (:mod:`.arrival`), the repair queue (:mod:`.repairs`)
and the robots, ships and record (:mod:`.state`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from uwcover.algorithm.coverage import LatticeCoverage
from uwcover.algorithm.directions import directions
from uwcover.algorithm.graph import TraversableGraph
from uwcover.algorithm.localize import chain
from uwcover.deployment import Deployment
from uwcover.events import Arrived, Dropped, Event, Finished, Planned, Replaced, Step, TargetChosen
from uwcover.scene import Scene
from uwcover.sim.arrival import corrected
from uwcover.sim.body import Body
from uwcover.sim.claims import ClaimIndex
from uwcover.sim.failures import Failures
from uwcover.sim.frontiers import delete_inside, frontier_event, has_room, marking, own_frontier, probe_directions
from uwcover.sim.links import add_edges, known_neighbours, links
from uwcover.sim.placed import Placed
from uwcover.sim.policies import blueprint_of, make_policy
from uwcover.sim.repairs import RepairQueue
from uwcover.sim.schedule import ARRIVE, BREAK, READY, STEP, Schedule
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import FixLog, Robot, Ship, deployment_of, fleet, status_of
from uwcover.sim.trips import Planner, pass_over, refused_counts
from uwcover.sim.wakeups import WakeUps
from uwcover.tol import TOL

if TYPE_CHECKING:  # for the annotations only
    from uwcover.algorithm.repair import Water


class Engine:
    """One run of Algorithm 1 on ``scene``.

    ``sensors``: the robots' only way to the world (default: :class:`Sensors` over the
    scene's :class:`~uwcover.geometry.world.World`, with noise from one generator seeded by
    the scene). ``on_event``: called with every :mod:`uwcover.events` record, in order.
    Drive it with :meth:`run` (to the end, or ``until`` a simulated time) or :meth:`step`.
    """

    def __init__(self, scene: Scene, on_event: Callable[[Event], None] | None = None, *,
                 sensors: Sensors | None = None):
        self.scene = scene
        self.graph = TraversableGraph()
        # Every change of a frontier marks its robot in the graph, for the searches.
        self.emit = marking(self.graph, on_event or (lambda event: None))
        self._quiet = on_event is None  # no one listens: the Step events are not even made
        if sensors is None:
            from uwcover.geometry.world import World

            sensors = Sensors(World(scene), scene.noise, np.random.default_rng(scene.seed))
        self.sensors = sensors
        self.rng = sensors.rng  # one generator per run: the sensors' noise and the policies
        self.dirs = directions(scene.sensing)
        self.lo = np.array(scene.workspace.min, dtype=float)
        self.hi = np.array(scene.workspace.max, dtype=float)
        self.policy = make_policy(scene, blueprint_of)  # uwcover.sim.policies
        self.margin = scene.policy.margin
        self.body = Body(scene)
        self.robots, self.ships = fleet(scene)
        cell = max((r.extent for r in self.robots), default=1.0)
        self.placed = Placed(self.robots, cell)
        # moving robot -> (target_est, r), its centres in a hash grid (uwcover.sim.claims)
        self.claims = ClaimIndex(cell, len(self.robots))
        self.repairs = RepairQueue()  # holes to cover, from outside the engine
        self.pings = {"neighbor": 0, "broadcast": 0, "report": 0, "repair": 0}
        self.fixes = FixLog()  # every USBL fix between linked robots, for the cooperative estimate
        self.reports_lost = 0
        self.steps = 0
        self.t = 0.0
        self.t_last_arrival = 0.0
        self.hit_time_limit = False
        self.schedule = Schedule()
        self.wakeups = WakeUps(self.ships, self.graph, self.placed, self.schedule)
        self.failures = Failures(scene.faults, self.robots, self.ships, self.placed, self.graph,
                                 sensors=sensors, fixes=self.fixes, pings=self.pings, lo=self.lo, hi=self.hi,
                                 body=self.body, margin=self.margin, emit=self.emit)
        for ship in self.ships:
            self.schedule.push(0.0, READY, ship.idx)
        if self.failures.at_s is not None:  # failures during the deployment
            self.schedule.push(self.failures.at_s, BREAK, 0)
        self.coverage = LatticeCoverage(self.lo, self.hi)  # the estimate Arrived reports
        self.blueprint = getattr(self.policy, "plan", None)  # the plan, for the Planned event
        # Sonar ranges by robot id, kept only for a policy that reads them (``echoes = True``):
        # the others never pay for the ray casts.
        self.echoes: dict[int, np.ndarray] | None = {} if getattr(self.policy, "echoes", False) else None
        self.trips = Planner(scene, self.robots, self.graph, self.placed, self.claims, self.repairs,
                             sensors=sensors, body=self.body, policy=self.policy, coverage=self.coverage,
                             echoes=self.echoes, dirs=self.dirs, lo=self.lo, hi=self.hi,
                             blocked=self.wakeups.blocked, emit=self.emit)
        #: Targets refused: ``(t [s], robot id, "current" | "energy", reason)``, in order.
        self.refused = self.trips.refused
        self._planned_told = False  # the Planned event goes out once, before the first drop

    # ---- the loop -------------------------------------------------------------------------

    def run(self, until: float | None = None) -> Deployment:
        """Process events until the run is over, or until the next one lies after ``until``
        [s] of simulated time; return the record of the state reached. Same scene and seed,
        same record."""
        if self.blueprint is not None and not self._planned_told:
            bp, self._planned_told = self.blueprint, True
            self.emit(Planned(self.t, bp.sites.copy(), bp.ship.copy(), bp.index.copy()))
        while True:
            upcoming = self.schedule.next_time()
            if until is not None and upcoming is not None and upcoming > until:
                return self._record(self._status())
            if not self.step():
                return self._finish()

    def step(self) -> bool:
        """Process the next event (the robots' steps due at one instant count as one).
        ``False`` once nothing is left that could change the run."""
        if not len(self.schedule) and not self._idle():
            return False
        t, kind, who = self.schedule.pop()
        if t > self.scene.time_limit_s:
            self.hit_time_limit = True
            self.schedule.clear()
            self._idle()
            return False
        self.t = t
        if kind == STEP:
            self._step(who)
        elif kind == ARRIVE:
            self._arrive(self.robots[who])
        elif kind == BREAK:
            self._inject_faults()
        else:
            self._ready(self.ships[who])
        return True

    def _idle(self) -> bool:
        """Nothing is scheduled: ships still waiting have nothing left that could open a
        frontierPoint for them (line 19). Then robots may break (Section 3.2), once, and the
        robots the breaks cut off are covered again. Returns whether something new was
        scheduled."""
        self.wakeups.give_up()
        if self.hit_time_limit:
            return False
        if self.failures.due:
            self.failures.due = False
            self.schedule.push(self.t, BREAK, 0)
            return True
        cut_off = self.failures.cut_off()
        if cut_off is not None:
            self.repairs.extend(cut_off)
            self._wake_all()
            return True
        return False

    def _inject_faults(self) -> None:
        if self.failures.inject(self.t, self.rng, self.scene.path or "<scene>"):
            self._wake_all()

    def _wake_all(self) -> None:
        self.wakeups.wake_all(self.t)

    def _finish(self) -> Deployment:
        status = self._status()
        extra = {"pings": self._ping_total(), "steps": self.steps,
                 "repair_round": self.repairs.rounds, "repair_unserved": self.repairs.unserved,
                 **refused_counts(self.refused)}  # only when some were: paper runs keep their events
        self.emit(Finished(self.t, status, self._frontier_left(), extra))
        return self._record(status)

    # ---- lines 8-12: choose a target, drop, travel -----------------------------------------

    def _ready(self, ship: Ship) -> None:
        if ship.done or ship.moving is not None:  # woken twice at one instant, or still busy
            return
        self.wakeups.ready(ship)
        if ship.empty:
            ship.done = True
            return
        if ship.root is None:
            self._drop_root(ship)
            return
        before = len(self.refused)
        trip = self.trips.plan(ship, self.t)
        if trip is None:
            if pass_over(ship, self.refused[before:]):  # kept aboard: the next robot is decided now
                self.schedule.push(self.t, READY, ship.idx)
                return
            # Line 19, with several ships: a robot still moving or a ship still deciding may
            # open new frontierPoints, so wait for the next arrival before giving up.
            if self.repairs or len(self.refused) > before:
                self.wakeups.blocked.discard(ship.idx)  # waits for another reason: every arrival wakes it
            self.wakeups.wait(ship)
            return
        ship.passed = 0
        host, search, _, frontier_point = trip.choice
        robot = self._drop(ship)
        m = self.robots[host]
        robot.host, robot.hops = host, len(search)
        robot.target = trip.target
        robot.target_est = m.est + (robot.target - m.pos)
        robot.path = trip.path
        robot.traj = trip.traj
        robot.water_m = trip.leg.water_m
        robot.status = "moving"
        ship.moving = robot.id
        robot.replaces = self.failures.replaced_by(frontier_point)
        self.claims[robot.id] = (robot.target_est, robot.r_d)
        self.emit(TargetChosen(self.t, robot.id, host, robot.target.copy(), np.array(robot.path)))
        start = self.t + self.scene.delays.path_search_s
        if len(robot.traj):
            self.schedule.push_batched(start + self.scene.dt, STEP, (robot.id, 0))
        else:
            self.schedule.push(start, ARRIVE, robot.id)

    def _step(self, batch: list[tuple[int, int]]) -> None:
        """The steps due now, ``(robot id, index into its trajectory)`` in the order they were
        scheduled (one batch of the schedule): each robot moves to its next point, and
        arrives after its last."""
        t_next = self.t + self.scene.dt
        later = None  # the batch of steps at t_next, taken when a robot goes on
        for rid, k in batch:
            robot = self.robots[rid]
            traj = robot.traj
            self.steps += 1
            robot.pos = traj[k].copy()
            if not self._quiet:
                self.emit(Step(self.t, rid, robot.pos.copy()))
            if k + 1 < len(traj):
                if later is None:
                    later = self.schedule.batch(t_next, STEP)
                later.append((rid, k + 1))
            else:
                self.schedule.push(self.t, ARRIVE, rid)

    def repair(self, points: np.ndarray, *, see: bool = False, water: Water | np.ndarray | None = None,
               weights: np.ndarray | None = None) -> Deployment:
        """Send robots to cover ``points: (k, 3)`` [m] (holes found after the run, one point
        each), through the same loop, from where the run stopped; with ``see``, each robot
        must also see its point along a clear line. ``water: (m, 3)`` [m], points of
        reachable water near the holes (from the verifier, through the pipeline): targets may
        then lie anywhere in it, and robots are relayed through it toward holes no host can
        reach in one hop (:class:`~uwcover.sim.repairs.RepairQueue`); ``weights: (k,)``
        [m^3], the water each point stands for, tells the set cover what a target is worth.
        Returns the new record."""
        self.repairs.reset(points, see, water, weights)
        self._wake_all()
        return self.run()

    def _drop(self, ship: Ship) -> Robot:
        robot = self.robots[ship.robots[ship.dropped]]
        ship.dropped += 1
        robot.t_drop = self.t
        robot.pos = ship.position.copy()
        self.emit(Dropped(self.t, robot.id, ship.idx, robot.index, robot.r_dc, robot.speed,
                          ship.position.copy()))
        return robot

    def _drop_root(self, ship: Ship) -> None:
        """Lines 2-5: n_1^s stays at the ship and is localized by its GPS. (Also a ship's
        next robot after its first one broke.)"""
        robot = self._drop(ship)
        ship.root = robot.id
        robot.path = [ship.position.copy()]
        robot.target = ship.position.copy()
        robot.est = ship.position.copy()
        robot.hops = 0
        self._settle(robot)
        self.schedule.push(self.t, READY, ship.idx)

    # ---- lines 13-16: arrival --------------------------------------------------------------

    def _arrive(self, robot: Robot) -> None:
        host = self.robots[robot.host]
        robot.pos = self.sensors.settle(robot.target, TOL.clearance)
        # The body cannot come to rest in rock: where placement noise would put it closer than
        # its radius, it stops short, back toward its target.
        robot.pos = self.body.pull_back(robot.target, robot.pos)
        if self.scene.policy.correct_arrival:
            robot.pos = corrected(robot, host, self.sensors, self.scene.noise.range_sigma)
        rel, slant, elevation = self.sensors.usbl_fix(robot.pos, host.pos)
        self.fixes.add(host.id, robot.id, rel, slant, elevation)
        robot.est = chain(host.est, rel)
        claim = self.claims.pop(robot.id)
        self.repairs.served_by(robot.est, robot.pos, robot.r_d, self.sensors.line_of_sight)
        robot.pay_transit()
        delay = self._settle(robot)
        ship = self.ships[robot.ship]
        ship.moving = None
        self.schedule.push(self.t + delay, READY, ship.idx)
        self.wakeups.arrived(robot, claim, self.t)  # it may open frontierPoints for a waiting ship

    def _settle(self, robot: Robot) -> float:
        """Sense, link, update frontiers, count pings; return the report delay [s]."""
        robot.status = "placed"
        self.placed.add(robot)
        robot.t_arrive = self.t
        self.t_last_arrival = max(self.t_last_arrival, self.t)
        robot.dirs = probe_directions(self.dirs, robot.est, robot.r_d, self.lo, self.hi,
                                      self.scene.sensing.wall_probes)
        robot.free = self.sensors.sonar(robot.pos, robot.dirs, robot.r_d)
        if self.echoes is not None:  # the same pings' ranges; a clear ray reads r_d
            self.echoes[robot.id] = np.where(robot.free, robot.r_d,
                                             self.sensors.sonar_ranges(robot.pos, robot.dirs, robot.r_d))
        near, out_ok, in_ok = links(robot, self.placed.near(robot.pos, robot.extent), self.sensors.line_of_sight)
        linked = out_ok | in_ok
        ranges = np.zeros(len(near))
        for j in np.flatnonzero(linked):  # A1, A2: 5 pings per linked neighbour (Section 2.4)
            rel_j, ranges[j], elevation = self.sensors.usbl_fix(near[j].pos, robot.pos)
            self.fixes.add(robot.id, near[j].id, rel_j, ranges[j], elevation)
        self.pings["neighbor"] += 5 * int(linked.sum())
        add_edges(self.graph, self.ships, robot, near, out_ok, in_ok, ranges, self.emit, self.t)
        nbs, rel = known_neighbours(robot, near, linked, self.sensors, self.fixes)
        robot.frontier = own_frontier(robot, has_room(robot, self.lo, self.hi, self.body, self.margin), nbs, rel)
        self.emit(frontier_event(self.t, robot))
        for nb in delete_inside(robot, nbs, rel):  # deletion, in robot's frame
            self.emit(frontier_event(self.t, nb))
        ship = self.ships[robot.ship]
        self.pings["broadcast"] += self.graph.component_size(robot.id)
        hops = self.graph.hops(robot.id, ship.root) if robot.id != ship.root else 0
        self.coverage.add(robot.est, robot.r_d)
        robot.pay_pings(5 * int(linked.sum()) + 1 + (1 if hops else 0))
        self.emit(Arrived(self.t, robot.id, robot.pos.copy(), robot.est.copy(), robot.hops,
                          self._ping_total() + (hops or 0), len(self.placed),
                          self.coverage.fraction()))
        if robot.replaces is not None:
            self.emit(Replaced(self.t, robot.replaces, robot.id))
        if hops is None:  # line 16 needs a directed route back; the ship times out instead
            self.reports_lost += 1
            return self.scene.delays.ack_timeout_s
        self.pings["report"] += hops
        return hops * self.scene.delays.per_hop_s

    # ---- bookkeeping -----------------------------------------------------------------------

    def _placed_ids(self) -> list[int]:
        return self.placed.ids()

    def _frontier_left(self) -> int:
        return int(sum(r.frontier.sum() for r in self.placed.all()))

    def _ping_total(self) -> int:
        return sum(self.pings.values())

    def _status(self) -> str:
        return status_of(self.hit_time_limit, self._frontier_left(), self.ships)

    def _record(self, status: str) -> Deployment:
        return deployment_of(self.scene, self.robots, self.ships, self.graph.edges(), self.pings,
                             status=status, mission_time_s=self.t_last_arrival, steps=self.steps,
                             frontier_left=self._frontier_left(), reports_lost=self.reports_lost,
                             fixes=self.fixes)


def run(scene: Scene, on_event: Callable[[Event], None] | None = None) -> Deployment:
    """Run Algorithm 1 on ``scene``; every event goes to ``on_event``. Same scene and seed,
    same record."""
    return Engine(scene, on_event).run()
