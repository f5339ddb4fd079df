"""The verdict in a Rerun recording: holes as boxes, failed links and unsafe segments as lines.

:func:`log_verdict` writes into any stream (the engine's run recording, or one of ours);
:func:`write_recording` makes a recording of its own with the scene (workspace box and
obstacles, static) and the robots. Every array is copied before it is logged: Rerun keeps a
reference to float32 input.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

# Hole sets up to this many voxels are also drawn voxel by voxel.
MAX_VOXEL_BOXES = 50_000
HOLE = 0xE6301FFF          # reachable hole
UNREACHABLE = 0x8C8C8CFF   # hole in a sealed pocket
UNOBSERVABLE = 0x5B8FD9FF  # water no reachable robot position sees (reported, never failed)
LOS_HOLE = 0xF2A516FF
ONE_WAY = 0xF28C28FF
BLOCKED = 0xD62728FF
UNSAFE = 0xFF00FFFF
UNREACHED = 0xD62728FF
ROBOT = 0x1F77B4FF
LINE_RADIUS = 0.4          # [m]


def _f32(values, shape=(-1, 3)) -> np.ndarray:
    return np.array(values, dtype=np.float32, copy=True).reshape(shape)


def _colors(n: int, rgba: int) -> np.ndarray:
    return np.full(n, rgba, dtype=np.uint32)


def _log_holes(rec: rr.RecordingStream, path: str, hs, color: int, tag: str = "") -> None:
    if hs is None or not hs.holes:
        return
    bmin = np.array([h.bbox_min for h in hs.holes])
    bmax = np.array([h.bbox_max for h in hs.holes])
    colors = np.array([color if h.reachable else UNREACHABLE for h in hs.holes], dtype=np.uint32)
    labels = [f"{h.volume_m3:.1f} m^3" + tag + ("" if h.reachable else " (unreachable)") for h in hs.holes]
    rec.log(f"{path}/components", rr.Boxes3D(mins=_f32(bmin), sizes=_f32(bmax - bmin), colors=colors,
                                             labels=labels))
    if len(hs.cells) <= MAX_VOXEL_BOXES:
        half = np.broadcast_to(hs.grid.spacing / 2, hs.cells.shape)
        reach = np.array([h.reachable for h in hs.holes], dtype=bool)[hs.component]
        rec.log(f"{path}/voxels", rr.Boxes3D(centers=_f32(hs.centres), half_sizes=_f32(half),
                                             colors=np.where(reach, color, UNREACHABLE).astype(np.uint32),
                                             fill_mode=rr.components.FillMode.Solid))


def _strips(positions: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    return _f32(np.stack([positions[pairs[:, 0]], positions[pairs[:, 1]]], axis=1), (-1, 2, 3))


def log_verdict(rec: rr.RecordingStream, verdict, prefix: str = "verify") -> None:
    """Log ``verdict`` under ``prefix`` at the stream's current time: holes, line-of-sight
    holes and unobservable water (component boxes; voxel boxes for small sets), one-way and
    blocked links, robots no first robot reaches, unsafe path segments, and the summary as a
    text log."""
    _log_holes(rec, f"{prefix}/holes", verdict.holes, HOLE)
    _log_holes(rec, f"{prefix}/los_holes", verdict.los_holes, LOS_HOLE)
    _log_holes(rec, f"{prefix}/unobservable", getattr(verdict, "unobservable", None), UNOBSERVABLE,
               " unobservable")
    pos = verdict.positions
    one_way = verdict.links.one_way()
    if len(one_way):
        rec.log(f"{prefix}/links/one_way", rr.LineStrips3D(
            _strips(pos, one_way), colors=_colors(len(one_way), ONE_WAY),
            radii=np.array([LINE_RADIUS], dtype=np.float32),
            labels=[f"{verdict.robot_ids[a]} -> {verdict.robot_ids[b]}" for a, b in one_way]))
    if len(verdict.links.blocked):
        rec.log(f"{prefix}/links/blocked", rr.LineStrips3D(
            _strips(pos, verdict.links.blocked), colors=_colors(len(verdict.links.blocked), BLOCKED),
            radii=np.array([LINE_RADIUS], dtype=np.float32)))
    down = verdict.checks.get("downlink")
    if down is not None and down.where:
        rec.log(f"{prefix}/robots/unreached", rr.Points3D(
            _f32([w["position"] for w in down.where]), colors=_colors(len(down.where), UNREACHED),
            radii=np.array([2.0], dtype=np.float32), labels=[str(w["robot"]) for w in down.where]))
    if verdict.path_failures:
        segs = np.array([[f.start, f.end] for f in verdict.path_failures], dtype=float)
        rec.log(f"{prefix}/paths/unsafe", rr.LineStrips3D(
            _f32(segs, (-1, 2, 3)), colors=_colors(len(segs), UNSAFE),
            radii=np.array([LINE_RADIUS * 2], dtype=np.float32),
            labels=[f"robot {f.robot} " + ("final" if f.segment is None else f"segment {f.segment}")
                    for f in verdict.path_failures]))
    level = rr.TextLogLevel.INFO if verdict.passed else rr.TextLogLevel.WARN
    rec.log(f"{prefix}/summary", rr.TextLog(verdict.summary(), level=level))


def write_recording(path: str | Path, verdict, scene) -> None:
    """A recording of its own at ``path``: the workspace box and obstacles (static), the placed
    robots, then :func:`log_verdict`."""
    from uwcover_verify.geometry import Obstacles

    rec = rr.RecordingStream("uwcover-verify")
    rec.set_log_time_enabled(False)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    rec.save(str(path))
    rec.send_blueprint(rrb.Blueprint(rrb.Spatial3DView(origin="/", name="Verdict")))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
    lo, hi = np.asarray(scene.workspace.min), np.asarray(scene.workspace.max)
    rec.log("scene/workspace", rr.Boxes3D(mins=_f32(lo), sizes=_f32(hi - lo)), static=True)
    obstacles = Obstacles.from_scene(scene)
    for k, (v, f) in enumerate(zip(obstacles.vertices, obstacles.faces)):
        rec.log(f"scene/obstacles/{k}", rr.Mesh3D(vertex_positions=_f32(v),
                                                  triangle_indices=np.array(f, dtype=np.uint32, copy=True),
                                                  albedo_factor=0x6B7B8CFF), static=True)
    if len(verdict.positions):
        rec.log("scene/robots", rr.Points3D(_f32(verdict.positions), colors=_colors(len(verdict.positions), ROBOT),
                                            radii=np.array([1.5], dtype=np.float32),
                                            labels=[str(i) for i in verdict.robot_ids]), static=True)
    log_verdict(rec, verdict)
    rec.flush()
    rec.disconnect()
