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
of a batch entity holds the whole state at that instant: the latest row is what the viewer
shows.
    ``world``                               view coordinates (static)
    ``world/workspace``                     Boxes3D, the known workspace box (static)
    ``world/obstacles``                     Mesh3D, every obstacle in one mesh (static, if any)
    ``world/ships``                         Points3D + labels, ship positions (static)
    ``world/moving/<id>``                   Points3D, robot <id>, one row per recorded Step
                                            (see Decimation), cleared (``rr.Clear``) when it
                                            arrives: from then on ``world/robots`` shows it
    ``world/robots``                        Points3D, every robot placed so far at its true
                                            position (label = id, colour = ship, grey once
                                            broken), and Ellipsoids3D, the Sphere^dc of every
                                            working robot; a row per arrival and per break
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
every step. A row of a batch entity (robots, estimates, frontier, graph, routes, sonar)
holds every robot, so one per change would grow the file with the square of the robots:
while at most B = ``state_rows`` robots are placed, every change gets its row; beyond, a
row comes only while the number placed p is a multiple of ceil(p / B) (about B rows per
doubling of the network, so the file grows linearly), and the last state always at close.
``state_rows=None`` keeps a row per change. Scalars, the log and the verdict are whole.

Live viewers. ``connect`` first checks that something accepts a TCP connection at the
address's host and port within ``timeout`` seconds, and ``spawn`` that the viewer it started
does; otherwise :class:`~uwcover.errors.InputError` (one line, exit status 2 from the CLI). A
malformed address is refused the same way. ``spawn`` needs a display: on Linux without
``DISPLAY`` or ``WAYLAND_DISPLAY`` it is refused at once; a viewer that starts and dies (no
usable display) is refused after ``timeout``. Closing waits at most ``flush_timeout`` seconds
for the viewer to take the data, then warns and carries on (the file, if any, is complete).

Cost. The engine runs a paper-scene deployment in tens of milliseconds, and a Rerun call costs
tens of microseconds, more with every entity the stream holds. So the recorder keeps few
entities and makes few calls: rows are buffered in Python and sent as columns (one
``send_columns`` for many rows) when the recording closes, so that Rerun's threads stay out
of the engine's way while it runs; a moving robot's steps also go out every ``flush_steps``
steps. When a viewer watches live (``spawn`` / ``connect``), everything buffered goes out at
every arrival. Rows of one entity at one instant collapse into the last, which is what the
viewer would show anyway.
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
import rerun as rr
import rerun.blueprint as rrb

from uwcover import events as ev
from uwcover.errors import InputError
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.scene.model import Scene, Sphere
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

MAX_STEPS = 256          # Step rows per move, at most (see Decimation)
STATE_ROWS = 200         # batch rows at every change up to this many placed robots
CONNECT_TIMEOUT = 5.0    # [s] for a viewer to answer
FLUSH_TIMEOUT = 10.0     # [s] for a viewer to take the data on close
SPAWN_PORT = 9876
SPAWN_SETTLE = 1.5       # [s] a spawned viewer must still answer after this
URL_SCHEMES = ("rerun", "rerun+http", "rerun+https")

MOVING = "world/moving"
ROBOTS = "world/robots"
ESTIMATES = "world/estimates"
FRONTIER = "world/frontier"
GRAPH = "world/graph"
ROUTES = "world/routes"
SONAR = "world/sonar"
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
                rrb.Spatial3DView(origin="/world", name="Deployment", overrides=overrides),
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


def _per_row(value: float, rows: int) -> np.ndarray:
    # One radius per row: Rerun repeats a single value over all instances of the row.
    return np.full(rows, value, dtype=np.float32)


def _cat(arrays: list[np.ndarray], shape: tuple[int, ...], dtype=np.float32) -> np.ndarray:
    if not arrays:
        return np.zeros((0, *shape), dtype=dtype)
    return np.concatenate([np.asarray(a, dtype=dtype).reshape(-1, *shape) for a in arrays])


