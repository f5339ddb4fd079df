"""The Rerun sink: turns the engine's events into one Rerun recording per run.

The engine knows nothing of Rerun; :class:`Recorder` is an ``on_event`` callback. One
``rr.RecordingStream("uwcover")`` per run (never the global one), written to an ``.rrd`` file,
a spawned viewer and/or a viewer at a gRPC address. A blueprint (3D view, time series, event
log) travels in the recording.

Timelines
    ``sim_time``    simulated seconds (duration), on every time-varying row;
    ``deployment``  robots dropped so far (sequence).

Entities (z = 0 is the sea surface and depth grows with z, so the 3D view is Z-down)
    ``world``                               view coordinates (static)
    ``world/workspace``                     Boxes3D, the known workspace box (static)
    ``world/obstacles``                     Mesh3D, every obstacle in one mesh (static, if any)
    ``world/ships``                         Points3D + labels, ship positions (static)
    ``world/robots/<id>/position``          Points3D, one row per Step event of robot <id>
    ``world/robots/<id>/path``              LineStrips3D, the trajectory so far: drop point,
                                            every step, then the true arrival position
    ``world/robots/<id>/route``             LineStrips3D, the planned waypoints (TargetChosen)
    ``world/robots/<id>/target``            Points3D, the chosen frontierPoint (TargetChosen)
    ``world/robots/<id>/placed``            Points3D, true position once arrived (grey if broken)
    ``world/robots/<id>/sphere``            Ellipsoids3D, its Sphere^dc once placed (cleared
                                            when it breaks)
    ``world/robots/<id>/estimate``          Points3D, the localized position (Arrived)
    ``world/robots/<id>/error``             LineStrips3D, true position -> estimate
    ``world/robots/<id>/frontier``          Points3D, its open frontierPoints (empty = none)
    ``world/graph/edges/<src>``             LineStrips3D, the traversable edges out of <src>
    ``metrics/covered_fraction``            Scalars, of the workspace box (from Arrived)
    ``metrics/robots_placed``               Scalars
    ``metrics/pings``                       Scalars, all purposes so far
    ``metrics/localization_error/newest``   Scalars, |estimate - position| of the newest
                                            arrival [m]
    ``metrics/localization_error/max``      Scalars, running maximum of the above [m]
    ``log``                                 TextLog, one line per event except steps, frontier
                                            changes and edges

Colours are by ship (:data:`SHIP_COLORS`: ship 0 yellow, ship 1 blue, as in the paper's
figures). Step events are buffered per robot and sent as columns when the robot arrives (or
every ``flush_steps`` steps), so a live viewer sees progress at least once per arrival.
"""
from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Callable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from uwcover import events as ev
from uwcover.scene.meshes import combined_mesh
from uwcover.scene.model import Scene

#: RGB by ship index: ship 0 yellow and ship 1 blue as in the paper's Figures 2-4, then a
#: fixed palette; ships beyond it cycle.
SHIP_COLORS: tuple[tuple[int, int, int], ...] = (
    (230, 190, 0), (30, 90, 230), (40, 160, 60), (210, 50, 50), (140, 70, 190),
    (240, 120, 20), (20, 170, 190), (200, 60, 150),
)
BROKEN_COLOR = (128, 128, 128)
FRONTIER_COLOR = (60, 220, 120)
ESTIMATE_COLOR = (255, 60, 60)
WORKSPACE_COLOR = (200, 200, 200)
OBSTACLE_COLOR = (170, 95, 70)
SPHERE_ALPHA = 70

SHIP_RADIUS = 3.0       # [m] marker sizes in the 3D view
ROBOT_RADIUS = 2.0
STEP_RADIUS = 1.2
FRONTIER_RADIUS = 0.6
ESTIMATE_RADIUS = 1.0
PATH_RADIUS = 0.3
EDGE_RADIUS = 0.15


def ship_color(ship: int | None) -> tuple[int, int, int]:
    """RGB of ``ship`` (``None``: grey)."""
    if ship is None:
        return BROKEN_COLOR
    return SHIP_COLORS[ship % len(SHIP_COLORS)]


def robot_path(robot: int) -> str:
    """Entity path of robot ``robot``'s subtree."""
    return f"world/robots/{robot}"


