"""What the engine knows about each robot and ship during a run, and the record it becomes.

The engine's own state; nothing outside :mod:`uwcover.sim` reads it. At the end of a run it is
turned into the public :class:`~uwcover.deployment.Deployment` record by :func:`deployment_of`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uwcover._version import __version__
from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.scene import Scene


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

    @property
    def empty(self) -> bool:
        return self.dropped >= len(self.robots)


def _vec(v: np.ndarray | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def deployment_of(scene: Scene, robots: list[Robot], ships: list[Ship],
                  edges: list[tuple[int, int, float]], pings: dict[str, int], *, status: str,
                  mission_time_s: float, steps: int, frontier_left: int,
                  reports_lost: int) -> Deployment:
    """The public record of a run's state."""
    records = [RobotRecord(id=r.id, r_dc=r.r_dc, position=_vec(r.pos) if r.status != "in_ship" else None,
                           ship=r.ship, index=r.index, speed=r.speed, status=r.status,
                           estimate=_vec(r.est), target=_vec(r.target),
                           path=[_vec(p) for p in r.path], t_drop=r.t_drop, t_arrive=r.t_arrive,
                           host=r.host, hops=r.hops, replaces=r.replaces)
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
