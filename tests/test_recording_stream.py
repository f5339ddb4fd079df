"""uwcover/sinks/recording.py: the Recorder as a stream (live mode, copies, time stamps, flushing, refusals)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from tests.recording_cases import (F32, check_batches, hand_made_run, lattice_run, record, shown_robots,
                                   state_at)
from tests.rrd import chunks_by_entity, per_instant, rows, seconds
from uwcover import events as ev
from uwcover.sinks.recording import Recorder, moving_path, network_row_due


# -- properties of the recorder ------------------------------------------------------------

def test_live_mode_sends_the_same_rows(tmp_path):
    """A live viewer also gets the buffered steps and series at every arrival (a file gets
    them in batches): same rows, same values."""
    scene, events = hand_made_run()
    path = tmp_path / "live.rrd"
    rec = Recorder(scene, rrd=path, recording_id="live")
    rec.live = True  # as with spawn/connect, but into a file we can read back
    for e in events:
        rec(e)
    rec.close()
    ent = chunks_by_entity(path)
    assert check_batches(ent, events) > 15
    file_only = chunks_by_entity(record(tmp_path, events, scene))
    assert len(ent["log"]) > len(file_only["log"]) == 1  # the live log, in several pieces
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
        chunks = chunks_by_entity(path)[name]
        assert len(chunks) == (2 if name == moving_path(0) else 1), name  # the step, and its clear
        for chunk in chunks:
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
    assert seconds(b.column("sim_time")) == [pytest.approx(events[-1].t)]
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


# -- decimation and sonar rays -------------------------------------------------------------

def long_move(tmp_path, n_steps: int, route_steps: int, **kw):
    """One robot walking ``n_steps`` steps of 0.1 m (dt 1 s) along +x, its route planned for
    ``route_steps``: the recorded (t, position) rows and the steps."""
    scene, _ = hand_made_run()
    p0 = np.array([5.0, 5.0, 5.0])
    steps = [ev.Step(1.0 + k, 0, p0 + [0.1 * (k + 1), 0, 0]) for k in range(n_steps)]
    path = tmp_path / f"long{n_steps}-{route_steps}.rrd"
    with Recorder(scene, rrd=path, **kw) as rec:
        rec(ev.Dropped(0.0, 0, 0, 1, 10.0, 0.1, p0))
        rec(ev.TargetChosen(0.0, 0, 0, p0 + [0.1 * route_steps, 0, 0],
                            np.array([p0, p0 + [0.1 * route_steps, 0, 0]])))
        for s in steps:
            rec(s)
        rec(ev.Arrived(steps[-1].t, 0, steps[-1].position, steps[-1].position, 0, 0, 1, 0.1))
    chunks = chunks_by_entity(path)[moving_path(0)]
    return [(t, v[0]) for t, v in rows(chunks, "Points3D:positions")], steps, chunks


def test_long_moves_keep_at_most_k_evenly_spread_steps_with_the_first_and_last(tmp_path):
    got, steps, chunks = long_move(tmp_path, 300, 300, max_steps=20, flush_steps=7)
    times = [t for t, _ in got]
    assert len(got) == 20
    assert times[0] == pytest.approx(steps[0].t) and times[-1] == pytest.approx(steps[-1].t)
    # s = ceil(300 / 19) = 16: steps 0, 16, ..., 288, then the last (299).
    assert times == pytest.approx([steps[i].t for i in range(0, 300, 16)] + [steps[-1].t])
    by_t = {e.t: e.position for e in steps}
    np.testing.assert_allclose([v for _, v in got], [by_t[t] for t in times], atol=F32)
    # The arrival clears the point, after the last step.
    assert [t for t, _ in rows(chunks, "Clear:is_recursive")] == [pytest.approx(steps[-1].t)]


def test_short_moves_and_max_steps_none_keep_every_step(tmp_path):
    got, steps, _ = long_move(tmp_path, 19, 19, max_steps=20)
    assert [t for t, _ in got] == pytest.approx([e.t for e in steps])
    got, steps, _ = long_move(tmp_path, 300, 300, max_steps=None, flush_steps=50)
    assert [t for t, _ in got] == pytest.approx([e.t for e in steps])


def test_a_move_longer_than_planned_still_keeps_at_most_k(tmp_path):
    """Planned for 30 steps, walked 300: steps 0..18 (s = 2: 0, 2, ..., 36 would be 19) ... and
    then nothing but the last."""
    got, steps, _ = long_move(tmp_path, 300, 30, max_steps=20)
    times = [t for t, _ in got]
    assert len(got) == 20
    assert times[:-1] == pytest.approx([steps[i].t for i in range(0, 38, 2)])
    assert times[-1] == pytest.approx(steps[-1].t)


def test_sonar_rays_of_the_newest_robot(tmp_path):
    scene, events = hand_made_run()
    ent = chunks_by_entity(record(tmp_path, events, scene, sonar_rays=True))
    rays = {t: np.array(v, dtype=float).reshape(-1, 2, 3) for t, v in rows(ent["world/sonar"], "LineStrips3D:strips")}
    arrivals = [e for e in events if isinstance(e, ev.Arrived)]
    assert sorted(rays) == sorted({a.t for a in arrivals})
    for a in arrivals:
        first = next((e for e in events if isinstance(e, ev.FrontierChanged) and e.robot == a.robot and e.t == a.t), None)
        newest = [x for x in arrivals if x.t == a.t][-1]
        if a is not newest:
            continue
        want = np.zeros((0, 2, 3)) if first is None else np.array(
            [[a.position, p] for p in np.asarray(first.points).reshape(-1, 3)])
        np.testing.assert_allclose(rays[a.t], want.reshape(-1, 2, 3), atol=F32)
    # Robot 1 arrives and reports one frontierPoint 10 m along +x: one ray.
    a1 = next(a for a in arrivals if a.robot == 1)
    np.testing.assert_allclose(rays[a1.t], [[a1.position, np.array(a1.position) + [10, 0, 0]]], atol=F32)
    # Off by default.
    assert "world/sonar" not in chunks_by_entity(record(tmp_path, events, scene))


def test_state_rows_thin_out_in_big_networks(tmp_path):
    """40 robots placed one per second, state_rows=10, growth=4: a world/robots row at each of
    the first 10 arrivals, then once the count placed p reaches p_last + ceil(p_last / 4)
    (13, 17, 22, 28, 35; 44 is past the end), and the last state at close; every row still
    equals the state at its instant, and between rows the robots placed since are drawn from
    their own entities."""
    scene, _ = hand_made_run()
    events = []
    for r in range(40):
        p = np.array([1.0 + r % 7 * 5, 1.0 + r // 7 * 5, 2.0])
        events += [ev.Dropped(float(r), r, 0, r + 1, 10.0, 2.0, p),
                   ev.Arrived(float(r), r, p, p + 0.1, 0, r, r + 1, (r + 1) / 40),
                   ev.FrontierChanged(float(r), r, p + np.eye(3))]
        if r:
            events += [ev.EdgeAdded(float(r), r - 1, r, 5.0)]
    events.append(ev.Finished(40.0, "complete", 0))
    path = tmp_path / "thin.rrd"
    with Recorder(scene, rrd=path, state_rows=10, growth=4) as rec:
        for e in events:
            rec(e)
    ent = chunks_by_entity(path)
    counts = [len(v) for _, v in rows(ent["world/robots"], "Points3D:positions")]
    assert counts == list(range(1, 11)) + [13, 17, 22, 28, 35, 40]
    assert check_batches(ent, events) >= 4 * len(counts) - 1
    # Robot 35 arrived after the row of 35 robots: its own entity shows it, with its sphere.
    assert moving_path(35) in ent and moving_path(34) not in ent
    drawn = shown_robots(ent, [float(t) for t in range(40)])
    for t in range(40):
        placed = state_at(events, float(t))["placed"]
        shown = drawn[float(t)]
        assert sorted(shown) == sorted(placed), t
        np.testing.assert_allclose([shown[r] for r in sorted(placed)], [placed[r] for r in sorted(placed)], atol=F32)
    # Scalars are not thinned.
    assert len(rows(ent["metrics/robots_placed"], "Scalars:scalars")) == 40


def test_network_row_rule():
    """The rule itself, integers only: every row up to state_rows, then growth by 1/growth."""
    assert [p for p in range(1, 12) if network_row_due(p, p - 1, 10, 4)] == list(range(1, 11))
    assert not network_row_due(12, 10, 10, 4) and network_row_due(13, 10, 10, 4)
    assert not network_row_due(1999, 1600, 10, 4) and network_row_due(2000, 1600, 10, 4)
    assert network_row_due(5000, 4999, None, 4) and network_row_due(5000, 4999, 10, None)


def _buffered_peak(tmp_path, n: int) -> tuple[int, Path]:
    scene, events = lattice_run(n, steps=6)
    path = tmp_path / f"lattice{n}.rrd"
    rec = Recorder(scene, rrd=path, flush_steps=4, series_rows=8, state_rows=8, growth=4)
    peak = 0
    for e in events:
        rec(e)
        peak = max(peak, rec.buffered_rows)
    rec.close()
    assert rec.buffered_rows == 0 and rec.peak_buffered >= peak  # (close keeps a last step)
    return rec.peak_buffered, path


def test_rows_held_in_memory_do_not_grow_with_the_robots(tmp_path):
    """One robot moves at a time: at most flush_steps (4) of its steps and series_rows (8) rows
    of each of the 6 series (5 scalars, the log) are held, whether 20 or 160 robots run (a
    recorder holding its rows to the end would hold the 960 steps of 160 robots alone)."""
    bound = 4 + 6 * 8
    small, _ = _buffered_peak(tmp_path, 20)
    big, path = _buffered_peak(tmp_path, 160)
    assert 8 <= small <= bound and 8 <= big <= bound
    ent = chunks_by_entity(path)
    # Sent while the run went on: the log in many pieces, not one at close.
    assert len(ent["log"]) >= 160 * 3 // 8
    assert rows(ent["log"], "TextLog:text")[-1][1][0].startswith("finished")


def test_network_rows_grow_linearly_with_the_robots(tmp_path):
    """The robots logged over all world/robots rows: with state_rows F = 8 and growth K = 4,
    at most F (F + 1) / 2 + n (K + 1) + n (a row at every arrival up to F, rows growing
    geometrically by 1 + 1/K beyond, the last at close); every robot at every row would be
    n (n + 1) / 2. Counted exactly: the rows at p = 1..8, 10, 13, 17, 22, 28, 35, 44, 55, 69,
    87, 109 and 137, then 160 at close."""
    _, path = _buffered_peak(tmp_path, 160)
    ent = chunks_by_entity(path)
    counts = [len(v) for _, v in rows(ent["world/robots"], "Points3D:positions")]
    assert counts == list(range(1, 9)) + [10, 13, 17, 22, 28, 35, 44, 55, 69, 87, 109, 137, 160]
    assert sum(counts) <= 8 * 9 // 2 + 160 * 5 + 160 < 160 * 161 // 2


def test_a_long_move_is_sent_while_it_goes(tmp_path):
    """300 steps of one robot, every one recorded, flush_steps=16: at most 16 steps are held
    (plus the 2 log lines of its drop and route), and all 300 reach the file."""
    scene, _ = hand_made_run()
    p0 = np.array([5.0, 5.0, 5.0])
    path = tmp_path / "long.rrd"
    rec = Recorder(scene, rrd=path, max_steps=None, flush_steps=16)
    rec(ev.Dropped(0.0, 0, 0, 1, 10.0, 0.1, p0))
    rec(ev.TargetChosen(0.0, 0, 0, p0 + [30.0, 0, 0], np.array([p0, p0 + [30.0, 0, 0]])))
    for k in range(300):
        rec(ev.Step(1.0 + k, 0, p0 + [0.1 * (k + 1), 0, 0]))
    assert rec.peak_buffered == 16 + 2
    rec.close()
    assert len(rows(chunks_by_entity(path)[moving_path(0)], "Points3D:positions")) == 300


def test_one_clear_per_network_row_keeps_moving_robots_drawn(tmp_path):
    """state_rows=1, growth=1 (rows at 1, 2, 4 placed): robot 2 settles between rows, so the
    row at 4 placed clears world/moving recursively, once, while robot 3 is still on its way
    (its steps at 1.5 and 2.5 not sent yet). At every half second each robot is drawn once,
    at its latest step or arrival, and robot 3 is drawn again at the Clear's instant."""
    scene, _ = hand_made_run()
    p = [np.array([5.0 + 3 * r, 5.0, 2.0]) for r in range(5)]
    ship = np.array([5.0, 5.0, 0.0])
    E = [ev.Dropped(0.0, 0, 0, 1, 10.0, 2.0, ship), ev.Arrived(0.0, 0, p[0], p[0], 0, 0, 1, 0.1),
         ev.Dropped(0.0, 1, 0, 2, 10.0, 2.0, ship), ev.Dropped(0.0, 3, 1, 1, 12.0, 3.0, ship),
         ev.Step(0.5, 1, ship + [0, 0, 1.0]), ev.Arrived(1.0, 1, p[1], p[1], 1, 1, 2, 0.2),
         ev.Step(1.5, 3, ship + [1.0, 0, 0]), ev.Dropped(1.5, 2, 0, 3, 10.0, 2.0, ship),
         ev.Arrived(2.0, 2, p[2], p[2], 1, 2, 3, 0.3), ev.Step(2.5, 3, ship + [2.0, 0, 0]),
         ev.Dropped(2.5, 4, 0, 4, 10.0, 2.0, ship), ev.Arrived(3.0, 4, p[4], p[4], 1, 3, 4, 0.4),
         ev.Step(3.5, 3, ship + [3.0, 0, 0]), ev.Arrived(4.5, 3, p[3], p[3], 1, 4, 5, 0.5),
         ev.Finished(5.0, "complete", 0)]
    path = tmp_path / "clear.rrd"
    with Recorder(scene, rrd=path, state_rows=1, growth=1) as rec:
        for e in E:
            rec(e)
    ent = chunks_by_entity(path)
    assert [len(v) for _, v in rows(ent["world/robots"], "Points3D:positions")] == [1, 2, 4, 5]
    # ... and the final state at close clears robot 3, settled at 4.5 between rows.
    assert [t for t, _ in rows(ent["world/moving"], "Clear:is_recursive")] == pytest.approx([3.0, 5.0])
    assert [t for t, _ in rows(ent[moving_path(3)], "Points3D:positions")] == pytest.approx([1.5, 2.5, 3.0, 3.5, 4.5])
    instants = [0.5 * k for k in range(11)]
    drawn = shown_robots(ent, instants)
    for t in instants:
        latest = {}
        for e in E:
            if e.t <= t and isinstance(e, (ev.Step, ev.Arrived)):
                latest[e.robot] = e.position
        assert sorted(drawn[t]) == sorted(latest), t
        np.testing.assert_allclose([drawn[t][r] for r in sorted(latest)], [latest[r] for r in sorted(latest)],
                                   atol=F32)


