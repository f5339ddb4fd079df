"""The Rerun recorder: what goes in must come back out of the .rrd, value for value.

A hand-made run (two ships, five robots, interleaved moves, a break and its replacement) and a
real engine run are fed to the recorder; the file is read back with Rerun's chunk reader and
every row is compared with the state the events describe at that instant.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from uwcover import events as ev
from uwcover.record import (BROKEN_COLOR, SHIP_COLORS, Recorder, moving_path, obstacle_arrays, ship_color,
                            vertex_normals)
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
    return s, sorted(E, key=lambda e: e.t)  # stable: an instant keeps its order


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


# -- reading a recording back --------------------------------------------------------------

def chunks_by_entity(path: Path) -> dict[str, list]:
    out = defaultdict(list)
    for chunk in rr.chunk.RrdReader(path).stream():
        out[chunk.entity_path.lstrip("/")].append(chunk)
    return out


def _times(column) -> list:
    if pa.types.is_duration(column.type):
        return (column.cast(pa.int64()).to_numpy() / 1e9).tolist()
    return column.to_pylist()


def rows(chunks, component: str, timeline: str = "sim_time") -> list[tuple]:
    """``[(time, value)]`` of ``component`` in ``chunks``, in time order (stable: rows of one
    instant keep their logging order); static rows have time None."""
    out = []
    for c in chunks:
        b = c.to_record_batch()
        if component not in b.schema.names:
            continue
        values = b.column(component).to_pylist()
        times = _times(b.column(timeline)) if timeline in b.schema.names else [None] * len(values)
        out += list(zip(times, values))
    return sorted(out, key=lambda tv: -1 if tv[0] is None else tv[0])


def per_instant(chunks, component: str) -> dict[tuple[float, int], object]:
    """The last row of each instant, keyed by (sim_time, deployment)."""
    out = {}
    for (t, v), (d, _) in zip(rows(chunks, component), rows(chunks, component, timeline="deployment")):
        out[(t, d)] = v
    return out


def last_per_instant(chunks, component: str) -> dict[float, object]:
    """What the viewer shows at each instant that has rows: the last row of that instant."""
    return {t: v for t, v in rows(chunks, component)}


def unpack(packed: int) -> tuple[int, int, int]:
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


# -- the state the events describe, independently of the recorder --------------------------

def state_at(events, t: float) -> dict:
    """Placed robots, broken ones, open frontierPoints, edges and routes after every event
    at or before ``t``."""
    s = {"placed": {}, "estimate": {}, "broken": set(), "frontier": {}, "edges": set(),
         "routes": {}, "ship": {}, "r_dc": {}, "where": {}}
    for e in events:
        if e.t > t:
            break
        if isinstance(e, ev.Dropped):
            s["ship"][e.robot], s["r_dc"][e.robot] = e.ship, e.r_dc
            s["where"][e.robot] = np.array(e.position)
        elif isinstance(e, ev.Step):
            s["where"][e.robot] = np.array(e.position)
        elif isinstance(e, ev.Arrived):
            s["placed"][e.robot] = s["where"][e.robot] = np.array(e.position)
            s["estimate"][e.robot] = np.array(e.estimate)
        elif isinstance(e, ev.FrontierChanged):
            s["frontier"][e.robot] = np.array(e.points).reshape(-1, 3)
        elif isinstance(e, ev.EdgeAdded):
            s["edges"].add((e.src, e.dst))
        elif isinstance(e, ev.Broken):
            s["broken"].add(e.robot)
            s["edges"] = {p for p in s["edges"] if e.robot not in p}
        elif isinstance(e, ev.TargetChosen):
            s["routes"][e.robot] = (np.array(e.waypoints), np.array(e.target))
    return s


def check_batches(ent, events) -> int:
    """Every row of every batch entity equals the state at its instant; returns rows checked."""
    checked = 0
    for t, value in last_per_instant(ent["world/robots"], "Points3D:positions").items():
        s = state_at(events, t)
        ids = sorted(s["placed"])
        np.testing.assert_allclose(value, [s["placed"][r] for r in ids], atol=F32)
        colors = last_per_instant(ent["world/robots"], "Points3D:colors")[t]
        assert [unpack(c) for c in colors] == [BROKEN_COLOR if r in s["broken"] else ship_color(s["ship"][r])
                                              for r in ids]
        assert last_per_instant(ent["world/robots"], "Points3D:labels")[t] == [str(r) for r in ids]
        working = [r for r in ids if r not in s["broken"]]
        centers = last_per_instant(ent["world/robots"], "Ellipsoids3D:centers")[t]
        np.testing.assert_allclose(np.array(centers).reshape(-1, 3),
                                   np.array([s["placed"][r] for r in working]).reshape(-1, 3), atol=F32)
        halves = last_per_instant(ent["world/robots"], "Ellipsoids3D:half_sizes")[t]
        np.testing.assert_allclose(np.array(halves).reshape(-1, 3),
                                   np.array([[s["r_dc"][r]] * 3 for r in working]).reshape(-1, 3), atol=1e-6)
        checked += 1
    for t, value in last_per_instant(ent["world/estimates"], "Points3D:positions").items():
        s = state_at(events, t)
        ids = sorted(s["estimate"])
        np.testing.assert_allclose(value, [s["estimate"][r] for r in ids], atol=F32)
        strips = last_per_instant(ent["world/estimates"], "LineStrips3D:strips")[t]
        np.testing.assert_allclose(strips, [[s["placed"][r], s["estimate"][r]] for r in ids], atol=F32)
        checked += 1
    for t, value in last_per_instant(ent["world/frontier"], "Points3D:positions").items():
        s = state_at(events, t)
        live = [s["frontier"][r] for r in sorted(s["frontier"]) if r not in s["broken"]]
        want = np.concatenate(live) if live else np.zeros((0, 3))
        np.testing.assert_allclose(np.array(value, dtype=float).reshape(-1, 3), want, atol=F32)
        checked += 1
    for t, value in last_per_instant(ent["world/graph"], "LineStrips3D:strips").items():
        s = state_at(events, t)
        pairs = sorted(s["edges"])
        np.testing.assert_allclose(np.array(value, dtype=float).reshape(-1, 2, 3),
                                   np.array([[s["where"][a], s["where"][b]] for a, b in pairs]).reshape(-1, 2, 3),
                                   atol=F32)
        colors = last_per_instant(ent["world/graph"], "LineStrips3D:colors")[t]
        assert [unpack(c) for c in colors] == [ship_color(s["ship"][a]) for a, _ in pairs]
        checked += 1
    for t, value in last_per_instant(ent["world/routes"], "LineStrips3D:strips").items():
        s = state_at(events, t)
        ids = sorted(s["routes"])
        legs = [np.stack([w[:-1], w[1:]], axis=1) for w, _ in (s["routes"][r] for r in ids)]
        np.testing.assert_allclose(np.array(value, dtype=float).reshape(-1, 2, 3),
                                   np.concatenate(legs).reshape(-1, 2, 3), atol=F32)
        targets = last_per_instant(ent["world/routes"], "Points3D:positions")[t]
        np.testing.assert_allclose(targets, [s["routes"][r][1] for r in ids], atol=F32)
        checked += 1
    return checked


def change_times(events, kinds) -> list[float]:
    return sorted({e.t for e in events if isinstance(e, kinds)})


# -- the hand-made run ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def run(tmp_path_factory):
    scene, events = hand_made_run()
    path = record(tmp_path_factory.mktemp("rec"), events, scene, flush_steps=3)
    return scene, events, path, chunks_by_entity(path)


def test_documented_entities_exist(run):
    scene, events, path, ent = run
    expected = {"world", "world/workspace", "world/obstacles", "world/ships", "world/robots",
                "world/estimates", "world/frontier", "world/graph", "world/routes", "log",
                "metrics/covered_fraction", "metrics/robots_placed", "metrics/pings",
                "metrics/localization_error/newest", "metrics/localization_error/max"}
    expected |= {moving_path(r) for r in (1, 2, 4)}
    missing = expected - set(ent)
    assert not missing, f"missing entities {sorted(missing)}"
    # Robots that never moved have no steps; no entity is left empty.
    assert moving_path(0) not in ent and moving_path(3) not in ent
    assert all(sum(c.num_rows for c in chunks) > 0 for chunks in ent.values())


def test_step_rows_equal_step_events(run):
    scene, events, path, ent = run
    for robot in (1, 2, 4):
        steps = [e for e in events if isinstance(e, ev.Step) and e.robot == robot]
        chunks = ent[moving_path(robot)]
        got = rows(chunks, "Points3D:positions")
        assert len(got) == len(steps) > 3  # more than one flush of 3 steps
        assert sum(c.num_rows for c in chunks) == len(steps)
        assert [t for t, _ in got] == pytest.approx([e.t for e in steps], abs=1e-9)
        np.testing.assert_allclose(np.array([v[0] for _, v in got]),
                                   np.array([e.position for e in steps]), atol=F32)
        # The deployment timeline counts drops so far: 4 before robot 2 was dropped, then 5.
        drops = {d for d, _ in rows(chunks, "Points3D:positions", timeline="deployment")}
        assert drops == ({5} if robot == 2 else {4})
        colors = {c for _, v in rows(chunks, "Points3D:colors") for c in v}
        assert {unpack(c) for c in colors} == {ship_color(0 if robot < 3 else 1)}


def test_every_batch_row_is_the_state_at_its_instant(run):
    scene, events, path, ent = run
    assert check_batches(ent, events) > 15


def test_batch_rows_come_when_the_state_changes(run):
    """A row per instant (sim_time, deployment) at which the entity's state changed."""
    scene, events, path, ent = run

    def instants(name, component):
        return sorted({t for t, _ in rows(ent[name], component)})

    assert instants("world/robots", "Points3D:positions") == change_times(events, (ev.Arrived, ev.Broken))
    assert instants("world/estimates", "Points3D:positions") == change_times(events, ev.Arrived)
    assert instants("world/frontier", "Points3D:positions") == change_times(events, (ev.FrontierChanged, ev.Broken))
    assert instants("world/routes", "LineStrips3D:strips") == change_times(events, ev.TargetChosen)
    assert instants("world/graph", "LineStrips3D:strips") == change_times(events, (ev.EdgeAdded, ev.Broken))
    # Robots 0 and 3 settle at t = 0 as the first and second drop: two instants on the
    # deployment timeline, so two rows.
    at_zero = [d for d, _ in rows(ent["world/robots"], "Points3D:positions", timeline="deployment")][:2]
    assert at_zero == [1, 2]


