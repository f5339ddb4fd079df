"""What the engine knows about each robot and ship during a run, and the record it becomes.

The engine's own state; nothing outside :mod:`uwcover.sim` reads it. At the end of a run it is
turned into the public :class:`~uwcover.deployment.Deployment` record by :func:`deployment_of`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uwcover._version import __version__
from uwcover.algorithm.acoustics import capped_link_range
from uwcover.algorithm.energy import left_j, pings_j, transit_j
from uwcover.algorithm.localize import cooperative
from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.scene import Scene
from uwcover.scene.model import RobotSpec


@dataclass
class Robot:
    id: int
    ship: int
    index: int
    r_dc: float
    speed: float
    status: str = "in_ship"           # in_ship, moving, placed, broken
    pos: np.ndarray | None = None     # true [m]
    est: np.ndarray | None = None     # localized [m]
    target: np.ndarray | None = None  # true target the robot steers to [m]
    target_est: np.ndarray | None = None
    path: list[np.ndarray] = field(default_factory=list)
    traj: np.ndarray | None = None
    t_drop: float | None = None
    t_arrive: float | None = None
    host: int | None = None
    hops: int | None = None
    replaces: int | None = None
    dirs: np.ndarray | None = None      # (q, 3) its sonar directions
    free: np.ndarray | None = None      # (q,) freePoints
    frontier: np.ndarray | None = None  # (q,) open frontierPoints
    # The two ranges [m] (docs/physics.md): sensing r_d (coverage, sonar, frontierPoints) and
    # the link range r_c, capped where the scene's acoustic budget closes no farther. Both
    # r_dc in the paper's mode (0 given: r_dc).
    r_d: float = 0.0
    r_c: float = 0.0
    spec: RobotSpec | None = None
    used_j: float = 0.0        # energy used so far [J] (transit through the water, pings)
    water_m: float = 0.0       # its trip's distance through the water [m], paid on arrival

    def __post_init__(self) -> None:
        self.r_d = self.r_d or self.r_dc
        self.r_c = self.r_c or self.r_dc

    @property
    def reach(self) -> float:
        """How far from itself this robot, as a host, sends a new one [m]: within its sensing
        sphere (the target lies on its clear sonar ray) and its link range (its edge to the
        new robot, Theorem 1): min(r_d, r_c), r_dc in the paper's mode."""
        return min(self.r_d, self.r_c)

    @property
    def extent(self) -> float:
        """The farthest this robot senses or links [m]: max(r_d, r_c), for the spatial index."""
        return max(self.r_d, self.r_c)

    def pay_pings(self, pings: int) -> None:
        """Charge for ``pings`` it sends (a manifest ``ping_j``; a robot without a battery
        keeps no account)."""
        if self.spec is not None and self.spec.energy_j is not None:
            self.used_j += pings_j(pings, self.spec)

    def pay_transit(self) -> None:
        """Charge for its trip's ``water_m`` [m] through the water, paid on arrival."""
        if self.spec is not None and self.spec.energy_j is not None:
            self.used_j += transit_j(self.water_m, self.spec)


@dataclass
class Ship:
    idx: int
    name: str
    position: np.ndarray
    robots: list[int]
    dropped: int = 0
    root: int | None = None
    moving: int | None = None  # its robot under way: one at a time per ship
    done: bool = False
    waiting: bool = False
    passed: int = 0  # robots passed over in a row (no target they can pay for), kept aboard

    @property
    def empty(self) -> bool:
        return self.dropped >= len(self.robots)


def fleet(scene: Scene) -> tuple[list[Robot], list[Ship]]:
    """Every ship's robots, by id in ship order, still aboard, and the ships holding their ids.
    Links close within r_c and within the acoustic budget's range, taken at the shallowest
    depth a link may reach (absorption falls with depth, so it holds for all)."""
    robots: list[Robot] = []
    ships: list[Ship] = []
    shallowest = min([float(scene.workspace.min[2])] + [float(sh.position[2]) for sh in scene.ships])
    for s, ship in enumerate(scene.ships):
        ids = []
        for i, spec in enumerate(ship.robots, start=1):
            ids.append(len(robots))
            r_c = capped_link_range(spec.link_range, scene.acoustics, shallowest)
            robots.append(Robot(len(robots), s, i, spec.r_dc, spec.speed, r_d=spec.sensing_range, r_c=r_c,
                                spec=spec))
        ships.append(Ship(s, ship.name, np.array(ship.position, dtype=float), ids))
    return robots, ships