def blueprint() -> rrb.Blueprint:
    """The layout saved in every recording: the 3D world left, time series and log right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="Deployment"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/metrics/covered_fraction", name="Covered fraction"),
                rrb.TimeSeriesView(origin="/metrics/robots_placed", name="Robots placed"),
                rrb.TimeSeriesView(origin="/metrics/pings", name="Pings"),
                rrb.TimeSeriesView(origin="/metrics/localization_error",
                                   name="Localization error [m]"),
                rrb.TextLogView(origin="/log", name="Events"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


def _f32(values, shape: tuple[int, ...] = (-1, 3)) -> np.ndarray:
    # A fresh float32 array: Rerun keeps a reference to float32 input, so never hand it the
    # caller's array.
    return np.array(values, dtype=np.float32, copy=True).reshape(shape)


class Recorder:
    """An engine event sink that writes one Rerun recording.

    ``rrd``: write the recording to this file; ``spawn``: start a viewer and stream to it;
    ``connect``: stream to a viewer at this gRPC address (``rerun+http://HOST:PORT/proxy``).
    Any combination; at least one. ``flush_steps``: send a moving robot's buffered steps after
    this many (they are always sent on arrival). ``stream`` is the RecordingStream, for others
    (the verifier) to log into the same recording. Use as a context manager, or call
    :meth:`close`.
    """

    def __init__(self, scene: Scene, *, rrd: Path | None = None, spawn: bool = False,
                 connect: str | None = None, recording_id: str | None = None,
                 flush_steps: int = 256) -> None:
        if rrd is None and not spawn and connect is None:
            raise ValueError("Recorder needs a sink: rrd, spawn or connect")
        if flush_steps < 1:
            raise ValueError(f"flush_steps must be >= 1, got {flush_steps}")
        self.scene = scene
        self.flush_steps = flush_steps
        self.stream = rr.RecordingStream("uwcover", recording_id=recording_id)
        # Wall-clock time would make every row differ between identical runs.
        self.stream.set_log_time_enabled(False)
        sinks: list = []
        if spawn:
            rr.spawn(connect=False, hide_welcome_screen=True)
            sinks.append(rr.GrpcSink())
        if connect is not None:
            sinks.append(rr.GrpcSink(connect))
        if rrd is not None:
            Path(rrd).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(rrd)))
        self.stream.set_sinks(*sinks)
        self.stream.send_blueprint(blueprint())

        self._drops = 0
        self._t = 0.0
        self._ship: dict[int, int] = {}
        self._r_dc: dict[int, float] = {}
        self._where: dict[int, np.ndarray] = {}          # last known true position [m]
        self._trail: dict[int, list[np.ndarray]] = {}    # drop point + flushed steps [m]
        self._steps: dict[int, list[tuple[float, int, np.ndarray]]] = {}
        self._edges: dict[int, dict[int, float]] = {}    # src -> {dst: weight}
        self._dirty_edges: set[int] = set()
        self._edge_t: float | None = None                # newest unsent EdgeAdded [s]
        self._max_error = 0.0
        self._closed = False
        self._handlers: dict[type, Callable] = {
            ev.Dropped: self._dropped, ev.TargetChosen: self._target, ev.Arrived: self._arrived,
            ev.FrontierChanged: self._frontier, ev.GraphsMerged: self._merged,
            ev.Broken: self._broken, ev.Replaced: self._replaced, ev.Finished: self._finished,
        }
        self._log_scene()

    # -- the sink -------------------------------------------------------------------------

    def __call__(self, event: ev.Event) -> None:
        """Consume one engine event."""
        kind = type(event)
        if kind is ev.Step:
            # The hot path: one list append per dt step, no Rerun call.
            buf = self._steps.setdefault(event.robot, [])
            buf.append((event.t, self._drops, np.array(event.position, dtype=float)))
            if len(buf) >= self.flush_steps:
                self._flush_steps(event.robot)
            return
        if kind is ev.EdgeAdded:
            # Edges come in bursts around an arrival: redraw each source's edges once, after
            # the burst, when both ends' positions are known.
            self._edges.setdefault(event.src, {})[event.dst] = event.weight
            self._dirty_edges.add(event.src)
            self._edge_t = float(event.t)
            return
        handler = self._handlers.get(kind)
        if handler is None:
            raise TypeError(f"not an engine event: {event!r}")
        self._at(event.t)
        handler(event)
        if self._dirty_edges:
            self._send_edges()

    def close(self) -> None:
        """Send everything still buffered, flush and finish the sinks (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for robot in list(self._steps):
            self._flush_steps(robot)
        self._send_edges()
        self.stream.flush()
        self.stream.disconnect()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- helpers --------------------------------------------------------------------------

    def _at(self, t: float) -> None:
        self._t = float(t)
        self.stream.set_time("sim_time", duration=self._t)
        self.stream.set_time("deployment", sequence=self._drops)

    def _text(self, text: str, level: str = "INFO") -> None:
        self.stream.log("log", rr.TextLog(text, level=level))

    def _scalar(self, name: str, value: float) -> None:
        self.stream.log(f"metrics/{name}", rr.Scalars(float(value)))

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
                                            colors=[WORKSPACE_COLOR], fill_mode="MajorWireframe",
                                            labels=[self.scene.name]), static=True)
        if self.scene.obstacles:
            mesh = combined_mesh(self.scene)
            s.log("world/obstacles", rr.Mesh3D(
                vertex_positions=_f32(mesh.vertices),
                triangle_indices=np.array(mesh.faces, dtype=np.uint32, copy=True),
                vertex_normals=_f32(mesh.vertex_normals),
                albedo_factor=[*OBSTACLE_COLOR, 255]), static=True)
        ships = self.scene.ships
        s.log("world/ships", rr.Points3D(
            _f32([sh.position for sh in ships]), radii=SHIP_RADIUS,
            colors=[ship_color(k) for k in range(len(ships))],
            labels=[sh.name for sh in ships]), static=True)

    def _flush_steps(self, robot: int) -> None:
        buf = self._steps.pop(robot, None)
        if not buf:
            return
        t = np.fromiter((b[0] for b in buf), dtype=float, count=len(buf))
        drops = np.fromiter((b[1] for b in buf), dtype=np.int64, count=len(buf))
        pos = _f32([b[2] for b in buf])
        self.stream.send_columns(
            f"{robot_path(robot)}/position",
            indexes=[rr.TimeColumn("sim_time", duration=t), rr.TimeColumn("deployment", sequence=drops)],
            columns=rr.Points3D.columns(positions=pos))
        trail = self._trail.setdefault(robot, [])
        trail.extend(b[2] for b in buf)
        self._where[robot] = buf[-1][2]
        # The trajectory so far, stamped at its newest step.
        self.stream.set_time("sim_time", duration=float(t[-1]))
        self.stream.set_time("deployment", sequence=int(drops[-1]))
        self._path_strip(robot, trail)
        self._at(self._t)

    def _path_strip(self, robot: int, points: list[np.ndarray]) -> None:
        if len(points) < 2:
            return
        self.stream.log(f"{robot_path(robot)}/path", rr.LineStrips3D(
            [_f32(points)], radii=PATH_RADIUS, colors=[ship_color(self._ship.get(robot))]))

    def _send_edges(self) -> None:
        if not self._dirty_edges:
            return
        self.stream.set_time("sim_time", duration=self._t if self._edge_t is None else self._edge_t)
        for src in sorted(self._dirty_edges):
            out = self._edges.get(src, {})
            strips = [_f32([self._where[src], self._where[dst]]) for dst in sorted(out)
                      if src in self._where and dst in self._where]
            self.stream.log(f"world/graph/edges/{src}", rr.LineStrips3D(
                strips, radii=EDGE_RADIUS, colors=[ship_color(self._ship.get(src))]))
        self._dirty_edges.clear()
        self._edge_t = None
        self._at(self._t)

    # -- events ---------------------------------------------------------------------------

    def _dropped(self, e: ev.Dropped) -> None:
        self._drops += 1
        self._at(e.t)
        self._ship[e.robot] = e.ship
        self._r_dc[e.robot] = float(e.r_dc)
        where = np.array(e.position, dtype=float)
        self._where[e.robot] = where
        self._trail[e.robot] = [where]
        self._text(f"dropped {self._name(e.robot)}: #{e.index} of its ship, r_dc {e.r_dc:g} m, "
                   f"speed {e.speed:g} m/s, at {_xyz(e.position)}")

    def _target(self, e: ev.TargetChosen) -> None:
        base = robot_path(e.robot)
        color = [ship_color(self._ship.get(e.robot))]
        self.stream.log(f"{base}/route", rr.LineStrips3D([_f32(e.waypoints)], radii=PATH_RADIUS / 2,
                                                         colors=color))
        self.stream.log(f"{base}/target", rr.Points3D(_f32(e.target), radii=ROBOT_RADIUS / 2,
                                                      colors=color))
        self._text(f"target chosen: {self._name(e.robot)} takes a frontierPoint of robot {e.host} "
                   f"at {_xyz(e.target)}, {len(e.waypoints)} waypoints")

    def _arrived(self, e: ev.Arrived) -> None:
        self._flush_steps(e.robot)
        base = robot_path(e.robot)
        pos = np.array(e.position, dtype=float)
        est = np.array(e.estimate, dtype=float)
        self._where[e.robot] = pos
        # Edges touching it were drawn from where it was before.
        for src, out in self._edges.items():
            if src == e.robot or e.robot in out:
                self._dirty_edges.add(src)
        trail = self._trail.setdefault(e.robot, [])
        if len(trail) > 1:  # it moved: the path ends where placement noise left it
            trail.append(pos)
            self._path_strip(e.robot, trail)
        color = ship_color(self._ship.get(e.robot))
        s = self.stream
        s.log(f"{base}/placed", rr.Points3D(_f32(pos), radii=ROBOT_RADIUS, colors=[color],
                                            labels=[str(e.robot)]))
        r_dc = self._r_dc.get(e.robot)
        if r_dc is not None:
            s.log(f"{base}/sphere", rr.Ellipsoids3D(
                centers=_f32(pos), half_sizes=_f32([r_dc] * 3), colors=[[*color, SPHERE_ALPHA]],
                fill_mode="MajorWireframe", line_radii=0.1))
        s.log(f"{base}/estimate", rr.Points3D(_f32(est), radii=ESTIMATE_RADIUS, colors=[ESTIMATE_COLOR]))
        s.log(f"{base}/error", rr.LineStrips3D([_f32([pos, est])], radii=PATH_RADIUS / 2,
                                               colors=[ESTIMATE_COLOR]))
        error = float(np.linalg.norm(est - pos))
        self._max_error = max(self._max_error, error)
        self._scalar("covered_fraction", e.covered_fraction)
        self._scalar("robots_placed", e.placed)
        self._scalar("pings", e.pings)
        self._scalar("localization_error/newest", error)
        self._scalar("localization_error/max", self._max_error)
        self._text(f"arrived: {self._name(e.robot)} at {_xyz(pos)}, localized {error:.2f} m off, "
                   f"{e.hops} hops; {e.placed} placed, {100 * e.covered_fraction:.1f} % covered")

    def _frontier(self, e: ev.FrontierChanged) -> None:
        self.stream.log(f"{robot_path(e.robot)}/frontier", rr.Points3D(
            _f32(e.points), radii=FRONTIER_RADIUS, colors=[FRONTIER_COLOR]))

    def _merged(self, e: ev.GraphsMerged) -> None:
        names = ", ".join(self.scene.ships[k].name if k < len(self.scene.ships) else str(k)
                          for k in e.ships)
        self._text(f"graphs merged: ships {names}")

    def _broken(self, e: ev.Broken) -> None:
        base = robot_path(e.robot)
        s = self.stream
        if e.robot in self._where:
            s.log(f"{base}/placed", rr.Points3D(_f32(self._where[e.robot]), radii=ROBOT_RADIUS,
                                                colors=[BROKEN_COLOR], labels=[f"{e.robot} broken"]))
        s.log(f"{base}/sphere", rr.Clear(recursive=False))
        s.log(f"{base}/frontier", rr.Points3D(np.zeros((0, 3), dtype=np.float32)))
        if self._edges.pop(e.robot, None) is not None:
            self._dirty_edges.add(e.robot)
        for src, out in self._edges.items():
            if out.pop(e.robot, None) is not None:
                self._dirty_edges.add(src)
        self._text(f"broken: {self._name(e.robot)}; its edges are gone", level="WARN")

    def _replaced(self, e: ev.Replaced) -> None:
        self._text(f"replaced: {self._name(e.robot)} closes the hole of broken robot {e.broken}")

    def _finished(self, e: ev.Finished) -> None:
        for robot in list(self._steps):
            self._flush_steps(robot)
        extra = "".join(f", {k} {v}" for k, v in sorted(e.extra.items()))
        self._text(f"finished: {e.status}, {e.frontier_left} frontierPoints left{extra}")


def _xyz(p) -> str:
    x, y, z = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return f"({x:.1f}, {y:.1f}, {z:.1f})"