def test_broken_robot_is_grey_without_sphere_frontier_or_edges(run):
    scene, events, path, ent = run
    t_break = next(e.t for e in events if isinstance(e, ev.Broken))
    at = state_at(events, t_break)
    final = {k: rows(ent["world/robots"], k)[-1][1] for k in
             ("Points3D:positions", "Points3D:colors", "Ellipsoids3D:centers")}
    ids = sorted(state_at(events, events[-1].t)["placed"])
    assert ids == [0, 1, 2, 3, 4]
    assert unpack(final["Points3D:colors"][ids.index(1)]) == BROKEN_COLOR
    assert len(final["Ellipsoids3D:centers"]) == len(ids) - 1
    edges = rows(ent["world/graph"], "LineStrips3D:strips")
    before = [v for t, v in edges if t < t_break][-1]
    after = edges[-1][1]
    p1 = at["placed"][1]
    touches = [any(np.allclose(end, p1, atol=F32) for end in strip) for strip in before]
    assert sum(touches) == 4  # 0 <-> 1 and 1 <-> 4
    assert not any(np.allclose(end, p1, atol=F32) for strip in after for end in strip)


def test_scalars_over_time(run):
    """One row per arrival, in arrival order (two robots settle at t = 0: two rows)."""
    scene, events, path, ent = run
    arrivals = [e for e in events if isinstance(e, ev.Arrived)]

    def series(name):
        got = rows(ent[f"metrics/{name}"], "Scalars:scalars")
        assert [t for t, _ in got] == pytest.approx([a.t for a in arrivals]), name
        return [v[0] for _, v in got]

    assert series("covered_fraction") == pytest.approx([a.covered_fraction for a in arrivals])
    assert series("robots_placed") == [a.placed for a in arrivals]
    assert series("pings") == [a.pings for a in arrivals]
    errors = [float(np.linalg.norm(np.array(a.estimate) - a.position)) for a in arrivals]
    assert series("localization_error/newest") == pytest.approx(errors, abs=1e-12)
    running = series("localization_error/max")
    assert running == pytest.approx(list(np.maximum.accumulate(errors)), abs=1e-12)
    assert running[-1] == pytest.approx(1.5)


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
    levels = [v[0] for _, v in rows(ent["log"], "TextLog:level")]
    assert levels.count("WARN") == 1 and levels.count("INFO") == len(lines) - 1
    assert [t for t, _ in rows(ent["log"], "TextLog:text")] == pytest.approx([e.t for e in logged])