class _Rows:
    """Buffered rows of one entity: ``(sim_time, deployment, payload)``. A ``state`` entity
    keeps one row per instant (the viewer shows only the last); a series keeps every row."""

    __slots__ = ("times", "drops", "payloads", "state")

    def __init__(self, state: bool) -> None:
        self.times: list[float] = []
        self.drops: list[int] = []
        self.payloads: list = []
        self.state = state

    def put(self, t: float, drops: int, payload) -> None:
        if self.state and self.times and self.times[-1] == t and self.drops[-1] == drops:
            self.payloads[-1] = payload
            return
        self.times.append(t)
        self.drops.append(drops)
        self.payloads.append(payload)

    def indexes(self) -> list:
        return _indexes(self.times, self.drops)


def _indexes(times, drops) -> list:
    # Whole nanoseconds, rounded: Rerun would truncate float seconds (0.3 s -> 299999999 ns).
    ns = np.round(np.asarray(times, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")
    return [rr.TimeColumn("sim_time", duration=ns),
            rr.TimeColumn("deployment", sequence=np.asarray(drops, dtype=np.int64))]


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


class Recorder:
    """An engine event sink that writes one Rerun recording.

    ``rrd``: write the recording to this file; ``spawn``: start a viewer (on ``spawn_port``)
    and stream to it; ``connect``: stream to a viewer at this gRPC address
    (``rerun+http://HOST:PORT/proxy``, see :func:`grpc_address`). Any combination; at least
    one. A live viewer must answer within ``timeout`` [s] (else
    :class:`~uwcover.errors.InputError`); :meth:`close` waits at most ``flush_timeout`` [s]
    for it. ``flush_steps``: send a moving robot's buffered steps after this many (else at
    close, or on arrival when live). ``max_steps``: Step rows per move, at most;
    ``state_rows``: placed robots up to which every state change gets its row (module
    docstring, Decimation; ``None``: all). ``sonar_rays``: record ``world/sonar``. ``stream``
    is the RecordingStream, for others (the verifier) to log into the same recording at the
    run's current time. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, scene: Scene, *, rrd: Path | None = None, spawn: bool = False,
                 connect: str | None = None, recording_id: str | None = None,
                 flush_steps: int = 256, max_steps: int | None = MAX_STEPS,
                 sonar_rays: bool = False, timeout: float = CONNECT_TIMEOUT,
                 flush_timeout: float = FLUSH_TIMEOUT, spawn_port: int = SPAWN_PORT,
                 state_rows: int | None = STATE_ROWS) -> None:
        if rrd is None and not spawn and connect is None:
            raise ValueError("Recorder needs a sink: rrd, spawn or connect")
        if flush_steps < 1:
            raise ValueError(f"flush_steps must be >= 1, got {flush_steps}")
        if max_steps is not None and max_steps < 2:
            raise ValueError(f"max_steps must be >= 2 (the first and the last step), got {max_steps}")
        self.scene = scene
        self.flush_steps = flush_steps
        self.max_steps = max_steps
        self.state_rows = state_rows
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
        # Writing a file, nothing needs sending before close(): without the batcher's periodic
        # tick, its thread stays out of the way of the engine's (Open3D uses every core).
        self.stream = rr.RecordingStream(
            "uwcover", recording_id=recording_id,
            batcher_config=None if self.live else rr.ChunkBatcherConfig.NEVER())
        # Wall-clock time would make every row differ between identical runs.
        self.stream.set_log_time_enabled(False)
        sinks: list = []
        if spawn:
            # On this stream, not the global one (which, unset, makes Rerun ignore the call).
            rr.spawn(port=spawn_port, connect=False, hide_welcome_screen=True,
                     executable_path=_rerun_executable(), recording=self.stream)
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
        self.stream.set_sinks(*sinks)
        self.stream.send_blueprint(blueprint())

        self._drops = 0
        self._stream_drops = -1
        self._t = 0.0
        self._ship: dict[int, int] = {}
        self._r_dc: dict[int, float] = {}
        self._where: dict[int, np.ndarray] = {}          # last known true position [m]
        self._steps: dict[int, list[tuple[float, int, np.ndarray]]] = {}
        self._placed: dict[int, np.ndarray] = {}         # true position on arrival [m]
        self._estimate: dict[int, np.ndarray] = {}       # [m]
        self._broken: set[int] = set()
        self._frontier: dict[int, np.ndarray] = {}       # robot -> (k, 3) open points [m]
        self._edges: dict[tuple[int, int], float] = {}   # (src, dst) -> weight [m]
        self._routes: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # robot -> legs, target
        self._dirty: set[str] = set()                    # batch entities that changed
        self._rows: dict[str, _Rows] = {}
        self._max_error = 0.0
        self._speed: dict[int, float] = {}
        self._move_steps: dict[int, int] = {}            # steps of the current move so far
        self._kept: dict[int, int] = {}                  # ... of which recorded
        self._every: dict[int, int] = {}                 # the move's stride s
        self._skipped: dict[int, tuple] = {}             # the newest step not recorded
        self._newest: int | None = None                  # the newest robot placed
        self._rays: tuple[np.ndarray, np.ndarray] | None = None  # its origin and ray ends
        self._closed = False
        self._handlers: dict[type, Callable] = {
            ev.Planned: self._planned,
            ev.Dropped: self._dropped, ev.TargetChosen: self._target, ev.Arrived: self._arrived,
            ev.GraphsMerged: self._merged, ev.Broken: self._broken_event,
            ev.Replaced: self._replaced, ev.Finished: self._finished,
        }
        self._log_scene()

    # -- the sink -------------------------------------------------------------------------

    def __call__(self, event: ev.Event) -> None:
        """Consume one engine event."""
        kind = type(event)
        if kind is ev.Step:
            # The hot path: one list append per dt step, no Rerun call.
            robot = event.robot
            i = self._move_steps.get(robot, 0)
            self._move_steps[robot] = i + 1
            row = (event.t, self._drops, np.array(event.position, dtype=float))
            kept = self._kept.get(robot, 0)
            if i % self._every.get(robot, 1) or (self.max_steps is not None and kept >= self.max_steps - 1):
                self._skipped[robot] = row   # recorded only if it turns out the last
                return
            self._skipped.pop(robot, None)
            self._kept[robot] = kept + 1
            buf = self._steps.setdefault(robot, [])
            buf.append(row)
            if len(buf) >= self.flush_steps:
                self._flush_steps(robot)
            return
        # Frontier changes and edges come in bursts around an arrival: one row after the burst.
        if kind is ev.EdgeAdded or kind is ev.FrontierChanged:
            self._now(float(event.t))
            if kind is ev.EdgeAdded:
                self._edges[(event.src, event.dst)] = event.weight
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
        self._snapshot()

    def _now(self, t: float) -> None:
        # Changes from an earlier instant get their row at that instant.
        if t != self._t or self._drops != self._stream_drops:
            self._snapshot()
            self._t = t
            # Rows go out as columns; the stream's own clock is for others who log into it
            # (the verifier logs its verdict at the end of the run).
            self.stream.set_time("sim_time", duration=np.timedelta64(round(t * 1e9), "ns"))
            self.stream.set_time("deployment", sequence=self._drops)
            self._stream_drops = self._drops

    def verdict(self, verdict, prefix: str = "world/verify") -> None:
        """Log ``verdict`` into the run's recording at the current time: what the verifier
        draws (:func:`uwcover_verify.record.log_verdict`: holes, failing links, the summary as
        a text log) and the whole summary as a text document for the "Verdict" view."""
        from uwcover_verify.record import log_verdict

        log_verdict(self.stream, verdict, prefix=prefix)
        self.stream.log(VERDICT_TEXT, rr.TextDocument(verdict_text(verdict), media_type=rr.MediaType.MARKDOWN))

    def close(self) -> None:
        """Send everything still buffered, flush and finish the sinks (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for robot in list(self._skipped):
            self._keep_last(robot)
        for robot in list(self._steps):
            self._flush_steps(robot)
        self._snapshot(force=True)
        self._send_rows()
        try:
            self.stream.flush(timeout_sec=self.flush_timeout)
        except Exception as err:  # a viewer gone away: the run and its file are still good
            _log.warning("Rerun viewer did not take the recording within %g s: %s", self.flush_timeout, err)
        finally:
            self.stream.disconnect()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- rows -----------------------------------------------------------------------------

    def _put(self, entity: str, payload, *, state: bool = True) -> None:
        rows = self._rows.get(entity)
        if rows is None:
            rows = self._rows[entity] = _Rows(state)
        rows.put(self._t, self._drops, payload)

    def _text(self, text: str, level: str = "INFO") -> None:
        self._put(LOG, (text, level), state=False)

    def _scalar(self, name: str, value: float) -> None:
        self._put(f"metrics/{name}", float(value), state=False)

    def _snapshot(self, force: bool = False) -> None:
        """One row for each batch entity that changed since the last snapshot (thinned in big
        networks: see Decimation)."""
        if not self._dirty:
            return
        placed = len(self._placed)
        if not force and self.state_rows is not None and placed > self.state_rows \
                and placed % math.ceil(placed / self.state_rows):
            return  # the changes wait for a later row
        if GRAPH in self._dirty:
            where = {r: self._position(r) for pair in self._edges for r in pair}
            pairs = [p for p in sorted(self._edges) if where[p[0]] is not None and where[p[1]] is not None]
            self._put(GRAPH, (np.array([[where[a], where[b]] for a, b in pairs],
                                       dtype=np.float32).reshape(-1, 2, 3),
                              _u32([_rgba(ship_color(self._ship.get(a))) for a, _ in pairs])))
        if FRONTIER in self._dirty:
            live = [self._frontier[r] for r in sorted(self._frontier) if r not in self._broken]
            self._put(FRONTIER, _cat(live, (3,)))
        if ROBOTS in self._dirty:
            ids = sorted(self._placed)
            working = [r for r in ids if r not in self._broken and r in self._r_dc]
            self._put(ROBOTS, (
                _cat([self._placed[r] for r in ids], (3,)),
                _u32([_rgba(BROKEN_COLOR if r in self._broken else ship_color(self._ship.get(r)))
                      for r in ids]),
                [str(r) for r in ids],
                _cat([self._placed[r] for r in working], (3,)),
                _cat([[self._r_dc[r]] * 3 for r in working], (3,)),
                _u32([_rgba(ship_color(self._ship.get(r)), SPHERE_ALPHA) for r in working])))
        if ESTIMATES in self._dirty:
            ids = sorted(self._estimate)
            self._put(ESTIMATES, (
                _cat([self._estimate[r] for r in ids], (3,)),
                np.array([[self._placed[r], self._estimate[r]] for r in ids],
                         dtype=np.float32).reshape(-1, 2, 3)))
        if SONAR in self._dirty:
            origin, ends = self._rays if self._rays is not None else (np.zeros(3), np.zeros((0, 3)))
            self._put(SONAR, np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1).astype(np.float32))
        if ROUTES in self._dirty:
            ids = sorted(self._routes)
            legs = [self._routes[r][0] for r in ids]
            colors = [_rgba(ship_color(self._ship.get(r))) for r in ids]
            self._put(ROUTES, (
                _cat(legs, (2, 3)),
                _u32([c for c, leg in zip(colors, legs) for _ in range(len(leg))]),
                _cat([self._routes[r][1] for r in ids], (3,)),
                _u32(colors)))
        self._dirty.clear()

    def _send_rows(self) -> None:
        """Send every buffered row, one ``send_columns`` per entity."""
        for entity, rows in self._rows.items():
            if not rows.times:
                continue
            self.stream.send_columns(entity, indexes=rows.indexes(), columns=self._columns(entity, rows))
        self._rows.clear()

    def _columns(self, entity: str, rows: _Rows) -> list:
        p, n = rows.payloads, len(rows.payloads)
        if entity == LOG:
            return rr.TextLog.columns(text=[x[0] for x in p], level=[x[1] for x in p])
        if entity.startswith("metrics/"):
            return rr.Scalars.columns(scalars=np.array(p, dtype=float))
        if entity.startswith(MOVING + "/"):  # the arrival clears the moving point
            return rr.Clear.columns(is_recursive=np.zeros(n, dtype=bool))
        if entity == SONAR:
            return [*rr.LineStrips3D.columns(strips=_cat(p, (2, 3))).partition([len(x) for x in p]),
                    *rr.LineStrips3D.columns(colors=_u32([_rgba(FRONTIER_COLOR)] * n),
                                             radii=_per_row(SONAR_RADIUS, n))]
        if entity == FRONTIER:
            return [*rr.Points3D.columns(positions=_cat(p, (3,))).partition([len(x) for x in p]),
                    *rr.Points3D.columns(colors=_u32([_rgba(FRONTIER_COLOR)] * n),
                                         radii=_per_row(FRONTIER_RADIUS, n))]
        if entity == GRAPH:
            return [*rr.LineStrips3D.columns(strips=_cat([x[0] for x in p], (2, 3)),
                                             colors=_cat([x[1] for x in p], (), np.uint32)
                                             ).partition([len(x[0]) for x in p]),
                    *rr.LineStrips3D.columns(radii=_per_row(EDGE_RADIUS, n))]
        if entity == ROBOTS:
            return [*rr.Points3D.columns(positions=_cat([x[0] for x in p], (3,)),
                                         colors=_cat([x[1] for x in p], (), np.uint32),
                                         labels=[s for x in p for s in x[2]]
                                         ).partition([len(x[0]) for x in p]),
                    *rr.Points3D.columns(radii=_per_row(ROBOT_RADIUS, n)),
                    *rr.Ellipsoids3D.columns(centers=_cat([x[3] for x in p], (3,)),
                                             half_sizes=_cat([x[4] for x in p], (3,)),
                                             colors=_cat([x[5] for x in p], (), np.uint32)
                                             ).partition([len(x[3]) for x in p]),
                    *rr.Ellipsoids3D.columns(fill_mode=["MajorWireframe"] * n,
                                             line_radii=_per_row(SPHERE_LINE_RADIUS, n))]
        if entity == ESTIMATES:
            lengths = [len(x[0]) for x in p]
            return [*rr.Points3D.columns(positions=_cat([x[0] for x in p], (3,))).partition(lengths),
                    *rr.Points3D.columns(colors=_u32([_rgba(ESTIMATE_COLOR)] * n),
                                         radii=_per_row(ESTIMATE_RADIUS, n)),
                    *rr.LineStrips3D.columns(strips=_cat([x[1] for x in p], (2, 3))).partition(lengths),
                    *rr.LineStrips3D.columns(colors=_u32([_rgba(ESTIMATE_COLOR)] * n),
                                             radii=_per_row(ERROR_RADIUS, n))]
        if entity == ROUTES:
            return [*rr.LineStrips3D.columns(strips=_cat([x[0] for x in p], (2, 3)),
                                             colors=_cat([x[1] for x in p], (), np.uint32)
                                             ).partition([len(x[0]) for x in p]),
                    *rr.LineStrips3D.columns(radii=_per_row(ROUTE_RADIUS, n)),
                    *rr.Points3D.columns(positions=_cat([x[2] for x in p], (3,)),
                                         colors=_cat([x[3] for x in p], (), np.uint32)
                                         ).partition([len(x[2]) for x in p]),
                    *rr.Points3D.columns(radii=_per_row(TARGET_RADIUS, n))]
        raise KeyError(entity)

    def _position(self, robot: int) -> np.ndarray | None:
        """Where ``robot`` is at the current instant: placed, at its newest step so far, or
        where it was dropped (or last sent)."""
        if robot in self._placed:
            return self._placed[robot]
        skipped = self._skipped.get(robot)
        if skipped is not None and skipped[0] <= self._t:
            return skipped[2]
        for t, _, position in reversed(self._steps.get(robot, ())):
            if t <= self._t:  # steps buffered past a pending row's instant do not count
                return position
        return self._where.get(robot)

    def _keep_last(self, robot: int) -> None:
        """The newest step of ``robot``'s move, if not recorded yet, is its last: record it."""
        row = self._skipped.pop(robot, None)
        if row is not None:
            self._steps.setdefault(robot, []).append(row)
            self._kept[robot] = self._kept.get(robot, 0) + 1

    def _new_move(self, robot: int, stride: int = 1) -> None:
        self._keep_last(robot)
        self._move_steps[robot] = self._kept[robot] = 0
        self._every[robot] = stride

    def _flush_steps(self, robot: int) -> None:
        buf = self._steps.pop(robot, None)
        if not buf:
            return
        n = len(buf)
        self.stream.send_columns(
            moving_path(robot), indexes=_indexes([b[0] for b in buf], [b[1] for b in buf]),
            columns=rr.Points3D.columns(positions=_f32([b[2] for b in buf]),
                                        colors=_u32([_rgba(ship_color(self._ship.get(robot)))] * n),
                                        radii=_per_row(STEP_RADIUS, n)))
        self._where[robot] = buf[-1][2]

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
        self._drops += 1
        self.stream.set_time("deployment", sequence=self._drops)
        self._stream_drops = self._drops
        self._ship[e.robot] = e.ship
        self._r_dc[e.robot] = float(e.r_dc)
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
        moved = self._kept.get(e.robot, 0) > 0
        if self.live:
            self._flush_steps(e.robot)
        if moved:
            self._put(moving_path(e.robot), None, state=True)  # its point, cleared
        pos = np.array(e.position, dtype=float)
        est = np.array(e.estimate, dtype=float)
        self._where[e.robot] = self._placed[e.robot] = pos
        self._estimate[e.robot] = est
        self._dirty |= {ROBOTS, ESTIMATES}
        if any(e.robot in pair for pair in self._edges):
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
        if self.live:
            self._snapshot()
            self._send_rows()

    def _merged(self, e: ev.GraphsMerged) -> None:
        names = ", ".join(self.scene.ships[k].name if k < len(self.scene.ships) else str(k)
                          for k in e.ships)
        self._text(f"graphs merged: ships {names}")

    def _broken_event(self, e: ev.Broken) -> None:
        self._broken.add(e.robot)
        self._dirty |= {ROBOTS, FRONTIER}
        gone = [pair for pair in self._edges if e.robot in pair]
        for pair in gone:
            del self._edges[pair]
        if gone:
            self._dirty.add(GRAPH)
        self._text(f"broken: {self._name(e.robot)}; its edges are gone", level="WARN")

    def _replaced(self, e: ev.Replaced) -> None:
        self._text(f"replaced: {self._name(e.robot)} closes the hole of broken robot {e.broken}")

    def _finished(self, e: ev.Finished) -> None:
        if self.live:
            for robot in list(self._skipped):
                self._keep_last(robot)
            for robot in list(self._steps):
                self._flush_steps(robot)
        extra = "".join(f", {k} {v}" for k, v in sorted(e.extra.items()))
        self._text(f"finished: {e.status}, {e.frontier_left} frontierPoints left{extra}")


def _xyz(p) -> str:
    x, y, z = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return f"({x:.1f}, {y:.1f}, {z:.1f})"
