"""Scene model: plain frozen dataclasses, every length in metres, every time in seconds.

Coordinates: the sea surface is z = 0 and depth grows with z (the paper's ships sit at z = 0
above a workspace [0, 200]^3).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Union

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class RobotSpec:
    """One robot's hardware. ``r_dc`` = min(r_d, r_c) (eq. 1) [m]; ``speed`` = U_i [m/s]
    through the water.

    ``r_d`` (sensing) and ``r_c`` (communication) [m] are kept apart only when the scene has
    ``sensing.ranges = "separate"``; ``None`` otherwise (the paper's one range, r_dc, for
    both). ``energy_j`` [J]: the battery (``None``: no energy limit, the paper's);
    ``transit_j_per_m`` [J/m]: spent per metre moved through the water; ``ping_j`` [J]: per
    acoustic ping the robot sends."""

    r_dc: float
    speed: float
    r_d: float | None = None
    r_c: float | None = None
    energy_j: float | None = None
    transit_j_per_m: float = 0.0
    ping_j: float = 0.0

    @property
    def sensing_range(self) -> float:
        """The range coverage, frontierPoints and Theorem 4 use [m]: r_d, else r_dc."""
        return self.r_dc if self.r_d is None else self.r_d

    @property
    def link_range(self) -> float:
        """The range links, USBL fixes and connectivity use [m]: r_c, else r_dc."""
        return self.r_dc if self.r_c is None else self.r_c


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
    """A triangle mesh from a file (STL/OBJ/PLY/OFF/GLB/DAE), placed, closed, then translated.

    Placement, in this order (scenes/README.md, "Placing a mesh"): the file's own frame is
    mapped to the scene's by ``up_axis`` (which axis of the file points up, toward the sea
    surface: ``"Z_UP"``, ``"Y_UP"``, ``"X_UP"``, or ``"Z_DOWN"``, the scene's own frame;
    ``None``: the file says, a COLLADA file by its ``<up_axis>``, every other format
    ``"Z_DOWN"``); ``scale`` (a float, or (sx, sy, sz) along the scene's axes) about the file's
    origin; ``rotate`` (rx, ry, rz) [deg], about the scene's x, then y, then z axes (fixed
    axes) through the file's origin; then ``close``; ``translate`` [m] last.

    ``close`` says what to do with a mesh that is not a closed solid: ``"none"`` (refuse it),
    ``"voxel"`` (remesh the filled voxels at ``pitch`` [m]), ``"hull"`` (its convex hull),
    ``"surface"`` (keep the sheet as a closed shell ``thickness`` [m] thick) or ``"below"`` (a
    terrain sheet: its top surface, sampled at ``pitch`` [m], is a seabed, solid down to below
    the workspace floor; ``fill_holes``: fill the columns inside its outline that it does not
    cover from their neighbours instead of refusing them). ``pitch`` and ``thickness`` are in
    scene metres (after ``scale``)."""

    path: Path
    scale: float | Vec3 = 1.0
    translate: Vec3 = (0.0, 0.0, 0.0)
    close: str = "none"
    pitch: float | None = None
    thickness: float | None = None
    up_axis: str | None = None
    rotate: Vec3 = (0.0, 0.0, 0.0)
    fill_holes: bool = False
    kind: str = field(default="mesh", init=False)


#: The ``close`` modes of a mesh obstacle (scenes/README.md).
MESH_CLOSE_MODES = ("none", "voxel", "hull", "surface", "below")
#: A mesh file's up axis (``up_axis``): which of its axes points up, toward the sea surface.
#: ``Z_DOWN`` is the scene's own frame (z grows with depth); the COLLADA names are its
#: ``<up_axis>`` values.
MESH_UP_AXES = ("Z_UP", "Y_UP", "X_UP", "Z_DOWN")


#: Grid files a heightfield reads: georeferenced rasters that give their own grid (GeoTIFF,
#: netCDF, XYZ points), and NumPy arrays (any other suffix; ``cell`` and ``origin`` from the
#: scene).
ARRAY_SUFFIXES = (".npy", ".npz")
XYZ_SUFFIXES = (".xyz", ".txt", ".csv")
RASTER_SUFFIXES = (".tif", ".tiff", ".nc") + XYZ_SUFFIXES
GRID_VALUES = ("depth", "elevation")
GRID_PROJECTIONS = ("utm", "local")
CROP_FRAMES = ("lonlat", "file")


@dataclass(frozen=True)
class GridCrop:
    """Part of a grid file to keep: the box ``min``..``max`` (x, y), in lon/lat degrees
    (``crs = "lonlat"``) or in the file's own coordinates (``crs = "file"``)."""

    min: tuple[float, float]
    max: tuple[float, float]
    crs: str = "lonlat"