def test_static_scene_and_timed_rest(run):
    scene, events, path, ent = run
    for name in ("world", "world/workspace", "world/obstacles", "world/ships"):
        assert ent[name] and all(c.is_static for c in ent[name]), name
    for name, chunks in ent.items():
        if name.startswith(("world/moving", "world/robots", "world/estimates", "world/frontier",
                            "world/graph", "world/routes", "metrics", "log")):
            assert not any(c.is_static for c in chunks), name
            assert all(set(c.timeline_names) == {"sim_time", "deployment"} for c in chunks), name
    # No wall-clock timeline: the recording holds simulated time only.
    assert not any("log_time" in c.timeline_names for cs in ent.values() for c in cs)


def test_static_geometry_is_the_scene(run):
    scene, events, path, ent = run
    mesh = combined_mesh(scene)
    b = ent["world/obstacles"][0].to_record_batch()
    vertices = np.array(b.column("Mesh3D:vertex_positions").to_pylist()[0])
    faces = np.array(b.column("Mesh3D:triangle_indices").to_pylist()[0])
    normals = np.array(b.column("Mesh3D:vertex_normals").to_pylist()[0])
    assert vertices.shape == mesh.vertices.shape and faces.shape == mesh.faces.shape
    np.testing.assert_allclose(vertices, mesh.vertices, atol=F32)
    np.testing.assert_array_equal(faces, mesh.faces)
    # The sphere obstacle's normals point radially out.
    radial = (vertices - [30, 10, 30]) / 4.0
    np.testing.assert_allclose(normals, radial, atol=1e-3)
    ships = rows(ent["world/ships"], "Points3D:positions")[0][1]
    np.testing.assert_allclose(ships, [s.position for s in scene.ships], atol=F32)
    assert rows(ent["world/ships"], "Points3D:labels")[0][1] == ["p1", "p2"]
    centers = rows(ent["world/workspace"], "Boxes3D:centers")[0][1][0]
    half = rows(ent["world/workspace"], "Boxes3D:half_sizes")[0][1][0]
    np.testing.assert_allclose(np.array(centers) - half, scene.workspace.min, atol=F32)
    np.testing.assert_allclose(np.array(centers) + half, scene.workspace.max, atol=F32)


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


