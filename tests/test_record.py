"""The Rerun recorder: what goes in must come back out of the .rrd, value for value.

A hand-made run (two ships, five robots, interleaved moves, a break and its replacement) is fed
to the recorder; the file is read back with Rerun's chunk reader and compared with the events.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from uwcover import events as ev
from uwcover.record import SHIP_COLORS, Recorder, robot_path, ship_color
from uwcover.scene import parse_scene
from uwcover.scene.meshes import combined_mesh

F32 = 1e-4  # [m] float32 round trip of coordinates below 100 m


def tiny_scene():
    return parse_scene({
        "name": "tiny", "seed": 3, "dt": 1.0,
        "workspace": {"min": [0, 0, 0], "max": [40, 40, 40]},
        "ships": [{"name": "p1", "position": [5, 5, 0], "manifest": [{"r_dc": 10, "speed": 2}], "robots": 3},
                  {"name": "p2", "position": [35, 35, 0], "manifest": [{"r_dc": 12, "speed": 3}], "robots": 2}],
        "obstacles": [{"type": "sphere", "center": [30, 10, 30], "radius": 4}],
    })


def walk(start, waypoints, speed, dt):
    """Step positions of eqs. 10-13 along ``waypoints`` from ``start``."""
    pos = np.array(start, dtype=float)
    out = []
    for k, w in enumerate(np.asarray(waypoints, dtype=float)):
        last = k == len(waypoints) - 1
        while True:
            g = w - pos
            d = np.linalg.norm(g)
            if d <= speed * dt:
                if last:
                    pos = w.copy()
                    out.append(pos.copy())
                break
            pos = pos + speed * g / d * dt
            out.append(pos.copy())
    return out


def hand_made_run():
    """Events of a small two-ship run, in time order, with Step events interleaved."""
    s = tiny_scene()
    p1, p2 = np.array(s.ships[0].position), np.array(s.ships[1].position)
    E = []
    E += [ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, p1.copy()),
          ev.Arrived(0.0, 0, p1.copy(), p1.copy(), 0, 0, 1, 0.05),
          ev.FrontierChanged(0.0, 0, p1 + np.array([[10, 0, 0], [0, 10, 0], [0, 0, 10.0]])),
          ev.Dropped(0.0, 3, 1, 1, 12.0, 3.0, p2.copy()),
          ev.Arrived(0.0, 3, p2.copy(), p2.copy(), 0, 0, 2, 0.10),
          ev.FrontierChanged(0.0, 3, p2 + np.array([[-12, 0, 0], [0, 0, 12.0]]))]
    # Robot 1 (ship 0) and robot 4 (ship 1) move at the same time.
    t1, t4 = p1 + [10, 0, 0], p2 + [0, 0, 12]
    w1, w4 = np.array([p1, t1]), np.array([p2, t4])
    E += [ev.Dropped(1.0, 1, 0, 2, 10.0, 2.0, p1.copy()),
          ev.TargetChosen(1.0, 1, 0, t1.copy(), w1),
          ev.Dropped(1.0, 4, 1, 2, 12.0, 3.0, p2.copy()),
          ev.TargetChosen(1.0, 4, 3, t4.copy(), w4)]
    s1, s4 = walk(p1, w1[1:], 2.0, 1.0), walk(p2, w4[1:], 3.0, 1.0)
    for k in range(max(len(s1), len(s4))):
        if k < len(s1):
            E.append(ev.Step(2.0 + k, 1, s1[k]))
        if k < len(s4):
            E.append(ev.Step(2.0 + k, 4, s4[k]))
    a4 = t4 + [0.3, -0.2, 0.1]
    a1 = t1 + [-0.5, 0.4, 0.2]
    E += [ev.Arrived(2.0 + len(s4) - 1, 4, a4, a4 + [0.05, 0.0, 0.0], 1, 20, 3, 0.20),
          ev.EdgeAdded(2.0 + len(s4) - 1, 3, 4, 12.0), ev.EdgeAdded(2.0 + len(s4) - 1, 4, 3, 12.0),
          ev.FrontierChanged(2.0 + len(s4) - 1, 3, p2 + np.array([[-12, 0, 0.0]])),
          ev.Arrived(2.0 + len(s1) - 1, 1, a1, a1 + [0.0, 0.3, -0.4], 1, 40, 4, 0.30),
          ev.EdgeAdded(2.0 + len(s1) - 1, 0, 1, 10.0), ev.EdgeAdded(2.0 + len(s1) - 1, 1, 0, 10.0),
          ev.FrontierChanged(2.0 + len(s1) - 1, 0, np.zeros((0, 3))),
          ev.FrontierChanged(2.0 + len(s1) - 1, 1, a1 + np.array([[10, 0, 0.0]]))]
    t = 2.0 + max(len(s1), len(s4))
    E += [ev.EdgeAdded(t, 1, 4, 9.0), ev.EdgeAdded(t, 4, 1, 9.0), ev.GraphsMerged(t, (0, 1)),
          ev.Broken(t + 5, 1)]
    # Robot 2 (ship 0) replaces robot 1.
    w2 = np.array([p1, p1, t1])
    E += [ev.Dropped(t + 6, 2, 0, 3, 10.0, 2.0, p1.copy()),
          ev.TargetChosen(t + 6, 2, 0, t1.copy(), w2)]
    s2 = walk(p1, w2[1:], 2.0, 1.0)
    E += [ev.Step(t + 7 + k, 2, p) for k, p in enumerate(s2)]
    a2 = t1 + [0.1, 0.1, -0.1]
    tf = t + 7 + len(s2) - 1
    E += [ev.Arrived(tf, 2, a2, a2 + [0.0, 0.0, 1.5], 1, 60, 4, 0.30),
          ev.EdgeAdded(tf, 0, 2, 10.0), ev.EdgeAdded(tf, 2, 0, 10.0),
          ev.Replaced(tf, 1, 2),
          ev.Finished(tf, "complete", 0)]
    return s, E


def record(tmp_path: Path, events, scene, **kw) -> Path:
    out = tmp_path / "run.rrd"
    with Recorder(scene, rrd=out, recording_id="test-run", **kw) as rec:
        for e in events:
            rec(e)
    return out


def chunks_by_entity(path: Path) -> dict[str, list]:
    out = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream():
        out[chunk.entity_path.lstrip("/")].append(chunk)
    return out


def rows(chunks, component: str, timeline: str = "sim_time"):
    """``[(time, value)]`` of ``component`` over ``chunks``, sorted by time (static: time None)."""
    out = []
    for c in chunks:
        b = c.to_record_batch()
        if component not in b.schema.names:
            continue
        values = b.column(component).to_pylist()
        if timeline in b.schema.names:
            times = b.column(timeline)
            if pa.types.is_duration(times.type):
                times = (times.cast(pa.int64()).to_numpy() / 1e9).tolist()
            else:
                times = times.to_pylist()
        else:
            times = [None] * len(values)
        out += list(zip(times, values))
    return sorted(out, key=lambda tv: (-1 if tv[0] is None else tv[0]))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    scene, events = hand_made_run()
    path = record(tmp_path_factory.mktemp("rec"), events, scene, flush_steps=3)
    return scene, events, path, chunks_by_entity(path)


def test_documented_entities_exist(run):
    scene, events, path, ent = run
    expected = {"world", "world/workspace", "world/obstacles", "world/ships", "log",
                "metrics/covered_fraction", "metrics/robots_placed", "metrics/pings",
                "metrics/localization_error/newest", "metrics/localization_error/max"}
    for r in (1, 2, 4):
        expected |= {f"world/robots/{r}/{leaf}" for leaf in
                     ("position", "path", "route", "target", "placed", "sphere", "estimate", "error")}
    expected |= {f"world/robots/{r}/frontier" for r in (0, 1, 3)}
    expected |= {f"world/graph/edges/{r}" for r in (0, 1, 2, 3, 4)}
    missing = expected - set(ent)
    assert not missing, f"missing entities {sorted(missing)}"
    # Robots that never moved have no steps, so no position entity.
    for r in (0, 3):
        assert f"world/robots/{r}/position" not in ent and f"world/robots/{r}/path" not in ent


def test_position_rows_equal_step_events(run):
    scene, events, path, ent = run
    for robot in (1, 2, 4):
        steps = [e for e in events if isinstance(e, ev.Step) and e.robot == robot]
        got = rows(ent[f"world/robots/{robot}/position"], "Points3D:positions")
        assert len(got) == len(steps) > 3  # more than one flush of 3 steps
        assert sum(c.num_rows for c in ent[f"world/robots/{robot}/position"]) == len(steps)
        np.testing.assert_allclose([t for t, _ in got], [e.t for e in steps], atol=1e-9)
        np.testing.assert_allclose(np.array([v[0] for _, v in got]),
                                   np.array([e.position for e in steps]), atol=F32)
        # The deployment timeline counts drops so far: 4 before robot 2 was dropped, then 5.
        drops = [d for d, _ in rows(ent[f"world/robots/{robot}/position"], "Points3D:positions",
                                    timeline="deployment")]
        assert set(drops) == ({5} if robot == 2 else {4})


def test_placed_estimate_and_sphere_match_arrivals(run):
    scene, events, path, ent = run
    r_dc = {e.robot: e.r_dc for e in events if isinstance(e, ev.Dropped)}
    for a in (e for e in events if isinstance(e, ev.Arrived)):
        base = robot_path(a.robot)
        placed = rows(ent[f"{base}/placed"], "Points3D:positions")
        # Broken robot 1 is re-drawn grey at the same place; the first row is its arrival.
        assert placed[0][0] == pytest.approx(a.t)
        for _, value in placed:
            np.testing.assert_allclose(value[0], a.position, atol=F32)
        est = rows(ent[f"{base}/estimate"], "Points3D:positions")
        assert len(est) == 1
        np.testing.assert_allclose(est[0][1][0], a.estimate, atol=F32)
        sphere = rows(ent[f"{base}/sphere"], "Ellipsoids3D:half_sizes")
        np.testing.assert_allclose(sphere[0][1][0], [r_dc[a.robot]] * 3, atol=1e-6)
        np.testing.assert_allclose(rows(ent[f"{base}/sphere"], "Ellipsoids3D:centers")[0][1][0],
                                   a.position, atol=F32)
        err = rows(ent[f"{base}/error"], "LineStrips3D:strips")
        np.testing.assert_allclose(err[0][1][0], [a.position, a.estimate], atol=F32)


def test_path_is_drop_point_steps_then_arrival(run):
    scene, events, path, ent = run
    for robot in (1, 2, 4):
        drop = next(e for e in events if isinstance(e, ev.Dropped) and e.robot == robot)
        steps = [e.position for e in events if isinstance(e, ev.Step) and e.robot == robot]
        arrive = next(e for e in events if isinstance(e, ev.Arrived) and e.robot == robot)
        final = rows(ent[f"world/robots/{robot}/path"], "LineStrips3D:strips")[-1]
        assert final[0] == pytest.approx(arrive.t)
        np.testing.assert_allclose(final[1][0], [drop.position, *steps, arrive.position], atol=F32)
        route = rows(ent[f"world/robots/{robot}/route"], "LineStrips3D:strips")
        chosen = next(e for e in events if isinstance(e, ev.TargetChosen) and e.robot == robot)
        np.testing.assert_allclose(route[0][1][0], chosen.waypoints, atol=F32)


def test_robot_colours_follow_the_ship(run):
    scene, events, path, ent = run
    ship = {e.robot: e.ship for e in events if isinstance(e, ev.Dropped)}
    assert ship_color(0) == SHIP_COLORS[0] and ship_color(1) == SHIP_COLORS[1]
    r, g, b = SHIP_COLORS[0]
    assert r > 200 and g > 150 and b < 50, "ship 0 is yellow"
    r, g, b = SHIP_COLORS[1]
    assert b > 200 and r < 60, "ship 1 is blue"
    for robot in (0, 2, 3, 4):  # robot 1 broke: grey
        packed = rows(ent[f"world/robots/{robot}/placed"], "Points3D:colors")[-1][1][0]
        rgb = ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)
        assert rgb == ship_color(ship[robot])


def test_frontier_appears_and_clears(run):
    scene, events, path, ent = run
    for robot in (0, 1, 3):
        changes = [e for e in events if isinstance(e, ev.FrontierChanged) and e.robot == robot]
        got = rows(ent[f"world/robots/{robot}/frontier"], "Points3D:positions")
        if robot == 1:  # broken: its frontier is cleared
            changes = changes + [ev.FrontierChanged(0, 1, np.zeros((0, 3)))]
        assert len(got) == len(changes)
        for (_, value), change in zip(got, changes):
            np.testing.assert_allclose(np.array(value, dtype=float).reshape(-1, 3),
                                       change.points, atol=F32)
    assert rows(ent["world/robots/0/frontier"], "Points3D:positions")[-1][1] == []


def test_edges_follow_the_graph_and_broken_robots_lose_theirs(run):
    scene, events, path, ent = run
    where = {e.robot: np.array(e.position) for e in events if isinstance(e, ev.Arrived)}
    t_break = next(e.t for e in events if isinstance(e, ev.Broken))
    final = {k: rows(ent[f"world/graph/edges/{k}"], "LineStrips3D:strips")[-1][1] for k in range(5)}
    assert final[1] == []                      # its own edges are gone
    assert len(final[4]) == 1                  # 4 -> 3 stays, 4 -> 1 is gone
    np.testing.assert_allclose(final[4][0], [where[4], where[3]], atol=F32)
    assert len(final[0]) == 1                  # 0 -> 2 stays, 0 -> 1 is gone
    np.testing.assert_allclose(final[0][0], [where[0], where[2]], atol=F32)
    before = [v for t, v in rows(ent["world/graph/edges/4"], "LineStrips3D:strips") if t < t_break]
    assert len(before[-1]) == 2                # 4 -> 3 and 4 -> 1 while robot 1 worked


def test_scalars_over_time(run):
    scene, events, path, ent = run
    arrivals = [e for e in events if isinstance(e, ev.Arrived)]
    cov = rows(ent["metrics/covered_fraction"], "Scalars:scalars")
    assert [v[0] for _, v in cov] == pytest.approx([a.covered_fraction for a in arrivals])
    assert [t for t, _ in cov] == pytest.approx([a.t for a in arrivals])
    placed = rows(ent["metrics/robots_placed"], "Scalars:scalars")
    assert [v[0] for _, v in placed] == [a.placed for a in arrivals]
    pings = rows(ent["metrics/pings"], "Scalars:scalars")
    assert [v[0] for _, v in pings] == [a.pings for a in arrivals]
    errors = [float(np.linalg.norm(np.array(a.estimate) - a.position)) for a in arrivals]
    newest = rows(ent["metrics/localization_error/newest"], "Scalars:scalars")
    assert [v[0] for _, v in newest] == pytest.approx(errors, abs=1e-12)
    running = rows(ent["metrics/localization_error/max"], "Scalars:scalars")
    assert [v[0] for _, v in running] == pytest.approx(np.maximum.accumulate(errors), abs=1e-12)
    assert running[-1][1][0] == pytest.approx(1.5)


def test_text_log_has_one_line_per_event(run):
    scene, events, path, ent = run
    lines = [v[0] for _, v in rows(ent["log"], "TextLog:text")]
    quiet = (ev.Step, ev.FrontierChanged, ev.EdgeAdded)
    logged = [e for e in events if not isinstance(e, quiet)]
    assert len(lines) == len(logged)
    words = {ev.Dropped: "dropped", ev.TargetChosen: "target chosen", ev.Arrived: "arrived",
             ev.Broken: "broken", ev.Replaced: "replaced", ev.GraphsMerged: "graphs merged",
             ev.Finished: "finished"}
    for kind, word in words.items():
        n = sum(isinstance(e, kind) for e in logged)
        assert sum(line.startswith(word) for line in lines) == n > 0, word
    assert any("broken robot 1" in line for line in lines)


def test_static_scene_and_timed_robots(run):
    scene, events, path, ent = run
    for name in ("world", "world/workspace", "world/obstacles", "world/ships"):
        assert ent[name] and all(c.is_static for c in ent[name]), name
    for name, chunks in ent.items():
        if name.startswith(("world/robots", "world/graph", "metrics", "log")):
            assert not any(c.is_static for c in chunks), name
            assert all("sim_time" in c.timeline_names and "deployment" in c.timeline_names
                       for c in chunks), name
    # No wall-clock timeline: the recording holds simulated time only.
    assert not any("log_time" in c.timeline_names for cs in ent.values() for c in cs)


def test_static_geometry_is_the_scene(run):
    scene, events, path, ent = run
    mesh = combined_mesh(scene)
    b = ent["world/obstacles"][0].to_record_batch()
    vertices = np.array(b.column("Mesh3D:vertex_positions").to_pylist()[0])
    faces = np.array(b.column("Mesh3D:triangle_indices").to_pylist()[0])
    assert vertices.shape == mesh.vertices.shape and faces.shape == mesh.faces.shape
    np.testing.assert_allclose(vertices, mesh.vertices, atol=F32)
    np.testing.assert_array_equal(faces, mesh.faces)
    ships = rows(ent["world/ships"], "Points3D:positions")[0][1]
    np.testing.assert_allclose(ships, [s.position for s in scene.ships], atol=F32)
    assert rows(ent["world/ships"], "Points3D:labels")[0][1] == ["p1", "p2"]
    mins = rows(ent["world/workspace"], "Boxes3D:centers")[0][1][0]
    half = rows(ent["world/workspace"], "Boxes3D:half_sizes")[0][1][0]
    np.testing.assert_allclose(np.array(mins) - half, scene.workspace.min, atol=F32)
    np.testing.assert_allclose(np.array(mins) + half, scene.workspace.max, atol=F32)


def test_blueprint_is_saved(run):
    scene, events, path, ent = run
    reader = rr.chunk.RrdReader(path)
    assert [r.recording_id for r in reader.recordings()] == ["test-run"]
    (bp,) = reader.blueprints()
    kinds, origins = [], []
    for chunk in reader.stream(store=bp):
        b = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in b.schema.names:
            kinds += b.column("ViewBlueprint:class_identifier").to_pylist()
            origins += b.column("ViewBlueprint:space_origin").to_pylist()
    assert sorted(k[0] for k in kinds) == ["3D", "TextLog", "TimeSeries", "TimeSeries",
                                           "TimeSeries", "TimeSeries"]
    assert ["/world"] in origins and ["/log"] in origins and ["/metrics/pings"] in origins


def test_logged_arrays_are_copies(tmp_path):
    """Mutating an event's arrays after the recorder saw them must not change the file."""
    scene, _ = hand_made_run()
    start = np.array([5, 5, 0], dtype=np.float32)
    step = np.array([6, 5, 0], dtype=np.float32)
    frontier = np.array([[15, 5, 0], [5, 15, 0]], dtype=np.float32)
    events = [ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, start), ev.Step(1.0, 0, step)]
    path = tmp_path / "copy.rrd"
    with Recorder(scene, rrd=path) as rec:
        for e in events:
            rec(e)
        step += 100.0                     # an engine reusing its buffer for the next step
        rec(ev.Step(2.0, 0, step))
        rec(ev.FrontierChanged(2.0, 0, frontier))
        frontier[:] = -1.0
        rec(ev.Arrived(2.0, 0, step, step, 0, 0, 1, 0.1))
        step[:] = 0.0
    ent = chunks_by_entity(path)
    got = [v[0] for _, v in rows(ent["world/robots/0/position"], "Points3D:positions")]
    np.testing.assert_allclose(got, [[6, 5, 0], [106, 105, 100]], atol=F32)
    np.testing.assert_allclose(rows(ent["world/robots/0/frontier"], "Points3D:positions")[0][1],
                               [[15, 5, 0], [5, 15, 0]], atol=F32)
    np.testing.assert_allclose(rows(ent["world/robots/0/placed"], "Points3D:positions")[0][1][0],
                               [106, 105, 100], atol=F32)


def test_unfinished_moves_are_flushed_on_close(tmp_path):
    scene, _ = hand_made_run()
    path = tmp_path / "partial.rrd"
    rec = Recorder(scene, rrd=path, flush_steps=1000)
    rec(ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, np.array([5.0, 5.0, 0.0])))
    for k in range(7):
        rec(ev.Step(1.0 + k, 0, np.array([5.0 + k, 5.0, 0.0])))
    rec.close()
    rec.close()  # idempotent
    got = rows(chunks_by_entity(path)["world/robots/0/position"], "Points3D:positions")
    assert len(got) == 7
    assert got[-1][0] == pytest.approx(7.0)


def test_bad_use_is_refused():
    scene, _ = hand_made_run()
    with pytest.raises(ValueError, match="sink"):
        Recorder(scene)
    with pytest.raises(ValueError, match="flush_steps"):
        Recorder(scene, rrd=Path("never.rrd"), flush_steps=0)


def test_unknown_event_is_refused(tmp_path):
    scene, _ = hand_made_run()
    with Recorder(scene, rrd=tmp_path / "x.rrd") as rec:
        with pytest.raises(TypeError, match="not an engine event"):
            rec("dropped")
