"""Algorithm 1 (Kim 2021) for S ships at once, as an event loop in simulated time.

Read top to bottom:

1. Every ship drops its first robot n_1^s, which stays at the ship, is localized by the ship's
   GPS, runs its sonar and generates frontierPoints (lines 1-5).
2. Whenever a ship is ready, a directed breadth-first search over the traversable graph from
   n_1^s finds the nearest robot m with an open frontierPoint; the policy picks one, the ship
   drops its next robot, which travels the search path and then to the target (lines 8-12).
   The target lies ``margin`` inside m's Boundary^dc, so placement noise does not break m's
   edge to it. A target claimed by a moving robot is not handed out again: frontierPoints
   inside the claimed sphere are reserved until the robot arrives.
3. On arrival (lines 13-16) the robot settles with placement noise, is localized from m through
   USBL (Theorem 2), runs its sonar, exchanges positions and ranges with its neighbours
   (5|N(n)| pings), deletes their frontierPoints inside its sphere and broadcasts (|V(I^s)|
   pings), adds its directed edges, and reports to its ship over the graph (one ping a hop).
   The ship is ready again after the report's delay.
4. A ship stops when it is empty or finds no frontierPoint while nothing else can change the
   network (line 19). Then robots may break (Section 3.2): their neighbours regenerate
   frontierPoints and the ships send replacements through the same loop.

The engine touches the world only through :class:`~uwcover.sim.sensors.Sensors` and emits
:mod:`uwcover.events` to one callback; it never logs or plots.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from uwcover.algorithm.blueprint import Blueprint, blueprint
from uwcover.algorithm.coverage import LatticeCoverage, wall_hardness
from uwcover.algorithm.directions import directions, wall_directions
from uwcover.algorithm.faults import choose_broken
from uwcover.algorithm.frontier import (choose, frontier_held, frontier_mask, interior_targets,
                                        new_volume_score, outside_spheres, unit_ball_samples)
from uwcover.algorithm.graph import TraversableGraph
from uwcover.algorithm.localize import chain
from uwcover.algorithm.spatial import HashGrid
from uwcover.algorithm.motion import trajectory
from uwcover.deployment import Deployment
from uwcover.events import (Arrived, Broken, Dropped, EdgeAdded, Event, Finished, FrontierChanged,
                            GraphsMerged, Planned, Replaced, Step, TargetChosen)
from uwcover.scene import Scene
from uwcover.sim.repairs import RepairQueue
from uwcover.sim.schedule import ARRIVE, BREAK, READY, STEP, Schedule
from uwcover.sim.sensors import Sensors
from uwcover.sim.state import FixLog, Robot, Ship, deployment_of
from uwcover.tol import TOL, nearest, score_key

if TYPE_CHECKING:  # for the annotations only
    from uwcover.algorithm.repair import Water


# volume_greedy's three constants were chosen on paper-open, seeds 0-15 (robots placed until
# no frontierPoint is left), then checked on seeds 0-99; the README gives the figures.
#: How much more a cell near the walls counts: ``wall_hardness ** HARDNESS_POWER``.
HARDNESS_POWER = 1.0
#: The gain counts uncovered cells within this share of the new robot's range: an inner ball
#: (0.5 measured best of 0-0.6) makes spheres overlap and leaves fewer slivers for the end.
GAIN_CORE = 0.5
#: Below this share of its ball left to gain, a candidate is after slivers.
TAIL_SHARE = 0.05
RELINK_ROUNDS = 3  # re-link attempts after failures; each one that adds no link ends the tries
FIT_TRIES = 32  # repair points given up in a row (no body fits at their target) before a ship waits


class Body:
    """The robot's body against the world, in the engine's own geometry (not the verifier's):
    a ball of ``sensing.body_radius`` [m] that keeps that clearance from rock. A place it does
    not fit is no place to send a robot: in water thinner than the body (rock within the
    radius) the verifier finds no robot position. The sea surface is left out of the test
    (``surface=False``, the default): in open water a target near the surface lies in a robot
    position all the same (the verifier's positions have samples below it), so the paper's
    run is left as it was where no rock is near."""

    #: Steps [m] along a segment when a target is pulled back to where the body fits.
    STEP = 0.25

    def __init__(self, scene: Scene):
        self.radius = float(getattr(scene.sensing, "body_radius", 0.0))
        self._origin = np.array(scene.workspace.min, dtype=float)
        self._rs = None
        if self.radius > 0 and scene.obstacles:
            from uwcover.geometry.shapes import combined_mesh
            from uwcover.geometry.world import raycasting_scene

            mesh = combined_mesh(scene)
            if len(mesh.faces):
                self._rs = raycasting_scene(mesh.vertices, mesh.faces, self._origin)

    def clearance(self, points: np.ndarray, surface: bool = False) -> np.ndarray:
        """Distance to rock and (with ``surface``) depth below the surface, the smaller:
        ``(n, 3)`` [m] -> ``(n,)`` [m] (float32 distances; ``inf`` with no rock and no
        surface)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        out = points[:, 2].copy() if surface else np.full(len(points), np.inf)
        if self._rs is not None and len(points):
            from uwcover.geometry._open3d import o3d

            q = o3d.core.Tensor(np.ascontiguousarray((points - self._origin).astype(np.float32)))
            out = np.minimum(out, self._rs.compute_distance(q).numpy().astype(float))
        return out

    def fits(self, points: np.ndarray, surface: bool = False) -> np.ndarray:
        """Whether the body fits at each point: ``(n, 3)`` [m] -> ``(n,) bool``."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if self.radius <= 0 or (not surface and self._rs is None):
            return np.ones(len(points), dtype=bool)
        return self.clearance(points, surface) >= self.radius

    def pull_back(self, start: np.ndarray, target: np.ndarray, surface: bool = False) -> np.ndarray:
        """``target`` when the body fits there, else the point nearest it on the segment back
        to ``start`` where it does, in steps of :attr:`STEP` (``start`` itself when none)."""
        if self.radius <= 0 or self.fits(target[None], surface)[0]:
            return target
        gap = np.asarray(target, dtype=float) - start
        n = int(np.ceil(np.linalg.norm(gap) / self.STEP))
        if n < 1:
            return target
        pts = target - gap * (np.arange(1, n + 1) / n)[:, None]
        ok = np.flatnonzero(self.fits(pts, surface))
        return pts[ok[0]] if len(ok) else np.asarray(start, dtype=float).copy()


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
        if sensors is None:
            from uwcover.geometry.world import World

            sensors = Sensors(World(scene), scene.noise, np.random.default_rng(scene.seed))
        self.sensors = sensors
        self.rng = sensors.rng  # one generator per run: the sensors' noise and the policies
        self.dirs = directions(scene.sensing)
        self.lo = np.array(scene.workspace.min, dtype=float)
        self.hi = np.array(scene.workspace.max, dtype=float)
        self.policy = scene.policy.frontier
        self.margin = scene.policy.margin
        self.body = Body(scene)
        self.graph = TraversableGraph()
        self.robots: list[Robot] = []
        self.ships: list[Ship] = []
        for s, ship in enumerate(scene.ships):
            ids = []
            for i, spec in enumerate(ship.robots, start=1):
                ids.append(len(self.robots))
                self.robots.append(Robot(len(self.robots), s, i, spec.r_dc, spec.speed))
            self.ships.append(Ship(s, ship.name, np.array(ship.position, dtype=float), ids))
        # Placed robots by true and by localized position: who can be near whom.
        cell = max((r.r_dc for r in self.robots), default=1.0)
        self._at, self._at_est = HashGrid(cell, len(self.robots)), HashGrid(cell, len(self.robots))
        self.claims: dict[int, tuple[np.ndarray, float]] = {}  # moving robot -> (target_est, r)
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
        self._hardness = None
        self.blueprint: Blueprint | None = None
        self._planned_told = False  # the Planned event goes out once, before the first drop
        if self.policy == "blueprint":  # its fallback is volume_greedy
            self.blueprint = blueprint_of(scene)
        if self.policy in ("volume_greedy", "blueprint"):
            typical = float(np.median([r.r_dc for r in self.robots])) if self.robots else 1.0
            self._hardness = wall_hardness(self.coverage.axes, self.lo, self.hi, typical) ** HARDNESS_POWER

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
        """Process the next event. ``False`` once nothing is left that could change the run."""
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
        if self.faults_due and not self.hit_time_limit:
            self.faults_due = False
            self.schedule.push(self.t, BREAK, 0)
            return True
        if self.relinks_left and not self.hit_time_limit:
            orphans = self._orphans()
            if orphans:
                # Theorem 3 needs every robot reachable from a first robot; a robot whose only
                # in-links came from broken ones is cut off. A new robot sent to cover it
                # stops within its range and links to it (the repair targets' rule).
                self.relinks_left -= 1
                self.repairs.extend(np.array([self.robots[i].est for i in orphans]))
                self._wake_all()
                return True
        return False

    def _orphans(self) -> list[int]:
        """Placed robots no first robot reaches by directed edges."""
        reached = set()
        for ship in self.ships:
            if ship.root is not None and self.robots[ship.root].status == "placed":
                reached.update(node for node, _, _ in self.graph.search(ship.root))
        return [r.id for r in self._placed() if r.id not in reached]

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

    def _finish(self) -> Deployment:
        status = self._status()
        self.emit(Finished(self.t, status, self._frontier_left(),
                           {"pings": self._ping_total(), "steps": self.steps,
                            "repair_round": self.repairs.rounds, "repair_unserved": self.repairs.unserved}))
        return self._record(status)

    # ---- lines 8-12: choose a target, drop, travel -----------------------------------------

    def _ready(self, ship: Ship) -> None:
        if ship.done or ship.moving is not None:  # woken twice at one instant, or still busy
            return
        ship.waiting = False
        if ship.empty:
            ship.done = True
            return
        if ship.root is None:
            self._drop_root(ship)
            return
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
            k = int(np.argmin(np.linalg.norm(m.pos + m.r_dc * m.dirs - found[3], axis=1)))
            m.frontier[k] = False
            self.emit(FrontierChanged(self.t, m.id, m.est + m.r_dc * m.dirs[m.frontier]))
            found = self._find_target(ship)
        repairing = found is None
        if repairing:
            found = self._find_fitting_repair(ship)
        if found is None:
            # Line 19, with several ships: a robot still moving or a ship still deciding may
            # open new frontierPoints, so wait for the next arrival before giving up.
            ship.waiting = True
            return
        host, path, offset, frontier_point = found
        robot = self._drop(ship)
        m = self.robots[host]
        robot.host, robot.hops = host, len(path)
        # The target passed the workspace test in localized coordinates; in truth it may lie
        # a localization error outside the box, where the robot stops.
        robot.target = self.sensors.geofence(m.pos, m.pos + offset)
        if repairing:   # a repair target may hug rock: back to where a body fits
            robot.target = self.body.pull_back(m.pos, robot.target)
        robot.target_est = m.est + (robot.target - m.pos)
        # path[0] is n_1^s, which sits at the drop point.
        robot.path = [self.robots[p].pos.copy() for p in path] + [robot.target]
        robot.traj = trajectory(np.array(robot.path), robot.speed, self.scene.dt)
        robot.status = "moving"
        ship.moving = robot.id
        robot.replaces = self._replaces(frontier_point)
        self.claims[robot.id] = (robot.target_est, robot.r_dc)
        self.emit(TargetChosen(self.t, robot.id, host, robot.target.copy(), np.array(robot.path)))
        start = self.t + self.scene.delays.path_search_s
        if len(robot.traj):
            self.schedule.push(start + self.scene.dt, STEP, self._step_key(robot.id, 0))
        else:
            self.schedule.push(start, ARRIVE, robot.id)

    def _step_key(self, robot: int, k: int) -> int:
        # Steps carry (robot, step index) in one int so the heap holds plain tuples.
        return k * len(self.robots) + robot

    def _step(self, key: int) -> None:
        k, rid = divmod(key, len(self.robots))
        robot = self.robots[rid]
        self.steps += 1
        robot.pos = robot.traj[k].copy()
        self.emit(Step(self.t, rid, robot.pos.copy()))
        if k + 1 < len(robot.traj):
            self.schedule.push(self.t + self.scene.dt, STEP, self._step_key(rid, k + 1))
        else:
            self.schedule.push(self.t, ARRIVE, rid)

    def _find_target(self, ship: Ship) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """Directed BFS from n_1^s to the nearest robot with an unclaimed frontierPoint;
        returns (host, path root..host, target relative to the host, the frontierPoint) or
        None."""
        r_new = self.robots[ship.robots[ship.dropped]].r_dc
        claims = _claim_arrays(self.claims)
        if not self._any_open(ship.root, claims):
            return None
        if self.policy == "volume_greedy":
            return self._find_target_greedy(ship, r_new, claims)
        if self.policy == "blueprint":
            return self._find_site(ship, r_new, claims) or self._find_target_greedy(ship, r_new, claims)
        for node, _, path in self.graph.iter_search(ship.root):
            if node not in self.graph.marked:  # no open frontierPoint
                continue
            m = self.robots[node]
            ks, _ = self._open_frontier(m, claims)
            if len(ks) == 0:
                continue
            targets = m.est + (m.r_dc - self.margin) * m.dirs[ks]
            scores = None
            if self.policy == "max_new_volume":
                near = [r for r in self._placed_near(m.est, m.r_dc + r_new, estimate=True) if
                        np.linalg.norm(r.est - m.est) < m.r_dc + r_new + r.r_dc]
                scores = new_volume_score(targets, r_new, np.array([r.est for r in near]).reshape(-1, 3),
                                          np.array([r.r_dc for r in near]), self.lo, self.hi, self._samples)
            k = int(ks[choose(self.policy, targets, rng=self.rng, ship=ship.position, scores=scores)])
            return node, path, (m.r_dc - self.margin) * m.dirs[k], m.pos + m.r_dc * m.dirs[k]
        return None

    def _open_frontier(self, m: Robot, claims) -> tuple[np.ndarray, np.ndarray]:
        """``m``'s open frontierPoints no moving robot claims: their direction indices and
        where the network knows them to be, ``(k,) int`` and ``(k, 3) float`` [m]."""
        ks = np.flatnonzero(m.frontier)
        fp_est = m.est + m.r_dc * m.dirs[ks]
        for target_est, r in _claims_near(claims, m.est, m.r_dc):
            keep = np.einsum("ij,ij->i", fp_est - target_est, fp_est - target_est) >= r * r
            ks, fp_est = ks[keep], fp_est[keep]
        return ks, fp_est

    def _find_target_greedy(self, ship: Ship, r_new: float, claims
                            ) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """``volume_greedy``, beyond the paper. Over every robot the directed search from n_1^s
        reaches that still has an open frontierPoint, candidate targets lie anywhere inside
        its reach (r_dc - margin) along its clear sonar rays
        (:func:`~uwcover.algorithm.frontier.interior_targets`), and the paper's own targets
        too. A candidate must hold an open frontierPoint of the network (so the run moves on).
        The winner covers the most of what the network does not yet cover: uncovered cells of
        the coverage estimate's lattice within ``GAIN_CORE`` of its range (an inner ball, so
        spheres overlap rather than touch), each weighted by how hard it is to reach
        (:func:`~uwcover.algorithm.coverage.wall_hardness`: cells near walls, edges and
        corners count more, so they are not left as slivers for the end), robots on their way
        counted as covering. Once no candidate gains ``TAIL_SHARE`` of its ball, what is left
        are slivers the lattice does not see: the candidate holding the most open
        frontierPoints wins. Ties go to the nearer host in search order. Knowledge stays
        local: the rays are the host's own sonar, the lattice is the localized spheres, and
        obstacles are unknown until a robot's sonar meets them."""
        hosts = []
        for node, _, path in self.graph.iter_search(ship.root):
            if node in self.graph.marked:
                ks, fp_est = self._open_frontier(self.robots[node], claims)
                if len(ks):
                    hosts.append((self.robots[node], path, ks))
        if not hosts:
            return None
        # Every open frontierPoint, wherever it is: a candidate may hold other robots' too.
        points = np.vstack([self._open_frontier(m, claims)[1] for m, _, _ in hosts])
        inset = TOL.wall_inset + self.margin  # inner points keep the margin off the walls
        best, best_key = None, None
        for m, path, ks in hosts:
            reach = m.r_dc - self.margin
            inner = interior_targets(m.est, reach, m.dirs, m.free)
            inner = inner[np.all((inner >= self.lo + inset) & (inner <= self.hi - inset), axis=1)]
            targets = np.vstack([inner, m.est + reach * m.dirs[ks]])
            held = frontier_held(targets, r_new - self.margin, points)
            if not held.any():
                continue
            targets, held = targets[held > 0], held[held > 0]
            share = self.coverage.uncovered_in_balls(targets, r_new, self._samples, claims[1], claims[2])
            gain = score_key(self.coverage.uncovered_in_balls(targets, r_new * GAIN_CORE, self._samples, claims[1],
                                                              claims[2], weights=self._hardness))
            tail = share.max() < TAIL_SHARE * len(self._samples)
            first, second = (held, gain) if tail else (gain, held)
            k = int(np.lexsort((-second, -first))[0])
            key = (not tail, float(first[k]), float(second[k]))
            if best_key is None or key > best_key:
                best, best_key = (m, path, targets[k]), key
        if best is None:
            return None
        m, path, target = best
        # The frontierPoint it answers (for Replaced): the nearest one it holds, in truth.
        fp = points[nearest(np.linalg.norm(points - target, axis=1))]
        return m.id, path, target - m.est, fp + (m.pos - m.est)

    def _find_site(self, ship: Ship, r_new: float, claims
                   ) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """``blueprint``, beyond the paper: the ship's next robot goes to its site in the plan
        (:mod:`uwcover.algorithm.blueprint`), hosted by the first robot the directed search
        from n_1^s reaches that has the site within its reach (r_dc - margin, in localized
        coordinates), sees it along a clear sonar ray, and the site still has water the
        network does not cover within the new robot's range. None (and ``volume_greedy``
        decides) when the plan has no site for this robot or none of that holds: an obstacle
        the plan knew nothing of, or a site the network already covers."""
        if self.blueprint is None:
            return None
        site = self.blueprint.site_of(ship.idx, ship.dropped)
        if site is None:
            return None
        inset = TOL.wall_inset + self.margin
        site = np.clip(site, self.lo + inset, self.hi - inset)
        if self.coverage.uncovered_in_balls(site[None], r_new - self.margin, self._samples,
                                            claims[1], claims[2])[0] == 0:
            return None
        for node, _, path in self.graph.iter_search(ship.root):
            m = self.robots[node]
            offset = site - m.est
            if np.linalg.norm(offset) > m.r_dc - self.margin:
                continue
            if not self.sensors.line_of_sight(m.pos[None], (m.pos + offset)[None])[0]:
                continue
            # The frontierPoint it answers (for Replaced): the nearest open one, in truth.
            hosts = [self.robots[n] for n in sorted(self.graph.marked)]
            points = [(h, self._open_frontier(h, claims)[1]) for h in hosts]
            points = [(h, p) for h, p in points if len(p)]
            if not points:
                return None
            fps = np.vstack([p + (h.pos - h.est) for h, p in points])
            fp = fps[nearest(np.linalg.norm(fps - (m.pos + offset), axis=1))]
            return m.id, path, offset, fp
        return None

    def _find_repair(self, ship: Ship) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """A pending repair point and how to reach it (:class:`~uwcover.sim.repairs.RepairQueue`)."""
        if not self.repairs:
            return None
        reach = self.graph.search(ship.root)
        self.repairs.fits = self.body.fits if self.body.radius > 0 else None
        return self.repairs.find(self.robots[ship.robots[ship.dropped]].r_dc,
                                 [self.robots[node] for node, _, _ in reach], [p for _, _, p in reach],
                                 list(self.claims.values()), self.dirs, self.sensors.line_of_sight,
                                 self.lo, self.hi, self.margin)

    def _find_fitting_repair(self, ship: Ship) -> tuple[int, list[int], np.ndarray, np.ndarray] | None:
        """:meth:`_find_repair`, kept where a robot's body fits: a point whose target (in
        truth) lies closer to rock than the body's radius, so that the robot
        would stop more than a step short of it, is dropped as unserved and the next asked.
        (Sent anyway, the robot would stop short, leave the point pending, and the next robot
        would be sent to the same place: a fleet spent on one spot.) After :data:`FIT_TRIES`
        points given up in a row the ship sends nothing this time (each ask costs a search)."""
        for _ in range(FIT_TRIES):
            found = self._find_repair(ship)
            if found is None or self.body.radius <= 0:
                return found
            host, _, offset, point = found
            m = self.robots[host]
            target = self.sensors.geofence(m.pos, m.pos + offset)
            if np.linalg.norm(self.body.pull_back(m.pos, target) - target) <= Body.STEP:
                return found
            self.repairs.drop(point, m.est + offset)
        return None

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
            self._correct(robot, host)
        rel, slant, elevation = self.sensors.usbl_fix(robot.pos, host.pos)
        self.fixes.add(host.id, robot.id, rel, slant, elevation)
        robot.est = chain(host.est, rel)
        del self.claims[robot.id]
        self.repairs.served_by(robot.est, robot.pos, robot.r_dc, self.sensors.line_of_sight)
        delay = self._settle(robot)
        ship = self.ships[robot.ship]
        ship.moving = None
        self.schedule.push(self.t + delay, READY, ship.idx)
        for other in self.ships:  # an arrival may open frontierPoints for a waiting ship
            if other.waiting:
                self.schedule.push(self.t, READY, other.idx)

    def _correct(self, robot: Robot, host: Robot) -> None:
        """Placement noise may leave the robot beyond its host's range, or behind an obstacle
        from it, so the host's edge to it fails. The robot measures its range to the host
        (USBL) and hears whether the host's ping came through: out of range, it moves back
        toward the host until it measures a range ``guard`` inside; out of sight, it returns
        to the target it aimed at (on the host's clear sonar ray)."""
        measured = self.sensors.usbl(robot.pos, host.pos)[1]
        guard = 3.0 * self.scene.noise.range_sigma + TOL.link
        if not self.sensors.line_of_sight(host.pos[None], robot.pos[None])[0]:
            robot.pos = robot.target.copy()
        elif measured > host.r_dc - guard:
            back = host.pos - robot.pos
            robot.pos = robot.pos + back * min(1.0, (measured - (host.r_dc - guard)) / np.linalg.norm(back))

    def _settle(self, robot: Robot) -> float:
        """Sense, link, update frontiers, count pings; return the report delay [s]."""
        robot.status = "placed"
        self._index(robot)
        robot.t_arrive = self.t
        self.t_last_arrival = max(self.t_last_arrival, self.t)
        robot.dirs = self._probe_directions(robot)
        robot.free = self.sensors.sonar(robot.pos, robot.dirs, robot.r_dc)
        near, out_ok, in_ok = self._links(robot)
        linked = out_ok | in_ok
        ranges = np.zeros(len(near))
        for j in np.flatnonzero(linked):  # A1, A2: 5 pings per linked neighbour (Section 2.4)
            rel_j, ranges[j], elevation = self.sensors.usbl_fix(near[j].pos, robot.pos)
            self.fixes.add(robot.id, near[j].id, rel_j, ranges[j], elevation)
        self.pings["neighbor"] += 5 * int(linked.sum())
        self._add_edges(robot, near, out_ok, in_ok, ranges)
        nbs, rel = self._known_neighbours(robot, near, linked)
        boundary = robot.r_dc * robot.dirs
        # A frontierPoint is open only where the body fits at its target (r_dc - margin along
        # the ray, in truth) clear of rock: water thinner than a robot is no place to send one.
        room = self._in_box(robot.est + boundary)
        if self.body.radius > 0 and room.any():
            room[room] = self.body.fits(robot.pos + (robot.r_dc - self.margin) * robot.dirs[room])
        robot.frontier = frontier_mask(robot.free, boundary, room,
                                       rel, np.array([nb.r_dc for nb in nbs]))
        self.emit(FrontierChanged(self.t, robot.id, robot.est + boundary[robot.frontier]))
        for nb, rel_nb in zip(nbs, rel):  # deletion, in robot's frame
            ks = np.flatnonzero(nb.frontier)
            if len(ks) == 0:
                continue
            inside = ~outside_spheres(rel_nb + nb.r_dc * nb.dirs[ks], np.zeros((1, 3)),
                                      np.array([robot.r_dc]))
            if inside.any():
                nb.frontier[ks[inside]] = False
                self.emit(FrontierChanged(self.t, nb.id, nb.est + nb.r_dc * nb.dirs[nb.frontier]))
        ship = self.ships[robot.ship]
        self.pings["broadcast"] += self.graph.component_size(robot.id)
        hops = self.graph.hops(robot.id, ship.root) if robot.id != ship.root else 0
        self.coverage.add(robot.est, robot.r_dc)
        self.emit(Arrived(self.t, robot.id, robot.pos.copy(), robot.est.copy(), robot.hops,
                          self._ping_total() + (hops or 0), self._placed_count(),
                          self.coverage.fraction()))
        if robot.replaces is not None:
            self.emit(Replaced(self.t, robot.replaces, robot.id))
        if hops is None:  # line 16 needs a directed route back; the ship times out instead
            self.reports_lost += 1
            return self.scene.delays.ack_timeout_s
        self.pings["report"] += hops
        return hops * self.scene.delays.per_hop_s

    def _links(self, robot: Robot) -> tuple[list[Robot], np.ndarray, np.ndarray]:
        """Placed robots whose Sphere^dc overlaps ``robot``'s, and whether each link exists:
        ``out_ok[j]`` robot -> near[j], ``in_ok[j]`` near[j] -> robot. A link i -> j needs
        ||n_i - n_j|| <= r_i and a clear segment (assumption A1; the verifier's rule too).
        Who hears whom is physics, so true positions decide."""
        near = [r for r in self._placed_near(robot.pos, robot.r_dc) if r.id != robot.id and
                np.linalg.norm(r.pos - robot.pos) < r.r_dc + robot.r_dc]
        if not near:
            return near, np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
        pos = np.array([nb.pos for nb in near])
        dist = np.linalg.norm(pos - robot.pos, axis=1)
        clear = self.sensors.line_of_sight(np.broadcast_to(robot.pos, pos.shape), pos)
        radii = np.array([nb.r_dc for nb in near])
        return near, clear & (dist <= robot.r_dc), clear & (dist <= radii)

    def _known_neighbours(self, robot: Robot, near: list[Robot], linked: np.ndarray
                          ) -> tuple[list[Robot], np.ndarray]:
        """Where ``robot`` knows the overlapping robots to be, in its own frame: linked ones
        from its USBL fix (drawn here; assumption A1 needs a link), the others from their
        localized positions, which every robot's arrival broadcast and the ships relay (the
        ships talk over radio at the surface). -> (robots, ``(k, 3)`` relative positions [m])."""
        rel = []
        for nb, link in zip(near, linked):
            if link:
                fix, slant, elevation = self.sensors.usbl_fix(nb.pos, robot.pos)
                self.fixes.add(robot.id, nb.id, fix, slant, elevation)
                rel.append(fix)
            else:
                rel.append(nb.est - robot.est)
        return list(near), np.array(rel, dtype=float).reshape(-1, 3)

    def _add_edges(self, robot: Robot, near: list[Robot], out_ok: np.ndarray, in_ok: np.ndarray,
                   ranges: np.ndarray) -> None:
        """Directed edges of I, weighted by the measured range [m]."""
        self.graph.add_node(robot.id)
        if not (out_ok.any() or in_ok.any()):
            return
        before = self._ship_groups() if self._may_merge(robot, near, out_ok | in_ok) else None
        for nb, rng, out, inc in zip(near, ranges, out_ok, in_ok):
            if out:
                self.graph.add_edge(robot.id, nb.id, float(rng))
                self.emit(EdgeAdded(self.t, robot.id, nb.id, float(rng)))
            if inc:
                self.graph.add_edge(nb.id, robot.id, float(rng))
                self.emit(EdgeAdded(self.t, nb.id, robot.id, float(rng)))
        if before is None:
            return
        group = frozenset(s.idx for s in self.ships
                          if s.root is not None and self.graph.connected(s.root, robot.id))
        if len(group) > 1 and group not in before:
            self.emit(GraphsMerged(self.t, tuple(sorted(group))))

    def _may_merge(self, robot: Robot, near: list[Robot], linked: np.ndarray) -> bool:
        """Whether ``robot``'s new links can join two ships' graphs. A robot that is no
        ship's first robot and links into one component only joins that component's group,
        which is a group already."""
        if self.ships[robot.ship].root == robot.id:
            return True
        return len({self.graph.component_id(near[j].id) for j in np.flatnonzero(linked)}) > 1

    def _ship_groups(self) -> set[frozenset[int]]:
        by_component: dict[int, set[int]] = {}
        for s in self.ships:
            if s.root is not None and s.root in self.graph.succ:
                by_component.setdefault(self.graph.component_id(s.root), set()).add(s.idx)
        return {frozenset(g) for g in by_component.values()}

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
        for robot in self._placed_near_any(broken):
            if not any(np.linalg.norm(robot.pos - b.pos) < robot.r_dc + b.r_dc for b in broken):
                continue
            near, out_ok, in_ok = self._links(robot)
            self.pings["repair"] += 5 * int((out_ok | in_ok).sum())
            neighbors, rel = self._known_neighbours(robot, near, out_ok | in_ok)
            boundary = robot.r_dc * robot.dirs
            robot.frontier = frontier_mask(robot.free, boundary,
                                           self._in_box(robot.est + boundary), rel,
                                           np.array([nb.r_dc for nb in neighbors]))
            self.emit(FrontierChanged(self.t, robot.id, robot.est + boundary[robot.frontier]))

    def _replaces(self, frontier_point: np.ndarray) -> int | None:
        """The open broken robot whose sphere held this frontierPoint, if any."""
        for rid in self.broken_open:
            b = self.robots[rid]
            if np.linalg.norm(frontier_point - b.pos) < b.r_dc:
                self.broken_open.remove(rid)
                return rid
        return None

    # ---- bookkeeping -----------------------------------------------------------------------

    def _in_box(self, points: np.ndarray) -> np.ndarray:
        """Whether points lie in the known workspace box (the robots know it; not obstacles),
        walls included up to rounding (the wall probes lie exactly on them)."""
        slack = TOL.boundary * float(np.max(self.hi - self.lo))
        return np.all((points >= self.lo - slack) & (points <= self.hi + slack), axis=-1)

    def _probe_directions(self, robot: Robot) -> np.ndarray:
        """The scene's Q directions, plus those toward where the robot's Boundary^dc meets the
        walls it knows (:func:`~uwcover.algorithm.directions.wall_directions`), about as far
        apart as the Q boundary points."""
        if not self.scene.sensing.wall_probes:
            return self.dirs
        spacing = robot.r_dc * float(np.sqrt(4 * np.pi / len(self.dirs)))
        extra = wall_directions(robot.est, robot.r_dc, self.lo, self.hi, spacing)
        return np.vstack([self.dirs, extra]) if len(extra) else self.dirs

    def _placed(self) -> list[Robot]:
        return [self.robots[i] for i in self._at.keys()]

    def _placed_ids(self) -> list[int]:
        return self._at.keys()

    def _placed_count(self) -> int:
        return len(self._at)

    def _index(self, robot: Robot) -> None:
        """A robot is placed: keep it in the grids :meth:`_placed_near` asks."""
        self._at.insert(robot.id, robot.pos, robot.r_dc)
        self._at_est.insert(robot.id, robot.est, robot.r_dc)

    def _unindex(self, rid: int) -> None:
        self._at.remove(rid)
        self._at_est.remove(rid)
        self.graph.mark(rid, False)

    def _watch(self, sink: Callable[[Event], None]) -> Callable[[Event], None]:
        """``sink``, marking in the graph the robots with an open frontierPoint, from the
        FrontierChanged event every change of a frontier emits."""
        def emit(event: Event) -> None:
            if type(event) is FrontierChanged:
                self.graph.mark(event.robot, len(event.points) > 0)
            sink(event)
        return emit

    def _any_open(self, root: int, claims) -> bool:
        """Whether some robot the directed search from ``root`` reaches has an open
        frontierPoint no moving robot claims: without one, the search finds none."""
        for rid in self.graph.marked_reachable(root):
            m = self.robots[rid]
            fp_est = m.est + m.r_dc * m.dirs[m.frontier]
            keep = np.ones(len(fp_est), dtype=bool)
            for target_est, r in _claims_near(claims, m.est, m.r_dc):
                keep &= np.einsum("ij,ij->i", fp_est - target_est, fp_est - target_est) >= r * r
            if keep.any():
                return True
        return False

    def _placed_near(self, point: np.ndarray, reach: float, *, estimate: bool = False) -> list[Robot]:
        """Placed robots, in id order, whose Sphere^dc may reach within ``reach`` [m] of
        ``point`` (true positions, or localized ones with ``estimate``): a superset of those
        with ``|p - point| < r_dc + reach``, for the caller's exact test."""
        grid = self._at_est if estimate else self._at
        return [self.robots[i] for i in grid.near(point, reach)]

    def _placed_near_any(self, robots: list[Robot]) -> list[Robot]:
        """Placed robots, in id order, whose Sphere^dc may overlap any of ``robots``'."""
        ids = set()
        for b in robots:
            ids.update(self._at.near(b.pos, b.r_dc))
        return [self.robots[i] for i in sorted(ids)]

    def _frontier_left(self) -> int:
        return int(sum(r.frontier.sum() for r in self._placed()))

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


def _claim_arrays(claims: dict[int, tuple[np.ndarray, float]]) -> tuple[list, np.ndarray, np.ndarray]:
    """The claims ``(target_est, r)`` of moving robots, in order, with their centres and radii
    as arrays for :func:`_claims_near`."""
    values = list(claims.values())
    return (values, np.array([t for t, _ in values], dtype=float).reshape(-1, 3),
            np.array([r for _, r in values], dtype=float))


def _claims_near(claims: tuple[list, np.ndarray, np.ndarray], center: np.ndarray, r_dc: float) -> list:
    """The claims whose sphere may hold a point of the Boundary^dc of radius ``r_dc`` [m]
    around ``center``; the others keep every such point (the caller's test, skipped)."""
    values, centres, radii = claims
    if not values:
        return values
    d = centres - center
    near = np.sqrt(np.einsum("ij,ij->i", d, d)) < radii + r_dc + 1e-6 * (1.0 + r_dc)
    return [values[k] for k in np.flatnonzero(near)]


def run(scene: Scene, on_event: Callable[[Event], None] | None = None) -> Deployment:
    """Run Algorithm 1 on ``scene``; every event goes to ``on_event``. Same scene and seed,
    same record."""
    return Engine(scene, on_event).run()


_BLUEPRINTS: dict[tuple, Blueprint | None] = {}


def blueprint_of(scene: Scene) -> Blueprint | None:
    """The ``blueprint`` policy's plan for ``scene``: a function of the box, the ships'
    positions, their robots' ranges in drop order and the margin alone (not of the seed or
    the obstacles), so it is made once per process for every seed of a study."""
    radii = [[spec.r_dc for spec in ship.robots] for ship in scene.ships]
    key = (tuple(scene.workspace.min), tuple(scene.workspace.max),
           tuple(tuple(ship.position) for ship in scene.ships), tuple(map(tuple, radii)),
           float(scene.policy.margin))
    if key not in _BLUEPRINTS:
        _BLUEPRINTS[key] = blueprint(scene.workspace.min, scene.workspace.max,
                                     [ship.position for ship in scene.ships], radii, scene.policy.margin)
    return _BLUEPRINTS[key]
