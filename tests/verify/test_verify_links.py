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