# -- properties of the recorder ------------------------------------------------------------

def test_live_mode_sends_the_same_rows(tmp_path):
    """A live viewer gets rows at every arrival instead of at the end: same rows, same values."""
    scene, events = hand_made_run()
    path = tmp_path / "live.rrd"
    rec = Recorder(scene, rrd=path, recording_id="live")
    rec.live = True  # as with spawn/connect, but into a file we can read back
    for e in events:
        rec(e)
    rec.close()
    ent = chunks_by_entity(path)
    assert len(ent["world/robots"]) > 1  # sent in several pieces
    assert check_batches(ent, events) > 15
    file_only = chunks_by_entity(record(tmp_path, events, scene))
    for name in ("log", "metrics/pings"):
        component = {"log": "TextLog:text", "metrics/pings": "Scalars:scalars"}[name]
        assert rows(ent[name], component) == rows(file_only[name], component), name
    for name in ("world/robots", "world/frontier", "world/graph", "world/estimates", "world/routes"):
        component = {"world/graph": "LineStrips3D:strips",
                     "world/routes": "LineStrips3D:strips"}.get(name, "Points3D:positions")
        assert per_instant(ent[name], component) == per_instant(file_only[name], component), name


def test_logged_arrays_are_copies(tmp_path):
    """Mutating an event's arrays after the recorder saw them must not change the file."""
    scene, _ = hand_made_run()
    start = np.array([5, 5, 0], dtype=np.float32)
    step = np.array([6, 5, 0], dtype=np.float32)
    frontier = np.array([[15, 5, 0], [5, 15, 0]], dtype=np.float32)
    waypoints = np.array([[5, 5, 0], [8, 5, 0]], dtype=np.float32)
    path = tmp_path / "copy.rrd"
    with Recorder(scene, rrd=path) as rec:
        rec(ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, start))
        rec(ev.TargetChosen(0.0, 0, 0, waypoints[-1], waypoints))
        waypoints[:] = -7.0
        rec(ev.Step(1.0, 0, step))
        step += 100.0                     # an engine reusing its buffer for the next step
        rec(ev.Step(2.0, 0, step))
        rec(ev.FrontierChanged(2.0, 0, frontier))
        frontier[:] = -1.0
        rec(ev.Arrived(2.0, 0, step, step, 0, 0, 1, 0.1))
        step[:] = 0.0
        start[:] = 0.0
    ent = chunks_by_entity(path)
    got = [v[0] for _, v in rows(ent[moving_path(0)], "Points3D:positions")]
    np.testing.assert_allclose(got, [[6, 5, 0], [106, 105, 100]], atol=F32)
    np.testing.assert_allclose(rows(ent["world/frontier"], "Points3D:positions")[0][1],
                               [[15, 5, 0], [5, 15, 0]], atol=F32)
    np.testing.assert_allclose(rows(ent["world/robots"], "Points3D:positions")[0][1][0],
                               [106, 105, 100], atol=F32)
    np.testing.assert_allclose(rows(ent["world/routes"], "LineStrips3D:strips")[0][1][0],
                               [[5, 5, 0], [8, 5, 0]], atol=F32)