# The geometry layer (uwcover.geometry.heightfield) reads raster grid files; the format layer
# records their keys and imports no reader, so that layer registers here how a raster
# heightfield's cell and origin are found.
_raster_frame: Callable[["Heightfield"], tuple[tuple[float, float], tuple[float, float]]] | None = None


def register_raster_frame(reader: Callable[["Heightfield"],
                                           tuple[tuple[float, float], tuple[float, float]]]) -> None:
    """Set the function that reads a raster heightfield's (cell, origin) [m]."""
    global _raster_frame
    _raster_frame = reader


@dataclass(frozen=True, init=False)
class Heightfield:
    """A seabed grid file: ``depth[i, j]`` [m] (z of the sea floor) at x = origin[0] +
    i*cell[0], y = origin[1] + j*cell[1]. Everything deeper than the floor is solid.

    ``.npy``/``.npz`` (``key``: the array in a ``.npz``): ``cell`` and ``origin`` [m] are the
    scene's. Raster files (GeoTIFF, netCDF, XYZ) give their own grid: ``values`` (``"depth"``
    or ``"elevation"``), ``variable`` (netCDF), ``crop`` (:class:`GridCrop`), ``resample`` (a
    new cell [m]), ``projection`` (``"utm"`` or ``"local"``, for lon/lat files) and ``crs``
    (of an XYZ file's x, y) say how to read it, and ``cell``/``origin`` are what the reader in
    :mod:`uwcover.geometry.heightfield` finds (the metric frame's (0, 0) is the grid's first
    node). The dataclass fields are the scene's keys as given (``given_cell``,
    ``given_origin``: None for a raster).
    """

    path: Path
    given_cell: tuple[float, float] | None
    given_origin: tuple[float, float] | None
    key: str | None
    values: str | None
    variable: str | None
    crop: GridCrop | None
    resample: tuple[float, float] | None
    projection: str
    crs: str | None
    kind: str = field(default="heightfield", init=False)

    def __init__(self, path: Path, cell: tuple[float, float] | None = None,
                 origin: tuple[float, float] | None = None, key: str | None = None, *,
                 values: str | None = None, variable: str | None = None,
                 crop: GridCrop | None = None, resample: tuple[float, float] | None = None,
                 projection: str = "utm", crs: str | None = None):
        put = object.__setattr__  # frozen: the generated __init__ does the same
        put(self, "path", Path(path))
        put(self, "given_cell", cell)
        put(self, "given_origin", origin)
        for name, value in (("key", key), ("values", values), ("variable", variable),
                            ("crop", crop), ("resample", resample), ("projection", projection),
                            ("crs", crs)):
            put(self, name, value)

    @property
    def is_raster(self) -> bool:
        """Whether the file gives its own grid (GeoTIFF, netCDF, XYZ); any other suffix is
        read as a NumPy array."""
        return self.path.suffix.lower() in RASTER_SUFFIXES

    @property
    def cell(self) -> tuple[float, float]:
        """Grid spacing (dx, dy) [m] in the scene's frame."""
        if not self.is_raster:
            assert self.given_cell is not None, "a .npy/.npz heightfield needs its cell"
            return self.given_cell
        return self._frame()[0]

    @property
    def origin(self) -> tuple[float, float]:
        """x, y [m] of ``depth[0, 0]`` in the scene's frame."""
        if not self.is_raster:
            return self.given_origin if self.given_origin is not None else (0.0, 0.0)
        return self._frame()[1]

    def _frame(self) -> tuple[tuple[float, float], tuple[float, float]]:
        if _raster_frame is None:
            raise RuntimeError(f"the grid of {self.path.name} is read by "
                               "uwcover.geometry.heightfield: import it first")
        return _raster_frame(self)


Obstacle = Union[Sphere, Box, Cylinder, MeshFile, Heightfield]


@dataclass(frozen=True)
class Sensing:
    """Q directions on Boundary^dc. ``rotation``: the paper's eqs. 2-4 with ``steps`` angles
    each (Q = steps^2 before duplicates are removed); ``fibonacci``: ``q`` points.
    ``wall_probes``: also probe where Boundary^dc meets the workspace walls (not in the paper;
    it closes the slivers at walls and corners that finite Q leaves). ``body_radius`` [m]: a
    robot's size, as a sphere: water it cannot enter (a slit narrower than twice this) is not
    reachable, for the engine's repair and for the verifier alike."""

    scheme: str = "rotation"
    steps: int = 36
    q: int = 1296
    wall_probes: bool = True
    body_radius: float = 0.5
    #: ``"paper"``: one range r_dc = min(r_d, r_c) for everything (eq. 1); ``"separate"``:
    #: sensing uses each robot's r_d, links its r_c (:data:`RANGE_MODES`).
    ranges: str = "paper"