class FixLog:
    """Every USBL fix of a run as the sensors reported it (eqs. 5-9): robot ``observer``
    measured robot ``target`` at ``rel`` (eq. 9, ``(3,)`` [m]) with slant range ``slant`` [m]
    and, from a USBL that reports it, elevation angle ``elevation`` [rad] (else NaN).
    The engine keeps the fixes it draws anyway (arrival, neighbour exchange, ranges), so
    recording them changes no draw."""

    def __init__(self) -> None:
        self.observer: list[int] = []
        self.target: list[int] = []
        self.rel: list[np.ndarray] = []
        self.slant: list[float] = []
        self.elevation: list[float] = []

    def __len__(self) -> int:
        return len(self.observer)

    def add(self, observer: int, target: int, rel: np.ndarray, slant: float,
            elevation: float = np.nan) -> None:
        self.observer.append(int(observer))
        self.target.append(int(target))
        self.rel.append(np.array(rel, dtype=float))
        self.slant.append(float(slant))
        self.elevation.append(float(elevation))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``observer (k,) int``, ``target (k,) int``, ``rel (k, 3)`` [m], ``slant (k,)`` [m]."""
        return (np.array(self.observer, dtype=np.int64), np.array(self.target, dtype=np.int64),
                np.array(self.rel, dtype=float).reshape(-1, 3), np.array(self.slant, dtype=float))

    def elevations(self) -> np.ndarray:
        """``(k,) float`` [rad] elevation angle of each fix, NaN where the USBL gave none."""
        return np.array(self.elevation, dtype=float)


def estimates_of(scene: Scene, robots: list[Robot], ships: list[Ship], fixes: FixLog | None
                 ) -> list[dict[str, list[float]] | None]:
    """Each robot's position estimates by method, ``None`` for a robot never localized:

    - ``literal``: Algorithm 1 line 15 as written, the coordinates of its frontierPoint as the
      network knew them (its ``target_est``); a ship's first robot, the ship's GPS position.
    - ``chain``: Theorem 2, its host's estimate plus the USBL fix on arrival (what the engine
      navigates with).
    - ``cooperative``: least squares over every fix of the run, anchored at the first robots'
      GPS positions (:func:`~uwcover.algorithm.localize.cooperative`); absent for a robot no
      chain of fixes ties to a first robot.
    """
    located = [r for r in robots if r.est is not None]
    coop = np.full((len(robots), 3), np.nan)
    roots = [r.id for r in located if r.host is None]
    if fixes is not None and len(fixes) and roots:
        observer, target, rel, slant = fixes.arrays()
        init = np.array([r.est if r.est is not None else [np.nan] * 3 for r in robots], dtype=float)
        noise = scene.noise
        coop = cooperative(init, np.array(roots), np.array([ships[robots[i].ship].position for i in roots]),
                           observer, target, rel, slant, bearing_sigma=float(np.radians(noise.bearing_sigma_deg)),
                           range_sigma=noise.range_sigma, depth_sigma=noise.depth_sigma,
                           elevation=fixes.elevations(),
                           elevation_sigma=float(np.radians(noise.elevation_sigma_deg or 0.0)))
    elif roots:
        coop[roots] = [ships[robots[i].ship].position for i in roots]
    out: list[dict[str, list[float]] | None] = [None] * len(robots)
    for r in located:
        literal = ships[r.ship].position if r.host is None else r.target_est
        est = {"literal": _vec(literal), "chain": _vec(r.est)}
        if np.isfinite(coop[r.id]).all():
            est["cooperative"] = _vec(coop[r.id])
        out[r.id] = est
    return out


def _physics_fields(r: Robot) -> dict[str, float]:
    """The record's optional fields of robot ``r``, only those its scene sets: r_d and r_c
    (the manifest's, ``sensing.ranges = "separate"``; the acoustic cap is the scene's, which
    the verifier applies itself), energy used and left [J] (a manifest ``energy_j``)."""
    out: dict[str, float] = {}
    spec = r.spec
    if spec is None:
        return out
    if spec.r_d is not None and spec.r_c is not None:
        out["r_d"], out["r_c"] = float(spec.r_d), float(spec.r_c)
    if spec.energy_j is not None:
        out["energy_used_j"] = float(r.used_j)
        out["energy_left_j"] = float(left_j(spec, r.used_j))
    return out


def _vec(v: np.ndarray | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def status_of(hit_time_limit: bool, frontier_left: int, ships: list[Ship]) -> str:
    """How a run stands: ``time_limit``, ``complete`` (no open frontierPoint left),
    ``out_of_robots`` or ``stalled``."""
    if hit_time_limit:
        return "time_limit"
    if frontier_left == 0:
        return "complete"
    if all(s.empty for s in ships):
        return "out_of_robots"
    return "stalled"


def deployment_of(scene: Scene, robots: list[Robot], ships: list[Ship],
                  edges: list[tuple[int, int, float]], pings: dict[str, int], *, status: str,
                  mission_time_s: float, steps: int, frontier_left: int,
                  reports_lost: int, fixes: FixLog | None = None) -> Deployment:
    """The public record of a run's state; ``fixes`` feed the cooperative estimate."""
    estimates = estimates_of(scene, robots, ships, fixes)
    records = [RobotRecord(id=r.id, r_dc=r.r_dc, position=_vec(r.pos) if r.status != "in_ship" else None,
                           ship=r.ship, index=r.index, speed=r.speed, status=r.status,
                           estimate=_vec(r.est), target=_vec(r.target),
                           path=[_vec(p) for p in r.path], t_drop=r.t_drop, t_arrive=r.t_arrive,
                           host=r.host, hops=r.hops, replaces=r.replaces, estimates=estimates[r.id],
                           **_physics_fields(r))
               for r in robots]
    return Deployment(
        robots=records,
        scene=str(scene.path) if scene.path else None,
        scene_sha256=scene.sha256 or None,
        seed=scene.seed,
        engine_version=__version__,
        ships=[ShipRecord(s.name, [float(x) for x in s.position], len(s.robots), s.dropped) for s in ships],
        edges=[[s, d, w] for s, d, w in edges],
        pings={**pings, "total": sum(pings.values())},
        mission_time_s=mission_time_s,
        status=status,
        policy=scene.policy.frontier,
        margin=scene.policy.margin,
        steps=steps,
        frontier_left=frontier_left,
        reports_lost=reports_lost,
    )
