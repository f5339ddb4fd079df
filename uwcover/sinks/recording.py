"""The Rerun sink: turns the engine's events into one Rerun recording per run.

The engine knows nothing of Rerun; :class:`Recorder` is an ``on_event`` callback. One
``rr.RecordingStream("uwcover")`` per run (never the global one), written to an ``.rrd`` file,
a spawned viewer and/or a viewer at a gRPC address, any combination at once (one stream with
several sinks). A blueprint (3D view, time series, the verdict, event log) travels in the
recording.

Timelines
    ``sim_time``    simulated seconds (duration), on every time-varying row;
    ``deployment``  robots dropped so far (sequence).

Entities (z = 0 is the sea surface and depth grows with z, so the 3D view is Z-down). A row
of a network entity holds the whole network at that instant: the latest row is what the
viewer shows (see Thinning for when rows come).
    ``world``                               view coordinates (static)
    ``world/workspace``                     Boxes3D, the known workspace box (static)
    ``world/obstacles``                     Mesh3D, every obstacle in one mesh (static, if any)
    ``world/ships``                         Points3D + labels, ship positions (static)
    ``world/moving/<id>``                   Points3D, robot <id> until ``world/robots`` shows
                                            it: a row per recorded Step (see Decimation),
                                            then, if it settles between network rows, a row
                                            where it settled with its Sphere^dc
                                            (Ellipsoids3D); cleared at the first
                                            ``world/robots`` row that holds it (see Thinning)
    ``world/robots``                        Points3D, every robot placed so far at its true
                                            position (label = id, colour = ship, grey once
                                            broken), and Ellipsoids3D, the Sphere^dc of every
                                            working robot (the sensing sphere, at r_d, with
                                            ``sensing.ranges = "separate"``); a network entity
    ``world/estimates``                     Points3D, the localized positions, and
                                            LineStrips3D, true position -> estimate
    ``world/frontier``                      Points3D, every open frontierPoint of every robot
                                            (empty = none left)
    ``world/graph``                         LineStrips3D, every traversable edge src -> dst,
                                            coloured by the source's ship
    ``world/routes``                        LineStrips3D, the path each robot travels: the
                                            TargetChosen waypoints (eqs. 10-13 follow them in
                                            straight lines), one segment per leg; Points3D,
                                            the chosen targets
    ``world/blueprint``                     Points3D, static, with ``policy.frontier =
                                            "blueprint"`` only: the planned sites, coloured
                                            by ship, labelled ship.index
    ``world/sonar``                         LineStrips3D, with ``sonar_rays=True`` only: the
                                            newest placed robot's sonar rays that found free
                                            space, from its position to each frontierPoint its
                                            first FrontierChanged reported (the engine emits
                                            no sonar event: rays ending on an obstacle, and
                                            free ones already covered, are not known here)
    ``world/margins``                       LineStrips3D, with ``[acoustics]`` only: every link
                                            (either way) coloured by its margin
                                            (:func:`margin_colors`), labelled in dB, with the
                                            margin [dB] as a ``margin_db`` value per link
                                            (:func:`link_margins`); a network entity
    ``world/current``                       Arrows3D, static, with ``[current]`` only: the
                                            water's velocity at the centres of a coarse grid
                                            over the workspace box (:func:`current_arrows`)
    ``metrics/coverage_estimate``           Scalars, the lattice coverage estimate of the
                                            workspace box (from Arrived); the verified
                                            figure is the verdict's
    ``metrics/robots_placed``               Scalars
    ``metrics/pings``                       Scalars, all purposes so far
    ``metrics/localization_error/newest``   Scalars, |estimate - position| of the newest
                                            arrival [m]
    ``metrics/localization_error/max``      Scalars, running maximum of the above [m]
    ``log``                                 TextLog, one line per event except steps, frontier
                                            changes and edges

The verifier (``verify/record.py``) logs into the same stream under ``world/verify``; the
blueprint shows its ``world/verify/summary`` in a "Verdict" view, and in the 3D view labels
the failing (one-way) links ``world/verify/links/one_way`` always, and the graph's links never.

Colours are by ship (:data:`SHIP_COLORS`: ship 0 yellow, ship 1 blue, as in the paper's
figures).

Decimation. A robot's move is recorded with at most ``max_steps`` (K) Step rows, always its
first and its last step, the rest evenly spread: when a robot chooses a target, the recorder
estimates the move's steps n from the route (sum over the legs of ceil(leg / (speed * dt)))
and keeps step i (0-based in the move) when i % s == 0, s = ceil(n / (K - 1)), plus the
last step; should the move run longer than estimated, no step is kept beyond the (K - 1)-th
but the last. A move of at most K - 1 steps is recorded whole. ``max_steps=None`` keeps
every step.

Thinning. The network entities (robots, estimates, frontier, graph, routes, sonar) get a row,
at the end of an instant (a sim_time and deployment value) in which they changed, only when
one is due: while at most F = ``state_rows`` robots are placed, at every change; beyond,
once the number placed p reaches p_last + ceil(p_last / K), K = ``growth``, p_last the
number at the previous row (about K ln 2 rows per doubling of the network, so that with n
robots and no breaks the robots logged over all rows stay below F (F + 1) / 2 + n (K + 1) +
n: the file grows linearly); at every instant a robot breaks; and the final state at close.
Changes that are not due wait for the next row. In between, each robot placed since the
last row is drawn from its own entity (``world/moving/<id>``, its last row), so at every
instant the viewer shows every robot once, where it is; the estimates, frontier, graph and
routes show the state of the last row. A network row clears the own entities of the robots
it now shows: when some of them settled before its instant, with one recursive ``rr.Clear``
of ``world/moving`` (one chunk, not one a robot), after which each robot still on its way is
drawn again at that instant at its latest recorded step (a row beyond Decimation's K); else
with a ``rr.Clear`` of each robot's entity. At one instant, the viewer orders a Clear and
the rows it hides by row id, the order they were sent. ``state_rows=None`` gives a row at
every change. Scalars, the log and the verdict are whole.

Live viewers. ``connect`` first checks that something accepts a TCP connection at the
address's host and port within ``timeout`` seconds, and ``spawn`` that the viewer it started
does; otherwise :class:`~uwcover.errors.InputError` (one line, exit status 2 from the CLI). A
malformed address is refused the same way. ``spawn`` needs a display: on Linux without
``DISPLAY`` or ``WAYLAND_DISPLAY`` it is refused at once; a viewer that starts and dies (no
usable display) is refused after ``timeout``. Closing waits at most ``flush_timeout`` seconds
for the viewer to take the data, then warns and carries on (the file, if any, is complete).

Cost and memory. Rows go out as they are made, as columns (``send_columns``, which hands a
chunk to the sinks without Rerun's batcher), so what the recorder holds does not grow with
the run: the steps since the last other event (at most ``flush_steps``), a moving robot's
steps until it arrives or ``flush_steps`` of them, and the scalars' and the log's rows in
batches of ``series_rows`` (:attr:`Recorder.buffered_rows`); the network rows are sent when
made. Where it goes: nearly every event comes between two of the engine's steps, when little
of the recorder is in the CPU's caches, so per event the recorder does little: a Step is
copied into one buffer and sorted into its robot's move with the run of steps it belongs to
(``_absorb``), a robot's steps go out in one chunk when it arrives, the columns that repeat
(colours, radii, spheres) are built once, and the network rows are built from arrays, not a
Python object per robot or edge. The columns are built from numpy arrays in
:mod:`uwcover.sinks.columns` (an archetype's ``.columns`` costs far more per call, and a big
run sends about one chunk per robot, the floor with an entity per robot). Whatever the run,
``import rerun`` and opening the stream cost about 0.6 s of CPU and 72 MB (``bench/record.py
--fixed``); pyarrow would import pandas on its first array (40 MB more), which
:func:`~uwcover.sinks.columns.skip_pandas_probe` avoids. Rerun keeps, until it writes the file's
footer at close, an index of every chunk and a schema column per entity and component (a
few KB each, and a robot's own entity has six): with 2,000 robots about 10 MB during the run
and 30 MB more while the footer is written, so the Recorder drops its own state before. Rerun's
native module allocates with mimalloc, which by default keeps the pages its threads freed
(every chunk they encode) for a while: this module loads it with :data:`ALLOCATOR_OPTIONS`
(freed pages go back at once, arenas committed as used), about 17 MB less at the command
line's peak with 2,000 robots, for no measurable CPU; only when it is the first to import
Rerun in the process (:data:`ALLOCATOR_SET` says what it set). When a viewer watches live
(``spawn`` / ``connect``), every robot's buffered steps and the series go out at every
arrival too.
"""
from __future__ import annotations

