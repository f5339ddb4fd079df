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
from typing import Any

import numpy as np

from uwcover.errors import InputError
from uwcover.files import write_text_atomic

SCHEMA = "uwcover.deployment/1"
ROBOT_STATUSES = ("placed", "moving", "broken", "in_ship")  # moving: stopped by the time limit
RUN_STATUSES = ("complete", "out_of_robots", "stalled", "time_limit", "external")

Vec = list[float]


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

    def estimates(self) -> np.ndarray:
        """Localized positions of placed robots, ``(n, 3) float`` [m] (NaN where unknown)."""
        return np.array([r.estimate if r.estimate is not None else [np.nan] * 3
                         for r in self.placed()], dtype=float).reshape(-1, 3)

    def table(self) -> dict[str, np.ndarray]:
        """Every robot as columns of equal length (no pandas needed; ``pandas.DataFrame(
        dep.table())`` makes a frame): ``id``, ``ship``, ``index``, ``status``, ``r_dc`` [m],
        ``speed`` [m/s], ``x``, ``y``, ``z`` and ``est_x``, ``est_y``, ``est_z`` [m] (NaN in
        the ship), ``t_drop``, ``t_arrive`` [s] (NaN when not), ``host``, ``hops`` (-1 when
        none)."""
        def col(name, dtype, missing):
            return np.array([missing if getattr(r, name) is None else getattr(r, name)
                             for r in self.robots], dtype=dtype)

        def xyz(name):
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

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        order = ["schema", "scene", "scene_sha256", "seed", "engine_version", "status",
                 "mission_time_s", "steps", "policy", "margin", "frontier_left", "reports_lost", "pings",
                 "ships", "robots", "edges"]
        return {k: data[k] for k in order}


def write(deployment: Deployment, path: str | Path) -> None:
    """Write ``deployment`` to ``path`` atomically (temp file + rename), scene path made
    relative to the file's folder. Same record, same bytes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = deployment.to_json()
    if data["scene"] is not None:
        data["scene"] = os.path.relpath(Path(data["scene"]).resolve(), path.parent.resolve())
    text = _NUMBER_LIST.sub(_inline, json.dumps(data, indent=1, allow_nan=False)) + "\n"
    write_text_atomic(path, text)


# A JSON array holding only numbers, spread over lines by indent=1: written on one line.
_NUMBER_LIST = re.compile(r"\[\s*(-?[0-9][-+0-9.eE]*(?:,\s*-?[0-9][-+0-9.eE]*)*)\s*\]")


def _inline(match: re.Match) -> str:
    return "[" + ", ".join(x.strip() for x in match.group(1).split(",")) + "]"


def read(path: str | Path) -> Deployment:
    """Read and validate a deployment JSON file. Raises :class:`InputError`.

    The ``scene`` path in the result is resolved against the file's folder.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise InputError(path, "", f"cannot read deployment file: {err.strerror or err}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(path, "", f"not valid JSON: {err}") from None
    return from_json(data, path)


