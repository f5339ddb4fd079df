"""The recorder tests' hand-made run, and the state its events describe (independently of the recorder)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.rrd import last_per_instant, latest_at, timeline, unpack
from uwcover import events as ev
from uwcover.scene import parse_scene
from uwcover.sinks.recording import BROKEN_COLOR, Recorder, ship_color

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


def lattice_run(n: int, steps: int = 4):
    """Events of an ``n``-robot run of the tiny scene's ships, one robot at a time: drop,
    route, ``steps`` steps, arrival on a 2 m lattice near its ship, an edge each way to the
    robot before it, its frontier (3 points) and the one before it emptied."""
    s = tiny_scene()
    ships = [np.array(sh.position, dtype=float) for sh in s.ships]
    E, t = [], 0.0
    for r in range(n):
        ship = r % 2
        start = ships[ship]
        target = start + [2.0 * (r // 2 % 10) + 1, 2.0 * (r // 20) + 1, 3.0]
        E += [ev.Dropped(t, r, ship, r // 2 + 1, 10.0, 2.0, start.copy()),
              ev.TargetChosen(t, r, max(r - 1, 0), target.copy(), np.array([start, target]))]
        for k in range(1, steps + 1):
            E.append(ev.Step(t + k, r, start + (target - start) * k / steps))
        t += steps
        E.append(ev.Arrived(t, r, target.copy(), target + 0.1, 1, 10 * r, r + 1, (r + 1) / n))
        if r:
            E += [ev.EdgeAdded(t, r - 1, r, 2.0), ev.EdgeAdded(t, r, r - 1, 2.0),
                  ev.FrontierChanged(t, r - 1, np.zeros((0, 3)))]
        E.append(ev.FrontierChanged(t, r, target + np.eye(3)))
        t += 1.0
    E.append(ev.Finished(t, "complete", 0))
    return s, E


def shown_robots(ent, times) -> dict[float, dict[int, tuple]]:
    """At each of ``times``, each robot the viewer draws -> its position: from the latest
    ``world/robots`` row, and from each robot's own entity (``world/moving/<id>``) unless
    cleared (by its own Clear or a recursive one of ``world/moving``). A robot drawn twice
    fails."""
    network = [timeline(ent.get("world/robots", []), c) for c in ("Points3D:positions", "Points3D:labels")]
    parent = ent.get("world/moving", [])  # its recursive Clears clear every robot's entity
    own = {int(name.rsplit("/", 1)[1]): timeline(chunks, "Points3D:positions", ancestors=parent)
           for name, chunks in ent.items() if name.startswith("world/moving/")}
    out = {}
    for t in times:
        positions, labels = (latest_at(r, t) for r in network)
        shown = {int(label): tuple(p) for label, p in zip(labels or [], positions or [])}
        for robot, resolved in own.items():
            value = latest_at(resolved, t)
            if value is not None:
                assert robot not in shown, f"robot {robot} drawn twice at t = {t}"
                shown[robot] = tuple(value[0])
        out[t] = shown
    return out
