"""Algorithm 1 (Kim 2021) for S ships at once, as an event loop in simulated time.

Read top to bottom:

1. Every ship drops its first robot n_1^s, which stays at the ship, is localized by the ship's
   GPS, runs its sonar and generates frontierPoints (lines 1-5).
2. Whenever a ship is ready, a directed breadth-first search over the traversable graph from
   n_1^s finds the nearest robot m with an open frontierPoint; the policy picks one
   (:mod:`uwcover.sim.policies`, one module each), the ship drops its next robot, which
   travels the search path and then to the target (lines 8-12).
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
   network (line 19). Then robots may break (Section 3.2): their neighbours regenerate
   frontierPoints and the ships send replacements through the same loop.

Beyond the paper (docs/physics.md), each only when the scene sets it: sensing uses each
robot's r_d and links its r_c (``sensing.ranges = "separate"``), r_c capped where the
``[acoustics]`` budget stops closing; robots cross a ``[current]`` holding their tracks; robots
with a battery pay for transit and pings. A target a robot cannot reach against the current or
pay for is refused and the policy asked again (:meth:`Engine._plan`, :attr:`Engine.refused`).

The engine touches the world only through :class:`~uwcover.sim.sensors.Sensors` and emits
:mod:`uwcover.events` to one callback; it never logs or plots. What is not the loop lives
beside it: the robot's body (:mod:`.body`), links and edges (:mod:`.links`), frontierPoints
(:mod:`.frontiers`), claims (:mod:`.claims`), the placed robots' index (:mod:`.placed`), the
arrival correction (:mod:`.arrival`) and the repair queue (:mod:`.repairs`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from uwcover.algorithm import current as water
from uwcover.algorithm.acoustics import capped_link_range
from uwcover.algorithm.coverage import LatticeCoverage
from uwcover.algorithm.directions import directions
from uwcover.algorithm.energy import affordable, pings_j, transit_j
from uwcover.algorithm.faults import choose_broken
from uwcover.algorithm.frontier import unit_ball_samples
from uwcover.algorithm.graph import TraversableGraph
from uwcover.algorithm.localize import chain
from uwcover.algorithm.motion import trajectory
from uwcover.deployment import Deployment
from uwcover.events import (Arrived, Broken, Dropped, Event, Finished, FrontierChanged, Planned, Replaced,
                            Step, TargetChosen)
from uwcover.scene import Scene
from uwcover.sim.arrival import corrected
from uwcover.sim.body import Body
from uwcover.sim.claims import ClaimIndex
from uwcover.sim.frontiers import delete_inside, in_box, own_frontier, probe_directions
from uwcover.sim.links import add_edges, known_neighbours, links, orphans
from uwcover.sim.placed import Placed
from uwcover.sim.policies import Choice, NetworkView, blueprint_of, make_policy
from uwcover.sim.repairs import RepairQueue
from uwcover.sim.schedule import ARRIVE, BREAK, READY, STEP, Schedule
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import FixLog, Robot, Ship, deployment_of
from uwcover.tol import TOL

if TYPE_CHECKING:  # for the annotations only
    from uwcover.algorithm.repair import Water


RELINK_ROUNDS = 3  # re-link attempts after failures; each one that adds no link ends the tries
#: Targets refused in a row for one robot (a current it cannot make headway against, a
#: battery it would empty) before its ship waits for the network to change.
REFUSE_TRIES = 8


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
        self.emit = self._watch(on_event or (lambda event: None))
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
        self.graph = TraversableGraph()
        self.robots: list[Robot] = []
        self.ships: list[Ship] = []
        # Links close within r_c and within the acoustic budget's range, taken at the
        # shallowest depth a link may reach (absorption falls with depth, so it holds for all).
        shallowest = min([float(self.lo[2])] + [float(sh.position[2]) for sh in scene.ships])
        for s, ship in enumerate(scene.ships):
            ids = []
            for i, spec in enumerate(ship.robots, start=1):
                ids.append(len(self.robots))
                r_c = capped_link_range(spec.link_range, scene.acoustics, shallowest)
                self.robots.append(Robot(len(self.robots), s, i, spec.r_dc, spec.speed,
                                         r_d=spec.sensing_range, r_c=r_c, spec=spec))
            self.ships.append(Ship(s, ship.name, np.array(ship.position, dtype=float), ids))
        self.placed = Placed(self.robots, max((r.extent for r in self.robots), default=1.0))
        self.field = water.field_of(scene.current, scene.path or "<scene>")  # None: still water
        #: Targets refused: ``(t [s], robot id, "current" | "energy", reason)``, in order.
        self.refused: list[tuple[float, int, str, str]] = []
        # moving robot -> (target_est, r), its centres in a hash grid (uwcover.sim.claims)
        self.claims = ClaimIndex(max((r.extent for r in self.robots), default=1.0), len(self.robots))
        # Ships whose last search found no open unclaimed frontierPoint in their reach (no
        # repair pending, no target held for a refusal): only an arrival that changes that can
        # give them a target, so only such an arrival wakes them (see _woken_by).
        self._blocked: set[int] = set()
        self._skipped: dict[int, tuple[float, int]] = {}  # ship -> (t, place) of a wake-up left out
        # The ships with ``waiting`` set, by index: an arrival looks at these, not at every
        # ship (a scan of every ship per arrival grew with robots times ships).
        self._waiting: set[int] = set()
        self.broken_open: list[int] = []  # broken robots no replacement has answered yet
        self.repairs = RepairQueue()  # holes to cover, from outside the engine
        self.pings = {"neighbor": 0, "broadcast": 0, "report": 0, "repair": 0}
        self.fixes = FixLog()  # every USBL fix between linked robots, for the cooperative estimate
        self.reports_lost = 0
        self.steps = 0
        self.t = 0.0
        self.t_last_arrival = 0.0
        self.hit_time_limit = False
        self.faults_due = bool(scene.faults.break_count or scene.faults.break_ids)
        self.relinks_left = 0  # re-link rounds still allowed after failures
        self.schedule = Schedule()
        for ship in self.ships:
            self.schedule.push(0.0, READY, ship.idx)
        if self.faults_due and scene.faults.at_s is not None:  # failures during the deployment
            self.faults_due = False
            self.schedule.push(scene.faults.at_s, BREAK, 0)
        self._samples = unit_ball_samples()
        self.coverage = LatticeCoverage(self.lo, self.hi)  # the estimate Arrived reports
        self.blueprint = getattr(self.policy, "plan", None)  # the plan, for the Planned event
        # Sonar ranges by robot id, kept only for a policy that reads them (``echoes = True``):
        # the others never pay for the ray casts.
        self.echoes: dict[int, np.ndarray] | None = {} if getattr(self.policy, "echoes", False) else None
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
        frontierPoint for them (line 19). Then robots may break (Section 3.2), once. Returns
        whether something new was scheduled."""
        for ship in self.ships:
            if ship.waiting:
                ship.waiting, ship.done = False, True
        self._waiting.clear()
        if self.faults_due and not self.hit_time_limit:
            self.faults_due = False
            self.schedule.push(self.t, BREAK, 0)
            return True
        if self.relinks_left and not self.hit_time_limit:
            cut_off = orphans(self.graph, self.ships, self.robots, self.placed.all())
            if cut_off:
                # Theorem 3 needs every robot reachable from a first robot; a robot whose only
                # in-links came from broken ones is cut off. A new robot sent to cover it
                # stops within its range and links to it (the repair targets' rule).
                self.relinks_left -= 1
                self.repairs.extend(np.array([self.robots[i].est for i in cut_off]))
                self._wake_all()
                return True
        return False

    def _inject_faults(self) -> None:
        faults = self.scene.faults
        self._break(choose_broken(self._placed_ids(), {s.root for s in self.ships}, faults,
                                  self.rng, self.scene.path or "<scene>"))
        if faults.replace:
            self._wake_all()
            if faults.relink:
                self.relinks_left = RELINK_ROUNDS

    def _wake_all(self) -> None:
        for ship in self.ships:
            ship.done = ship.waiting = False
            self.schedule.push(self.t, READY, ship.idx)
        self._waiting.clear()

    def _finish(self) -> Deployment:
        status = self._status()
        extra = {"pings": self._ping_total(), "steps": self.steps,
                 "repair_round": self.repairs.rounds, "repair_unserved": self.repairs.unserved}
        for kind in ("current", "energy"):  # only when some were: paper runs keep their events
            n = sum(1 for _, _, k, _ in self.refused if k == kind)
            if n:
                extra[f"refused_{kind}"] = n
        self.emit(Finished(self.t, status, self._frontier_left(), extra))
        return self._record(status)

    # ---- lines 8-12: choose a target, drop, travel -----------------------------------------

    def _ready(self, ship: Ship) -> None:
        if ship.done or ship.moving is not None:  # woken twice at one instant, or still busy
            return
        ship.waiting = False
        self._waiting.discard(ship.idx)
        if ship.empty:
            ship.done = True
            return
        if ship.root is None:
            self._drop_root(ship)
            return
        before = len(self.refused)
        plan = self._plan(ship)
        if plan is None:
            if self._pass_over(ship, before):
                return
            # Line 19, with several ships: a robot still moving or a ship still deciding may
            # open new frontierPoints, so wait for the next arrival before giving up.
            if self.repairs or len(self.refused) > before:
                self._blocked.discard(ship.idx)  # waits for another reason: every arrival wakes it
            ship.waiting = True
            self._waiting.add(ship.idx)
            return
        ship.passed = 0
        found, repairing, target, path, traj, trip = plan
        host, _, _, frontier_point = found
        robot = self._drop(ship)
        m = self.robots[host]
        robot.host, robot.hops = host, len(found[1])
        robot.target = target
        robot.target_est = m.est + (robot.target - m.pos)
        robot.path = path
        robot.traj = traj
        robot.water_m = trip.water_m
        robot.status = "moving"
        ship.moving = robot.id
        robot.replaces = self._replaces(frontier_point)
        self.claims[robot.id] = (robot.target_est, robot.r_d)
        self.emit(TargetChosen(self.t, robot.id, host, robot.target.copy(), np.array(robot.path)))
        start = self.t + self.scene.delays.path_search_s
        if len(robot.traj):
            self.schedule.push_batched(start + self.scene.dt, STEP, (robot.id, 0))
        else:
            self.schedule.push(start, ARRIVE, robot.id)

    def _plan(self, ship: Ship) -> tuple[Choice, bool, np.ndarray, list[np.ndarray], np.ndarray, water.Leg] | None:
        """The ship's next robot's target and trip, or ``None``: the policy's choice (or a
        repair point's), whether it is a repair, where the robot stops in truth ``(3,)`` [m],
        its path (waypoints [m]), its trajectory ``(m, 3)`` [m] and the trip's
        :class:`~uwcover.algorithm.current.Leg` (time, water distance). A target the robot
        cannot reach against the current, or whose transit (and the pings of its arrival) its
        battery cannot pay for, is refused (:attr:`refused`) and held as claimed while the
        policy is asked again, up to :data:`REFUSE_TRIES` times."""
        robot = self.robots[ship.robots[ship.dropped]]
        held: list[int] = []
        try:
            for _ in range(REFUSE_TRIES):
                found, repairing = self._choice(ship)
                if found is None:
                    return None
                host, search, offset, _ = found
                m = self.robots[host]
                # The target passed the workspace test in localized coordinates; in truth it
                # may lie a localization error outside the box, where the robot stops.
                target = self.sensors.geofence(m.pos, m.pos + offset)
                if repairing:   # a repair target may hug rock or lie past a slit: where the body stops
                    target = self.body.stop(m.pos, target)
                # search[0] is n_1^s, which sits at the drop point.
                path = [self.robots[p].pos.copy() for p in search] + [target]
                if self.field is None:
                    traj = trajectory(np.array(path), robot.speed, self.scene.dt)
                    trip = water.path_time(np.array(path), robot.speed, None)
                else:
                    traj, trip = water.trajectory(np.array(path), robot.speed, self.scene.dt, self.field)
                refusal = self._refusal(robot, trip, target)
                if refusal is None:
                    return found, repairing, target, path, traj, trip
                self.refused.append((self.t, robot.id, *refusal))
                if repairing:  # the queue handed the point out: it stays pending for others
                    self.repairs.give_back(found[3])
                # Held as if a robot were on its way there, for this decision only.
                key = -1 - len(held)
                self.claims[key] = (m.est + (target - m.pos), robot.r_d)
                held.append(key)
            return None
        finally:
            for key in held:
                del self.claims[key]

    def _pass_over(self, ship: Ship, before: int) -> bool:
        """After the ship's next robot was refused every target for its battery (refusals
        from index ``before`` of :attr:`refused` on): keep it aboard, behind the robots still
        to go, and decide again for the next one, once for each robot aboard. Returns whether
        it did."""
        kinds = {kind for _, _, kind, _ in self.refused[before:]}
        aboard = len(ship.robots) - ship.dropped
        if "energy" not in kinds or ship.passed + 1 >= aboard:
            return False
        ship.robots.append(ship.robots.pop(ship.dropped))
        ship.passed += 1
        self.schedule.push(self.t, READY, ship.idx)
        return True

    def _refusal(self, robot: Robot, trip: water.Leg, target: np.ndarray) -> tuple[str, str] | None:
        """Why ``robot`` cannot take a trip (``(kind, reason)``), or ``None``: the current
        (``trip.reason``), or a battery that cannot pay its transit and the pings of its
        arrival (5 per placed robot it may link to, its broadcast and its report's first hop;
        counted over the placed robots whose ranges may reach it, an upper bound)."""
        if trip.reason is not None:
            return "current", trip.reason
        spec = robot.spec
        if spec is None or spec.energy_j is None:
            return None
        pings = 5 * len(self.placed.near(target, robot.extent)) + 2
        cost = transit_j(trip.water_m, spec) + pings_j(pings, spec)
        if affordable(spec, robot.used_j, cost):
            return None
        return "energy", (f"the trip needs {cost:,.1f} J (transit {trip.water_m:,.1f} m through "
                          f"the water and up to {pings} pings); {spec.energy_j - robot.used_j:,.1f} J left")

    def _choice(self, ship: Ship) -> tuple[Choice | None, bool]:
        """The policy's answer for the ship's next robot, else a repair point's; and whether
        it is a repair."""
        found = self._find_target(ship)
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
            self.emit(FrontierChanged(self.t, m.id, m.est + m.r_d * m.dirs[m.frontier]))
            found = self._find_target(ship)
        if found is not None:
            return found, False
        return self._find_repair(ship), True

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

    def _find_target(self, ship: Ship) -> Choice | None:
        """Line 8-10: the policy's target for the ship's next robot, among what the directed
        search from n_1^s reaches (:mod:`uwcover.sim.policies`), or None."""
        view = NetworkView(self.robots, self.graph, self.claims.view(), self.lo, self.hi, self.margin,
                           self.coverage, self._samples, self.rng, self.placed.near, self.sensors.line_of_sight,
                           self.echoes if self.echoes is not None else {})
        if not view.any_open(ship.root):
            if not self.claims.holds_refusal():  # no target held for a refusal
                self._blocked.add(ship.idx)
            return None
        self._blocked.discard(ship.idx)
        return self.policy.choose(view, ship, self.robots[ship.robots[ship.dropped]].r_d)

    def _find_repair(self, ship: Ship) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """A pending repair point and how to reach it, where a body fits
        (:meth:`~uwcover.sim.repairs.RepairQueue.find_fitting`)."""
        if not self.repairs:
            return None
        reach = self.graph.search(ship.root)
        return self.repairs.find_fitting(self.body, self.sensors.geofence, self.robots[ship.robots[ship.dropped]].r_d,
                                         [self.robots[node] for node, _, _ in reach], [p for _, _, p in reach],
                                         list(self.claims.values()), self.dirs, self.sensors.line_of_sight,
                                         self.lo, self.hi, self.margin)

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
        if robot.spec is not None and robot.spec.energy_j is not None:
            robot.used_j += transit_j(robot.water_m, robot.spec)
        delay = self._settle(robot)
        ship = self.ships[robot.ship]
        ship.moving = None
        self.schedule.push(self.t + delay, READY, ship.idx)
        waiting = [self.ships[i] for i in sorted(self._waiting)]  # in ship order
        if waiting:  # an arrival may open frontierPoints for a waiting ship
            woken = self._woken_by(robot, claim)
            for other in waiting:
                place = self.schedule.reserve()
                if woken(other):
                    # Woken later in an instant, a ship decides where its first wake-up of the
                    # instant would have put it among the ships deciding then.
                    first = self._skipped.pop(other.idx, None)
                    if first is not None and first[0] == self.t:
                        place = first[1]
                    self.schedule.push_at(self.t, READY, place, other.idx)
                elif self._skipped.get(other.idx, (None,))[0] != self.t:
                    self._skipped[other.idx] = (self.t, place)

    def _woken_by(self, robot: Robot, claim: tuple[np.ndarray, float]) -> Callable[[Ship], bool]:
        """Whether ``robot``'s arrival may give a waiting ship a target: a blocked ship (no
        open unclaimed frontierPoint in its reach) stays blocked unless its root now reaches
        ``robot`` (new edges reach new nodes only through it) or reaches a marked robot whose
        boundary the arrived robot's claim, now lifted, may have held. Marks only turn off
        meanwhile, and other claims only reserve more. Without this every arrival woke every
        waiting ship, whose search found nothing: ship decisions grew with robots squared."""
        centre, r = claim
        bits = self.graph.reach_mask(robot.id)
        for m in self.placed.near(centre, r, estimate=True):
            if m.id in self.graph.marked:
                bits |= self.graph.reach_mask(m.id)

        def woken(ship: Ship) -> bool:
            if ship.idx not in self._blocked or ship.root is None:
                return True
            bit = self.graph.root_bit(ship.root)
            return bit is None or bool(bits >> bit & 1)
        return woken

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
        boundary = robot.r_d * robot.dirs
        # A frontierPoint is open only where the body fits at its target (reach - margin along
        # the ray, in truth) clear of rock: water thinner than a robot is no place to send one.
        room = in_box(robot.est + boundary, self.lo, self.hi)
        if self.body.radius > 0 and room.any():
            room[room] = self.body.fits(robot.pos + (robot.reach - self.margin) * robot.dirs[room])
        robot.frontier = own_frontier(robot, room, nbs, rel)
        self.emit(FrontierChanged(self.t, robot.id, robot.est + boundary[robot.frontier]))
        for nb in delete_inside(robot, nbs, rel):  # deletion, in robot's frame
            self.emit(FrontierChanged(self.t, nb.id, nb.est + nb.r_d * nb.dirs[nb.frontier]))
        ship = self.ships[robot.ship]
        self.pings["broadcast"] += self.graph.component_size(robot.id)
        hops = self.graph.hops(robot.id, ship.root) if robot.id != ship.root else 0
        self.coverage.add(robot.est, robot.r_d)
        self._pay_pings(robot, 5 * int(linked.sum()) + 1 + (1 if hops else 0))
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

    # ---- Section 3.2: broken robots --------------------------------------------------------

    def _break(self, ids: list[int]) -> None:
        for rid in ids:
            robot = self.robots[rid]
            robot.status = "broken"
            self._unindex(rid)
            self.graph.remove_node(rid)
            self.broken_open.append(rid)
            self.emit(Broken(self.t, rid))
        for ship in self.ships:  # a broken first robot: the ship's next robot takes its place
            if ship.root in ids:
                ship.root = None
        broken = [self.robots[i] for i in ids]
        for robot in self.placed.near_any(broken):
            if not any(np.linalg.norm(robot.pos - b.pos) < robot.r_d + b.r_d for b in broken):
                continue
            near, out_ok, in_ok = links(robot, self.placed.near(robot.pos, robot.extent), self.sensors.line_of_sight)
            self.pings["repair"] += 5 * int((out_ok | in_ok).sum())
            self._pay_pings(robot, 5 * int((out_ok | in_ok).sum()))
            neighbors, rel = known_neighbours(robot, near, out_ok | in_ok, self.sensors, self.fixes)
            boundary = robot.r_d * robot.dirs
            robot.frontier = own_frontier(robot, in_box(robot.est + boundary, self.lo, self.hi), neighbors, rel)
            self.emit(FrontierChanged(self.t, robot.id, robot.est + boundary[robot.frontier]))

    def _replaces(self, frontier_point: np.ndarray) -> int | None:
        """The open broken robot whose sphere held this frontierPoint, if any."""
        for rid in self.broken_open:
            b = self.robots[rid]
            if np.linalg.norm(frontier_point - b.pos) < b.r_d:
                self.broken_open.remove(rid)
                return rid
        return None

    # ---- bookkeeping -----------------------------------------------------------------------

    def _pay_pings(self, robot: Robot, pings: int) -> None:
        """Charge ``robot`` for ``pings`` it sends (a manifest ``ping_j``; robots without a
        battery keep no account)."""
        if robot.spec is not None and robot.spec.energy_j is not None:
            robot.used_j += pings_j(pings, robot.spec)

    def _placed_ids(self) -> list[int]:
        return self.placed.ids()

    def _unindex(self, rid: int) -> None:
        self.placed.remove(rid)
        self.graph.mark(rid, False)

    def _watch(self, sink: Callable[[Event], None]) -> Callable[[Event], None]:
        """``sink``, marking in the graph the robots with an open frontierPoint, from the
        FrontierChanged event every change of a frontier emits."""
        def emit(event: Event) -> None:
            if type(event) is FrontierChanged:
                self.graph.mark(event.robot, len(event.points) > 0)
            sink(event)
        return emit

    def _frontier_left(self) -> int:
        return int(sum(r.frontier.sum() for r in self.placed.all()))

    def _ping_total(self) -> int:
        return sum(self.pings.values())

    def _status(self) -> str:
        if self.hit_time_limit:
            return "time_limit"
        if self._frontier_left() == 0:
            return "complete"
        if all(s.empty for s in self.ships):
            return "out_of_robots"
        return "stalled"

    def _record(self, status: str) -> Deployment:
        return deployment_of(self.scene, self.robots, self.ships, self.graph.edges(), self.pings,
                             status=status, mission_time_s=self.t_last_arrival, steps=self.steps,
                             frontier_left=self._frontier_left(), reports_lost=self.reports_lost,
                             fixes=self.fixes)


def run(scene: Scene, on_event: Callable[[Event], None] | None = None) -> Deployment:
    """Run Algorithm 1 on ``scene``; every event goes to ``on_event``. Same scene and seed,
    same record."""
    return Engine(scene, on_event).run()