def from_json(data: Any, path: str | Path = "<deployment>") -> Deployment:
    """Validate a parsed deployment document."""
    path = Path(path)

    def fail(key: str, problem: str) -> InputError:
        return InputError(path, key, problem)

    if not isinstance(data, dict):
        raise fail("", "top level must be a JSON object")
    if data.get("schema") != SCHEMA:
        raise fail("schema", f"must be {SCHEMA!r}, got {data.get('schema')!r}")
    known = set(Deployment.__dataclass_fields__)
    unknown = sorted(set(data) - known)
    if unknown:
        raise fail(unknown[0], "unknown key")
    robots_d = data.get("robots")
    if not isinstance(robots_d, list):
        raise fail("robots", "missing or not a list")
    robot_keys = set(RobotRecord.__dataclass_fields__)
    robots = []
    seen: set[int] = set()
    for k, rd in enumerate(robots_d):
        key = f"robots[{k}]"
        if not isinstance(rd, dict):
            raise fail(key, "must be an object")
        unknown = sorted(set(rd) - robot_keys)
        if unknown:
            raise fail(f"{key}.{unknown[0]}", "unknown key")
        rid = rd.get("id", k)
        if isinstance(rid, bool) or not isinstance(rid, int) or rid < 0:
            raise fail(f"{key}.id", f"must be an integer >= 0, got {rid!r}")
        if rid in seen:
            raise fail(f"{key}.id", f"duplicate robot id {rid}")
        seen.add(rid)
        status = rd.get("status", "placed")
        if status not in ROBOT_STATUSES:
            raise fail(f"{key}.status", f"must be one of {', '.join(ROBOT_STATUSES)}; got {status!r}")
        r_dc = _number(rd.get("r_dc"), f"{key}.r_dc", fail, positive=True)
        needs_position = status != "in_ship"
        position = _vec(rd.get("position"), f"{key}.position", fail, required=needs_position)
        rec = RobotRecord(id=rid, r_dc=r_dc, position=position, status=status)
        rec.estimate = _vec(rd.get("estimate"), f"{key}.estimate", fail, required=False)
        rec.target = _vec(rd.get("target"), f"{key}.target", fail, required=False)
        path_d = rd.get("path", [])
        if not isinstance(path_d, list):
            raise fail(f"{key}.path", "must be a list of [x, y, z] waypoints")
        rec.path = [_vec(p, f"{key}.path[{j}]", fail, required=True) for j, p in enumerate(path_d)]
        for name in ("speed", "t_drop", "t_arrive"):
            if rd.get(name) is not None:
                setattr(rec, name, _number(rd[name], f"{key}.{name}", fail, positive=(name == "speed"),
                                           nonnegative=True))
        for name in ("ship", "index", "host", "hops", "replaces"):
            value = rd.get(name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
                raise fail(f"{key}.{name}", f"must be an integer >= 0, got {value!r}")
            setattr(rec, name, value)
        robots.append(rec)

    dep = Deployment(robots=robots)
    scene = data.get("scene")
    if scene is not None:
        if not isinstance(scene, str):
            raise fail("scene", "must be a path string")
        scene_path = Path(scene)
        if not scene_path.is_absolute():
            scene_path = (path.parent / scene_path).resolve()
        dep.scene = str(scene_path)
    for name in ("scene_sha256", "engine_version", "policy"):
        if data.get(name) is not None and not isinstance(data[name], str):
            raise fail(name, "must be a string")
        setattr(dep, name, data.get(name))
    status = data.get("status", "external")
    if status not in RUN_STATUSES:
        raise fail("status", f"must be one of {', '.join(RUN_STATUSES)}; got {status!r}")
    dep.status = status
    for name in ("seed", "steps", "frontier_left", "reports_lost"):
        value = data.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise fail(name, f"must be an integer, got {value!r}")
        setattr(dep, name, value)
    for name in ("mission_time_s", "margin"):
        if data.get(name) is not None:
            setattr(dep, name, _number(data[name], name, fail, nonnegative=True))
    ships_d = data.get("ships", [])
    if not isinstance(ships_d, list):
        raise fail("ships", "must be a list")
    for k, sd in enumerate(ships_d):
        if not isinstance(sd, dict) or not {"name", "position", "robots"} <= set(sd):
            raise fail(f"ships[{k}]", "must be an object with name, position and robots")
        dep.ships.append(ShipRecord(name=str(sd["name"]),
                                    position=_vec(sd["position"], f"ships[{k}].position", fail, required=True),
                                    robots=int(sd["robots"]), dropped=int(sd.get("dropped", 0))))
    edges = data.get("edges", [])
    if not isinstance(edges, list):
        raise fail("edges", "must be a list of [from_id, to_id, weight]")
    for k, e in enumerate(edges):
        if not (isinstance(e, list) and len(e) == 3 and e[0] in seen and e[1] in seen):
            raise fail(f"edges[{k}]", "must be [from_id, to_id, weight] with known robot ids")
        dep.edges.append([int(e[0]), int(e[1]), _number(e[2], f"edges[{k}][2]", fail, nonnegative=True)])
    pings = data.get("pings", {})
    if not isinstance(pings, dict) or any(isinstance(v, bool) or not isinstance(v, int) for v in pings.values()):
        raise fail("pings", "must be an object of integer counts")
    dep.pings = dict(pings)
    return dep


def read_robots_csv(path: str | Path) -> Deployment:
    """Read a deployment made elsewhere: one robot a line, ``x,y,z,r_dc`` [m], header optional."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise InputError(path, "", f"cannot read robots CSV: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise InputError(path, "", "not a UTF-8 text file") from None
    robots = []
    for lineno, row in enumerate(csv.reader(lines), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if lineno == 1 and not _is_float(row[0]):
            if [c.strip().lower() for c in row] != ["x", "y", "z", "r_dc"]:
                raise InputError(path, "line 1", f"header must be x,y,z,r_dc, got {','.join(row)}")
            continue
        if len(row) != 4:
            raise InputError(path, f"line {lineno}", f"expected 4 columns x,y,z,r_dc, got {len(row)}")
        try:
            x, y, z, r = (float(c) for c in row)
        except ValueError:
            raise InputError(path, f"line {lineno}", f"not numbers: {','.join(row)}") from None
        if not all(math.isfinite(v) for v in (x, y, z, r)):
            raise InputError(path, f"line {lineno}", "values must be finite")
        if r <= 0:
            raise InputError(path, f"line {lineno}", f"r_dc must be > 0, got {r:g}")
        robots.append(RobotRecord(id=len(robots), r_dc=r, position=[x, y, z]))
    if not robots:
        raise InputError(path, "", "no robots in file")
    return Deployment(robots=robots)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _number(value: Any, key: str, fail, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(key, f"must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise fail(key, "must be finite")
    if positive and value <= 0:
        raise fail(key, f"must be > 0, got {value:g}")
    if nonnegative and value < 0:
        raise fail(key, f"must be >= 0, got {value:g}")
    return value


def _vec(value: Any, key: str, fail, *, required: bool) -> Vec | None:
    if value is None:
        if required:
            raise fail(key, "missing (required)")
        return None
    if not isinstance(value, list) or len(value) != 3:
        raise fail(key, "must be [x, y, z]")
    return [_number(v, f"{key}[{j}]", fail) for j, v in enumerate(value)]
