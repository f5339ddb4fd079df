"""uwcover/sinks/recording.py: what goes in must come back out of the .rrd, value for value."""
# A hand-made run (two ships, five robots, interleaved moves, a break and its replacement) and a
# real engine run are fed to the recorder; the file is read back with Rerun's chunk reader and
# every row is compared with the state the events describe at that instant
# (tests/recording_cases.py).
from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
import rerun as rr

from tests.recording_cases import (F32, change_times, check_batches, hand_made_run, record, shown_robots,
                                   state_at)
from tests.rrd import blueprint_rows, chunks_by_entity, column, rows, step_rows, unpack
from uwcover import events as ev
from uwcover.geometry.shapes import combined_mesh
from uwcover.scene import parse_scene
from uwcover.sinks.recording import (BROKEN_COLOR, Recorder, moving_path, obstacle_arrays, ship_color,
                                     vertex_normals)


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
                "metrics/coverage_estimate", "metrics/robots_placed", "metrics/pings",
                "metrics/localization_error/newest", "metrics/localization_error/max"}
    expected |= {moving_path(r) for r in (1, 2, 4)}
    missing = expected - set(ent)
    assert not missing, f"missing entities {sorted(missing)}"
    assert "world/blueprint" not in ent  # only a blueprint run has a plan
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
        assert step_rows(chunks) == len(steps)
        # Cleared once it arrived: from then on world/robots shows it.
        arrival = next(e.t for e in events if isinstance(e, ev.Arrived) and e.robot == robot)
        assert [t for t, _ in rows(chunks, "Clear:is_recursive")] == [pytest.approx(arrival)]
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

    assert series("coverage_estimate") == pytest.approx([a.coverage_estimate for a in arrivals])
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
    bp = blueprint_rows(path)
    views = {e: (c["ViewBlueprint:class_identifier"][0][0], c["ViewBlueprint:space_origin"][0][0])
             for e, c in bp.items() if "ViewBlueprint:class_identifier" in c}
    assert sorted(views.values()) == sorted([
        ("3D", "/world"), ("TextLog", "/"), ("TextDocument", "/world/verify/verdict"),
        ("TimeSeries", "/metrics/coverage_estimate"), ("TimeSeries", "/metrics/localization_error"),
        ("TimeSeries", "/metrics/robots_placed"), ("TimeSeries", "/metrics/pings")])
    # In the 3D view, labels on the failing (one-way) links only, never on the graph's.
    (view3d,) = [e for e, (k, _) in views.items() if k == "3D"]
    shown = {}
    for e, c in bp.items():
        if e.startswith(f"{view3d}/ViewContents/overrides/") and "LineStrips3D:show_labels" in c:
            entity = e[len(f"{view3d}/ViewContents/overrides"):].split("/visualizers")[0]
            shown[entity] = c["LineStrips3D:show_labels"][0]
    assert shown == {"/world/verify/links/one_way": [True], "/world/graph": [False]}
    # (the rest of the blueprint: tests/test_recording_blueprint.py)


# -- the static geometry's arrays ---------------------------------------------------------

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


# -- a real run ----------------------------------------------------------------------------

def test_engine_run_round_trips(tmp_path):
    """The engine streams into the recorder; the file agrees with the events and the record."""
    from uwcover.sim.engine import run as engine_run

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
    # Every step (max_steps=None): decimation has its own tests (test_recording_stream.py).
    with Recorder(scene, rrd=path, recording_id="e2e", max_steps=None) as rec:
        dep = engine_run(scene, lambda e: (events.append(e), rec(e)))
    ent = chunks_by_entity(path)
    steps = defaultdict(int)
    for e in events:
        if isinstance(e, ev.Step):
            steps[e.robot] += 1
    assert len(steps) >= 3, "a run in which robots move"
    for robot, n in steps.items():
        assert step_rows(ent[moving_path(robot)]) == n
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
    cov = rows(ent["metrics/coverage_estimate"], "Scalars:scalars")[-1][1][0]
    assert cov == pytest.approx([e for e in events if isinstance(e, ev.Arrived)][-1].coverage_estimate)
    last = rows(ent["log"], "TextLog:text")[-1][1][0]
    assert last.startswith(f"finished: {dep.status}")


