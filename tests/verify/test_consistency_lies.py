"""Records that lie: robots per ship against ``ships[].robots`` and ``dropped``, one drop index
per robot of a ship, and the record's edges against the links the geometry gives. Each
mutation of an honest engine run must fail ``consistency`` at the right ship, index or edge."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

import uwcover_verify as verify
from uwcover.deployment import RobotRecord
from uwcover.scene import load_scene
from uwcover_verify.geometry import Obstacles
from uwcover_verify.links import find_links

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenes" / "paper.toml"


@pytest.fixture(scope="module")
def paper():
    from uwcover.sim.engine import run

    scene = load_scene(PAPER)
    return scene, run(scene)


def consistency(dep, scene):
    return verify.check(dep, scene, resolution=4.0, los=False).checks["consistency"]


def problems(c, kind):
    return [w for w in c.where if w["kind"] == kind]


def test_the_honest_run_is_consistent_and_records_every_link(paper):
    scene, dep = paper
    c = consistency(dep, scene)
    assert c.status == "pass", c.note
    placed = dep.placed()
    links = find_links(np.array([r.position for r in placed]), np.array([r.r_dc for r in placed]),
                       Obstacles.from_scene(scene))
    assert c.figures["links_geometry"] == len(links.edges) == len(dep.edges) > 50
    assert c.figures["links_not_recorded"] == 0
    for k, s in enumerate(dep.ships):   # the known answer the rules rest on
        assert sum(r.ship == k for r in dep.robots) == s.robots == 25
        assert sum(r.ship == k and r.status != "in_ship" for r in dep.robots) == s.dropped


def test_a_ship_that_dropped_17_with_16_robots_out_fails(paper):
    scene, good = paper
    dep = copy.deepcopy(good)
    ship = dep.ships[0]
    gone = max((r for r in dep.robots if r.ship == 0 and r.status == "placed"), key=lambda r: r.index)
    dep.robots = [r for r in dep.robots if r.id != gone.id]
    dep.edges = [e for e in dep.edges if gone.id not in (e[0], e[1])]
    c = consistency(dep, scene)
    assert c.status == "fail"
    (w,) = problems(c, "ships")
    assert w["ship"] == 0
    assert w["problem"] == (f"ship 0 dropped {ship.dropped} robots, but {ship.dropped - 1} of its robots "
                            "are out of the ship")


def test_a_dropped_count_one_too_high_fails(paper):
    scene, good = paper
    dep = copy.deepcopy(good)
    dep.ships[1].dropped += 1
    c = consistency(dep, scene)
    (w,) = problems(c, "ships")
    assert w["ship"] == 1 and "dropped" in w["problem"] and c.status == "fail"


def test_ten_extra_in_ship_robots_sharing_index_21_fail_twice(paper):
    scene, good = paper
    dep = copy.deepcopy(good)
    top = max(r.id for r in dep.robots)
    dep.robots += [RobotRecord(id=top + 1 + k, r_dc=50.0, position=None, ship=0, index=21, status="in_ship")
                   for k in range(10)]
    c = consistency(dep, scene)
    assert c.status == "fail"
    ships = problems(c, "ships")
    assert [w["problem"] for w in ships] == ["ship 0 carries 25 robots, but the record lists 35 on it"]
    (dup,) = problems(c, "indexes")
    # The engine gave index 21 to one robot of ship 0 already: eleven share it.
    assert dup["ship"] == 0 and dup["index"] == 21 and len(dup["robots"]) == 11
    assert "11 robots of ship 0 share index 21" in dup["problem"]


def test_an_index_past_the_ships_load_fails(paper):
    scene, good = paper
    dep = copy.deepcopy(good)
    r = next(r for r in dep.robots if r.ship == 1 and r.status == "in_ship")
    r.index = 26
    c = consistency(dep, scene)
    (w,) = problems(c, "indexes")
    assert w["robot"] == r.id and w["problem"] == "index 26 on ship 1, which carries 25 robots"


def test_no_edges_where_the_geometry_gives_links_fails_naming_the_count(paper):
    scene, good = paper
    dep = copy.deepcopy(good)
    n = len(dep.edges)
    dep.edges = []
    c = consistency(dep, scene)
    assert c.status == "fail"
    (w,) = problems(c, "edges")
    assert w["problem"] == (f"the record has no edges, but the geometry gives {n} links among its "
                            f"{len(dep.placed())} placed robots")
    # Another tool's record (status external) need not carry edges: nothing to contradict.
    dep.status = "external"
    assert consistency(dep, scene).status == "pass"


def test_an_edge_beyond_range_and_one_through_rock_are_refuted(paper):
    scene, good = paper
    placed = good.placed()
    pos = np.array([r.position for r in placed])
    rad = np.array([r.r_dc for r in placed])
    links = find_links(pos, rad, Obstacles.from_scene(scene))
    assert len(links.blocked) > 0          # paper seed 1: pairs in range that rock parts
    a, b = links.blocked[0]
    d_ab = float(np.linalg.norm(pos[a] - pos[b]))
    src = a if d_ab <= rad[a] else b
    dst = b if src == a else a
    d = np.linalg.norm(pos - pos[0], axis=1)
    far = int(np.argmax(d))
    assert d[far] > rad[0]
    dep = copy.deepcopy(good)
    dep.edges += [[placed[src].id, placed[dst].id, d_ab], [placed[0].id, placed[far].id, float(d[far])]]
    c = consistency(dep, scene)
    got = {tuple(w["edge"]): w["problem"] for w in problems(c, "edges")}
    assert got[(placed[src].id, placed[dst].id)] == "the segment crosses an obstacle"
    assert got[(placed[0].id, placed[far].id)].startswith(f"{d[far]:.3f} m apart, beyond the source's r_dc")
    assert len(got) == 2 and c.status == "fail"


def test_a_lie_is_exit_1_on_the_command_line(paper, tmp_path, capsys):
    from uwcover import deployment as dio
    from uwcover_verify.cli import main

    scene, good = paper
    dep = copy.deepcopy(good)
    dep.edges = []
    dep.scene = str(PAPER)
    path = tmp_path / "lie.json"
    dio.write(dep, path)
    assert main([str(path), "--resolution", "4", "--no-los"]) == 1
    out = capsys.readouterr().out
    assert "consistency" in out and "the geometry gives" in out


def test_a_csv_has_nothing_to_contradict(paper):
    scene, good = paper
    from uwcover.deployment import Deployment

    bare = Deployment(robots=[RobotRecord(id=k, r_dc=r.r_dc, position=r.position)
                              for k, r in enumerate(good.placed())])
    c = consistency(bare, scene)
    assert c.status == "pass" and c.figures["links_geometry"] > 0 and c.figures["edges_recorded"] == 0
