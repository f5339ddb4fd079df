"""Two ranges in the engine (``sensing.ranges = "separate"``) and the acoustic cap on links:
sensing uses r_d, links r_c (at most where the budget closes), targets min(r_d, r_c) - margin."""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import SCENES
from uwcover import pipeline
from uwcover.algorithm.acoustics import closing_range_m
from uwcover.scene import parse_scene
from uwcover.sim.engine import Engine
from uwcover.sim.links import links
from uwcover.sim.state import Robot


def _open(manifest, *, ranges="separate", robots=12, extra=None):
    doc = {"name": "open", "seed": 2, "workspace": {"min": [0.0, 0.0, 0.0], "max": [90.0, 90.0, 40.0]},
           "ships": [{"name": "p1", "position": [20.0, 20.0, 0.0], "robots": robots, "manifest": manifest}],
           "sensing": {"scheme": "fibonacci", "q": 300, "ranges": ranges}}
    doc.update(extra or {})
    return parse_scene(doc, path="open.toml")


def _robot(rid, pos, r_d, r_c):
    r = Robot(rid, 0, rid + 1, min(r_d, r_c), 1.0, r_d=r_d, r_c=r_c)
    r.pos = np.array(pos, dtype=float)
    return r


def test_a_link_needs_the_senders_r_c_not_its_r_d():
    a = _robot(0, [0, 0, 0], 10.0, 30.0)
    b = _robot(1, [25, 0, 0], 10.0, 20.0)
    near, out_ok, in_ok = links(a, [b], lambda p, q: np.ones(len(p), dtype=bool))
    # 25 m: within a's r_c (30), beyond b's (20); both senses reach 10 m only.
    assert near == [b] and out_ok.tolist() == [True] and in_ok.tolist() == [False]
    paper = [_robot(0, [0, 0, 0], 10.0, 10.0), _robot(1, [25, 0, 0], 10.0, 10.0)]
    assert links(paper[0], [paper[1]], lambda p, q: np.ones(len(p), dtype=bool))[0] == []


def test_separate_ranges_equal_to_r_dc_deploy_as_the_paper():
    scene = pipeline.load(SCENES / "paper-open.toml")
    paper = Engine(scene).run()
    split = Engine(scene.with_(**{"sensing.ranges": "separate"})).run()
    assert [r.position for r in split.robots] == [r.position for r in paper.robots]
    assert split.edges == paper.edges
    assert all(r.r_d == r.r_c == r.r_dc for r in split.robots) and all(r.r_d is None for r in paper.robots)


def test_r_c_below_r_d_pulls_targets_in_to_the_hosts_link_range():
    scene = _open([{"r_d": 30.0, "r_c": 18.0, "speed": 2.0}], robots=60)
    result = pipeline.deploy(scene, resolution=2.0, repair=False)
    dep = result.deployment
    by_id = {r.id: r for r in dep.robots}
    sent = [r for r in dep.placed() if r.host is not None]
    assert len(sent) >= 5
    margin = scene.policy.margin
    for r in sent:   # the target lies margin inside r_c = 18 m of its host (not r_d = 30 m)
        d = np.linalg.norm(np.array(r.target) - np.array(by_id[r.host].position))
        assert d <= 18.0 - margin + 1e-6, r.id
    reach = [np.linalg.norm(np.array(r.target) - np.array(by_id[r.host].position)) for r in sent]
    assert max(reach) > 18.0 - margin - 0.5   # frontier targets sit at that reach
    assert result.verdict.checks["downlink"].status == "pass"
    assert result.verdict.checks["coverage"].status == "pass", result.verdict.checks["coverage"].note


@pytest.mark.parametrize("absorption, closes_m", [("thorp", 55.08), ("francois-garrison", 55.58)])
def test_the_acoustic_budget_caps_every_link_the_engine_makes(absorption, closes_m):
    budget = {"frequency_khz": 25.0, "source_level_db": 115.0, "detection_threshold_db": 50.0,
              "shipping": 1.0, "wind_mps": 5.0, "absorption": absorption}
    manifest = [{"r_dc": 80.0, "speed": 3.0}]
    free = Engine(_open(manifest, ranges="paper")).run()
    scene = _open(manifest, ranges="paper", extra={"acoustics": budget})
    capped = Engine(scene).run()
    cap = closing_range_m(scene.acoustics, 0.0)   # at the surface: absorption falls with depth
    assert cap == pytest.approx(closes_m, abs=0.01)

    def lengths(dep):
        pos = {r.id: np.array(r.position) for r in dep.placed()}
        return np.array([np.linalg.norm(pos[a] - pos[b]) for a, b, _ in dep.edges])

    assert lengths(free).max() > cap + 5.0       # without the budget, links run to r_dc
    assert lengths(capped).max() <= cap          # with it, none beyond where it closes
    assert lengths(capped).max() > cap - 5.0
    result = pipeline.deploy(scene, resolution=3.0, repair=False)
    assert result.verdict.checks["link_budget"].status == "pass"
    assert result.verdict.checks["link_budget"].figures["min_margin_db"] >= 0.0
