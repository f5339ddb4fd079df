"""Energy in the engine: each robot pays for its transit through the water and its pings, the
record holds what it used and has left, and a target it cannot pay for is refused."""
from __future__ import annotations

import numpy as np
import pytest

from tests.test_physics_scenes import _leg_time
from uwcover.scene import parse_scene
from uwcover.sim.engine import Engine


def _scene(manifest, robots=8, current=None):
    doc = {"name": "battery", "seed": 3, "workspace": {"min": [0.0, 0.0, 0.0], "max": [80.0, 80.0, 30.0]},
           "ships": [{"name": "p1", "position": [10.0, 10.0, 0.0], "robots": robots, "manifest": manifest}],
           "sensing": {"scheme": "fibonacci", "q": 200}}
    if current is not None:
        doc["current"] = {"velocity": current}
    return parse_scene(doc, path="battery.toml")


def _length(path) -> float:
    return float(np.linalg.norm(np.diff(np.array(path, dtype=float).reshape(-1, 3), axis=0), axis=1).sum())


def test_used_is_transit_per_metre_plus_whole_pings():
    spec = {"r_dc": 25.0, "speed": 2.0, "energy_j": 1e5, "transit_j_per_m": 3.0, "ping_j": 0.25}
    dep = Engine(_scene([spec])).run()
    placed = dep.placed()
    assert len(placed) >= 5
    for r in dep.robots:
        assert r.energy_used_j + r.energy_left_j == pytest.approx(1e5, rel=1e-12)
        pings = (r.energy_used_j - 3.0 * _length(r.path)) / 0.25
        assert pings == pytest.approx(round(pings), abs=1e-6), r.id
        if r.status == "placed":
            assert round(pings) >= 1          # its broadcast at least
        else:
            assert r.energy_used_j == 0.0     # still aboard: nothing spent


def test_in_a_current_transit_is_paid_for_the_water_crossed():
    spec = {"r_dc": 25.0, "speed": 2.0, "energy_j": 1e5, "transit_j_per_m": 1.0}
    c = [0.8, -0.3, 0.0]
    dep = Engine(_scene([spec], current=c)).run()
    moved = [r for r in dep.placed() if len(r.path) > 1]
    assert len(moved) >= 4
    for r in moved:   # speed through the water x the legs' time, not the path's length
        water = 2.0 * sum(_leg_time(a, b, 2.0, np.array(c)) for a, b in zip(r.path[:-1], r.path[1:]))
        assert r.energy_used_j == pytest.approx(water, rel=1e-9)
        assert abs(water - _length(r.path)) > 1e-3


def test_a_robot_that_cannot_pay_for_any_trip_stays_aboard():
    big = {"r_dc": 25.0, "speed": 2.0, "energy_j": 1e5, "transit_j_per_m": 3.0, "ping_j": 0.25}
    tiny = {"r_dc": 25.0, "speed": 2.0, "energy_j": 20.0, "transit_j_per_m": 3.0, "ping_j": 0.25}
    eng = Engine(_scene([big, tiny], robots=10))
    dep = eng.run()
    tinies = [r for r in dep.robots if r.index % 2 == 0]
    assert [r.status for r in tinies] == ["in_ship"] * len(tinies)   # 20 J: under 7 m of transit
    assert sum(r.status == "placed" for r in dep.robots if r.index % 2) == 5
    assert eng.refused and {kind for _, _, kind, _ in eng.refused} == {"energy"}
    assert all(why.endswith("20.0 J left") for *_, why in eng.refused)
    assert min(r.energy_left_j for r in dep.robots) >= 0.0


def test_no_battery_no_energy_in_the_record():
    dep = Engine(_scene([{"r_dc": 25.0, "speed": 2.0}], robots=4)).run()
    doc = dep.to_json()
    assert all(r.energy_used_j is None and r.energy_left_j is None for r in dep.robots)
    assert not any(key in r for r in doc["robots"] for key in ("energy_used_j", "energy_left_j", "r_d", "r_c"))


def test_a_refused_repair_point_goes_back_to_the_queue_once():
    from uwcover.sim.repairs import RepairQueue

    q = RepairQueue()
    q.reset(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), see=False)
    handed = q.points.pop(0)          # the queue hands a point out (find pops it)
    q.give_back(handed)
    q.give_back(handed)               # planned repair keeps its points: no second copy
    assert len(q.points) == 2 and sum(np.array_equal(p, handed) for p in q.points) == 1
