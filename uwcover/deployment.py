"""The deployment record of a run and its JSON file format, ``uwcover.deployment/1``.

The public contract between the engine and everything downstream (the verifier, the plots,
other people's tools). ``schemas/deployment-1.schema.json`` describes the same format; the
tests validate engine output against it. Other tools may write only ``schema``, ``scene`` and
``robots`` with ``position`` and ``r_dc``: :func:`read` accepts that and fills the rest.

Positions are metres in the scene frame (z = 0 at the sea surface, depth grows with z).
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from uwcover.errors import InputError, read_bounded
from uwcover.files import is_special, write_text_atomic
from uwcover.limits import MAX_ROBOTS as SCENE_MAX_ROBOTS

SCHEMA = "uwcover.deployment/1"
ROBOT_STATUSES = ("placed", "moving", "broken", "in_ship")  # moving: stopped by the time limit
RUN_STATUSES = ("complete", "out_of_robots", "stalled", "time_limit", "external")
#: Localization methods a robot's ``estimates`` may hold: ``literal`` (Algorithm 1 line 15 as
#: written: the frontierPoint's coordinates), ``chain`` (Theorem 2: host's estimate plus the
#: USBL fix), ``cooperative`` (least squares over every USBL fix, anchored at the ships' GPS).
ESTIMATE_METHODS = ("literal", "chain", "cooperative")

Vec = list[float]

if TYPE_CHECKING:  # for the annotations only
    from collections.abc import Callable

    from numpy.typing import DTypeLike

    #: What :func:`from_json` hands its readers: ``fail(key, problem)`` builds the error to raise.
    _Fail = Callable[[str, str], InputError]


@dataclass
class RobotRecord:
    """One robot. ``position`` is the true final position, ``estimate`` the localized one
    (chained from the ship's GPS through USBL, Theorem 2); both ``None`` while ``in_ship``."""

    id: int
    r_dc: float                         # [m]
    position: Vec | None                # [m]
    ship: int | None = None             # index into Deployment.ships
    index: int | None = None            # drop order within its ship, 1-based
    speed: float | None = None          # [m/s]
    status: str = "placed"
    estimate: Vec | None = None         # [m]
    target: Vec | None = None           # the frontier-derived target [m]
    path: list[Vec] = field(default_factory=list)  # waypoints travelled, drop point first [m]
    t_drop: float | None = None         # [s]
    t_arrive: float | None = None       # [s]
    host: int | None = None             # id of the robot whose frontierPoint it took
    hops: int | None = None             # directed hops from its ship's first robot
    replaces: int | None = None         # id of the broken robot it replaced
    #: Position estimates by localization method (:data:`ESTIMATE_METHODS`) [m]; ``None`` in
    #: files written before 0.3 and for robots never localized. ``estimate`` is the engine's own.
    estimates: dict[str, Vec] | None = None
    #: Sensing range r_d and communication range r_c [m], kept apart (``sensing.ranges =
    #: "separate"``); ``None``: the paper's one range, r_dc, for both. r_dc = min(r_d, r_c).
    r_d: float | None = None
    r_c: float | None = None
    #: Energy used and left [J] (a robot with a battery, manifest ``energy_j``); ``None``: no
    #: energy limit.
    energy_used_j: float | None = None
    energy_left_j: float | None = None

    @property
    def sensing_range(self) -> float:
        """The range coverage is judged with [m]: r_d, else r_dc."""
        return self.r_dc if self.r_d is None else self.r_d

    @property
    def link_range(self) -> float:
        """The range links are judged with [m]: r_c, else r_dc."""
        return self.r_dc if self.r_c is None else self.r_c


#: Keys of a robot written only when set (files without them keep their bytes), each after
#: the key named: the ranges after r_dc, the energy after t_arrive.
OPTIONAL_ROBOT_KEYS = {"r_d": "r_dc", "r_c": "r_d", "energy_used_j": "t_arrive",
                       "energy_left_j": "energy_used_j"}


@dataclass
class ShipRecord:
    name: str
    position: Vec                       # [m], GPS
    robots: int                         # carried at the start
    dropped: int = 0


@dataclass
class Deployment:
    """A whole run. ``edges`` are directed links ``[from_id, to_id, weight_m]`` of the
    traversable graph at the end; ``pings`` counts acoustic pings by purpose."""

    robots: list[RobotRecord]
    scene: str | None = None            # path, relative to the deployment file when written
    scene_sha256: str | None = None
    seed: int | None = None
    engine_version: str | None = None
    ships: list[ShipRecord] = field(default_factory=list)
    edges: list[list[float]] = field(default_factory=list)
    pings: dict[str, int] = field(default_factory=dict)
    mission_time_s: float | None = None
    status: str = "external"
    policy: str | None = None
    margin: float | None = None
    steps: int | None = None            # dt steps simulated
    frontier_left: int | None = None    # frontierPoints still open at the end
    reports_lost: int | None = None     # arrival reports with no directed route to the ship
    #: SHA-256 of every file the scene references (meshes, grids), keyed by the path as the
    #: scene names it; ``None`` in files written before 0.3 (then only the TOML is compared).
    files_sha256: dict[str, str] | None = None
    schema: str = SCHEMA

    def placed(self) -> list[RobotRecord]:
        """Robots in the water and working."""
        return [r for r in self.robots if r.status == "placed"]

    def positions(self) -> np.ndarray:
        """True positions of placed robots, ``(n, 3) float`` [m]."""
        return np.array([r.position for r in self.placed()], dtype=float).reshape(-1, 3)

    def radii(self) -> np.ndarray:
        """r_dc of placed robots, ``(n,) float`` [m]."""
        return np.array([r.r_dc for r in self.placed()], dtype=float)

    def sensing_radii(self) -> np.ndarray:
        """r_d of placed robots (r_dc where the record keeps one range), ``(n,) float`` [m]."""
        return np.array([r.sensing_range for r in self.placed()], dtype=float)

    def link_radii(self) -> np.ndarray:
        """r_c of placed robots (r_dc where the record keeps one range), ``(n,) float`` [m]."""
        return np.array([r.link_range for r in self.placed()], dtype=float)

    def estimates(self, method: str | None = None) -> np.ndarray:
        """Localized positions of placed robots, ``(n, 3) float`` [m] (NaN where unknown):
        ``estimate``, or with ``method`` (one of :data:`ESTIMATE_METHODS`) that method's."""
        if method is not None and method not in ESTIMATE_METHODS:
            raise ValueError(f"method must be one of {', '.join(ESTIMATE_METHODS)}, got {method!r}")

        def of(r: RobotRecord) -> Vec | None:
            if method is None:
                return r.estimate
            return (r.estimates or {}).get(method)

        return np.array([v if (v := of(r)) is not None else [np.nan] * 3
                         for r in self.placed()], dtype=float).reshape(-1, 3)

    def table(self) -> dict[str, np.ndarray]:
        """Every robot as columns of equal length (no pandas needed; ``pandas.DataFrame(
        dep.table())`` makes a frame): ``id``, ``ship``, ``index``, ``status``, ``r_dc`` [m],
        ``speed`` [m/s], ``x``, ``y``, ``z`` and ``est_x``, ``est_y``, ``est_z`` [m] (NaN in
        the ship), ``t_drop``, ``t_arrive`` [s] (NaN when not), ``host``, ``hops`` (-1 when
        none)."""
        def col(name: str, dtype: DTypeLike, missing: float | str) -> np.ndarray:
            return np.array([missing if getattr(r, name) is None else getattr(r, name)
                             for r in self.robots], dtype=dtype)

        def xyz(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            v = np.array([getattr(r, name) if getattr(r, name) is not None else [np.nan] * 3
                          for r in self.robots], dtype=float).reshape(-1, 3)
            return v[:, 0], v[:, 1], v[:, 2]

        x, y, z = xyz("position")
        ex, ey, ez = xyz("estimate")
        return {"id": col("id", np.int64, -1), "ship": col("ship", np.int64, -1),
                "index": col("index", np.int64, -1), "status": col("status", object, ""),
                "r_dc": col("r_dc", float, np.nan), "speed": col("speed", float, np.nan),
                "x": x, "y": y, "z": z, "est_x": ex, "est_y": ey, "est_z": ez,
                "t_drop": col("t_drop", float, np.nan), "t_arrive": col("t_arrive", float, np.nan),
                "host": col("host", np.int64, -1), "hops": col("hops", np.int64, -1)}

    def __repr__(self) -> str:
        placed = sum(r.status == "placed" for r in self.robots)
        return (f"Deployment(scene={self.scene!r}, seed={self.seed}, status={self.status!r}, "
                f"robots={len(self.robots)}, placed={placed}, edges={len(self.edges)}, "
                f"mission_time_s={self.mission_time_s})")

    def _repr_html_(self) -> str:
        """A notebook's view: a compact table of the scene, seed, status, robots placed (of
        those carried), links and mission time."""
        from html import escape

        placed = sum(r.status == "placed" for r in self.robots)
        broken = sum(r.status == "broken" for r in self.robots)
        rows = [("scene", Path(self.scene).stem if self.scene else "(none named)"), ("seed", self.seed),
                ("status", self.status),
                ("robots placed", f"{placed} of {len(self.robots)}" + (f" ({broken} broken)" if broken else "")),
                ("links (edges)", len(self.edges)),
                ("mission time", "" if self.mission_time_s is None else f"{self.mission_time_s:,.0f} s"),
                ("policy", self.policy or "")]
        body = "".join(f"<tr><th style='text-align:left'>{escape(k)}</th><td style='text-align:left'>"
                       f"{escape(str(v))}</td></tr>" for k, v in rows if v not in (None, ""))
        return f"<table class='uwcover-deployment'><caption style='text-align:left'><b>Deployment</b></caption>{body}</table>"

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        order = ["schema", "scene", "scene_sha256", "seed", "engine_version", "status",
                 "mission_time_s", "steps", "policy", "margin", "frontier_left", "reports_lost", "pings",
                 "ships", "robots", "edges"]
        out = {k: data[k] for k in order}
        out["robots"] = [_robot_json(r) for r in out["robots"]]
        if self.files_sha256 is not None:  # files without it keep their bytes
            out = {**{k: out[k] for k in order[:3]}, "files_sha256": dict(sorted(self.files_sha256.items())),
                   **{k: out[k] for k in order[3:]}}
        return out


def _robot_json(robot: dict[str, Any]) -> dict[str, Any]:
    """A robot's JSON object: the :data:`OPTIONAL_ROBOT_KEYS` left out when ``None``, and
    placed after the key each follows when set."""
    base = {k: v for k, v in robot.items() if k not in OPTIONAL_ROBOT_KEYS}
    extra = {k: robot[k] for k in OPTIONAL_ROBOT_KEYS if robot.get(k) is not None}
    if not extra:
        return base
    out: dict[str, Any] = {}
    for k, v in base.items():
        out[k] = v
        follow = k
        while True:  # the chain r_dc -> r_d -> r_c, t_arrive -> energy_used_j -> energy_left_j
            nxt = next((e for e, after in OPTIONAL_ROBOT_KEYS.items() if after == follow), None)
            if nxt is None:
                break
            if nxt in extra:
                out[nxt] = extra[nxt]
            follow = nxt
    return out


def write(deployment: Deployment, path: str | Path, *, relative_to: str | Path | None = None) -> None:
    """Write ``deployment`` to ``path`` atomically (temp file + rename), scene path made
    relative to the file's folder (or to ``relative_to``, the folder the file is published
    into when ``path`` is a staging name). Same record, same bytes."""
    path = Path(path)
    if not is_special(path):
        path.parent.mkdir(parents=True, exist_ok=True)
    data = deployment.to_json()
    if data["scene"] is not None:
        base = Path(relative_to) if relative_to is not None else path.parent
        data["scene"] = os.path.relpath(Path(data["scene"]).resolve(), base.resolve())
    text = _NUMBER_LIST.sub(_inline, json.dumps(data, indent=1, allow_nan=False)) + "\n"
    write_text_atomic(path, text)


# A JSON array holding only numbers, spread over lines by indent=1: written on one line.
_NUMBER_LIST = re.compile(r"\[\s*(-?[0-9][-+0-9.eE]*(?:,\s*-?[0-9][-+0-9.eE]*)*)\s*\]")


def _inline(match: re.Match[str]) -> str:
    return "[" + ", ".join(x.strip() for x in match.group(1).split(",")) + "]"


#: Limits of the format, checked while reading (the JSON Schema states the same ones).
MAX_ID = 2**63 - 1             # ids and counts fit an int64
MAX_COORDINATE = 1.0e7         # |coordinate|, r_dc, weights [m]
MAX_TIME = 1.0e9               # t_drop, t_arrive, mission_time_s [s]
MAX_SPEED = 1.0e7              # [m/s]
MAX_ENERGY = 1.0e15            # energy_used_j, energy_left_j [J]
#: r_dc must equal min(r_d, r_c) to this relative tolerance (a writer rounding its numbers).
RANGE_RTOL = 1e-9
MAX_NAME = 255                 # characters of a ship name, policy, engine version
MAX_PATH = 4096                # characters of the scene path
#: Robots in one file: the scene format's limit on robots of all ships, since no run places
#: more. Counted while the JSON is parsed, so a file of 600,000 robots stops at robot 100,001.
MAX_ROBOTS = SCENE_MAX_ROBOTS
MAX_SHIPS = 100_000
MAX_EDGES = 50_000_000
MAX_WAYPOINTS = 1_000_000      # waypoints of one robot's path
#: A deployment JSON file: reading stops one byte past this. An engine record takes about
#: 750 bytes a robot (paths and edges included), so MAX_ROBOTS robots fit three times over.
MAX_FILE_BYTES = 256 * 2**20
#: A robots CSV: reading stops one byte past this (100,000 lines of four long numbers fit).
MAX_CSV_BYTES = 64 * 2**20
#: Digits of a JSON integer: more than any count or coordinate the format allows (2^63 has
#: 19); Python refuses to convert 4300 and more, and a longer one is no value of the format.
MAX_DIGITS = 40
_SHA256 = re.compile(r"^([0-9a-f]{64})?$")
_SHA256_FULL = re.compile(r"^[0-9a-f]{64}$")


def read(path: str | Path) -> Deployment:
    """Read and validate a deployment JSON file. Raises :class:`InputError`.

    The ``scene`` path in the result is resolved against the file's folder. Reading stops
    one byte past :data:`MAX_FILE_BYTES`, parsing at robot ``MAX_ROBOTS + 1``; a key given
    twice in one object, an integer of more than :data:`MAX_DIGITS` digits and a string
    holding a lone UTF-16 surrogate (``"\\ud800"``, which no file name or text can carry) are
    refused. A UTF-8 byte order mark is skipped.
    """
    path = Path(path)
    raw = read_bounded(path, MAX_FILE_BYTES, "deployment file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(path, "", f"not valid JSON: not UTF-8 text (byte {err.start})") from None
    try:
        hook = _ObjectHook(surrogates=_SURROGATE_ESCAPE.search(text) is not None)
        data = json.loads(text, object_pairs_hook=hook, parse_int=_parse_int)
    except _Refused as err:
        raise InputError(path, err.key, err.problem) from None
    except RecursionError:
        raise InputError(path, "", "not a deployment: JSON nested too deeply") from None
    except ValueError as err:  # JSONDecodeError, and any conversion json itself refuses
        raise InputError(path, "", f"not valid JSON: {err}") from None
    return from_json(data, path)


class _Refused(Exception):
    """Raised inside the JSON parser to stop it: ``key`` and ``problem`` for the InputError."""

    def __init__(self, key: str, problem: str):
        super().__init__(problem)
        self.key, self.problem = key, problem


class _HugeInt:
    """An integer literal of more than :data:`MAX_DIGITS` digits, kept unconverted so the
    validation names its key (Python would spend quadratic time, or refuse, converting it)."""

    def __init__(self, digits: int):
        self.digits = digits

    def __repr__(self) -> str:
        return f"an integer of {self.digits:,} digits"


def _parse_int(text: str) -> int | _HugeInt:
    digits = len(text) - text.startswith("-")
    return int(text) if digits <= MAX_DIGITS else _HugeInt(digits)


class _ObjectHook:
    """``object_pairs_hook`` of :func:`read`: refuses duplicate keys and lone surrogates, and
    counts robot objects (those with an ``r_dc``) so parsing stops past :data:`MAX_ROBOTS`."""

    def __init__(self, surrogates: bool = True) -> None:
        self.robots = 0
        self.surrogates = surrogates

    def __call__(self, pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        obj: dict[str, Any] = {}
        for key, value in pairs:
            if key in obj:
                raise _Refused(_safe_key(key), "given twice in one object (a duplicate JSON key: "
                               "which value is meant?)")
            if self.surrogates and (_lone_surrogate(key) or
                                    (isinstance(value, str) and _lone_surrogate(value))):
                raise _Refused(_safe_key(key), "holds a lone UTF-16 surrogate (\\ud800-\\udfff "
                               "unpaired): not text")
            obj[key] = value
        if "r_dc" in obj:
            self.robots += 1
            if self.robots > MAX_ROBOTS:
                raise _Refused("robots", f"more than {MAX_ROBOTS:,} robots (parsing stopped at "
                               f"robot {MAX_ROBOTS + 1:,}); the limit is {MAX_ROBOTS:,}, the "
                               "scene format's")
        return obj


#: A surrogate can enter a decoded string only through a ``\uD800``-``\uDFFF`` escape (UTF-8
#: bytes cannot carry one): without such an escape in the text, no string needs the check.
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89abcdefABCDEF]")


def _lone_surrogate(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def _safe_key(key: str) -> str:
    """A key as an error message may show it: printable (lone surrogates escaped), short."""
    return _short_key(key.encode("utf-8", "backslashreplace").decode("utf-8"))


def from_json(data: Any, path: str | Path = "<deployment>") -> Deployment:
    """Validate a parsed deployment document: everything the JSON Schema
    ``schemas/deployment-1.schema.json`` requires (the tests check that both reject the same
    documents), and what a schema cannot say: robot ids unique, edges between known robots.
    Raises :class:`InputError` naming the key."""
    path = Path(path)

    def fail(key: str, problem: str) -> InputError:
        return InputError(path, key, problem)

    if not isinstance(data, dict):
        raise fail("", "top level must be a JSON object")
    if data.get("schema") != SCHEMA:
        raise fail("schema", f"must be {SCHEMA!r}, got {_short(data.get('schema'))}")
    known = set(Deployment.__dataclass_fields__)
    unknown = sorted(set(data) - known)
    if unknown:
        raise fail(_short_key(unknown[0]), "unknown key")
    robots_d = data.get("robots")
    if not isinstance(robots_d, list):
        raise fail("robots", "missing or not a list")
    if len(robots_d) > MAX_ROBOTS:  # robots without r_dc pass the parser's count
        raise fail("robots", f"{len(robots_d):,} robots; the limit is {MAX_ROBOTS:,}, the scene format's")
    robot_keys = set(RobotRecord.__dataclass_fields__)
    robots = []
    seen: set[int] = set()
    for k, rd in enumerate(robots_d):
        key = f"robots[{k}]"
        if not isinstance(rd, dict):
            raise fail(key, "must be an object")
        unknown = sorted(set(rd) - robot_keys)
        if unknown:
            raise fail(f"{key}.{_short_key(unknown[0])}", "unknown key")
        if "r_dc" not in rd:
            raise fail(f"{key}.r_dc", "missing (required)")
        rid = _count(rd["id"], f"{key}.id", fail) if "id" in rd else k
        if rid in seen:
            raise fail(f"{key}.id", f"duplicate robot id {rid}")
        seen.add(rid)
        status = rd.get("status", "placed")
        if not isinstance(status, str) or status not in ROBOT_STATUSES:
            raise fail(f"{key}.status", f"must be one of {', '.join(ROBOT_STATUSES)}; got {_short(status)}")
        r_dc = _number(rd["r_dc"], f"{key}.r_dc", fail, positive=True)
        needs_position = status != "in_ship"
        position = _vec(rd.get("position"), f"{key}.position", fail, required=needs_position)
        rec = RobotRecord(id=rid, r_dc=r_dc, position=position, status=status)
        rec.estimate = _vec(rd.get("estimate"), f"{key}.estimate", fail, required=False)
        rec.target = _vec(rd.get("target"), f"{key}.target", fail, required=False)
        rec.estimates = _estimates(rd.get("estimates"), f"{key}.estimates", fail)
        rec.r_d, rec.r_c = _ranges(rd, r_dc, key, fail)
        for name in ("energy_used_j", "energy_left_j"):
            if rd.get(name) is not None:
                setattr(rec, name, _number(rd[name], f"{key}.{name}", fail, nonnegative=True,
                                           limit=MAX_ENERGY))
        path_d = rd.get("path", [])
        if not isinstance(path_d, list):
            raise fail(f"{key}.path", "must be a list of [x, y, z] waypoints")
        if len(path_d) > MAX_WAYPOINTS:
            raise fail(f"{key}.path", f"{len(path_d):,} waypoints; the limit is {MAX_WAYPOINTS:,}")
        rec.path = [_vec(p, f"{key}.path[{j}]", fail, required=True) for j, p in enumerate(path_d)]
        if rd.get("speed") is not None:
            rec.speed = _number(rd["speed"], f"{key}.speed", fail, positive=True, limit=MAX_SPEED)
        for name in ("t_drop", "t_arrive"):
            if rd.get(name) is not None:
                setattr(rec, name, _number(rd[name], f"{key}.{name}", fail, nonnegative=True, limit=MAX_TIME))
        for name in ("ship", "index", "host", "hops", "replaces"):
            value = rd.get(name)
            if value is not None:
                value = _count(value, f"{key}.{name}", fail, minimum=1 if name == "index" else 0)
            setattr(rec, name, value)
        robots.append(rec)

    dep = Deployment(robots=robots)
    scene = data.get("scene")
    if scene is not None:
        if not isinstance(scene, str):
            raise fail("scene", "must be a path string")
        if len(scene) > MAX_PATH or "\0" in scene:
            raise fail("scene", f"not a usable path ({len(scene):,} characters; the limit is {MAX_PATH})")
        scene_path = Path(scene)
        if not scene_path.is_absolute():
            try:
                scene_path = (path.parent / scene_path).resolve()
            except (OSError, RuntimeError) as err:  # RuntimeError: a symlink loop
                raise fail("scene", f"cannot resolve {_short(scene)}: {err}") from None
        dep.scene = str(scene_path)
    for name in ("scene_sha256", "engine_version", "policy"):
        value = data.get(name)
        if value is not None:
            if not isinstance(value, str):
                raise fail(name, "must be a string")
            if len(value) > MAX_NAME:
                raise fail(name, f"{len(value):,} characters; the limit is {MAX_NAME}")
            if name == "scene_sha256" and not _SHA256.match(value):
                raise fail(name, "must be 64 hexadecimal digits (lower case) or empty")
        setattr(dep, name, value)
    files = data.get("files_sha256")
    if files is not None:
        if not isinstance(files, dict):
            raise fail("files_sha256", "must be an object of file -> SHA-256")
        for name, digest in files.items():
            if len(name) > MAX_PATH or not isinstance(digest, str) or not _SHA256_FULL.match(digest):
                raise fail(f"files_sha256.{_short_key(name)}", "must be 64 hexadecimal digits (lower case)")
        dep.files_sha256 = dict(files)
    status = data.get("status", "external")
    if not isinstance(status, str) or status not in RUN_STATUSES:
        raise fail("status", f"must be one of {', '.join(RUN_STATUSES)}; got {_short(status)}")
    dep.status = status
    seed = data.get("seed")
    if seed is not None:
        seed = _count(seed, "seed", fail, minimum=-MAX_ID - 1)
    dep.seed = seed
    for name in ("steps", "frontier_left", "reports_lost"):
        value = data.get(name)
        setattr(dep, name, None if value is None else _count(value, name, fail))
    for name, limit in (("mission_time_s", MAX_TIME), ("margin", MAX_COORDINATE)):
        if data.get(name) is not None:
            setattr(dep, name, _number(data[name], name, fail, nonnegative=True, limit=limit))
    ships_d = data.get("ships", [])
    if not isinstance(ships_d, list):
        raise fail("ships", "must be a list")
    if len(ships_d) > MAX_SHIPS:
        raise fail("ships", f"{len(ships_d):,} ships; the limit is {MAX_SHIPS:,}")
    for k, sd in enumerate(ships_d):
        key = f"ships[{k}]"
        if not isinstance(sd, dict) or not {"name", "position", "robots"} <= set(sd):
            raise fail(key, "must be an object with name, position and robots")
        unknown = sorted(set(sd) - set(ShipRecord.__dataclass_fields__))
        if unknown:
            raise fail(f"{key}.{_short_key(unknown[0])}", "unknown key")
        name = sd["name"]
        if not isinstance(name, str):
            raise fail(f"{key}.name", "must be a string")
        if len(name) > MAX_NAME:
            raise fail(f"{key}.name", f"{len(name):,} characters; the limit is {MAX_NAME}")
        dep.ships.append(ShipRecord(name=name,
                                    position=_vec(sd["position"], f"{key}.position", fail, required=True),
                                    robots=_count(sd["robots"], f"{key}.robots", fail),
                                    dropped=_count(sd.get("dropped", 0), f"{key}.dropped", fail)))
    edges = data.get("edges", [])
    if not isinstance(edges, list):
        raise fail("edges", "must be a list of [from_id, to_id, weight]")
    if len(edges) > MAX_EDGES:
        raise fail("edges", f"{len(edges):,} edges; the limit is {MAX_EDGES:,}")
    for k, e in enumerate(edges):
        if not (isinstance(e, list) and len(e) == 3):
            raise fail(f"edges[{k}]", "must be [from_id, to_id, weight]")
        a = _count(e[0], f"edges[{k}][0]", fail)
        b = _count(e[1], f"edges[{k}][1]", fail)
        w = _number(e[2], f"edges[{k}][2]", fail, nonnegative=True)
        for j, rid in ((0, a), (1, b)):
            if rid not in seen:
                raise fail(f"edges[{k}][{j}]", f"no robot has id {rid}")
        dep.edges.append([a, b, w])
    pings = data.get("pings", {})
    if not isinstance(pings, dict):
        raise fail("pings", "must be an object of integer counts")
    dep.pings = {name: _count(v, f"pings.{_short_key(name)}", fail) for name, v in pings.items()}
    return dep


def _short(value: Any) -> str:
    """``repr(value)``, cut to a readable length (a hostile file may hold megabytes)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _short_key(key: str) -> str:
    return key if len(key) <= 80 else key[:77] + "..."


def read_robots_csv(path: str | Path) -> Deployment:
    """Read a deployment made elsewhere: one robot a line, ``x,y,z,r_dc`` [m], header optional.
    Reading stops one byte past :data:`MAX_CSV_BYTES`; more than :data:`MAX_ROBOTS` lines of
    robots are refused before any is parsed. A UTF-8 byte order mark is skipped."""
    path = Path(path)
    raw = read_bounded(path, MAX_CSV_BYTES, "robots CSV")
    try:
        lines = raw.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError:
        raise InputError(path, "", "not a UTF-8 text file") from None
    rows = sum(1 for line in lines if line.strip())
    if rows > MAX_ROBOTS + 1:
        raise InputError(path, "", f"{rows:,} lines of robots; the limit is {MAX_ROBOTS:,} robots "
                         "(one a line, after an optional header), the scene format's")
    robots: list[RobotRecord] = []
    for lineno, row in enumerate(csv.reader(lines), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if lineno == 1 and not _is_float(row[0]):
            if [c.strip().lower() for c in row] != ["x", "y", "z", "r_dc"]:
                raise InputError(path, "line 1", f"header must be x,y,z,r_dc, got {_short(','.join(row))}")
            continue
        if len(row) != 4:
            raise InputError(path, f"line {lineno}", f"expected 4 columns x,y,z,r_dc, got {len(row)}")
        try:
            x, y, z, r = (float(c) for c in row)
        except ValueError:
            raise InputError(path, f"line {lineno}", f"not numbers: {_short(','.join(row))}") from None
        if not all(math.isfinite(v) for v in (x, y, z, r)):
            raise InputError(path, f"line {lineno}", "values must be finite")
        if not all(abs(v) <= MAX_COORDINATE for v in (x, y, z, r)):
            raise InputError(path, f"line {lineno}", f"values must be within {MAX_COORDINATE:g} m in magnitude")
        if r <= 0:
            raise InputError(path, f"line {lineno}", f"r_dc must be > 0, got {r:g}")
        robots.append(RobotRecord(id=len(robots), r_dc=r, position=[x, y, z]))
        if len(robots) > MAX_ROBOTS:  # a header-less file of MAX_ROBOTS + 1 lines
            raise InputError(path, f"line {lineno}", f"more than {MAX_ROBOTS:,} robots; the limit "
                             f"is {MAX_ROBOTS:,}, the scene format's")
    if not robots:
        raise InputError(path, "", "no robots in file")
    return Deployment(robots=robots)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _number(value: object, key: str, fail: _Fail, *, positive: bool = False, nonnegative: bool = False,
            limit: float = MAX_COORDINATE) -> float:
    if isinstance(value, _HugeInt):
        raise fail(key, f"{value!r} is beyond the limit of {limit:g} in magnitude")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(key, f"must be a number, got {_short(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise fail(key, f"must be at most {limit:g} in magnitude") from None
    if not math.isfinite(value):
        raise fail(key, "must be finite")
    if positive and value <= 0:
        raise fail(key, f"must be > 0, got {value:g}")
    if nonnegative and value < 0:
        raise fail(key, f"must be >= 0, got {value:g}")
    if abs(value) > limit:
        raise fail(key, f"{value:g} is beyond the limit of {limit:g} in magnitude")
    return value


def _ranges(rd: dict[str, Any], r_dc: float, key: str,
            fail: _Fail) -> tuple[float | None, float | None]:
    """A robot's ``r_d`` and ``r_c`` (``None`` when absent): each > 0; one absent reads as
    r_dc, so each given one is at least r_dc, and with both r_dc is their minimum."""
    out: list[float | None] = []
    for name in ("r_d", "r_c"):
        value = rd.get(name)
        if value is None:
            out.append(None)
            continue
        value = _number(value, f"{key}.{name}", fail, positive=True)
        if value < r_dc * (1.0 - RANGE_RTOL):
            raise fail(f"{key}.{name}", f"{value:g} is below r_dc = {r_dc:g}; r_dc = min(r_d, r_c)")
        out.append(value)
    r_d, r_c = out
    if r_d is not None and r_c is not None and abs(min(r_d, r_c) - r_dc) > RANGE_RTOL * r_dc:
        raise fail(f"{key}.r_dc", f"must be min(r_d, r_c) = {min(r_d, r_c):g}, got {r_dc:g}")
    return r_d, r_c


def _count(value: Any, key: str, fail: _Fail, *, minimum: int = 0) -> int:
    """An integer in ``minimum .. 2^63 - 1`` (a float with no fraction counts, as in JSON
    Schema)."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        value = int(value)
    if isinstance(value, _HugeInt):
        raise fail(key, f"must be an integer in {minimum} .. 2^63 - 1, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, int):
        raise fail(key, f"must be an integer >= {minimum}, got {_short(value)}")
    if not minimum <= value <= MAX_ID:
        raise fail(key, f"must be an integer in {minimum} .. 2^63 - 1, got {_short(value)}")
    return value


def _estimates(value: Any, key: str, fail: _Fail) -> dict[str, Vec] | None:
    """``{method: [x, y, z]}`` with methods from :data:`ESTIMATE_METHODS`, in that order."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise fail(key, f"must be an object of method -> [x, y, z] ({', '.join(ESTIMATE_METHODS)})")
    unknown = sorted(set(value) - set(ESTIMATE_METHODS))
    if unknown:
        raise fail(f"{key}.{_short_key(unknown[0])}",
                   f"unknown localization method; known: {', '.join(ESTIMATE_METHODS)}")
    return {m: _vec(value[m], f"{key}.{m}", fail, required=True) for m in ESTIMATE_METHODS if m in value}


# required=True never gives None: the overloads say so.
@overload
def _vec(value: Any, key: str, fail: _Fail, *, required: Literal[True]) -> Vec: ...


@overload
def _vec(value: Any, key: str, fail: _Fail, *, required: bool) -> Vec | None: ...


def _vec(value: Any, key: str, fail: _Fail, *, required: bool) -> Vec | None:
    if value is None:
        if required:
            raise fail(key, "missing (required)")
        return None
    if not isinstance(value, list) or len(value) != 3:
        raise fail(key, "must be [x, y, z]")
    return [_number(v, f"{key}[{j}]", fail) for j, v in enumerate(value)]