def test_times_are_whole_nanoseconds(tmp_path):
    """Simulated time summed from dt = 0.1 s reaches 0.7999999999999999 s after 8 steps:
    that is 800 000 000 ns, not the 799 999 999 that truncating t * 1e9 gives."""
    scene, _ = hand_made_run()
    t = 0.0
    for _ in range(8):
        t += 0.1
    assert int(t * 1e9) == 799_999_999
    path = tmp_path / "t.rrd"
    with Recorder(scene, rrd=path) as rec:
        rec(ev.Dropped(0.1, 0, 0, 1, 10.0, 2.0, np.array([5.0, 5.0, 0.0])))
        rec(ev.Step(t, 0, np.array([5.2, 5.0, 0.0])))
        rec(ev.Arrived(t, 0, np.array([5.2, 5.0, 0.0]), np.array([5.2, 5.0, 0.0]), 0, 0, 1, 0.1))
    for name in (moving_path(0), "world/robots", "metrics/pings"):
        (chunk,) = chunks_by_entity(path)[name]
        ns = chunk.to_record_batch().column("sim_time").cast(pa.int64()).to_pylist()
        assert ns == [800_000_000], name


def test_edges_follow_a_robot_that_settles_later(tmp_path):
    """An edge drawn before its robot settled is redrawn from where the robot settled."""
    scene, _ = hand_made_run()
    path = tmp_path / "late.rrd"
    p0, p1 = np.array([5.0, 5.0, 0.0]), np.array([12.0, 5.0, 0.0])
    events = [ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, p0), ev.Arrived(0.0, 0, p0, p0, 0, 0, 1, 0.1),
              ev.Dropped(1.0, 1, 0, 2, 10.0, 2.0, p0), ev.EdgeAdded(1.0, 0, 1, 0.0),
              ev.Step(2.0, 1, np.array([7.0, 5.0, 0.0])),
              ev.Arrived(3.0, 1, p1, p1, 1, 5, 2, 0.2)]
    with Recorder(scene, rrd=path) as rec:
        for e in events:
            rec(e)
    graph = rows(chunks_by_entity(path)["world/graph"], "LineStrips3D:strips")
    assert [t for t, _ in graph] == [1.0, 3.0]
    np.testing.assert_allclose(graph[0][1], [[p0, p0]], atol=F32)  # robot 1 still at the ship
    np.testing.assert_allclose(graph[1][1], [[p0, p1]], atol=F32)


def test_stream_clock_follows_the_run(tmp_path):
    """Others (the verifier) log into the stream at its current time: the end of the run."""
    scene, events = hand_made_run()
    path = tmp_path / "clock.rrd"
    with Recorder(scene, rrd=path) as rec:
        for e in events:
            rec(e)
        rec.stream.log("verify/marker", rr.Points3D(np.zeros((1, 3), dtype=np.float32)))
    (chunk,) = chunks_by_entity(path)["verify/marker"]
    b = chunk.to_record_batch()
    assert _times(b.column("sim_time")) == [pytest.approx(events[-1].t)]
    assert b.column("deployment").to_pylist() == [sum(isinstance(e, ev.Dropped) for e in events)]


def test_unfinished_moves_are_flushed_on_close(tmp_path):
    scene, _ = hand_made_run()
    path = tmp_path / "partial.rrd"
    rec = Recorder(scene, rrd=path, flush_steps=1000)
    rec(ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, np.array([5.0, 5.0, 0.0])))
    for k in range(7):
        rec(ev.Step(1.0 + k, 0, np.array([5.0 + k, 5.0, 0.0])))
    rec.close()
    rec.close()  # idempotent
    got = rows(chunks_by_entity(path)[moving_path(0)], "Points3D:positions")
    assert len(got) == 7
    assert got[-1][0] == pytest.approx(7.0)