def test_a_whole_file_is_told_from_a_truncated_one(tmp_path):
    """rrd_whole reads 16 bytes: a closed recording is whole; cut anywhere (as a full disk
    would), it is not, and Rerun's reader warns on the same cut files."""
    import warnings

    from uwcover.sinks.recording import rrd_whole

    scene, events = hand_made_run()
    path = record(tmp_path, events, scene)
    assert rrd_whole(path)
    data = path.read_bytes()
    for keep in (len(data) - 1, len(data) - 12, len(data) // 2, 3):
        cut = tmp_path / f"cut{keep}.rrd"
        cut.write_bytes(data[:keep])
        assert not rrd_whole(cut), keep
        if keep > 100:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    rr.chunk.RrdReader(str(cut))
                except Exception:  # noqa: BLE001 - refused outright counts too
                    caught.append(None)
            assert caught, keep
    other = tmp_path / "other.rrd"
    other.write_bytes(b"not a recording, but long enough to have a tail RRF2FOOT....")
    assert not rrd_whole(other)


def test_robots_between_network_rows_keep_their_look(tmp_path):
    """Robots placed between network rows are drawn from their own entities with columns the
    recorder builds once and sends again (colours, radii, spheres): every robot's rows still
    carry its own values, whatever its number of rows. Steps at STEP_RADIUS, the settled row
    at ROBOT_RADIUS with the robot's sphere (its r_dc, its ship's colour at SPHERE_ALPHA)."""
    from uwcover.sinks.recording import ROBOT_RADIUS, SPHERE_ALPHA, STEP_RADIUS

    scene, events = lattice_run(24, steps=4)
    # Moves of different lengths: robot r takes 2 + r % 3 steps (the lattice run takes 4).
    events = [e for e in events if not (isinstance(e, ev.Step) and (e.t % 5) > 2 + e.robot % 3)]
    path = tmp_path / "look.rrd"
    with Recorder(scene, rrd=path, state_rows=4, growth=2) as rec:
        for e in events:
            rec(e)
    ent = chunks_by_entity(path)
    settled = [r for r in range(24) if moving_path(r) in ent
               and rows(ent[moving_path(r)], "Ellipsoids3D:centers")]
    assert len(settled) >= 8  # most arrivals past the 4th wait for a network row
    placed = {e.robot: e.position for e in events if isinstance(e, ev.Arrived)}
    for r in settled:
        chunks = ent[moving_path(r)]
        steps = sum(1 for e in events if isinstance(e, ev.Step) and e.robot == r)
        radii = [v for _, v in rows(chunks, "Points3D:radii")]
        assert radii == [[pytest.approx(STEP_RADIUS)]] * steps + [[pytest.approx(ROBOT_RADIUS)]], r
        colors = {c for _, v in rows(chunks, "Points3D:colors") for c in v}
        assert colors == {(ship_color_packed := _packed(r % 2))}, r
        (center,) = [v for _, v in rows(chunks, "Ellipsoids3D:centers") if v]
        np.testing.assert_allclose(center, [placed[r]], atol=F32)
        (half,) = [v for _, v in rows(chunks, "Ellipsoids3D:half_sizes") if v]
        assert half == [[pytest.approx(10.0)] * 3]  # the lattice run's r_dc
        (sphere,) = [v for _, v in rows(chunks, "Ellipsoids3D:colors") if v]
        assert sphere == [(ship_color_packed & 0xFFFFFF00) | SPHERE_ALPHA]


def _packed(ship: int) -> int:
    from uwcover.sinks.recording import ship_color

    r, g, b = ship_color(ship)[:3]
    return (r << 24) | (g << 16) | (b << 8) | 255


def test_closing_lets_go_of_the_run(tmp_path):
    """A closed Recorder keeps none of the run's state (positions, frontiers, edges, routes,
    reused columns): the command line holds on to it while it writes the other outputs. What
    recording.py allocated and still holds after close is under a twentieth of what it held
    before (tracemalloc counts every Python allocation; blocks of 64 bytes or less are left
    out: Python keeps freed small tuples and floats for reuse, and tracemalloc still counts
    them where they were first made)."""
    import tracemalloc

    scene, events = lattice_run(120, steps=6)
    tracemalloc.start()
    try:
        rec = Recorder(scene, rrd=tmp_path / "held.rrd", state_rows=8, growth=4)
        for e in events:
            rec(e)

        def held() -> int:
            snap = tracemalloc.take_snapshot().filter_traces(
                [tracemalloc.Filter(True, "*uwcover/sinks/recording.py")])
            return sum(t.size for t in snap.traces if t.size > 64)

        before = held()
        rec.close()
        after = held()
    finally:
        tracemalloc.stop()
    assert before > 100_000  # 120 robots' state
    assert after < before / 20, (before, after)
