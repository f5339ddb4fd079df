"""Connectivity: the paper's directed edges, blocked segments, one-way links, the roots."""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover_verify.geometry import Obstacles
from uwcover_verify.links import find_links, hops_from

WS = dict(hi=(50, 40, 40), ships=((10, 20, 0),))
# The first robot (10, 20, 20) is a root: it sits at its ship's drop point.
WS_ROOT = dict(hi=(50, 40, 40), ships=((10, 20, 20),))


def test_three_in_a_line_with_the_second_segment_blocked():
    sc = vcases.scene(**WS_ROOT, obstacles=[vcases.box((31, 18, 18), (34, 22, 22))])
    dep = vcases.deployment([(10, 20, 20), (25, 20, 20), (40, 20, 20)], [16.0] * 3)
    v = verify.check(dep, sc, resolution=2.0, los=False)
    assert v.links.edges.tolist() == [[0, 1], [1, 0]]
    assert v.links.blocked.tolist() == [[1, 2]]
    down, up = v.checks["downlink"], v.checks["uplink"]
    assert down.status == "fail" and down.enforced
    assert [w["robot"] for w in down.where] == [2]
    assert [w["robot"] for w in up.where] == [2]
    assert down.figures["roots"] == [0] and down.figures["blocked_pairs"] == 1
    assert "downlink" in v.failed_checks and not v.passed


def test_nothing_blocked_all_three_reached():
    sc = vcases.scene(**WS_ROOT)
    dep = vcases.deployment([(10, 20, 20), (25, 20, 20), (40, 20, 20)], [16.0] * 3)
    v = verify.check(dep, sc, resolution=2.0, los=False)
    assert v.checks["downlink"].status == "pass"
    assert v.checks["downlink"].figures["max_hops"] == 2
    assert len(v.links.edges) == 4


def test_heterogeneous_ranges_make_a_one_way_link():
    # 15 m apart: the 20 m robot reaches the 10 m one, which cannot answer.
    sc = vcases.scene(**WS_ROOT)
    dep = vcases.deployment([(10, 20, 20), (25, 20, 20)], [20.0, 10.0])
    v = verify.check(dep, sc, resolution=2.0, los=False)
    assert v.links.edges.tolist() == [[0, 1]]
    assert v.checks["downlink"].status == "pass"
    up = v.checks["uplink"]
    assert up.status == "fail" and not up.enforced
    assert [w["robot"] for w in up.where] == [1]
    sym = v.checks["symmetric"]
    assert sym.status == "fail" and sym.figures["one_way"] == [{"from": 0, "to": 1, "distance_m": 15.0}]
    assert "uplink" not in v.failed_checks
    strict = verify.check(dep, sc, resolution=2.0, los=False, require_uplink=True)
    assert "uplink" in strict.failed_checks


def test_link_at_exactly_the_range_counts():
    links = find_links(np.array([[0.0, 0, 0], [10.0, 0, 0]]), np.array([10.0, 9.999]), Obstacles([]))
    assert links.edges.tolist() == [[0, 1]]


def test_hops_forward_and_back():
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 4]])
    assert hops_from(6, edges, np.array([0])).tolist() == [0, 1, 2, 3, 1, -1]
    assert hops_from(6, edges, np.array([0]), reverse=True).tolist() == [0, 3, 2, 1, -1, -1]


def test_csv_like_deployment_roots_are_robots_the_ship_reaches():
    # No drop order: robots within their own r_dc of the ship (10, 20, 0) on a clear segment.
    sc = vcases.scene(**WS, obstacles=[vcases.box((18, 18, 0.01), (22, 22, 4))])
    dep = vcases.deployment([(10, 20, 5), (30, 20, 20), (30, 20, 3), (48, 38, 38)],
                            [8.0, 30.0, 25.0, 10.0], first=())
    v = verify.check(dep, sc, resolution=2.0, los=False)
    down = v.checks["downlink"]
    # Robot 0 is 5 m from the ship; robot 1 is 28.3 m away within its 30 m, passing over the
    # box; robot 2 is 20.2 m away within 25 m but the box cuts the line; robot 3 is out of range.
    assert down.figures["roots"] == [0, 1]
    assert down.figures["root_rule"].startswith("within own r_dc")
    assert [w["robot"] for w in down.where] == [3]


def test_robot_ids_not_indices_are_reported():
    sc = vcases.scene(**WS_ROOT)
    dep = vcases.deployment([(10, 20, 20), (25, 20, 20), (45, 20, 20)], [16.0] * 3)
    for k, r in enumerate(dep.robots):
        r.id = 100 + k
    v = verify.check(dep, sc, resolution=2.0, los=False)
    assert [w["robot"] for w in v.checks["downlink"].where] == [102]
    assert v.checks["downlink"].where[0]["position"] == pytest.approx([45, 20, 20])


# ---- separate ranges (r_c) and the acoustic link budget -----------------------------------

from uwcover.scene.model import Acoustics  # noqa: E402
from uwcover_verify.acoustics import link_margins  # noqa: E402
from uwcover_verify.links import link_budget_check, record_pairs  # noqa: E402