def test_vertex_normals_of_a_sphere_are_radial():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    n = vertex_normals(mesh.vertices, mesh.faces)
    radial = mesh.vertices / 2.0
    cos = np.einsum("ij,ij->i", n, radial)
    assert cos.min() > np.cos(np.radians(1.0))  # within 1 degree everywhere
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    flipped = vertex_normals(mesh.vertices, mesh.faces[:, ::-1])  # inward faces, inward normals
    assert np.einsum("ij,ij->i", flipped, radial).max() < -np.cos(np.radians(1.0))


def test_obstacle_arrays_are_the_combined_mesh():
    scene = parse_scene({
        "workspace": {"min": [0, 0, 0], "max": [50, 50, 50]},
        "ships": [{"position": [5, 5, 0], "robots": 1}],
        "obstacles": [{"type": "box", "min": [10, 10, 10], "max": [20, 30, 40]},
                      {"type": "sphere", "center": [35, 35, 35], "radius": 5},
                      {"type": "cylinder", "center": [10, 40, 30], "radius": 3, "height": 10}],
    })
    vertices, faces, normals = obstacle_arrays(scene)
    mesh = combined_mesh(scene)
    np.testing.assert_array_equal(vertices, mesh.vertices)
    np.testing.assert_array_equal(faces, mesh.faces)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    # Outward: every normal points away from its solid's centre.
    centre = np.where(np.arange(len(vertices))[:, None] < 8, [15, 20, 25],
                      np.where(np.linalg.norm(vertices - [35, 35, 35], axis=1)[:, None] < 5.01,
                               [35, 35, 35], [10, 40, 30]))
    assert np.einsum("ij,ij->i", normals, vertices - centre).min() > 0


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


# -- a real run ----------------------------------------------------------------------------

def test_engine_run_round_trips(tmp_path):
    """The engine streams into the recorder; the file agrees with the events and the record."""
    from uwcover.engine import run as engine_run

    scene = parse_scene({
        "name": "e2e", "seed": 2,
        "workspace": {"min": [0, 0, 0], "max": [120, 120, 120]},
        "ships": [{"name": "p1", "position": [20, 20, 0], "robots": 12},
                  {"name": "p2", "position": [100, 100, 0], "robots": 12}],
        "obstacles": [{"type": "sphere", "center": [60, 60, 60], "radius": 15}],
        "sensing": {"steps": 18},
    })
    events: list = []
    path = tmp_path / "e2e.rrd"
    with Recorder(scene, rrd=path, recording_id="e2e") as rec:
        dep = engine_run(scene, lambda e: (events.append(e), rec(e)))
    ent = chunks_by_entity(path)
    steps = defaultdict(int)
    for e in events:
        if isinstance(e, ev.Step):
            steps[e.robot] += 1
    assert len(steps) >= 3, "a run in which robots move"
    for robot, n in steps.items():
        assert sum(c.num_rows for c in ent[moving_path(robot)]) == n
    assert not any(moving_path(r.id) in ent for r in dep.robots if r.id not in steps)
    assert check_batches(ent, events) >= len([e for e in events if isinstance(e, ev.Arrived)])
    # The last rows are the deployment record.
    placed = {r.id: r for r in dep.robots if r.status != "in_ship"}
    ids = sorted(placed)
    final = rows(ent["world/robots"], "Points3D:positions")[-1][1]
    np.testing.assert_allclose(final, [placed[r].position for r in ids], atol=F32)
    est = rows(ent["world/estimates"], "Points3D:positions")[-1][1]
    np.testing.assert_allclose(est, [placed[r].estimate for r in ids], atol=F32)
    spheres = rows(ent["world/robots"], "Ellipsoids3D:half_sizes")[-1][1]
    np.testing.assert_allclose(np.array(spheres)[:, 0], [placed[r].r_dc for r in ids if placed[r].status == "placed"])
    edges = rows(ent["world/graph"], "LineStrips3D:strips")[-1][1]
    want = sorted((int(a), int(b)) for a, b, _ in dep.edges)
    np.testing.assert_allclose(edges, [[placed[a].position, placed[b].position] for a, b in want], atol=F32)
    cov = rows(ent["metrics/covered_fraction"], "Scalars:scalars")[-1][1][0]
    assert cov == pytest.approx([e for e in events if isinstance(e, ev.Arrived)][-1].covered_fraction)
    last = rows(ent["log"], "TextLog:text")[-1][1][0]
    assert last.startswith(f"finished: {dep.status}")