def test_a_thinned_engine_run_shows_the_deployment_at_every_instant(tmp_path):
    """The engine run again with the whole-network rows thinned hard (every row only up to 2
    placed, then a row each time the count doubles): the last rows are the deployment record (every placed
    robot at its position, the links equal), and at every instant of the run the viewer
    draws each robot once, at its latest position: placed ones from world/robots or, if
    placed since its last row, from their own entity; moving ones at their latest step."""
    from uwcover.sim.engine import run as engine_run

    scene = parse_scene({
        "name": "thin", "seed": 2,
        "workspace": {"min": [0, 0, 0], "max": [120, 120, 120]},
        "ships": [{"name": "p1", "position": [20, 20, 0], "robots": 12},
                  {"name": "p2", "position": [100, 100, 0], "robots": 12}],
        "sensing": {"steps": 18},
    })
    events: list = []
    path = tmp_path / "thin.rrd"
    with Recorder(scene, rrd=path, max_steps=None, state_rows=2, growth=1) as rec:
        dep = engine_run(scene, lambda e: (events.append(e), rec(e)))
    ent = chunks_by_entity(path)
    arrivals = [e for e in events if isinstance(e, ev.Arrived)]
    robot_rows = rows(ent["world/robots"], "Points3D:positions")
    # Rows at 1, 2, 4 and 8 placed, and the last at close: the run places more than 8.
    assert [len(v) for _, v in robot_rows] == [1, 2, 4, 8, len(arrivals)] and len(arrivals) > 8
    placed = {r.id: r for r in dep.robots if r.status != "in_ship"}
    ids = sorted(placed)
    np.testing.assert_allclose(robot_rows[-1][1], [placed[r].position for r in ids], atol=F32)
    edges = rows(ent["world/graph"], "LineStrips3D:strips")[-1][1]
    want = sorted((int(a), int(b)) for a, b, _ in dep.edges)
    np.testing.assert_allclose(edges, [[placed[a].position, placed[b].position] for a, b in want], atol=F32)
    assert check_batches(ent, events) >= len(robot_rows)
    # Every instant: the robots with a step or an arrival so far, each at its latest position.
    instants = sorted({e.t for e in events})
    drawn = shown_robots(ent, instants)
    latest: dict[int, np.ndarray] = {}
    k = 0
    for t in instants:
        while k < len(events) and events[k].t <= t:
            e = events[k]
            if isinstance(e, (ev.Step, ev.Arrived)):
                latest[e.robot] = e.position
            k += 1
        assert sorted(drawn[t]) == sorted(latest), t
        np.testing.assert_allclose([drawn[t][r] for r in sorted(latest)], [latest[r] for r in sorted(latest)],
                                   atol=F32)
    assert len(latest) == len(placed)


def test_a_blueprint_run_records_its_planned_sites(tmp_path):
    """``world/blueprint``: one static row, the plan's sites value for value, labelled
    ship.index; runs of the other policies have no such entity (the hand-made run's check)."""
    from uwcover.sim.engine import run as engine_run

    scene = parse_scene({
        "name": "planned", "seed": 1,
        "workspace": {"min": [0, 0, 0], "max": [100, 100, 100]},
        "ships": [{"name": "p1", "position": [30, 30, 0], "robots": 12}],
        "sensing": {"steps": 18}, "policy": {"frontier": "blueprint"},
    })
    events: list = []
    path = tmp_path / "planned.rrd"
    with Recorder(scene, rrd=path, recording_id="planned") as rec:
        engine_run(scene, lambda e: (events.append(e), rec(e)))
    planned = [e for e in events if isinstance(e, ev.Planned)]
    assert len(planned) == 1 and isinstance(events[0], ev.Planned) and len(planned[0].sites) >= 2
    ent = chunks_by_entity(path)
    assert ent["world/blueprint"] and all(c.is_static for c in ent["world/blueprint"])
    np.testing.assert_allclose(column(ent["world/blueprint"], "Points3D:positions"), planned[0].sites, atol=F32)
    assert column(ent["world/blueprint"], "Points3D:labels")[:2] == ["0.0", "0.1"]
