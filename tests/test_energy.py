"""Energy (uwcover.algorithm.energy): what a path and pings cost, and what is left."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uwcover.algorithm import current as C
from uwcover.algorithm import energy as E
from uwcover.scene.model import RobotSpec

SPEC = RobotSpec(r_dc=50.0, speed=2.0, energy_j=10_000.0, transit_j_per_m=20.0, ping_j=3.0)


def test_path_length_3_4_5():
    assert E.path_length_m(np.array([[0, 0, 0], [3.0, 4.0, 0], [3.0, 4.0, 12.0]])) == pytest.approx(17.0, rel=1e-12)
    assert E.path_length_m(np.zeros((1, 3))) == 0.0


def test_used_and_left_by_hand():
    # 17 m at 20 J/m = 340 J, 5 pings at 3 J = 15 J: 355 J used, 9,645 J left.
    used = E.used_j(SPEC, 17.0, pings=5)
    assert used == pytest.approx(355.0, rel=1e-12)
    assert E.left_j(SPEC, used) == pytest.approx(9645.0, rel=1e-12)


def test_affordable_edge_and_no_limit():
    assert E.affordable(SPEC, 9_000.0, 1_000.0)
    assert not E.affordable(SPEC, 9_000.0, 1_000.5)
    free = RobotSpec(r_dc=50.0, speed=2.0)
    assert E.affordable(free, 1e12, 1e12) and E.left_j(free, 5.0) is None


def test_current_costs_water_distance():
    """Against a 0.5 m/s current a 2 m/s robot crosses 300 m over the ground in 200 s,
    swimming 400 m through the water: 8,000 J at 20 J/m (6,000 J in still water)."""
    a, b = np.zeros(3), np.array([300.0, 0.0, 0.0])
    leg = C.leg(a, b, SPEC.speed, C.Uniform((-0.5, 0.0, 0.0)))
    assert E.transit_j(leg.water_m, SPEC) == pytest.approx(8000.0, rel=1e-12)
    still = C.leg(a, b, SPEC.speed, None)
    assert E.transit_j(still.water_m, SPEC) == pytest.approx(6000.0, rel=1e-12)
    assert math.isinf(C.leg(a, b, SPEC.speed, C.Uniform((-2.0, 0.0, 0.0))).water_m)


def test_verifier_energy_check(tmp_path):
    """The verifier's energy check: the lowest left, and a record whose used + left is not
    the scene's battery fails."""
    from tests.scene_files import base_doc, write
    from uwcover.deployment import RobotRecord
    from uwcover.scene import load_scene
    from uwcover_verify.energy import energy_check

    doc = base_doc()
    doc["ships"][1]["manifest"][0].update(energy_j=1000.0, transit_j_per_m=2.0)
    scene = load_scene(write(tmp_path, doc))

    def robot(i, used, left):
        return RobotRecord(id=i, r_dc=60.0, position=[1.0, 1.0, 1.0], ship=1, index=1,
                           energy_used_j=used, energy_left_j=left)

    ok = energy_check([robot(3, 300.0, 700.0), robot(4, 900.0, 100.0)], scene)
    assert ok.status == "pass"
    assert (ok.figures["lowest_left_j"], ok.figures["lowest_robot"], ok.figures["used_j"]) == (100.0, 4, 1200.0)
    bad = energy_check([robot(3, 300.0, 800.0)], scene)
    assert bad.status == "fail" and bad.where[0]["robot"] == 3
    missing = energy_check([RobotRecord(id=5, r_dc=60.0, position=[1.0, 1.0, 1.0], ship=1, index=1)], scene)
    assert missing.status == "fail"
    plain = load_scene(write(tmp_path, base_doc(), "plain.toml"))
    none = energy_check([RobotRecord(id=0, r_dc=50.0, position=[1.0, 1.0, 1.0], ship=0, index=1)], plain)
    assert none.status == "not_applicable"
