"""Scene model: plain frozen dataclasses, every length in metres, every time in seconds.

Coordinates: the sea surface is z = 0 and depth grows with z (the paper's ships sit at z = 0
above a workspace [0, 200]^3).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class RobotSpec:
    """One robot's hardware. ``r_dc`` = min(r_d, r_c) (eq. 1) [m]; ``speed`` = U_i [m/s]."""

    r_dc: float
    speed: float


def paper_robot(i: int) -> RobotSpec:
    """The paper's Section 4 rule for the i-th robot of a ship (1-based).

    i mod 3 == 0: 100 m, 5 m/s; i mod 3 == 1: 50 m, 3 m/s; i mod 3 == 2: 75 m, 2 m/s.
    """
    return {0: RobotSpec(100.0, 5.0), 1: RobotSpec(50.0, 3.0), 2: RobotSpec(75.0, 2.0)}[i % 3]


@dataclass(frozen=True)
class Ship:
    """A surface ship at ``position`` (GPS-localized) carrying ``robots`` in drop order."""

    name: str
    position: Vec3
    robots: tuple[RobotSpec, ...]


@dataclass(frozen=True)
class Workspace:
    """The known axis-aligned workspace box [m]."""

    min: Vec3
    max: Vec3

    @property
    def volume(self) -> float:
        """Box volume [m^3]."""
        return (self.max[0] - self.min[0]) * (self.max[1] - self.min[1]) * (self.max[2] - self.min[2])


@dataclass(frozen=True)
class Sphere:
    center: Vec3
    radius: float
    kind: str = field(default="sphere", init=False)


@dataclass(frozen=True)
class Box:
    min: Vec3
    max: Vec3
    kind: str = field(default="box", init=False)


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder: ``center`` is the middle of its axis, ``axis`` a unit vector."""

    center: Vec3
    radius: float
    height: float
    axis: Vec3 = (0.0, 0.0, 1.0)
    kind: str = field(default="cylinder", init=False)


@dataclass(frozen=True)
class MeshFile:
    """A closed triangle mesh from a file (STL/OBJ/PLY/GLB), scaled then translated."""

    path: Path
    scale: float = 1.0
    translate: Vec3 = (0.0, 0.0, 0.0)
    kind: str = field(default="mesh", init=False)


@dataclass(frozen=True)
class Heightfield:
    """A seabed: ``depth[i, j]`` [m] (z of the sea floor) at x = origin[0] + i*cell[0],
    y = origin[1] + j*cell[1]. Everything deeper than the floor is solid."""

    path: Path
    cell: tuple[float, float]
    origin: tuple[float, float] = (0.0, 0.0)
    key: str | None = None
    kind: str = field(default="heightfield", init=False)


Obstacle = Union[Sphere, Box, Cylinder, MeshFile, Heightfield]


@dataclass(frozen=True)
class Sensing:
    """Q directions on Boundary^dc. ``rotation``: the paper's eqs. 2-4 with ``steps`` angles
    each (Q = steps^2 before duplicates are removed); ``fibonacci``: ``q`` points.
    ``wall_probes``: also probe where Boundary^dc meets the workspace walls (not in the paper;
    it closes the slivers at walls and corners that finite Q leaves)."""

    scheme: str = "rotation"
    steps: int = 36
    q: int = 1296
    wall_probes: bool = True


@dataclass(frozen=True)
class Noise:
    """Gaussian noise. ``placement_sigma`` [m] per axis on the arrival point (Section 4);
    USBL bearing [deg], range [m] and depth [m] sigmas (eqs. 5-7)."""

    placement_sigma: float = 1.0
    bearing_sigma_deg: float = 0.1
    range_sigma: float = 0.1
    depth_sigma: float = 0.05


#: Frontier choice policies (:func:`uwcover.algorithm.frontier.choose` documents each rule).
POLICIES = ("first", "random", "nearest_ship", "max_new_volume")


@dataclass(frozen=True)
class Policy:
    """Frontier choice (``first``, ``random``, ``nearest_ship``, ``max_new_volume``) and the
    placement margin [m]: targets lie at r_dc - margin from their host robot."""

    frontier: str = "first"
    margin: float = 3.0
    #: A robot that measures itself beyond its host's range after arrival moves back in
    #: before it settles (not in the paper; without it the host's edge can fail).
    correct_arrival: bool = True


@dataclass(frozen=True)
class Delays:
    """Simulated delays [s]: ``path_search_s`` (delta of Section 3.2, before a dropped robot
    moves), ``per_hop_s`` (one multi-hop relay), ``ack_timeout_s`` (how long a ship waits
    when the arrival report has no route back)."""

    path_search_s: float = 0.0
    per_hop_s: float = 0.0
    ack_timeout_s: float = 30.0


@dataclass(frozen=True)
class Faults:
    """Robots that break after the network is built (Section 3.2): ``break_count`` chosen
    by the run's generator, or the explicit ``break_ids``. ``replace``: ships send new robots
    to the holes that open."""

    break_count: int = 0
    break_ids: tuple[int, ...] = ()
    replace: bool = True
    #: After the replacements, robots no first robot reaches (their in-links came from broken
    #: robots) are re-linked by new robots (Theorem 3 needs it; the paper does not say how).
    relink: bool = True


@dataclass(frozen=True)
class Scene:
    """A whole scene as loaded from TOML. ``path`` and ``sha256`` identify the file."""

    name: str
    path: Path | None
    sha256: str
    seed: int
    dt: float
    time_limit_s: float
    workspace: Workspace
    ships: tuple[Ship, ...]
    obstacles: tuple[Obstacle, ...] = ()
    sensing: Sensing = Sensing()
    noise: Noise = Noise()
    policy: Policy = Policy()
    delays: Delays = Delays()
    faults: Faults = Faults()
    #: The parsed TOML document the scene came from (``None`` for a scene built in code);
    #: :meth:`with_` edits it and validates it again. Not part of equality or the hash.
    source: dict | None = field(default=None, compare=False, repr=False)

    @property
    def robot_count(self) -> int:
        """Robots carried by all ships together."""
        return sum(len(s.robots) for s in self.ships)

    def with_(self, **changes) -> "Scene":
        """This scene with some keys changed, validated exactly as the file would be.

        Keywords are the scene file's keys: top-level ones (``seed``, ``dt``, ...), dotted
        table keys given through a dict (``**{"noise.placement_sigma": 0.5}``), or these
        short names: ``policy`` (``policy.frontier``), ``margin`` (``policy.margin``),
        ``breaks`` (``faults.break``, replacing any ``faults.ids``), ``scheme``, ``steps``,
        ``q`` (``sensing.*``), ``placement_sigma`` (``noise.placement_sigma``). Raises
        :class:`~uwcover.errors.InputError` naming the file and key, like the loader.
        """
        from uwcover.scene.load import override

        return override(self, changes)

    def __repr__(self) -> str:
        obstacles = ", ".join(o.kind for o in self.obstacles) or "none"
        return (f"Scene({self.name!r}, seed={self.seed}, ships={len(self.ships)}, "
                f"robots={self.robot_count}, obstacles=[{obstacles}], "
                f"policy={self.policy.frontier!r}, margin={self.policy.margin:g})")