import logging
import math
import os
import socket
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import Callable
from urllib.parse import urlsplit

import numpy as np

from uwcover import events as ev
from uwcover.algorithm.acoustics import margin_db
from uwcover.algorithm.current import field_of
from uwcover.errors import InputError
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.scene.model import Scene, Sphere

#: Options of the allocator inside Rerun's native module (mimalloc), set only while it loads
#: and only where the environment does not set them: freed memory goes back to the system at
#: once (``purge_delay`` 0, not after 10 ms) and arenas are committed as they are used, not
#: up front. Rerun's threads allocate and free every chunk they encode; with the defaults
#: the pages they freed stay resident: ``bench/record.py --memory 2000`` rose +72 MB with
#: close before, +56 MB with these.
ALLOCATOR_OPTIONS = {"MIMALLOC_PURGE_DELAY": "0", "MIMALLOC_ARENA_EAGER_COMMIT": "0"}


def _load_rerun(options: dict[str, str] = ALLOCATOR_OPTIONS) -> dict[str, str]:
    """Import Rerun's native module with ``options`` in the environment (those not already
    there), then take them out again, so that processes started later (a spawned viewer)
    inherit the environment as it was. Returns the options it set (none when the module
    was loaded before: the allocator reads them once, when it starts)."""
    if "rerun_bindings" in sys.modules:
        return {}
    added = {k: v for k, v in options.items() if k not in os.environ}
    os.environ.update(added)
    try:
        import rerun_bindings  # noqa: F401 - the allocator starts with the module
    finally:
        for key in added:
            os.environ.pop(key, None)
    return added


#: The allocator options this process loaded Rerun with (empty: loaded before, or set by the
#: environment).
ALLOCATOR_SET = _load_rerun()

import rerun as rr  # noqa: E402 - after the allocator's options
import rerun.blueprint as rrb  # noqa: E402

from uwcover.sinks.columns import MAJOR_WIREFRAME, Column, column, skip_pandas_probe, times
from uwcover.sinks.palette import (BROKEN_COLOR, ESTIMATE_COLOR, FRONTIER_COLOR, OBSTACLE_COLOR,  # noqa: F401
                                   SHIP_COLORS, WORKSPACE_COLOR, ship_color)

SPHERE_ALPHA = 60

SHIP_RADIUS = 3.0       # [m] marker sizes in the 3D view
ROBOT_RADIUS = 2.0
STEP_RADIUS = 1.0
TARGET_RADIUS = 1.0
FRONTIER_RADIUS = 0.6
ESTIMATE_RADIUS = 1.0
ROUTE_RADIUS = 0.3
ERROR_RADIUS = 0.2
EDGE_RADIUS = 0.15
SPHERE_LINE_RADIUS = 0.1
SONAR_RADIUS = 0.1
MARGIN_RADIUS = 0.25     # drawn over the graph's edges (EDGE_RADIUS)
CURRENT_RADIUS = 0.3

MAX_STEPS = 64           # Step rows per move, at most (see Decimation)
STATE_ROWS = 32          # network rows at every change up to this many placed robots
GROWTH = 4               # beyond: a network row once the robots placed grew by 1/GROWTH
FLUSH_STEPS = 256        # a moving robot's steps are sent in batches of this many
MOVE_ROWS = MAX_STEPS + 1  # a move's row buffer starts this big (a decimated move fits whole)
SERIES_ROWS = 1024       # scalar and log rows are sent in batches of this many
CONNECT_TIMEOUT = 5.0    # [s] for a viewer to answer
FLUSH_TIMEOUT = 10.0     # [s] for a viewer to take the data on close
SPAWN_PORT = 9876
SPAWN_SETTLE = 1.5       # [s] a spawned viewer must still answer after this
URL_SCHEMES = ("rerun", "rerun+http", "rerun+https")
CURRENT_GRID = 5         # current arrows per axis of the workspace box
CURRENT_FILL = 0.8       # the fastest arrow spans this share of a grid cell
MARGIN_SPAN_DB = 20.0    # [dB] link margins from 0 (red) to this and above (green)
MARGIN_MIN_M = 1.0       # [m] shorter links take this distance (TL's reference distance)
CURRENT_COLOR = (0, 190, 255)

MOVING = "world/moving"
ROBOTS = "world/robots"
ESTIMATES = "world/estimates"
FRONTIER = "world/frontier"
GRAPH = "world/graph"
ROUTES = "world/routes"
SONAR = "world/sonar"
MARGINS = "world/margins"
CURRENT = "world/current"
BLUEPRINT = "world/blueprint"
LOG = "log"
VERDICT = "world/verify/summary"
ONE_WAY = "world/verify/links/one_way"

_log = logging.getLogger(__name__)


def moving_path(robot: int) -> str:
    """Entity path of robot ``robot``'s steps."""
    return f"{MOVING}/{robot}"


#: The obstacles' alpha in the 3D view (of 255): translucent, so that holes under a seabed or
#: inside a rock, and their labels, show through.
OBSTACLE_VIEW_ALPHA = 80
#: The verdict's whole summary as a text document (the "Verdict" view); the TextLog row at
#: :data:`VERDICT` stays too, in the event log.
VERDICT_TEXT = "world/verify/verdict"
#: Heights of the top row (3D view and time series) and of the verdict below it.
VERDICT_ROW_SHARES = (1.6, 1.0)
#: Boxes of the verifier's holes, whose labels (volume) the 3D view always shows.
HOLE_BOXES = tuple(f"world/verify/{kind}/components" for kind in ("holes", "los_holes", "unobservable"))


def blueprint() -> rrb.Blueprint:
    """The layout saved in every recording: the 3D world left; right, the time series, the
    verdict and the event log.

    It opens on the final state: the time panel follows the newest data, so the cursor
    stands at the end of the run once the file is loaded (scrub back to replay). In the 3D
    view the obstacles and a seabed are translucent (:data:`OBSTACLE_VIEW_ALPHA`) and every
    hole's box carries its label, so holes under the terrain show; only failing links carry
    labels: the verifier's one-way links always, the graph's links never. The verdict is a
    text document, every line of it in view (a text log shows one line an entry)."""
    labelled = rr.Boxes3D.from_fields(show_labels=True)
    overrides = {
        ONE_WAY: rr.LineStrips3D.from_fields(show_labels=True),
        GRAPH: rr.LineStrips3D.from_fields(show_labels=False),
        "world/obstacles": rr.Mesh3D.from_fields(albedo_factor=_rgba(OBSTACLE_COLOR, OBSTACLE_VIEW_ALPHA)),
        **{path: labelled for path in HOLE_BOXES},
    }
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="/world", name="Deployment", overrides=overrides,
                                  defaults=[rr.Ellipsoids3D.from_fields(fill_mode="MajorWireframe",
                                                                        line_radii=SPHERE_LINE_RADIUS)]),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="/metrics/coverage_estimate", name="Coverage estimate (lattice)"),
                    rrb.TimeSeriesView(origin="/metrics/localization_error",
                                       name="Localization error [m]"),
                    rrb.TimeSeriesView(origin="/metrics/robots_placed", name="Robots placed"),
                    rrb.TimeSeriesView(origin="/metrics/pings", name="Pings"),
                    rrb.TextLogView(origin="/", contents=[f"+ /{LOG}/**", f"+ /{VERDICT}"], name="Events"),
                ),
                column_shares=[3, 2],
            ),
            # Across the whole window: the summary's lines are up to 150 characters long.
            rrb.TextDocumentView(origin="/" + VERDICT_TEXT, name="Verdict"),
            row_shares=[VERDICT_ROW_SHARES[0], VERDICT_ROW_SHARES[1]],
        ),
        rrb.TimePanel(timeline="sim_time", play_state="following"),
        # The blueprint and selection panels take a third of the window and say nothing a
        # first look needs; a click opens them.
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


#: Holes named per kind on the verdict's line of largest holes.
VERDICT_HOLES = 3