#: The values of ``sensing.ranges``.
RANGE_MODES = ("paper", "separate")
#: Absorption models of ``[acoustics]``: Thorp (1967), Francois and Garrison (1982).
ABSORPTION_MODELS = ("thorp", "francois-garrison")


@dataclass(frozen=True)
class Acoustics:
    """The acoustic link budget (``[acoustics]``): a link closes when ``SL - TL - NL >= DT``
    on a clear line (docs/physics.md). ``frequency_khz`` [kHz]; ``source_level_db``
    [dB re 1 uPa at 1 m]; ``detection_threshold_db`` [dB], referred to a 1 Hz band (it holds
    the receiver's 10 log10 bandwidth); ``spreading`` k [1] (1 cylindrical .. 2 spherical);
    ``shipping`` [0..1] and ``wind_mps`` [m/s] set the Wenz noise; ``absorption`` one of
    :data:`ABSORPTION_MODELS`; ``temperature_c`` [deg C], ``salinity_ppt`` [ppt] and ``ph``
    are Francois-Garrison's water (depth is each link's mean depth)."""

    frequency_khz: float
    source_level_db: float
    detection_threshold_db: float
    spreading: float = 1.5
    shipping: float = 0.5
    wind_mps: float = 0.0
    absorption: str = "thorp"
    temperature_c: float = 10.0
    salinity_ppt: float = 35.0
    ph: float = 8.0


@dataclass(frozen=True)
class Current:
    """The water's velocity (``[current]``), exactly one of: ``velocity`` (u, v, w) [m/s],
    the same everywhere; ``profile``, rows (z [m], u, v, w [m/s]) with z increasing,
    piecewise linear in depth and constant beyond its ends; ``file``, a netCDF file with
    variables ``u``, ``v`` (and optionally ``w``) [m/s] on coordinates ``x``, ``y``, ``z``
    [m] of the scene's frame, interpolated trilinearly (read by the algorithm layer)."""

    velocity: Vec3 | None = None
    profile: tuple[tuple[float, float, float, float], ...] | None = None
    file: Path | None = None

    @property
    def kind(self) -> str:
        """``"uniform"``, ``"profile"`` or ``"file"``."""
        return "uniform" if self.velocity is not None else "profile" if self.profile is not None else "file"


@dataclass(frozen=True)
class Noise:
    """Gaussian noise. ``placement_sigma`` [m] per axis on the arrival point (Section 4);
    USBL bearing [deg], range [m] and depth [m] sigmas (eqs. 5-7). ``elevation_sigma_deg``
    [deg]: the USBL also reports the elevation angle of the signal (the same phase-differencing
    array gives it), with this noise; ``None`` (the default) is the paper's USBL, which
    reports the bearing only."""

    placement_sigma: float = 1.0
    bearing_sigma_deg: float = 0.1
    range_sigma: float = 0.1
    depth_sigma: float = 0.05
    elevation_sigma_deg: float | None = None


#: Frontier choice policies: the paper's four (:func:`uwcover.algorithm.frontier.choose`
#: documents each rule), and three beyond the paper (:mod:`uwcover.sim.policies`, one module
#: each): ``volume_greedy``, ``blueprint`` (:mod:`uwcover.algorithm.blueprint`) and
#: ``shadow_greedy`` (docs/shadows.md); README "Placement beyond the paper".
POLICIES = ("first", "random", "nearest_ship", "max_new_volume", "volume_greedy", "blueprint", "shadow_greedy")


@dataclass(frozen=True)
class Policy:
    """Frontier choice (one of :data:`POLICIES`) and the placement margin [m]: targets lie at
    most r_dc - margin from their host robot."""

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
    """Robots that break (Section 3.2): ``break_count`` chosen by the run's generator, or the
    explicit ``break_ids``, after the network is built, or at ``at_s`` [s] of simulated time
    during the deployment. ``replace``: ships send new robots to the holes that open."""

    break_count: int = 0
    break_ids: tuple[int, ...] = ()
    replace: bool = True
    at_s: float | None = None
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
    #: The acoustic link budget (``None``: links need only range and a clear line, the
    #: paper's); the water's current (``None``: still water, the paper's).
    acoustics: Acoustics | None = None
    current: Current | None = None
    #: The parsed TOML document the scene came from (``None`` for a scene built in code);
    #: :meth:`with_` edits it and validates it again. Not part of equality or the hash.
    source: dict[str, Any] | None = field(default=None, compare=False, repr=False)

    @property
    def robot_count(self) -> int:
        """Robots carried by all ships together."""
        return sum(len(s.robots) for s in self.ships)

    def with_(self, **changes: Any) -> "Scene":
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
