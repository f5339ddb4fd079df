"""Read a scene TOML file into a :class:`~uwcover.scene.model.Scene`, validating every key.

Every problem raises :class:`InputError` naming the file, the dotted key and what is wrong.
Unknown keys are errors: a typo must never fall back silently to a default.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload


from uwcover.errors import InputError
from uwcover.limits import MAX_ROBOTS  # robots of all ships together
from uwcover.scene.model import (
    ABSORPTION_MODELS,
    CROP_FRAMES,
    GRID_PROJECTIONS,
    GRID_VALUES,
    POLICIES,
    RANGE_MODES,
    RASTER_SUFFIXES,
    XYZ_SUFFIXES,
    Acoustics,
    Box,
    Current,
    Cylinder,
    Delays,
    Faults,
    GridCrop,
    Heightfield,
    MESH_CLOSE_MODES,
    MESH_UP_AXES,
    MeshFile,
    Noise,
    Obstacle,
    Policy,
    RobotSpec,
    Scene,
    Sensing,
    Ship,
    Sphere,
    Workspace,
    paper_robot,
)

SCHEMES = ("rotation", "fibonacci")
# TOML integers are 64-bit; Python's reader accepts any size, so the loader enforces it.
INT64_MAX = 2**63 - 1
MAX_ROBOTS_PER_SHIP = 100_000
# Limits checked before anything is allocated (each error says which key to change):
MAX_COORDINATE = 1.0e7        # |any length or coordinate| [m]: 10,000 km
MAX_TIME = 1.0e9              # any time [s]
MAX_STEPS = 10**12            # time_limit_s / dt: simulated steps of a run
MAX_MOVE_STEPS = 10_000_000   # steps of the longest move: workspace diagonal / (speed * dt)
#: Steps of dt a whole run may simulate, bounded before it starts: every robot crossing the
#: workspace's diagonal at the slowest speed (robots x the longest move). The engine takes
#: about 300,000 steps a second, so a run stays within about a minute.
MAX_RUN_STEPS = 20_000_000
MAX_NAME = 255                # characters of a name (the scene's becomes a directory name)
#: The TOML file itself, and the values in it: the reader (tomllib, pure Python) takes about
#: 2.5 us a value and 10 us a table, so the largest scene these allow parses in about 2 s
#: (bench/hostile.py, "scene limits"; the bundled scenes are 0.5 to 28 KB). Values are
#: counted from the bytes before parsing: each one needs a ',', '=', '[' or '{', and each
#: part of a dotted key (a table of its own) a '.'; a float's '.' counts too.
MAX_SCENE_BYTES = 2 * 2**20
MAX_SCENE_VALUES = 250_000
#: Parts of one dotted key (a.b.c): the reader's time grows with their square (30,000 parts
#: took 18 s); the scene format's deepest key has 3.
MAX_KEY_PARTS = 16
#: Obstacles of a scene: each is a mesh in the ray caster and the verifier's geometry (1,000
#: small spheres on a 60 m scene take 45 s and 2.2 GB to run; 3,000 crashed Open3D).
MAX_OBSTACLES = 1_000
MAX_FILE_BYTES = 1 * 2**30    # a mesh or grid file
MAX_MESH_FACES = 5_000_000    # triangles of a mesh file
MAX_ROTATION_STEPS = 1000   # Q = steps^2 directions per robot
MAX_FIBONACCI_Q = 1_000_000
MAX_BODY_RADIUS = 100.0       # [m] a robot's size (sensing.body_radius)
TOP_KEYS = {"name", "seed", "dt", "time_limit_s", "workspace", "ships", "obstacles",
            "sensing", "noise", "policy", "delays", "faults", "acoustics", "current"}
# The keys each table accepts (scenes/README.md documents every one).
TABLE_KEYS = {
    "workspace": {"min", "max"},
    "ships": {"name", "position", "robots", "manifest"},
    "manifest": {"r_dc", "r_d", "r_c", "speed", "energy_j", "transit_j_per_m", "ping_j"},
    "sensing": {"scheme", "steps", "q", "wall_probes", "body_radius", "ranges"},
    "noise": {"placement_sigma", "bearing_sigma_deg", "range_sigma", "depth_sigma", "elevation_sigma_deg"},
    "policy": {"frontier", "margin", "correct_arrival"},
    "delays": {"path_search_s", "per_hop_s", "ack_timeout_s"},
    "faults": {"break", "ids", "replace", "relink", "at_s"},
    "acoustics": {"frequency_khz", "source_level_db", "detection_threshold_db", "spreading",
                  "shipping", "wind_mps", "absorption", "temperature_c", "salinity_ppt", "ph"},
    "current": {"velocity", "profile", "file"},
}
#: Bounds of the physics keys (docs/scene-format.md): [acoustics] values as (low, high), each
#: inclusive; the Wenz noise fit and both absorption formulas are stated from about 100 Hz to
#: some hundreds of kHz.
ACOUSTIC_BOUNDS = {"frequency_khz": (0.1, 500.0), "source_level_db": (0.0, 300.0),
                   "detection_threshold_db": (-200.0, 200.0), "spreading": (1.0, 2.0),
                   "shipping": (0.0, 1.0), "wind_mps": (0.0, 50.0), "temperature_c": (-2.0, 40.0),
                   "salinity_ppt": (0.0, 45.0), "ph": (7.0, 9.0)}
#: Francois-Garrison's water: keys that apply only with absorption = "francois-garrison".
FG_KEYS = ("temperature_c", "salinity_ppt", "ph")
MAX_CURRENT = 20.0            # |any current component| [m/s]
MAX_PROFILE_ROWS = 10_000     # rows of a current profile
MAX_ENERGY = 1.0e15           # any energy [J]
OBSTACLE_KEYS = {
    "sphere": {"type", "center", "radius"},
    "box": {"type", "min", "max"},
    "cylinder": {"type", "center", "radius", "height", "axis"},
    "mesh": {"type", "file", "scale", "translate", "rotate", "up_axis", "close", "pitch",
             "thickness", "fill_holes"},
    "heightfield": {"type", "file", "cell", "origin", "key", "values", "variable", "crop",
                    "resample", "projection", "crs"},
}
# Keys of a heightfield that read a raster file (GeoTIFF, netCDF, XYZ): it gives its own grid.
RASTER_KEYS = ("values", "variable", "crop", "resample", "projection", "crs")
CROP_KEYS = {"min", "max", "crs"}


if TYPE_CHECKING:  # for the annotations only
    from collections.abc import Callable
    from typing import TypedDict

    class _TimeLimits(TypedDict):
        """The options of :meth:`_Reader.number` every delay shares."""

        nonnegative: bool
        maximum: float


class _Reader:
    """Typed access to a TOML table that knows its file and key path for error messages."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, problem: str) -> InputError:
        return InputError(self.path, key, problem)

    def check_keys(self, data: Any, key: str, allowed: set[str]) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(key, f"must be a table, got {_typename(data)}")
        unknown = sorted(set(data) - allowed)
        if unknown:
            where = f"{key}.{unknown[0]}" if key else unknown[0]
            raise self.fail(where, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        return data

    def number(self, data: dict[str, Any], name: str, key: str, default: float | None = None, *,
               positive: bool = False, nonnegative: bool = False,
               maximum: float = MAX_COORDINATE) -> float:
        full = f"{key}.{name}" if key else name
        if name not in data:
            if default is None:
                raise self.fail(full, "missing (required)")
            return float(default)
        value = self.finite(data[name], full, maximum)
        if positive and value <= 0:
            raise self.fail(full, f"must be > 0, got {value:g}")
        if nonnegative and value < 0:
            raise self.fail(full, f"must be >= 0, got {value:g}")
        return value

    def finite(self, value: Any, full: str, maximum: float = MAX_COORDINATE) -> float:
        """``value`` as a finite float of magnitude at most ``maximum``, or the error naming
        ``full``."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(full, f"must be a number, got {_typename(value)}")
        try:
            out = float(value)
        except OverflowError:  # TOML readers accept integers of any size
            raise self.fail(full, "must be finite, got an integer too large for a float") from None
        if not math.isfinite(out):
            raise self.fail(full, f"must be finite, got {out}")
        if abs(out) > maximum:
            raise self.fail(full, f"{out:g} is beyond the limit of {maximum:g} in magnitude "
                            "(metres or seconds); give a value in range")
        return out

    def integer(self, data: dict[str, Any], name: str, key: str, default: int | None = None, *,
                minimum: int | None = None, maximum: int | None = INT64_MAX) -> int:
        full = f"{key}.{name}" if key else name
        if name not in data:
            if default is None:
                raise self.fail(full, "missing (required)")
            return default
        value = data[name]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(full, f"must be an integer, got {_typename(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(full, f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.fail(full, f"must be <= {maximum}, got {value}")
        return value

    def string(self, data: dict[str, Any], name: str, key: str, default: str | None = None,
               choices: tuple[str, ...] | None = None, *, nonempty: bool = False) -> str:
        full = f"{key}.{name}" if key else name
        if name not in data:
            if default is None:
                raise self.fail(full, "missing (required)")
            return default
        value = data[name]
        if not isinstance(value, str):
            raise self.fail(full, f"must be a string, got {_typename(value)}")
        if len(value) > MAX_NAME and choices is None:
            raise self.fail(full, f"is {len(value):,} characters long; the limit is {MAX_NAME}")
        if choices is not None and value not in choices:
            raise self.fail(full, f"must be one of {', '.join(choices)}; got {value[:80]!r}")
        if nonempty and not value.strip():
            raise self.fail(full, "must not be empty")
        return value

    def boolean(self, data: dict[str, Any], name: str, key: str, default: bool) -> bool:
        full = f"{key}.{name}" if key else name
        value = data.get(name, default)
        if not isinstance(value, bool):
            raise self.fail(full, f"must be true or false, got {_typename(value)}")
        return value

    # The length of the tuple is n: two overloads give the two lengths the format uses.
    @overload
    def vector(self, data: dict[str, Any], name: str, key: str, n: Literal[2],
               default: tuple[float, float] | None = None) -> tuple[float, float]: ...

    @overload
    def vector(self, data: dict[str, Any], name: str, key: str, n: Literal[3] = 3,
               default: tuple[float, float, float] | None = None) -> tuple[float, float, float]: ...

    def vector(self, data: dict[str, Any], name: str, key: str, n: int = 3,
               default: tuple[float, ...] | None = None) -> tuple[float, ...]:
        full = f"{key}.{name}" if key else name
        if name not in data:
            if default is None:
                raise self.fail(full, "missing (required)")
            return default
        value = data[name]
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(full, f"must be a list of {n} numbers, got {_describe(value)}")
        return tuple(self.finite(item, f"{full}[{k}]") for k, item in enumerate(value))

    def file(self, data: dict[str, Any], name: str, key: str) -> Path:
        """The regular file a key names (relative to the scene's folder), checked by ``stat``
        alone: a directory, a FIFO (whose ``open`` would block), a device or a socket is
        refused naming what it is, never opened."""
        rel = self.string(data, name, key)
        full = f"{key}.{name}"
        try:
            path = (self.path.parent / rel).resolve()
            size = regular_file(path, self.fail, full, rel)
        except (OSError, RuntimeError) as err:  # RuntimeError: a symlink loop (Python < 3.13)
            problem = getattr(err, "strerror", None) or str(err)
            raise self.fail(full, f"cannot open {rel}: {problem}") from None
        if size > MAX_FILE_BYTES:
            raise self.fail(full, f"{rel} is {size / 2**20:,.0f} MB; the limit is "
                            f"{MAX_FILE_BYTES // 2**20:,} MB (decimate or crop the file)")
        return path


def regular_file(path: Path, fail: Callable[[str, str], Exception], key: str,
                 shown: str | Path | None = None) -> int:
    """The size of the regular file at ``path`` (symlinks followed), found by ``stat`` alone;
    ``fail(key, problem)`` builds the error raised when it is missing or is something else.
    Never opens it: opening a FIFO blocks until someone writes to it, a device may never end
    (``/dev/zero``). Raises what ``fail`` returns, or :class:`OSError` (permission, a loop)."""
    shown = path if shown is None else shown
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise fail(key, f"file not found: {shown}") from None
    except NotADirectoryError:
        raise fail(key, f"file not found: {shown} (a part of the path is a file)") from None
    if not stat.S_ISREG(st.st_mode):
        raise fail(key, f"{shown} is {kind_of(st.st_mode)}, not a regular file")
    return st.st_size


def kind_of(mode: int) -> str:
    """What a file of this ``st_mode`` is, in words (``a directory``, ``a FIFO``, ...)."""
    for test, words in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                        (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                        (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a regular file")):
        if test(mode):
            return words
    return "not a regular file"


def _typename(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)


def _describe(value: Any) -> str:
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return _typename(value)


def scene_path(arg: str | Path) -> Path:
    """The one rule for what a scene argument means, in ``uwcover.load_scene`` and on every
    command line: the file ``arg`` when it exists or when the text has a folder in it
    (``scenes/paper.toml``), else the bundled scene of that name (``paper-open``,
    :func:`uwcover.bundled.scene_file`). Raises :class:`InputError` when it is neither."""
    from uwcover import bundled

    try:
        return bundled.scene_file(arg)
    except LookupError as err:
        raise InputError(str(arg), "", f"no such file, and {err}") from None


def load_scene(path: str | Path) -> Scene:
    """Read and validate the scene file at ``path``, or the bundled scene of that name
    (:func:`scene_path`: ``load_scene("paper-open")``). Raises :class:`InputError`."""
    path = scene_path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_SCENE_BYTES + 1)
    except IsADirectoryError:
        raise InputError(path, "", "is a directory, not a scene file") from None
    except OSError as err:
        raise InputError(path, "", f"cannot read scene file: {err.strerror or err}") from None
    if len(raw) > MAX_SCENE_BYTES:
        raise InputError(path, "", f"scene file is larger than the limit of {MAX_SCENE_BYTES // 2**20} MB "
                         "(the bundled scenes are under 30 KB; put a seabed in a grid file)")
    check_scene_size(path, raw)
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))  # tolerate a byte-order mark
    except UnicodeDecodeError:
        raise InputError(path, "", "not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, "", f"TOML syntax error: {err}") from None
    except RecursionError:
        raise InputError(path, "", "TOML nested too deeply") from None
    return parse_scene(data, path=path, sha256=hashlib.sha256(raw).hexdigest())


def check_scene_size(path: Path, raw: bytes) -> None:
    """Refuse, before parsing, a scene whose values or dotted keys would take the reader
    longer than a few seconds (:data:`MAX_SCENE_VALUES`, :data:`MAX_KEY_PARTS`). Counting
    is done on the bytes, so a comma in a string or a comment counts too (never fewer)."""
    values = sum(raw.count(c) for c in (b",", b"=", b"[", b"{", b"."))
    if values > MAX_SCENE_VALUES:
        raise InputError(path, "", f"holds {values:,} values or more; the limit is "
                         f"{MAX_SCENE_VALUES:,} (a manifest repeats: list each kind of robot once)")
    line = _long_dotted_key(raw)
    if line is not None:
        raise InputError(path, f"line {line}", f"a dotted key of more than {MAX_KEY_PARTS} parts; "
                         "the scene format's deepest has 3")


def _long_dotted_key(raw: bytes) -> int | None:
    """The line of the first key (before an ``=``, or in a ``[table]`` header) with more than
    :data:`MAX_KEY_PARTS` parts, or None; one linear pass, no regular expression (whose
    backtracking on a long run of letters would take minutes)."""
    at = 0
    for piece in raw.split(b"=")[:-1]:  # the text before each '=': its tail is the key
        start = max(piece.rfind(b","), piece.rfind(b"{"), piece.rfind(b"\n"))
        if piece.count(b".", start + 1) >= MAX_KEY_PARTS:
            return raw.count(b"\n", 0, at + start + 1) + 1
        at += len(piece) + 1
    for number, line in enumerate(raw.split(b"\n"), 1):
        head = line.lstrip()
        if head.startswith(b"["):
            header = head[:head.find(b"]")] if b"]" in head else head
            if b"," not in header and header.count(b".") >= MAX_KEY_PARTS:
                return number
    return None


def parse_scene(data: dict[str, Any], *, path: str | Path = "<scene>", sha256: str = "") -> Scene:
    """Validate an already-parsed TOML document (``dict``) into a :class:`Scene`."""
    path = Path(path)
    r = _Reader(path)
    r.check_keys(data, "", TOP_KEYS)

    if "workspace" not in data:
        raise r.fail("workspace", "missing (required)")
    ws_d = r.check_keys(data["workspace"], "workspace", TABLE_KEYS["workspace"])
    ws = Workspace(min=r.vector(ws_d, "min", "workspace"), max=r.vector(ws_d, "max", "workspace"))
    for k, axis in enumerate("xyz"):
        if ws.max[k] <= ws.min[k]:
            raise r.fail("workspace.max", f"{axis} must exceed workspace.min ({ws.max[k]:g} <= {ws.min[k]:g})")

    noise = _noise(r, data)
    ranges = _ranges(r, data)
    scene = Scene(
        name=_scene_name(r, data, path),
        path=path if path.name != "<scene>" else None,
        sha256=sha256,
        seed=r.integer(data, "seed", "", default=0, minimum=0),
        dt=r.number(data, "dt", "", default=1.0, positive=True, maximum=MAX_TIME),
        time_limit_s=r.number(data, "time_limit_s", "", default=1.0e6, positive=True, maximum=MAX_TIME),
        workspace=ws,
        ships=_ships(r, data, ws, ranges),
        obstacles=_obstacles(r, data),
        sensing=_sensing(r, data),
        noise=noise,
        policy=_policy(r, data, noise),
        delays=_delays(r, data),
        faults=_faults(r, data),
        acoustics=_acoustics(r, data),
        current=_current(r, data),
    )
    _check_margin(r, data, scene)
    _check_faults(r, scene)
    _check_steps(r, data, scene)
    return dataclasses.replace(scene, source=data)


#: Short names :meth:`Scene.with_` accepts, and the dotted key each stands for.
SHORT_KEYS = {"policy": "policy.frontier", "margin": "policy.margin", "breaks": "faults.break",
              "scheme": "sensing.scheme", "steps": "sensing.steps", "q": "sensing.q",
              "placement_sigma": "noise.placement_sigma"}


def override(scene: Scene, changes: dict[str, Any]) -> Scene:
    """``scene`` with ``changes`` (see :meth:`Scene.with_`) applied to its source document,
    parsed and validated again."""
    if scene.source is None:
        raise ValueError("this scene was not read from a file or a document; build a new one")
    data = copy.deepcopy(scene.source)
    for name, value in changes.items():
        key = SHORT_KEYS.get(name, name)
        table, _, leaf = key.rpartition(".")
        if table:
            if table not in TABLE_KEYS or table in ("ships", "manifest", "workspace"):
                raise InputError(scene.path or "<scene>", key, "cannot be overridden this way; "
                                 "edit the scene file")
            section = data.setdefault(table, {})
            if not isinstance(section, dict):
                raise InputError(scene.path or "<scene>", table, "must be a table")
            section[leaf] = value
            if key == "faults.break":
                section.pop("ids", None)
        else:
            if key not in TOP_KEYS or key in ("workspace", "ships", "obstacles"):
                raise InputError(scene.path or "<scene>", key, f"unknown scene key (allowed: "
                                 f"{', '.join(sorted({'name', 'seed', 'dt', 'time_limit_s', *SHORT_KEYS}))}, "
                                 f"or a dotted table key)")
            data[key] = value
    return parse_scene(data, path=scene.path or "<scene>", sha256=scene.sha256)


def _scene_name(r: _Reader, data: dict[str, Any], path: Path) -> str:
    # The name becomes a directory (runs/<name>): it must be one path component.
    name = r.string(data, "name", "", default=path.stem, nonempty=True)
    if any(c in name for c in "/\\") or name in (".", "..") or not name.isprintable():
        raise r.fail("name", f"must be usable as a directory name (no slashes), got {name!r}")
    return name


def _ships(r: _Reader, data: dict[str, Any], ws: Workspace, ranges: str = "paper") -> tuple[Ship, ...]:
    ships_d = data.get("ships")
    if ships_d is None:
        raise r.fail("ships", "missing (required): at least one [[ships]] table")
    if not isinstance(ships_d, list) or not ships_d:
        raise r.fail("ships", "must be a non-empty array of tables ([[ships]])")
    ships = []
    total = 0
    for k, ship_d in enumerate(ships_d):
        key = f"ships[{k}]"
        r.check_keys(ship_d, key, TABLE_KEYS["ships"])
        count = ship_d.get("robots")
        if isinstance(count, int) and not isinstance(count, bool) and 0 < count <= MAX_ROBOTS_PER_SHIP:
            total += count
            if total > MAX_ROBOTS:  # before any manifest is built
                raise r.fail(f"{key}.robots", f"the ships carry {total:,} robots or more; the "
                             f"limit is {MAX_ROBOTS:,} in total (lower ships[].robots)")
        pos = r.vector(ship_d, "position", key)
        for a, axis in enumerate("xyz"):
            if not ws.min[a] <= pos[a] <= ws.max[a]:
                raise r.fail(f"{key}.position", f"ship is outside the workspace ({axis} = {pos[a]:g} "
                             f"not in [{ws.min[a]:g}, {ws.max[a]:g}])")
        ships.append(Ship(name=r.string(ship_d, "name", key, default=f"p{k + 1}", nonempty=True),
                          position=pos, robots=_manifest(r, ship_d, key, ranges)))
    for k, ship in enumerate(ships):
        if any(other.name == ship.name for other in ships[:k]):
            raise r.fail(f"ships[{k}].name", f"ship names must be unique; {ship.name!r} is taken")
    return tuple(ships)


def _manifest(r: _Reader, ship_d: dict[str, Any], key: str,
              ranges: str = "paper") -> tuple[RobotSpec, ...]:
    """The robots of a ship. ``ranges = "separate"`` keeps each robot's r_d and r_c (an entry
    giving r_dc alone has r_d = r_c = r_dc); ``"paper"`` keeps r_dc = min(r_d, r_c) alone."""
    separate = ranges == "separate"
    manifest = ship_d.get("manifest", "paper")
    if isinstance(manifest, str):
        if manifest != "paper":
            raise r.fail(f"{key}.manifest", f"must be \"paper\" (the i mod 3 rule) or a list of "
                         f"robot tables; got {manifest!r}")
        count = r.integer(ship_d, "robots", key, minimum=1, maximum=MAX_ROBOTS_PER_SHIP)
        robots = (paper_robot(i) for i in range(1, count + 1))
        if separate:
            return tuple(dataclasses.replace(p, r_d=p.r_dc, r_c=p.r_dc) for p in robots)
        return tuple(robots)
    if not isinstance(manifest, list) or not manifest:
        raise r.fail(f"{key}.manifest", "must be \"paper\" or a non-empty list of robot tables")
    if len(manifest) > MAX_ROBOTS:
        raise r.fail(f"{key}.manifest", f"{len(manifest):,} robot tables; the limit is {MAX_ROBOTS:,} in total")
    specs = []
    for j, robot_d in enumerate(manifest):
        rkey = f"{key}.manifest[{j}]"
        r.check_keys(robot_d, rkey, TABLE_KEYS["manifest"])
        if "r_dc" in robot_d:
            extra = "r_d" if "r_d" in robot_d else "r_c" if "r_c" in robot_d else None
            if extra:
                raise r.fail(f"{rkey}.{extra}", "conflicts with r_dc: give either r_dc, or both "
                             "r_d and r_c (r_dc = min(r_d, r_c))")
            r_dc = r.number(robot_d, "r_dc", rkey, positive=True)
            r_d = r_c = r_dc
        else:
            if "r_d" not in robot_d and "r_c" not in robot_d:
                raise r.fail(f"{rkey}.r_dc", "missing (required): r_dc, or r_d and r_c")
            r_d = r.number(robot_d, "r_d", rkey, positive=True)
            r_c = r.number(robot_d, "r_c", rkey, positive=True)
            r_dc = min(r_d, r_c)  # eq. 1
        spec = RobotSpec(r_dc=r_dc, speed=r.number(robot_d, "speed", rkey, positive=True),
                         **_energy(r, robot_d, rkey))
        specs.append(dataclasses.replace(spec, r_d=r_d, r_c=r_c) if separate else spec)
    count = r.integer(ship_d, "robots", key, default=len(specs), minimum=1,
                      maximum=MAX_ROBOTS_PER_SHIP)
    # A manifest shorter than the robot count repeats in order, like the paper's i mod 3 rule.
    return tuple(specs[i % len(specs)] for i in range(count))


def _obstacles(r: _Reader, data: dict[str, Any]) -> tuple[Obstacle, ...]:
    obs_d = data.get("obstacles", [])
    if not isinstance(obs_d, list):
        raise r.fail("obstacles", "must be an array of tables ([[obstacles]])")
    if len(obs_d) > MAX_OBSTACLES:
        raise r.fail("obstacles", f"{len(obs_d):,} obstacles; the limit is {MAX_OBSTACLES:,} "
                     "(merge small ones into a mesh or a heightfield)")
    out: list[Obstacle] = []
    for k, o in enumerate(obs_d):
        key = f"obstacles[{k}]"
        if not isinstance(o, dict):
            raise r.fail(key, f"must be a table, got {_typename(o)}")
        kind = r.string(o, "type", key, choices=tuple(OBSTACLE_KEYS))
        r.check_keys(o, key, OBSTACLE_KEYS[kind])
        if kind == "sphere":
            out.append(Sphere(center=r.vector(o, "center", key),
                              radius=r.number(o, "radius", key, positive=True)))
        elif kind == "box":
            lo, hi = r.vector(o, "min", key), r.vector(o, "max", key)
            if any(h <= l for l, h in zip(lo, hi)):
                raise r.fail(f"{key}.max", "must exceed min on every axis")
            out.append(Box(min=lo, max=hi))
        elif kind == "cylinder":
            axis = r.vector(o, "axis", key, default=(0.0, 0.0, 1.0))
            norm = math.sqrt(sum(a * a for a in axis))
            if not norm > 1e-12:
                raise r.fail(f"{key}.axis", "must not be the zero vector")
            out.append(Cylinder(center=r.vector(o, "center", key),
                                radius=r.number(o, "radius", key, positive=True),
                                height=r.number(o, "height", key, positive=True),
                                # tuple() of a generator has no length for mypy; it has 3 items, as axis
                                axis=tuple(a / norm for a in axis)))  # type: ignore[arg-type]
        elif kind == "mesh":
            out.append(_mesh_obstacle(r, o, key))
        elif isinstance(o.get("file"), str) and Path(o["file"]).suffix.lower() in RASTER_SUFFIXES:
            out.append(_raster_heightfield(r, o, key))
        else:
            cell = r.vector(o, "cell", key, n=2)
            for a, size in enumerate(cell):
                if size <= 0:
                    raise r.fail(f"{key}.cell[{a}]", f"cell size must be > 0, got {size:g}")
            hf_path = r.file(o, "file", key)
            array = r.string(o, "key", key, nonempty=True) if "key" in o else None
            if array is not None and hf_path.suffix.lower() != ".npz":
                raise r.fail(f"{key}.key", f"only a .npz file holds named arrays; {hf_path.name} "
                             "is not one")
            for name in RASTER_KEYS:
                if name in o:
                    raise r.fail(f"{key}.{name}", f"applies to raster grid files "
                                 f"({', '.join(RASTER_SUFFIXES)}), not to the array {hf_path.name}")
            out.append(Heightfield(hf_path, cell, r.vector(o, "origin", key, n=2,
                                                           default=(0.0, 0.0)), array))
    return tuple(out)


def _raster_heightfield(r: _Reader, o: dict[str, Any], key: str) -> Heightfield:
    """A heightfield on a GeoTIFF, netCDF or XYZ file: the keys are recorded and checked here;
    the file is read by the geometry layer (uwcover.geometry.heightfield)."""
    path = r.file(o, "file", key)
    name, suffix = path.name, path.suffix.lower()
    if "cell" in o:
        raise r.fail(f"{key}.cell", f"does not apply to {name}: the file gives its own grid "
                     "spacing (resample changes it)")
    if "origin" in o:
        raise r.fail(f"{key}.origin", f"does not apply to {name}: a raster's first node is "
                     "(0, 0) of the scene's frame")
    if "key" in o:
        raise r.fail(f"{key}.key", f"only a .npz file holds named arrays; {name} is not one")
    if "variable" in o and suffix != ".nc":
        raise r.fail(f"{key}.variable", f"only a netCDF (.nc) file holds named variables; "
                     f"{name} is not one")
    if "crs" in o and suffix not in XYZ_SUFFIXES:
        raise r.fail(f"{key}.crs", f"does not apply to {name}: the file names its own CRS "
                     f"(crs is for XYZ point files: {', '.join(XYZ_SUFFIXES)})")
    if suffix != ".nc" and "values" not in o:  # only netCDF metadata may say
        raise r.fail(f"{key}.values", f"missing: say whether {name} holds \"elevation\" "
                     "(negative below the sea surface, as GEBCO) or \"depth\" (positive down)")
    values = r.string(o, "values", key, choices=GRID_VALUES) if "values" in o else None
    variable = r.string(o, "variable", key, nonempty=True) if "variable" in o else None
    crs = r.string(o, "crs", key, nonempty=True) if "crs" in o else None
    return Heightfield(path, values=values, variable=variable, crop=_crop(r, o, key),
                       resample=_resample(r, o, key), crs=crs,
                       projection=r.string(o, "projection", key, default="utm",
                                           choices=GRID_PROJECTIONS))


def _crop(r: _Reader, o: dict[str, Any], key: str) -> GridCrop | None:
    if "crop" not in o:
        return None
    k = f"{key}.crop"
    d = r.check_keys(o["crop"], k, CROP_KEYS)
    lo, hi = r.vector(d, "min", k, n=2), r.vector(d, "max", k, n=2)
    frame = r.string(d, "crs", k, default="lonlat", choices=CROP_FRAMES)
    for a, axis in enumerate("xy"):
        if hi[a] <= lo[a]:
            raise r.fail(f"{k}.max", f"{axis} must exceed crop.min ({hi[a]:g} <= {lo[a]:g})")
    if frame == "lonlat":
        for name, (lon, lat) in (("min", lo), ("max", hi)):
            if not -90.0 <= lat <= 90.0:
                raise r.fail(f"{k}.{name}[1]", f"a latitude must lie in -90..90, got {lat:g}")
            if not -180.0 <= lon <= 360.0:
                raise r.fail(f"{k}.{name}[0]", f"a longitude must lie in -180..360, got {lon:g}")
    return GridCrop(min=lo, max=hi, crs=frame)


def _resample(r: _Reader, o: dict[str, Any], key: str) -> tuple[float, float] | None:
    if "resample" not in o:
        return None
    k = f"{key}.resample"
    value = o["resample"]
    if isinstance(value, list):
        cell = r.vector(o, "resample", key, n=2)
    else:
        cell = (r.finite(value, k),) * 2
    for a, size in enumerate(cell):
        if size <= 0:
            raise r.fail(k, f"cell size must be > 0, got {size:g}")
    return cell


def _energy(r: _Reader, robot_d: dict[str, Any], rkey: str) -> dict[str, float]:
    """A manifest entry's energy keys: ``energy_j`` [J] (> 0), and with it ``transit_j_per_m``
    [J/m] and ``ping_j`` [J] (>= 0, default 0); none of them: no energy limit."""
    if "energy_j" not in robot_d:
        for name in ("transit_j_per_m", "ping_j"):
            if name in robot_d:
                raise r.fail(f"{rkey}.{name}", "needs energy_j (the battery [J]) in the same "
                             "manifest entry: without it the robot has no energy limit")
        return {}
    top = MAX_ENERGY
    return {"energy_j": r.number(robot_d, "energy_j", rkey, positive=True, maximum=top),
            "transit_j_per_m": r.number(robot_d, "transit_j_per_m", rkey, default=0.0,
                                        nonnegative=True, maximum=top),
            "ping_j": r.number(robot_d, "ping_j", rkey, default=0.0, nonnegative=True, maximum=top)}


def _ranges(r: _Reader, data: dict[str, Any]) -> str:
    """``sensing.ranges`` alone (the manifests need it before the rest of ``[sensing]``)."""
    d = data.get("sensing", {})
    if not isinstance(d, dict):
        return "paper"  # _sensing names the problem
    return r.string(d, "ranges", "sensing", default="paper", choices=RANGE_MODES)


def _acoustics(r: _Reader, data: dict[str, Any]) -> Acoustics | None:
    """``[acoustics]``, the link budget: each value within :data:`ACOUSTIC_BOUNDS`; the
    water keys (:data:`FG_KEYS`) only with ``absorption = "francois-garrison"``."""
    if "acoustics" not in data:
        return None
    k = "acoustics"
    d = r.check_keys(data[k], k, TABLE_KEYS[k])
    absorption = r.string(d, "absorption", k, default="thorp", choices=ABSORPTION_MODELS)
    if absorption != "francois-garrison":
        for name in FG_KEYS:
            if name in d:
                raise r.fail(f"{k}.{name}", f'applies only to absorption = "francois-garrison" '
                             f'(this table has absorption = "{absorption}")')
    defaults = {f.name: f.default for f in dataclasses.fields(Acoustics)}
    values: dict[str, Any] = {"absorption": absorption}
    for name, (lo, hi) in ACOUSTIC_BOUNDS.items():
        default = defaults[name]
        value = r.number(d, name, k, default=None if default is dataclasses.MISSING else default)
        if not lo <= value <= hi:
            raise r.fail(f"{k}.{name}", f"must lie in {lo:g} .. {hi:g}, got {value:g}")
        values[name] = value
    return Acoustics(**values)


def _current(r: _Reader, data: dict[str, Any]) -> Current | None:
    """``[current]``: exactly one of ``velocity`` [u, v, w] [m/s], ``profile`` (rows
    [z, u, v, w], z [m] strictly increasing) or ``file`` (a netCDF file, read by the engine)."""
    if "current" not in data:
        return None
    k = "current"
    d = r.check_keys(data[k], k, TABLE_KEYS[k])
    given = [name for name in ("velocity", "profile", "file") if name in d]
    if len(given) != 1:
        raise r.fail(k, "give exactly one of velocity, profile or file"
                     + (f" (got {' and '.join(given)})" if given else ""))
    if "velocity" in d:
        velocity = r.vector(d, "velocity", k)
        _check_current(r, velocity, f"{k}.velocity")
        return Current(velocity=velocity)
    if "file" in d:
        path = r.file(d, "file", k)
        if path.suffix.lower() != ".nc":
            raise r.fail(f"{k}.file", f"must be a netCDF file (.nc) holding u, v (and w) on x, y, "
                         f"z; got {path.name}")
        return Current(file=path)
    rows = d["profile"]
    full = f"{k}.profile"
    if not isinstance(rows, list) or not rows:
        raise r.fail(full, f"must be a non-empty list of [z, u, v, w] rows, got {_describe(rows)}")
    if len(rows) > MAX_PROFILE_ROWS:
        raise r.fail(full, f"{len(rows):,} rows; the limit is {MAX_PROFILE_ROWS:,}")
    profile: list[tuple[float, float, float, float]] = []
    for j, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != 4:
            raise r.fail(f"{full}[{j}]", f"must be [z, u, v, w] (4 numbers), got {_describe(row)}")
        z, u, v, w = (r.finite(x, f"{full}[{j}][{a}]") for a, x in enumerate(row))
        _check_current(r, (u, v, w), f"{full}[{j}]", first=1)
        if profile and z <= profile[-1][0]:
            raise r.fail(f"{full}[{j}][0]", f"depths must increase strictly, got z = {z:g} after "
                         f"{profile[-1][0]:g}")
        profile.append((z, u, v, w))
    return Current(profile=tuple(profile))


def _check_current(r: _Reader, uvw: tuple[float, ...], full: str, first: int = 0) -> None:
    for a, c in enumerate(uvw):
        if abs(c) > MAX_CURRENT:
            raise r.fail(f"{full}[{a + first}]", f"a current of {c:g} m/s is beyond the limit of "
                         f"{MAX_CURRENT:g} m/s")


def _sensing(r: _Reader, data: dict[str, Any]) -> Sensing:
    d = r.check_keys(data.get("sensing", {}), "sensing", TABLE_KEYS["sensing"])
    scheme = r.string(d, "scheme", "sensing", default="rotation", choices=SCHEMES)
    # Each scheme reads one count; the other one given would be silently ignored.
    unused = "q" if scheme == "rotation" else "steps"
    if unused in d:
        raise r.fail(f"sensing.{unused}", f"does not apply to scheme = {scheme!r} (rotation "
                     "uses steps, fibonacci uses q)")
    return Sensing(scheme=scheme,
                   steps=r.integer(d, "steps", "sensing", default=36, minimum=2,
                                   maximum=MAX_ROTATION_STEPS),
                   q=r.integer(d, "q", "sensing", default=1296, minimum=4, maximum=MAX_FIBONACCI_Q),
                   wall_probes=r.boolean(d, "wall_probes", "sensing", default=True),
                   body_radius=r.number(d, "body_radius", "sensing", default=0.5, nonnegative=True,
                                        maximum=MAX_BODY_RADIUS),
                   ranges=_ranges(r, data))


def _noise(r: _Reader, data: dict[str, Any]) -> Noise:
    d = r.check_keys(data.get("noise", {}), "noise", TABLE_KEYS["noise"])
    k = "noise"
    return Noise(placement_sigma=r.number(d, "placement_sigma", k, default=1.0, nonnegative=True),
                 bearing_sigma_deg=r.number(d, "bearing_sigma_deg", k, default=0.1, nonnegative=True),
                 range_sigma=r.number(d, "range_sigma", k, default=0.1, nonnegative=True),
                 depth_sigma=r.number(d, "depth_sigma", k, default=0.05, nonnegative=True),
                 elevation_sigma_deg=r.number(d, "elevation_sigma_deg", k, nonnegative=True)
                 if "elevation_sigma_deg" in d else None)


def _policy(r: _Reader, data: dict[str, Any], noise: Noise) -> Policy:
    d = r.check_keys(data.get("policy", {}), "policy", TABLE_KEYS["policy"])
    return Policy(frontier=r.string(d, "frontier", "policy", default="first", choices=POLICIES),
                  margin=r.number(d, "margin", "policy", default=3.0 * noise.placement_sigma,
                                  nonnegative=True),
                  correct_arrival=r.boolean(d, "correct_arrival", "policy", default=True))


def _delays(r: _Reader, data: dict[str, Any]) -> Delays:
    d = r.check_keys(data.get("delays", {}), "delays", TABLE_KEYS["delays"])
    t: _TimeLimits = {"nonnegative": True, "maximum": MAX_TIME}
    return Delays(path_search_s=r.number(d, "path_search_s", "delays", default=0.0, **t),
                  per_hop_s=r.number(d, "per_hop_s", "delays", default=0.0, **t),
                  ack_timeout_s=r.number(d, "ack_timeout_s", "delays", default=30.0, **t))


def _faults(r: _Reader, data: dict[str, Any]) -> Faults:
    d = r.check_keys(data.get("faults", {}), "faults", TABLE_KEYS["faults"])
    ids = d.get("ids", [])
    if not isinstance(ids, list):
        raise r.fail("faults.ids", f"must be a list of robot ids (integers >= 0), got {_typename(ids)}")
    for k, i in enumerate(ids):
        if isinstance(i, bool) or not isinstance(i, int) or i < 0:
            raise r.fail(f"faults.ids[{k}]", f"must be a robot id (an integer >= 0), got {i!r}")
        if i in ids[:k]:
            raise r.fail(f"faults.ids[{k}]", f"robot {i} is listed twice")
    if "break" in d and "ids" in d:
        raise r.fail("faults.ids", "give either break (a count drawn by the run's generator) "
                     "or ids, not both")
    return Faults(break_count=r.integer(d, "break", "faults", default=0, minimum=0),
                  break_ids=tuple(ids), replace=r.boolean(d, "replace", "faults", default=True),
                  relink=r.boolean(d, "relink", "faults", default=True),
                  at_s=r.number(d, "at_s", "faults", default=None, nonnegative=True) if "at_s" in d else None)


def _check_margin(r: _Reader, data: dict[str, Any], scene: Scene) -> None:
    """Targets lie at r_dc - margin from their host: the margin must leave a positive radius."""
    smallest = min(spec.r_dc for ship in scene.ships for spec in ship.robots)
    if scene.policy.margin >= smallest:
        given = "margin" in data.get("policy", {})
        how = "" if given else " (the default, 3 * noise.placement_sigma)"
        raise r.fail("policy.margin", f"must be smaller than the smallest r_dc ({smallest:g} m), "
                     f"got {scene.policy.margin:g}{how}")


def _check_steps(r: _Reader, data: dict[str, Any], scene: Scene) -> None:
    """Steps of dt the run may simulate, and the steps of the longest move (its waypoints are
    arrays of that length), within the limits, before the engine allocates anything."""
    steps = scene.time_limit_s / scene.dt
    if steps > MAX_STEPS:
        raise r.fail("dt", f"time_limit_s / dt = {steps:.3g} steps, more than the limit of "
                     f"{MAX_STEPS:,}: raise dt or lower time_limit_s")
    lo, hi = scene.workspace.min, scene.workspace.max
    diagonal = math.sqrt(sum((b - a) ** 2 for a, b in zip(lo, hi)))
    slowest = min(spec.speed for ship in scene.ships for spec in ship.robots)
    move = diagonal / (slowest * scene.dt)
    if move > MAX_MOVE_STEPS:
        key = "dt"
        for k, ship_d in enumerate(data["ships"]):
            manifest = ship_d.get("manifest")
            if isinstance(manifest, list):
                j = next((j for j, m in enumerate(manifest) if m.get("speed") == slowest), None)
                if j is not None:
                    key = f"ships[{k}].manifest[{j}].speed"
                    break
        raise r.fail(key, f"a robot at {slowest:g} m/s crossing the workspace ({diagonal:,.0f} m) "
                     f"takes {move:.3g} steps of dt = {scene.dt:g} s, more than the limit of "
                     f"{MAX_MOVE_STEPS:,}: raise the speed or dt")
    total = move * scene.robot_count
    if total > MAX_RUN_STEPS:
        raise r.fail("dt", f"{scene.robot_count:,} robots each crossing the workspace "
                     f"({diagonal:,.0f} m at {slowest:g} m/s) take {move:.3g} steps of dt = "
                     f"{scene.dt:g} s each, {total:.3g} in all, more than the limit of "
                     f"{MAX_RUN_STEPS:,} a run: raise dt (to {scene.dt * total / MAX_RUN_STEPS:.2g} s "
                     "or more)")


def _mesh_obstacle(r: _Reader, o: dict[str, Any], key: str) -> MeshFile:
    """A mesh obstacle: its file, how it is placed (``up_axis``, ``scale``, ``rotate``,
    ``translate``) and how an open mesh is closed (``pitch`` only with ``close = "voxel"`` or
    ``"below"``, ``thickness`` only with ``"surface"``, each required there; ``fill_holes``
    only with ``"below"``)."""
    path = _mesh_file(r, o, key)
    close = r.string(o, "close", key, default="none", choices=MESH_CLOSE_MODES)
    needs = {"pitch": ("voxel", "below"), "thickness": ("surface",)}
    sizes = {}
    for name, modes in needs.items():
        if close in modes:
            sizes[name] = r.number(o, name, key, positive=True)
        elif name in o:
            raise r.fail(f"{key}.{name}", f"applies only to {_modes(modes)} (this mesh has "
                         f'close = "{close}")')
    if "fill_holes" in o and close != "below":
        raise r.fail(f"{key}.fill_holes", f'applies only to close = "below" (this mesh has '
                     f'close = "{close}")')
    return MeshFile(path=path, scale=_mesh_scale(r, o, key),
                    translate=r.vector(o, "translate", key, default=(0.0, 0.0, 0.0)),
                    close=close, pitch=sizes.get("pitch"), thickness=sizes.get("thickness"),
                    up_axis=r.string(o, "up_axis", key, choices=MESH_UP_AXES)
                    if "up_axis" in o else None,
                    rotate=_mesh_rotate(r, o, key),
                    fill_holes=r.boolean(o, "fill_holes", key, default=False))


def _modes(modes: tuple[str, ...]) -> str:
    return " or ".join(f'close = "{m}"' for m in modes)


def _mesh_scale(r: _Reader, o: dict[str, Any], key: str) -> float | tuple[float, float, float]:
    """``scale``: one factor, or one per scene axis ([sx, sy, sz], as a Gazebo ``<scale>``)."""
    value = o.get("scale", 1.0)
    if not isinstance(value, list):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise r.fail(f"{key}.scale", f"must be a number or a list of 3 numbers [sx, sy, sz], "
                         f"got {_typename(value)}")
        return r.number(o, "scale", key, default=1.0, positive=True)
    factors = r.vector(o, "scale", key)
    for a, f in enumerate(factors):
        if f <= 0:
            raise r.fail(f"{key}.scale[{a}]", f"must be > 0, got {f:g}")
    return factors


def _mesh_rotate(r: _Reader, o: dict[str, Any], key: str) -> tuple[float, float, float]:
    """``rotate``: three angles [deg], each in -360..360."""
    angles = r.vector(o, "rotate", key, default=(0.0, 0.0, 0.0))
    for a, angle in enumerate(angles):
        if abs(angle) > 360.0:
            raise r.fail(f"{key}.rotate[{a}]", f"an angle in degrees must lie in -360..360, "
                         f"got {angle:g}")
    return angles


def _mesh_file(r: _Reader, o: dict[str, Any], key: str) -> Path:
    """The mesh file, with its triangle count checked from its header where the format gives
    one (binary STL, PLY) or by counting face lines (OBJ), before any mesh is built."""
    path = r.file(o, "file", key)
    faces = None
    try:
        suffix = path.suffix.lower()
        with open(path, "rb") as f:
            head = f.read(512)
            if suffix == ".stl" and not head[:5].lower().startswith(b"solid") and len(head) >= 84:
                faces = int.from_bytes(head[80:84], "little")
            elif suffix == ".ply":
                for line in head.split(b"\n"):
                    parts = line.split()
                    if len(parts) == 3 and parts[:2] == [b"element", b"face"] and parts[2].isdigit():
                        faces = int(parts[2])
            elif suffix in (".obj", ".stl"):
                f.seek(0)
                token = b"f " if suffix == ".obj" else b"facet"
                faces = sum(line.lstrip().startswith(token) for line in f)
    except OSError as err:
        raise r.fail(f"{key}.file", f"cannot read: {err.strerror or err}") from None
    if faces is not None and faces > MAX_MESH_FACES:
        raise r.fail(f"{key}.file", f"{path.name} has {faces:,} faces; the limit is "
                     f"{MAX_MESH_FACES:,} (decimate the mesh)")
    return path


def _check_faults(r: _Reader, scene: Scene) -> None:
    n = scene.robot_count
    if scene.faults.break_count > n:
        raise r.fail("faults.break", f"cannot break {scene.faults.break_count} robots: the ships "
                     f"carry {n}")
    for k, i in enumerate(scene.faults.break_ids):
        if i >= n:
            raise r.fail(f"faults.ids[{k}]", f"no robot {i}: ids run from 0 to {n - 1}")