def verdict_text(verdict) -> str:
    """The verdict as Markdown, short enough for the "Verdict" view to show whole: the
    verdict and its grid; every check's status on one line; one line per kind of hole naming
    the largest (volume [m^3], centroid [m]). The full summary, every check's note, is the
    text log row at :data:`VERDICT` (in "Events")."""
    words = {"pass": "pass", "fail": "FAIL", "not_applicable": "n/a"}
    lines = [verdict.summary().splitlines()[0], ""]
    lines.append("checks: " + ", ".join(
        f"`{name}` " + ("fail (reported only)" if c.status == "fail" and not c.enforced else words[c.status])
        for name, c in verdict.checks.items()))
    lines.append("")
    for title, hs in (("holes", verdict.holes), ("line-of-sight holes", getattr(verdict, "los_holes", None)),
                      ("unobservable water", getattr(verdict, "unobservable", None))):
        if hs is None or not hs.holes:
            continue
        named = "; ".join(f"{h.volume_m3:,.1f} m^3 at ({', '.join(f'{v:.0f}' for v in h.centroid)})"
                          + ("" if h.reachable else " unreachable") for h in hs.holes[:VERDICT_HOLES])
        more = f"; {len(hs.holes) - VERDICT_HOLES} more" if len(hs.holes) > VERDICT_HOLES else ""
        lines.append(f"- largest {title}: {_md(named + more)}")
    return "\n".join(lines)


def _md(text: str) -> str:
    """``text`` with Markdown's emphasis characters escaped (``m^3`` stays as it is)."""
    return "".join("\\" + ch if ch in "*_`[]<>#" else ch for ch in text)


def obstacle_arrays(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The obstacles as one mesh: ``(n, 3) float`` vertices [m], ``(m, 3) int64`` faces (the
    same arrays as ``combined_mesh(scene)``, without building a trimesh object) and ``(n, 3)
    float32`` unit vertex normals (exact for sphere obstacles)."""
    meshes = obstacle_meshes(scene)
    if not meshes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3), dtype=np.float32)
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    normals = []
    for obstacle, mesh in zip(scene.obstacles, meshes):
        if isinstance(obstacle, Sphere):
            v = np.asarray(mesh.vertices) - obstacle.center
            normals.append((v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32))
        else:
            normals.append(vertex_normals(mesh.vertices, mesh.faces))
    return (np.concatenate([np.asarray(m.vertices) for m in meshes]),
            np.concatenate([np.asarray(m.faces) + o for m, o in zip(meshes, offsets)]),
            np.concatenate(normals))


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (Rerun lights a Mesh3D only when it has them).
    ``vertices: (n, 3) float``, ``faces: (m, 3) int`` -> ``(n, 3) float32``, zero for
    vertices no face uses."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    a = v[f[:, 0]]
    u, w = v[f[:, 1]] - a, v[f[:, 2]] - a
    # u x w, written out: np.cross is several times slower on many short rows.
    face_n = np.empty_like(u)  # length = 2 * triangle area
    face_n[:, 0] = u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1]
    face_n[:, 1] = u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2]
    face_n[:, 2] = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    idx = f.ravel()
    out = np.stack([np.bincount(idx, weights=np.repeat(face_n[:, k], 3), minlength=len(v))
                    for k in range(3)], axis=1)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return (out / np.where(norm > 0, norm, 1.0)).astype(np.float32)


def current_grid(lo, hi, n: int = CURRENT_GRID) -> np.ndarray:
    """The centres of an ``n`` x ``n`` x ``n`` grid of equal cells over the box ``lo``..``hi``
    ``(3,)`` [m]: ``(n**3, 3) float`` [m], x slowest, z fastest."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    axes = [lo[a] + (np.arange(n) + 0.5) * (hi[a] - lo[a]) / n for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def current_arrows(scene: Scene, n: int = CURRENT_GRID, field=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The current's arrows: origins ``(n**3, 3)`` [m] (:func:`current_grid` over the
    workspace box), vectors ``(n**3, 3)`` [m] = velocity [m/s] x scale, and the scale [s]:
    the fastest arrow spans :data:`CURRENT_FILL` of the smallest cell side (scale 0 in still
    water). ``field``: the scene's (``uwcover.algorithm.current.field_of``) when None."""
    ws = scene.workspace
    origins = current_grid(ws.min, ws.max, n)
    if field is None:
        field = field_of(scene.current, scene.path or "<scene>")
    velocity = np.asarray(field.velocity(origins), dtype=float).reshape(-1, 3)
    fastest = float(np.max(np.linalg.norm(velocity, axis=1), initial=0.0))
    cell = float(np.min((np.asarray(ws.max, dtype=float) - np.asarray(ws.min, dtype=float)) / n))
    scale = CURRENT_FILL * cell / fastest if fastest > 0 else 0.0
    return origins, velocity * scale, scale