def test_links_use_r_c_when_the_record_keeps_it():
    """Two robots 30 m apart with r_dc = 20 m: no link by r_dc; with r_d = 20, r_c = 35 the
    record's link ranges (r_c) join them both ways."""
    sc = vcases.scene(**WS_ROOT)
    dep = vcases.deployment([(10, 20, 20), (40, 20, 20)], [20.0, 20.0])
    obstacles = Obstacles.from_scene(sc)
    assert len(find_links(dep.positions(), dep.radii(), obstacles).edges) == 0
    for r in dep.robots:
        r.r_d, r.r_c = 20.0, 35.0
    assert dep.sensing_radii().tolist() == [20.0, 20.0]
    assert find_links(dep.positions(), dep.link_radii(), obstacles).edges.tolist() == [[0, 1], [1, 0]]


# SL 100 dB, DT 10 dB, 10 kHz, Thorp, k = 1.5, s = 0.5, w = 0 (docs/physics.md): NL = 29.355,
# the margin at d is 60.645 - 15 log10(d) - 1.187 d / 1000 dB; it closes out to about 9.5 km.
BUDGET = Acoustics(frequency_khz=10.0, source_level_db=100.0, detection_threshold_db=10.0)


def test_budget_margins_by_hand():
    a = np.zeros((3, 3))
    b = np.array([[1000.0, 0, 0], [0, 100.0, 0], [0, 0, 5000.0]])
    hand = [100 - 45.0 - 1.187 - 29.355 - 10, 100 - 30.0 - 0.1187 - 29.355 - 10,
            100 - 15 * np.log10(5000.0) - 5.935 - 29.355 - 10]
    assert np.allclose(link_margins(BUDGET, a, b), hand, atol=0.01)


def test_budget_makes_faint_pairs_no_links():
    """Robots 200 m apart with 300 m ranges: linked without a budget; with SL lowered so
    the margin at 200 m is -1 dB (and at 50 m +8 dB), only the near pair links."""
    pos = np.array([[0.0, 0, 0], [50.0, 0, 0], [250.0, 0, 0]])
    r = np.full(3, 300.0)
    obstacles = Obstacles.from_scene(vcases.scene(lo=(-10, -10, -10), hi=(300, 10, 10), ships=((0, 0, 0),)))
    assert len(find_links(pos, r, obstacles).edges) == 6
    at_200 = float(link_margins(BUDGET, pos[1:2], pos[2:3])[0])
    weak = Acoustics(10.0, 100.0 - at_200 - 1.0, 10.0)
    links = find_links(pos, r, obstacles, weak)
    assert links.edges.tolist() == [[0, 1], [1, 0]]
    assert links.faint.tolist() == [[0, 2], [1, 2]]


def test_link_budget_check_lists_smallest_and_fails_below_zero():
    ids = np.array([7, 8, 9])
    pos = np.array([[0.0, 0, 0], [50.0, 0, 0], [250.0, 0, 0]])
    at_200 = float(link_margins(BUDGET, pos[1:2], pos[2:3])[0])
    weak = Acoustics(10.0, 100.0 - at_200 - 1.0, 10.0)
    pairs, left_out = record_pairs([[7, 8, 50.0], [8, 9, 200.0], [9, 8, 200.0], [7, 99, 1.0]], ids)
    assert left_out == 1
    res = link_budget_check(weak, pairs, ids, pos)
    assert res.status == "fail" and res.figures["failing"] == 2
    assert abs(res.figures["min_margin_db"] - (-1.0)) < 1e-9
    assert [(w["from"], w["to"]) for w in res.where] == [(8, 9), (9, 8)]
    assert res.figures["smallest"][-1]["from"] == 7  # the 50 m link, largest margin, last
    assert abs(res.figures["smallest"][-1]["margin_db"] - (-1.0 + 15 * np.log10(4) + 1.187 * 0.15)) < 0.01
    ok = link_budget_check(BUDGET, pairs, ids, pos)
    assert ok.status == "pass" and ok.where == []
    assert link_budget_check(None, pairs, ids, pos).status == "not_applicable"


def test_fixes_beyond_the_hosts_r_c_are_found():
    from uwcover_verify.localization import fixes_beyond_range

    dep = vcases.deployment([(10, 20, 20), (40, 20, 20), (10, 30, 20)], [20.0] * 3)
    dep.robots[1].host, dep.robots[2].host = 0, 0  # 30 m and 10 m from robot 0
    got = fixes_beyond_range(dep.placed(), dep.positions(), dep.link_radii())
    assert (got["checked"], got["beyond"]) == (2, 1)
    assert got["where"][0]["robot"] == 1 and abs(got["where"][0]["distance_m"] - 30.0) < 1e-12
    for r in dep.robots:
        r.r_d, r.r_c = 20.0, 35.0  # r_c reaches 30 m: the fix could be taken
    assert fixes_beyond_range(dep.placed(), dep.positions(), dep.link_radii())["beyond"] == 0