def link_margins(model, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The acoustic margin [dB] (``uwcover.algorithm.acoustics.margin_db``) of links between
    ``a`` and ``b`` ``(k, 3)`` [m]: over their distance (at least :data:`MARGIN_MIN_M`) at
    their mean depth (z). ``(k,) float``."""
    a, b = np.asarray(a, dtype=float).reshape(-1, 3), np.asarray(b, dtype=float).reshape(-1, 3)
    d = np.maximum(np.linalg.norm(b - a, axis=1), MARGIN_MIN_M)
    return np.asarray(margin_db(model, d, 0.5 * (a[:, 2] + b[:, 2])), dtype=float).reshape(-1)


def margin_colors(margins: np.ndarray) -> np.ndarray:
    """Packed colours of link margins [dB]: red at 0 dB and below, yellow at half
    :data:`MARGIN_SPAN_DB`, green at it and above (linear in between). ``(k,) uint32``."""
    u = np.clip(np.asarray(margins, dtype=float) / MARGIN_SPAN_DB, 0.0, 1.0)
    r = np.round(255 * np.clip(2.0 - 2.0 * u, 0.0, 1.0)).astype(np.uint32)
    g = np.round(255 * np.clip(2.0 * u, 0.0, 1.0)).astype(np.uint32)
    return (r << 24) | (g << 16) | np.uint32(255)


def _f32(values, shape: tuple[int, ...] = (-1, 3)) -> np.ndarray:
    # A fresh float32 array: Rerun keeps a reference to float32 input, so never hand it the
    # caller's array.
    return np.array(values, dtype=np.float32, copy=True).reshape(shape)


def _rgba(rgb: tuple[int, ...], alpha: int = 255) -> int:
    # Packed 0xRRGGBBAA: Rerun converts uint32 arrays several times faster than RGB tuples.
    r, g, b = rgb[:3]
    return (r << 24) | (g << 16) | (b << 8) | alpha


def _u32(values) -> np.ndarray:
    return np.array(values, dtype=np.uint32).reshape(-1)


def _cat(arrays: list[np.ndarray], shape: tuple[int, ...], dtype=np.float32) -> np.ndarray:
    """The items of ``arrays`` (each one item of ``shape``, or several) one after the other,
    as a new ``(n, *shape)`` array of ``dtype``."""
    if not arrays:
        return np.zeros((0, *shape), dtype=dtype)
    try:  # items of one rank (the usual case): one concatenation, no array object per item
        out = np.concatenate(arrays, axis=0)
    except ValueError:  # some of one item, some of several
        out = np.concatenate([np.asarray(a).reshape(-1, *shape) for a in arrays])
    return out.reshape(-1, *shape).astype(dtype, copy=False)


class _Series:
    """Rows of one entity waiting to be sent together: ``(sim_time, deployment, payload)``."""

    __slots__ = ("times", "drops", "payloads")

    def __init__(self) -> None:
        self.times: list[float] = []
        self.drops: list[int] = []
        self.payloads: list = []

    def put(self, t: float, drops: int, payload) -> int:
        self.times.append(t)
        self.drops.append(drops)
        self.payloads.append(payload)
        return len(self.times)


class _Move:
    """One robot's current move (Decimation's counters) and its step rows not sent yet.

    The positions go into one float64 array, a row copied in per kept step (no array object
    per step, and one contiguous block to convert when they are sent); float64, so that the
    float32 column made from it is always a copy (Rerun keeps a reference to float32 input,
    and this buffer is reused)."""

    __slots__ = ("i", "kept", "every", "times", "drops", "pos", "skip_t", "skip_drops", "skip_pos")

    def __init__(self) -> None:
        self.i = 0                       # steps of the current move so far
        self.kept = 0                    # ... of which recorded
        self.every = 1                   # the move's stride s
        self.times: list[float] = []     # rows not sent yet: sim_time [s],
        self.drops: list[int] = []       # deployment,
        self.pos: np.ndarray | None = None  # and positions (the first len(times) rows) [m]
        self.skip_t: float | None = None  # the newest step not recorded (None: none): time,
        self.skip_drops = 0              # deployment,
        self.skip_pos = np.zeros(3)      # position [m]

    def push(self, t: float, drops: int, position) -> int:
        """Buffer a row; returns the rows buffered."""
        n = len(self.times)
        if self.pos is None:
            self.pos = np.empty((MOVE_ROWS, 3))
        elif n == len(self.pos):
            self.pos = np.concatenate([self.pos, np.empty_like(self.pos)])
        self.pos[n] = position
        self.times.append(t)
        self.drops.append(drops)
        return n + 1

    def newest(self, t: float) -> np.ndarray | None:
        """The newest step known at or before ``t`` (a skipped one or a buffered row)."""
        if self.skip_t is not None and self.skip_t <= t:
            return self.skip_pos
        for k in range(len(self.times) - 1, -1, -1):
            if self.times[k] <= t:  # steps buffered past a pending row's instant do not count
                return self.pos[k]
        return None



def network_row_due(placed: int, last_row: int, state_rows: int | None, growth: int | None) -> bool:
    """Whether the whole-network rows are due when ``placed`` robots are placed and the
    previous network row had ``last_row`` (see Thinning): always while ``placed <=
    state_rows`` (or ``state_rows`` is None), else once ``placed >= last_row + ceil(last_row /
    growth)``. Integers only: no row hinges on a float's last bit."""
    if state_rows is None or placed <= state_rows or growth is None:
        return True
    return placed >= last_row + -(-last_row // growth)


def grpc_address(addr: str, flag: str = "--connect") -> tuple[str, str, int]:
    """``(url, host, port)`` of a viewer's gRPC address: ``rerun+http://HOST:PORT/proxy``
    (also ``rerun://``, ``rerun+https://``), ``HOST:PORT`` or a bare port (on 127.0.0.1).
    Anything else raises :class:`~uwcover.errors.InputError` naming ``flag``."""
    text = str(addr).strip()
    bad = InputError(flag, "", f"not a Rerun gRPC address: {addr!r} "
                     "(expected rerun+http://HOST:PORT/proxy, HOST:PORT or PORT)")
    if text.isdigit():
        text = f"127.0.0.1:{text}"
    if "://" not in text:
        text = f"rerun+http://{text}/proxy"
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError:
        raise bad from None
    if parts.scheme not in URL_SCHEMES or not parts.hostname or parts.path != "/proxy" \
            or parts.query or parts.fragment:
        raise bad
    if port is None:
        port = 443 if parts.scheme == "rerun+https" else SPAWN_PORT
    if not 0 < port < 65536:
        raise bad
    host = parts.hostname
    netloc = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    return f"{parts.scheme}://{netloc}/proxy", host, port


#: How a whole ``.rrd`` file starts, and ends (Rerun writes its footer's magic and a 4-byte
#: version last; a full disk truncates the file without an error).
RRD_HEAD, RRD_TAIL = b"RRF2", b"RRF2FOOT"


def rrd_whole(path: Path | str) -> bool:
    """Whether the ``.rrd`` file at ``path`` was written whole: it starts with
    :data:`RRD_HEAD` and its last 12 bytes are :data:`RRD_TAIL` and the footer's version.
    Reads 16 bytes, whatever the file's size (decoding it, ``rr.chunk.RrdReader``, reads
    the whole index)."""
    with open(path, "rb") as f:
        head = f.read(len(RRD_HEAD))
        f.seek(0, os.SEEK_END)
        if f.tell() < len(RRD_HEAD) + len(RRD_TAIL) + 4:
            return False
        f.seek(-(len(RRD_TAIL) + 4), os.SEEK_END)
        return head == RRD_HEAD and f.read(len(RRD_TAIL)) == RRD_TAIL


def answers(host: str, port: int, timeout: float) -> bool:
    """Whether something accepts a TCP connection at ``host:port`` within ``timeout`` [s]
    (retried until then: a viewer may still be starting)."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            with socket.create_connection((host, port), timeout=max(left, 0.05)):
                return True
        except OSError:
            if left <= 0.1:
                return False
            time.sleep(0.1)


def _rerun_executable() -> str | None:
    # The `rerun` installed next to this Python (a venv's bin/ need not be on PATH).
    here = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return str(here) if here.exists() else None


def _no_display() -> bool:
    return sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                     or os.environ.get("WAYLAND_DISPLAY"))


def _stride(waypoints: np.ndarray, start: np.ndarray | None, speed: float, dt: float,
            max_steps: int | None) -> int:
    """Keep every s-th step of a move along ``waypoints`` (see Decimation)."""
    if max_steps is None or not speed > 0 or not dt > 0:
        return 1
    w = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if start is not None:
        w = np.vstack([start, w])
    legs = np.linalg.norm(np.diff(w, axis=0), axis=1)
    n = int(np.ceil(legs / (speed * dt) - 1e-9).sum())  # a leg of exactly k steps is k
    return max(1, math.ceil(n / max(max_steps - 1, 1)))




def _series_columns(entity: str, p: list) -> list:
    """Columns of a series' rows: the log's ``(text, level)`` or a scalar."""
    if entity == LOG:
        return [column("TextLog:text", [x[0] for x in p]), column("TextLog:level", [x[1] for x in p])]
    return [column("Scalars:scalars", p)]


def _send_row(stream: rr.RecordingStream, entity: str, t: float, drops: int, payload) -> None:
    """One row of a network entity at (``t`` [s], ``drops``)."""
    stream.send_columns(entity, indexes=times([t], [drops]), columns=_layer_columns(entity, [payload]))


def _last_only(rows: int) -> np.ndarray:
    """Instances per row when only the last of ``rows`` rows holds one."""
    lengths = np.zeros(rows, dtype=np.int32)
    lengths[-1] = 1
    return lengths


def _each(value, n: int) -> np.ndarray:
    # One value a row: Rerun repeats it over the row's instances.
    return np.full(n, value)


def _layer_columns(entity: str, p: list) -> list:
    """Columns of rows of a network entity, from the payloads its builder makes."""
    n = len(p)
    if entity == SONAR:
        return [column("LineStrips3D:strips", _cat(p, (2, 3)), [len(x) for x in p]),
                column("LineStrips3D:colors", _each(_rgba(FRONTIER_COLOR), n)),
                column("LineStrips3D:radii", _each(SONAR_RADIUS, n))]
    if entity == MARGINS:
        lengths = [len(x[0]) for x in p]
        return [column("LineStrips3D:strips", _cat([x[0] for x in p], (2, 3)), lengths),
                column("LineStrips3D:colors", _cat([x[1] for x in p], (), np.uint32), lengths),
                column("LineStrips3D:labels", [s for x in p for s in x[2]], lengths),
                column("LineStrips3D:radii", _each(MARGIN_RADIUS, n)),
                column("margin_db", _cat([x[3] for x in p], (), np.float64), lengths)]
    if entity == FRONTIER:
        return [column("Points3D:positions", _cat(p, (3,)), [len(x) for x in p]),
                column("Points3D:colors", _each(_rgba(FRONTIER_COLOR), n)),
                column("Points3D:radii", _each(FRONTIER_RADIUS, n))]
    if entity == GRAPH:
        lengths = [len(x[0]) for x in p]
        return [column("LineStrips3D:strips", _cat([x[0] for x in p], (2, 3)), lengths),
                column("LineStrips3D:colors", _cat([x[1] for x in p], (), np.uint32), lengths),
                column("LineStrips3D:radii", _each(EDGE_RADIUS, n))]
    if entity == ROBOTS:
        lengths, spheres = [len(x[0]) for x in p], [len(x[3]) for x in p]
        return [column("Points3D:positions", _cat([x[0] for x in p], (3,)), lengths),
                column("Points3D:colors", _cat([x[1] for x in p], (), np.uint32), lengths),
                column("Points3D:labels", [s for x in p for s in x[2]], lengths),
                column("Points3D:radii", _each(ROBOT_RADIUS, n)),
                column("Ellipsoids3D:centers", _cat([x[3] for x in p], (3,)), spheres),
                column("Ellipsoids3D:half_sizes", _cat([x[4] for x in p], (3,)), spheres),
                column("Ellipsoids3D:colors", _cat([x[5] for x in p], (), np.uint32), spheres),
                column("Ellipsoids3D:fill_mode", _each(MAJOR_WIREFRAME, n)),
                column("Ellipsoids3D:line_radii", _each(SPHERE_LINE_RADIUS, n))]
    if entity == ESTIMATES:
        lengths = [len(x[0]) for x in p]
        return [column("Points3D:positions", _cat([x[0] for x in p], (3,)), lengths),
                column("Points3D:colors", _each(_rgba(ESTIMATE_COLOR), n)),
                column("Points3D:radii", _each(ESTIMATE_RADIUS, n)),
                column("LineStrips3D:strips", _cat([x[1] for x in p], (2, 3)), lengths),
                column("LineStrips3D:colors", _each(_rgba(ESTIMATE_COLOR), n)),
                column("LineStrips3D:radii", _each(ERROR_RADIUS, n))]
    if entity == ROUTES:
        legs, targets = [len(x[0]) for x in p], [len(x[2]) for x in p]
        return [column("LineStrips3D:strips", _cat([x[0] for x in p], (2, 3)), legs),
                column("LineStrips3D:colors", _cat([x[1] for x in p], (), np.uint32), legs),
                column("LineStrips3D:radii", _each(ROUTE_RADIUS, n)),
                column("Points3D:positions", _cat([x[2] for x in p], (3,)), targets),
                column("Points3D:colors", _cat([x[3] for x in p], (), np.uint32), targets),
                column("Points3D:radii", _each(TARGET_RADIUS, n))]
    raise KeyError(entity)


class Recorder:
    """An engine event sink that writes one Rerun recording.

    ``rrd``: write the recording to this file; ``spawn``: start a viewer (on ``spawn_port``)
    and stream to it; ``connect``: stream to a viewer at this gRPC address
    (``rerun+http://HOST:PORT/proxy``, see :func:`grpc_address`). Any combination; at least
    one. A live viewer must answer within ``timeout`` [s] (else
    :class:`~uwcover.errors.InputError`); :meth:`close` waits at most ``flush_timeout`` [s]
    for it. ``flush_steps``: send a moving robot's buffered steps after this many (and on its
    arrival); ``series_rows``: send the scalars' and the log's rows in batches of this many.
    ``max_steps``: Step rows per move, at most (module docstring, Decimation);
    ``state_rows`` and ``growth``: the thinning of the whole-network rows (Thinning;
    ``state_rows=None``: a row at every change). ``sonar_rays``: record ``world/sonar``.
    ``stream`` is the RecordingStream, for others (the verifier) to log into the same
    recording at the run's current time. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, scene: Scene, *, rrd: Path | None = None, spawn: bool = False,
                 connect: str | None = None, recording_id: str | None = None,
                 flush_steps: int = FLUSH_STEPS, max_steps: int | None = MAX_STEPS,
                 sonar_rays: bool = False, timeout: float = CONNECT_TIMEOUT,
                 flush_timeout: float = FLUSH_TIMEOUT, spawn_port: int = SPAWN_PORT,
                 state_rows: int | None = STATE_ROWS, growth: int | None = GROWTH,
                 series_rows: int = SERIES_ROWS) -> None:
        if rrd is None and not spawn and connect is None:
            raise ValueError("Recorder needs a sink: rrd, spawn or connect")
        if flush_steps < 1:
            raise ValueError(f"flush_steps must be >= 1, got {flush_steps}")
        if series_rows < 1:
            raise ValueError(f"series_rows must be >= 1, got {series_rows}")
        if max_steps is not None and max_steps < 2:
            raise ValueError(f"max_steps must be >= 2 (the first and the last step), got {max_steps}")
        if growth is not None and growth < 1:
            raise ValueError(f"growth must be >= 1, got {growth}")
        skip_pandas_probe()  # pandas is 40 MB that no recording needs (see the function)
        self.scene = scene
        self.flush_steps = flush_steps
        self.series_rows = series_rows
        self.max_steps = max_steps
        self.state_rows = state_rows
        self.growth = growth
        self.sonar_rays = sonar_rays
        self.flush_timeout = flush_timeout
        self.live = spawn or connect is not None
        # Check the live sinks before anything starts: a bad address or a silent viewer is
        # the user's to fix, in one line.
        target = None
        if connect is not None:
            target = grpc_address(connect)
            if not answers(target[1], target[2], timeout):
                raise InputError("--connect", "", f"nothing answers at {target[0]} within {timeout:g} s "
                                 "(start a viewer there: rerun, or rerun --serve-grpc)")
        if spawn and _no_display():
            raise InputError("--spawn", "", "no display for a viewer (DISPLAY and WAYLAND_DISPLAY are "
                             "unset); use --connect to a running viewer, or --rrd")
        # Rows go out as columns (send_columns bypasses the batcher); what is logged row by
        # row (the static scene, the verdict) waits for close() when writing a file only, so
        # the batcher's thread has no periodic tick to take from the engine's.
        self._stream = rr.RecordingStream(
            "uwcover", recording_id=recording_id,
            batcher_config=None if self.live else rr.ChunkBatcherConfig.NEVER())
        # Wall-clock time would make every row differ between identical runs.
        self._stream.set_log_time_enabled(False)
        sinks: list = []
        if spawn:
            # On this stream, not the global one (which, unset, makes Rerun ignore the call).
            rr.spawn(port=spawn_port, connect=False, hide_welcome_screen=True,
                     executable_path=_rerun_executable(), recording=self._stream)
            # A viewer with no usable display binds its port and dies a moment later: ask twice.
            if not answers("127.0.0.1", spawn_port, timeout) or not (
                    time.sleep(SPAWN_SETTLE) or answers("127.0.0.1", spawn_port, 0.5)):
                raise InputError("--spawn", "", f"the spawned viewer does not answer at 127.0.0.1:"
                                 f"{spawn_port} within {timeout:g} s (no usable display?)")
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{spawn_port}/proxy"))
        if target is not None:
            sinks.append(rr.GrpcSink(target[0]))
        if rrd is not None:
            Path(rrd).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(rrd)))
        self._stream.set_sinks(*sinks)
        self._stream.send_blueprint(blueprint())

        self._drops = 0
        self._t = 0.0
        self._clock: tuple[float, int] | None = None     # (sim_time, deployment) the stream is at
        self._ship: dict[int, int] = {}
        self._sphere: dict[int, float] = {}             # its sphere's radius: r_dc, or r_d [m]
        self._where: dict[int, np.ndarray] = {}          # last position sent [m]
        self._moves: dict[int, _Move] = {}              # each robot's move and its unsent steps
        self._pending: set[int] = set()                  # robots with steps not sent yet
        # Steps not yet taken into their moves (see _absorb): positions, robots, times; at
        # most flush_steps of them (the bound of buffered_rows), and no more than the default.
        self._raw_pos = np.empty((min(flush_steps, FLUSH_STEPS), 3))
        self._raw_robot: list[int] = []
        self._raw_t: list[float] = []
        self._raw_n = 0
        self._placed: dict[int, np.ndarray] = {}         # true position on arrival [m]
        self._estimate: dict[int, np.ndarray] = {}       # [m]
        self._broken: set[int] = set()
        self._frontier: dict[int, np.ndarray] = {}       # robot -> (k, 3) open points [m]
        self._edges: dict[tuple[int, int], float] = {}   # (src, dst) -> weight [m]
        self._touching: dict[int, set[tuple[int, int]]] = {}  # robot -> its edges
        self._routes: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # robot -> legs, target
        self._dirty: set[str] = set()                    # network entities changed since their row
        self._open = False                               # changes at the current instant
        self._broke = False                              # ... among them a break
        self._arrived_now: list[int] = []                # robots arrived at the current instant
        self._moved: set[int] = set()                    # robots shown in their own entity
        self._settled: set[int] = set()                  # ... of which with a settled row
        self._last_row = 0                               # robots placed at the last network row
        self._series: dict[str, _Series] = {}
        self._max_error = 0.0
        self._speed: dict[int, float] = {}
        self._rgb: dict[int, int] = {}                   # robot -> its ship's colour, packed
        self._consts: dict[tuple, Column] = {}           # columns whose values repeat (see _const)
        self._newest: int | None = None                  # the newest robot placed
        self._rays: tuple[np.ndarray, np.ndarray] | None = None  # its origin and ray ends
        self._buffered = 0                               # step and series rows held here
        self.peak_buffered = 0                           # ... at most, so far
        # A move keeps no step beyond the (K - 1)-th but its last (Decimation).
        self._kept_max = math.inf if max_steps is None else max_steps - 1
        self._closed = False
        self._handlers: dict[type, Callable] = {
            ev.Planned: self._planned,
            ev.Dropped: self._dropped, ev.TargetChosen: self._target, ev.Arrived: self._arrived,
            ev.GraphsMerged: self._merged, ev.Broken: self._broken_event,
            ev.Replaced: self._replaced, ev.Finished: self._finished,
        }
        # The whole-network entities, in the order their rows go out: what each row holds
        # (from the recorder's state) and its columns. A new layer is one entry here, one
        # builder, one columns function and the events that mark it dirty.
        self._layers: dict[str, Callable[[], object]] = {
            GRAPH: self._graph_row, FRONTIER: self._frontier_row, ROBOTS: self._robots_row,
            ESTIMATES: self._estimates_row, SONAR: self._sonar_row, ROUTES: self._routes_row,
        }
        if scene.acoustics is not None:  # a row whenever the graph's (margins follow the links)
            self._layers[MARGINS] = self._margins_row
        self._log_scene()

    # -- the sink -------------------------------------------------------------------------

    def __call__(self, event: ev.Event) -> None:
        """Consume one engine event."""
        kind = type(event)
        if kind is ev.Step:
            # The hot path (most events, each between two of the engine's steps, when little
            # of the recorder is in the CPU's caches): the step is only copied into one
            # buffer here; _absorb sorts a run of them into their robots' moves at once.
            t = event.t
            if self._open and t != self._t:
                self._end_instant()  # the changes before this step get their rows first
            n = self._raw_n
            self._raw_pos[n] = event.position  # a copy: the caller may reuse its array
            self._raw_robot.append(event.robot)
            self._raw_t.append(t)
            self._raw_n = n + 1
            self._buffered += 1
            if self._buffered > self.peak_buffered:
                self.peak_buffered = self._buffered
            if n + 1 == len(self._raw_pos):
                self._absorb()
            return
        if self._raw_n:
            self._absorb()  # the steps so far first: what follows may need where robots are
        # Frontier changes and edges come in bursts around an arrival: one row after the burst.
        if kind is ev.EdgeAdded or kind is ev.FrontierChanged:
            self._now(float(event.t))
            self._open = True
            if kind is ev.EdgeAdded:
                pair = (event.src, event.dst)
                self._edges[pair] = event.weight
                self._touching.setdefault(event.src, set()).add(pair)
                self._touching.setdefault(event.dst, set()).add(pair)
                self._dirty.add(GRAPH)
            else:
                self._frontier[event.robot] = _f32(event.points)
                self._dirty.add(FRONTIER)
                if self.sonar_rays and event.robot == self._newest and self._rays is None:
                    self._rays = (self._placed[event.robot], self._frontier[event.robot])
                    self._dirty.add(SONAR)
            return
        handler = self._handlers.get(kind)
        if handler is None:
            raise TypeError(f"not an engine event: {event!r}")
        self._now(float(event.t))
        handler(event)
        self._open = True

    def _absorb(self) -> None:
        """Take the steps buffered since the last call into their robots' moves, in order:
        Decimation keeps or skips each, and a robot's kept steps go out once ``flush_steps``
        are buffered. A run of steps has one deployment value (a drop absorbs first)."""
        n, self._raw_n = self._raw_n, 0
        robots, ts, pos = self._raw_robot, self._raw_t, self._raw_pos
        self._raw_robot, self._raw_t = [], []
        moves, drops, kept_max, flush = self._moves, self._drops, self._kept_max, self.flush_steps
        for k in range(n):
            robot = robots[k]
            m = moves.get(robot)
            if m is None:
                m = moves[robot] = _Move()
            i = m.i
            m.i = i + 1
            if i % m.every or m.kept >= kept_max:
                m.skip_t, m.skip_drops = ts[k], drops  # recorded only if it turns out the last
                m.skip_pos[:] = pos[k]
                self._buffered -= 1
                continue
            m.skip_t = None
            m.kept += 1
            if m.push(ts[k], drops, pos[k]) == 1:
                self._pending.add(robot)
            if len(m.times) >= flush:
                self._send_moving(robot)

    def _now(self, t: float) -> None:
        # A new instant: the changes of the one before get their rows at that instant.
        if t != self._t:
            self._end_instant()
            self._t = t

    @property
    def stream(self) -> rr.RecordingStream:
        """The run's RecordingStream, its clock at the run's current instant, for others (the
        verifier) to log into the same recording. The recorder's own rows go out as columns
        with their times, so the clock is set only when the stream is asked for."""
        now = (self._t, self._drops)
        if self._clock != now:
            self._stream.set_time("sim_time", duration=np.timedelta64(round(self._t * 1e9), "ns"))
            self._stream.set_time("deployment", sequence=self._drops)
            self._clock = now
        return self._stream

    @property
    def buffered_rows(self) -> int:
        """Rows held in this process, not yet handed to Rerun: buffered steps and series rows
        (at most ``flush_steps`` steps not yet sorted into their moves, ``flush_steps`` per
        moving robot and ``series_rows`` per series entity; the network rows go out as they
        are made)."""
        return self._buffered

    def verdict(self, verdict, prefix: str = "world/verify") -> None:
        """Log ``verdict`` into the run's recording at the current time: what the verifier
        draws (:func:`uwcover_verify.record.log_verdict`: holes, failing links, the summary as
        a text log) and the whole summary as a text document for the "Verdict" view."""
        from uwcover_verify.record import log_verdict

        log_verdict(self.stream, verdict, prefix=prefix)
        self.stream.log(VERDICT_TEXT, rr.TextDocument(verdict_text(verdict), media_type=rr.MediaType.MARKDOWN))

    def close(self) -> None:
        """Send everything still buffered, the final network state, flush and finish the
        sinks (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._absorb()
        for robot in [r for r, m in self._moves.items() if m.skip_t is not None]:
            self._keep_last(robot)
        self._end_instant(force=True)  # the final state, always
        for robot in sorted(self._pending):
            self._send_moving(robot)
        self._send_series()
        # Everything is sent: the run's state goes before Rerun writes the file's footer
        # (its chunk index), which needs memory of its own for a moment.
        self._release()
        try:
            self._stream.flush(timeout_sec=self.flush_timeout)
        except Exception as err:  # a viewer gone away: the run and its file are still good
            _log.warning("Rerun viewer did not take the recording within %g s: %s", self.flush_timeout, err)
        finally:
            self._stream.disconnect()

    def _release(self) -> None:
        """Drop the run's state (every robot's positions, frontier, edges, routes, the columns
        kept for reuse): all of it is in the recording now, and a caller that keeps the
        closed Recorder (the command line does, while it writes the other outputs) should
        not keep it too."""
        for state in (self._ship, self._sphere, self._where, self._moves, self._placed, self._estimate,
                      self._frontier, self._edges, self._touching, self._routes, self._speed, self._rgb,
                      self._consts, self._series):
            state.clear()
        self._pending.clear()
        self._moved.clear()
        self._rays = None

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- rows -----------------------------------------------------------------------------

    def _count(self, rows: int) -> None:
        self._buffered += rows
        if self._buffered > self.peak_buffered:
            self.peak_buffered = self._buffered

    def _const(self, component: str, value, rows: int, last_only: bool = False) -> Column:
        """A column of ``rows`` rows holding ``value`` each (with ``last_only``: the last row
        only, the others empty). A robot's colour, radius and sphere repeat on every one of
        its rows and robots share them, so each such column is built once and sent again
        (Arrow arrays are immutable); at most a few distinct values x ``flush_steps + 1``
        row counts."""
        key = (component, value, rows, last_only)
        col = self._consts.get(key)
        if col is None:
            if last_only:
                col = column(component, [value], _last_only(rows))
            else:
                col = column(component, np.full(rows, value))
            self._consts[key] = col
        return col

    def _put(self, entity: str, payload) -> None:
        """A row of a series (scalars, log): sent in batches of ``series_rows``."""
        series = self._series.get(entity)
        if series is None:
            series = self._series[entity] = _Series()
        self._count(1)
        if series.put(self._t, self._drops, payload) >= self.series_rows:
            self._send_series(entity)

    def _text(self, text: str, level: str = "INFO") -> None:
        self._put(LOG, (text, level))

    def _scalar(self, name: str, value: float) -> None:
        self._put(f"metrics/{name}", float(value))

    def _send_series(self, only: str | None = None) -> None:
        for entity in [only] if only is not None else list(self._series):
            series = self._series.pop(entity, None)
            if series is None or not series.times:
                continue
            self._stream.send_columns(entity, indexes=times(series.times, series.drops),
                                      columns=_series_columns(entity, series.payloads))
            self._buffered -= len(series.times)

    def _end_instant(self, force: bool = False) -> None:
        """The current instant is over: its network rows if due (Thinning), else its arrivals
        in their own entities; in live mode, everything buffered goes out at an arrival."""
        if self._raw_n:
            self._absorb()
        if not self._open and not force:
            return
        arrived, self._arrived_now = self._arrived_now, []
        due = self._dirty and (force or self._broke or network_row_due(
            len(self._placed), self._last_row, self.state_rows, self.growth))
        self._open = self._broke = False
        if due:
            for robot in arrived:
                self._send_moving(robot)
            self._network_rows()
        else:
            for robot in arrived:  # shown in its own entity until a network row shows it
                self._send_moving(robot, settled=True)
        if self.live and arrived:
            for robot in sorted(self._pending):
                self._send_moving(robot)
            self._send_series()

    def _network_rows(self) -> None:
        """One row, at the current instant, of every network entity that changed since its
        last row; robots shown in their own entity only until now are cleared there."""
        if GRAPH in self._dirty:
            self._dirty.add(MARGINS)
        for entity, build in self._layers.items():
            if entity in self._dirty:
                _send_row(self._stream, entity, self._t, self._drops, build())
        if ROBOTS in self._dirty:
            self._last_row = len(self._placed)
            shown = [r for r in self._moved if r in self._placed]
            if self._settled:  # robots settled between rows: one Clear for them all
                self._clear_all_moving()
            else:
                for robot in shown:
                    self._clear_moving(robot)
        self._dirty.clear()

    def _links(self, either_way: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The edges whose robots both have a position now, sorted: ``(m, 2)`` robot ids
        (with ``either_way``, each link once, the smaller id first), their ends ``(m, 2, 3)``
        float64 [m], and the robots' colours ``(m, 2)`` packed. Array lookups, not a Python
        object per edge: a big network's graph row holds thousands of them."""
        pairs = np.array(sorted(self._edges), dtype=np.int64).reshape(-1, 2)
        if either_way:
            pairs = np.unique(np.sort(pairs, axis=1), axis=0).reshape(-1, 2)
        ids = np.unique(pairs)
        where = np.zeros((len(ids), 3))
        known = np.zeros(len(ids), dtype=bool)
        for k, robot in enumerate(ids.tolist()):
            p = self._position(robot)
            if p is not None:
                where[k], known[k] = p, True
        idx = np.searchsorted(ids, pairs)
        keep = known[idx].all(axis=1)
        pairs, idx = pairs[keep], idx[keep]
        colors = np.array([self._color(r) for r in ids.tolist()], dtype=np.uint32)
        return pairs, where[idx].reshape(-1, 2, 3), colors[idx].reshape(-1, 2)

    def _graph_row(self):
        _, ends, colors = self._links()
        return ends.astype(np.float32), colors[:, 0].copy()  # coloured by the source's ship

    def _margins_row(self):
        """Every link once (either way), from where its robots are: segments, colours,
        labels and margins [dB]."""
        _, ends, _ = self._links(either_way=True)
        a, b = ends[:, 0], ends[:, 1]
        margins = link_margins(self.scene.acoustics, a, b)
        return (np.stack([a, b], axis=1).astype(np.float32), margin_colors(margins),
                [f"{m:.1f} dB" for m in margins], margins)

    def _sensing_range(self, e: ev.Dropped) -> float:
        """The radius of robot ``e.robot``'s sphere [m]: r_dc, or its r_d with
        ``sensing.ranges = "separate"`` (from its ship's manifest)."""
        if self.scene.sensing.ranges != "separate":
            return float(e.r_dc)
        specs = self.scene.ships[e.ship].robots
        return float(specs[e.index - 1].sensing_range) if 0 < e.index <= len(specs) else float(e.r_dc)

    def _frontier_row(self):
        return _cat([self._frontier[r] for r in sorted(self._frontier) if r not in self._broken], (3,))

    def _robots_row(self):
        ids = sorted(self._placed)
        working = [r for r in ids if r not in self._broken and r in self._sphere]
        broken, grey = _rgba(BROKEN_COLOR), self._color(None)
        rgb = self._rgb
        colors = _u32([broken if r in self._broken else rgb.get(r, grey) for r in ids])
        spheres = _u32([rgb.get(r, grey) for r in working]) & np.uint32(0xFFFFFF00) | np.uint32(SPHERE_ALPHA)
        return (_cat([self._placed[r] for r in ids], (3,)), colors, [str(r) for r in ids],
                _cat([self._placed[r] for r in working], (3,)),
                np.repeat(np.array([self._sphere[r] for r in working], dtype=np.float32).reshape(-1, 1), 3, axis=1),
                spheres)

    def _color(self, robot: int, alpha: int = 255) -> int:
        """``robot``'s ship colour, packed (grey for a robot of no known ship)."""
        rgb = self._rgb.get(robot)
        if rgb is None:
            rgb = _rgba(ship_color(None))
        return rgb if alpha == 255 else (rgb & 0xFFFFFF00) | alpha

    def _estimates_row(self):
        ids = sorted(self._estimate)
        est = _cat([self._estimate[r] for r in ids], (3,))
        return est, np.stack([_cat([self._placed[r] for r in ids], (3,)), est], axis=1)  # true -> estimate

    def _sonar_row(self):
        origin, ends = self._rays if self._rays is not None else (np.zeros(3), np.zeros((0, 3)))
        return np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1).astype(np.float32)

    def _routes_row(self):
        ids = sorted(self._routes)
        legs = [self._routes[r][0] for r in ids]
        grey = self._color(None)
        colors = [self._rgb.get(r, grey) for r in ids]
        return (_cat(legs, (2, 3)), np.repeat(_u32(colors), [len(leg) for leg in legs]),
                _cat([self._routes[r][1] for r in ids], (3,)), _u32(colors))

    def _position(self, robot: int) -> np.ndarray | None:
        """Where ``robot`` is at the current instant: placed, at its newest step so far, or
        where it was dropped (or last sent)."""
        if robot in self._placed:
            return self._placed[robot]
        m = self._moves.get(robot)
        newest = m.newest(self._t) if m is not None else None
        return newest if newest is not None else self._where.get(robot)

    def _keep_last(self, robot: int) -> None:
        """The newest step of ``robot``'s move, if not recorded yet, is its last: record it."""
        m = self._moves.get(robot)
        if m is not None and m.skip_t is not None:
            if m.push(m.skip_t, m.skip_drops, m.skip_pos) == 1:
                self._pending.add(robot)
            m.skip_t = None
            m.kept += 1
            self._count(1)

    def _new_move(self, robot: int, stride: int = 1) -> None:
        self._keep_last(robot)
        m = self._moves.get(robot)
        if m is None:
            m = self._moves[robot] = _Move()
        m.i = m.kept = 0
        m.every = stride

    def _send_moving(self, robot: int, settled: bool = False) -> None:
        """Send ``robot``'s buffered steps to its own entity, and with ``settled`` a last row
        at the current instant: where it settled (label, sphere), shown until a network row
        shows it."""
        m = self._moves.get(robot)
        k = len(m.times) if m is not None else 0  # steps buffered
        if not k and not settled:
            return
        self._buffered -= k
        self._pending.discard(robot)
        n = k + settled
        positions = np.empty((n, 3), dtype=np.float32)  # a copy: the buffer is reused
        seconds, drops = (m.times, m.drops) if k else ([], [])
        if k:
            positions[:k] = m.pos[:k]
        if settled:
            seconds, drops = seconds + [self._t], drops + [self._drops]
            positions[k] = self._placed[robot]
        color = self._color(robot)
        # STEP_RADIUS a step, ROBOT_RADIUS where it settled (the last row).
        radii = self._consts.get(("radii", k, settled))
        if radii is None:
            radii = self._consts[("radii", k, settled)] = column(
                "Points3D:radii", [STEP_RADIUS] * k + [ROBOT_RADIUS] * settled)
        columns = [column("Points3D:positions", positions), self._const("Points3D:colors", color, n), radii]
        if settled:  # the last row only; no label, and the 3D view's default sphere style
            # (every component is about half a kilobyte of schema in each chunk)
            columns += [column("Ellipsoids3D:centers", self._placed[robot], _last_only(n)),
                        self._const("Ellipsoids3D:half_sizes", (self._sphere.get(robot, 0.0),) * 3, n,
                                    last_only=True),
                        self._const("Ellipsoids3D:colors", self._color(robot, SPHERE_ALPHA), n, last_only=True)]
        self._stream.send_columns(moving_path(robot), indexes=times(seconds, drops), columns=columns)
        self._moved.add(robot)
        if settled:
            self._settled.add(robot)
        if k:
            self._where[robot] = m.pos[k - 1].copy()
            m.times, m.drops = [], []
        if robot in self._placed and m is not None:
            m.pos = None  # it has arrived: no more steps to buffer, unless it moves again

    def _clear_all_moving(self) -> None:
        """From this instant on ``world/robots`` shows every placed robot: one recursive
        Clear of ``world/moving``, then each robot still on its way drawn again at this
        instant where the viewer showed it (its latest recorded step), since the Clear hides
        its earlier rows too."""
        self._stream.send_columns(MOVING, indexes=times([self._t], [self._drops]),
                                  columns=[column("Clear:is_recursive", [True])])
        for robot in sorted((self._moved | self._pending) - set(self._placed)):
            m = self._moves.get(robot)
            shown = [k for k in range(len(m.times)) if m.times[k] <= self._t] if m is not None else []
            where = m.pos[shown[-1]] if shown else self._where.get(robot) if robot in self._moved else None
            if where is None:
                continue
            self._stream.send_columns(moving_path(robot), indexes=times([self._t], [self._drops]),
                                      columns=[column("Points3D:positions", where),
                                               self._const("Points3D:colors", self._color(robot), 1),
                                               self._const("Points3D:radii", STEP_RADIUS, 1)])
            self._moved.add(robot)
        self._moved -= set(self._placed)
        self._settled.clear()

    def _clear_moving(self, robot: int) -> None:
        """From this instant on ``world/robots`` shows ``robot``: clear its own entity."""
        self._moved.discard(robot)
        self._stream.send_columns(moving_path(robot), indexes=times([self._t], [self._drops]),
                                  columns=[column("Clear:is_recursive", [False])])

    # -- static scene ---------------------------------------------------------------------

    def _name(self, robot: int) -> str:
        ship = self._ship.get(robot)
        if ship is None or ship >= len(self.scene.ships):
            return f"robot {robot}"
        return f"robot {robot} ({self.scene.ships[ship].name})"

    def _log_scene(self) -> None:
        s = self.stream
        s.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
        ws = self.scene.workspace
        lo, hi = np.array(ws.min, dtype=float), np.array(ws.max, dtype=float)
        s.log("world/workspace", rr.Boxes3D(mins=_f32(lo), sizes=_f32(hi - lo),
                                            colors=_u32([_rgba(WORKSPACE_COLOR)]),
                                            fill_mode="MajorWireframe", labels=[self.scene.name]),
              static=True)
        if self.scene.obstacles:
            vertices, faces, normals = obstacle_arrays(self.scene)
            s.log("world/obstacles", rr.Mesh3D(
                vertex_positions=_f32(vertices),
                triangle_indices=np.array(faces, dtype=np.uint32, copy=True),
                vertex_normals=normals,
                albedo_factor=_rgba(OBSTACLE_COLOR)), static=True)
        if self.scene.current is not None:
            origins, vectors, scale = current_arrows(self.scene)
            s.log(CURRENT, rr.Arrows3D(origins=_f32(origins), vectors=_f32(vectors), radii=CURRENT_RADIUS,
                                       colors=_u32([_rgba(CURRENT_COLOR)])), static=True)
            self._text(f"current ({self.scene.current.kind}): {len(origins)} arrows at the centres of a "
                       f"{CURRENT_GRID}^3 grid over the box, length = velocity x {scale:.3g} s")
        ships = self.scene.ships
        s.log("world/ships", rr.Points3D(
            _f32([sh.position for sh in ships]), radii=SHIP_RADIUS,
            colors=_u32([_rgba(ship_color(k)) for k in range(len(ships))]),
            labels=[sh.name for sh in ships]), static=True)

    # -- events ---------------------------------------------------------------------------

    def _planned(self, e: ev.Planned) -> None:
        self.stream.log(BLUEPRINT, rr.Points3D(
            _f32(e.sites), radii=TARGET_RADIUS, colors=_u32([_rgba(ship_color(int(k))) for k in e.ship]),
            labels=[f"{int(s)}.{int(i)}" for s, i in zip(e.ship, e.index)]), static=True)
        self._text(f"blueprint: {len(e.sites)} sites planned over the box before the first drop")

    def _dropped(self, e: ev.Dropped) -> None:
        self._end_instant()  # a drop starts a new instant on the deployment timeline
        self._drops += 1
        self._ship[e.robot] = e.ship
        self._rgb[e.robot] = _rgba(ship_color(e.ship))
        self._sphere[e.robot] = self._sensing_range(e)
        self._speed[e.robot] = float(e.speed)
        self._where[e.robot] = np.array(e.position, dtype=float)
        self._new_move(e.robot)
        self._text(f"dropped {self._name(e.robot)}: #{e.index} of its ship, r_dc {e.r_dc:g} m, "
                   f"speed {e.speed:g} m/s, at {_xyz(e.position)}")

    def _target(self, e: ev.TargetChosen) -> None:
        w = _f32(e.waypoints)
        self._routes[e.robot] = (np.stack([w[:-1], w[1:]], axis=1), _f32(e.target))  # legs, target
        self._dirty.add(ROUTES)
        self._new_move(e.robot, _stride(e.waypoints, self._position(e.robot), self._speed.get(e.robot, 0.0),
                                        float(self.scene.dt), self.max_steps))
        self._text(f"target chosen: {self._name(e.robot)} takes a frontierPoint of robot {e.host} "
                   f"at {_xyz(e.target)}, {len(e.waypoints)} waypoints")

    def _arrived(self, e: ev.Arrived) -> None:
        self._keep_last(e.robot)
        pos = np.array(e.position, dtype=float)
        est = np.array(e.estimate, dtype=float)
        self._where[e.robot] = self._placed[e.robot] = pos
        self._estimate[e.robot] = est
        self._arrived_now.append(e.robot)
        self._dirty |= {ROBOTS, ESTIMATES}
        if self._touching.get(e.robot):
            self._dirty.add(GRAPH)  # drawn from where it was before it settled
        if self.sonar_rays:
            self._newest, self._rays = e.robot, None
            self._dirty.add(SONAR)
        error = float(np.linalg.norm(est - pos))
        self._max_error = max(self._max_error, error)
        self._scalar("coverage_estimate", e.coverage_estimate)
        self._scalar("robots_placed", e.placed)
        self._scalar("pings", e.pings)
        self._scalar("localization_error/newest", error)
        self._scalar("localization_error/max", self._max_error)
        self._text(f"arrived: {self._name(e.robot)} at {_xyz(pos)}, localized {error:.2f} m off, "
                   f"{e.hops} hops; {e.placed} placed, {100 * e.coverage_estimate:.1f} % covered (estimate)")

    def _merged(self, e: ev.GraphsMerged) -> None:
        names = ", ".join(self.scene.ships[k].name if k < len(self.scene.ships) else str(k)
                          for k in e.ships)
        self._text(f"graphs merged: ships {names}")

    def _broken_event(self, e: ev.Broken) -> None:
        self._broken.add(e.robot)
        self._broke = True  # a network row at this instant: world/robots turns it grey
        self._dirty |= {ROBOTS, FRONTIER}
        gone = self._touching.pop(e.robot, set())
        for pair in gone:
            self._edges.pop(pair, None)
            other = pair[1] if pair[0] == e.robot else pair[0]
            self._touching.get(other, set()).discard(pair)
        if gone:
            self._dirty.add(GRAPH)
        self._text(f"broken: {self._name(e.robot)}; its edges are gone", level="WARN")

    def _replaced(self, e: ev.Replaced) -> None:
        self._text(f"replaced: {self._name(e.robot)} closes the hole of broken robot {e.broken}")

    def _finished(self, e: ev.Finished) -> None:
        extra = "".join(f", {k} {v}" for k, v in sorted(e.extra.items()))
        self._text(f"finished: {e.status}, {e.frontier_left} frontierPoints left{extra}")


def _xyz(p) -> str:
    x, y, z = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return f"({x:.1f}, {y:.1f}, {z:.1f})"
