"""uwcover estimate: Section 4.1's robot count, as a small sweep; the same numbers as a plain
loop of engine runs on the open scene."""
from __future__ import annotations

import dataclasses
import json

from tests.conftest import SCENES
from uwcover.analysis.estimate import HEADER, SUPPLY_PER_SHIP, manifest_period, open_scene
from uwcover.cli import main
from uwcover.pipeline import load
from uwcover.sim.engine import run
from uwcover.sweep.studies import estimate


def test_the_sweep_gives_the_numbers_of_a_loop_of_runs():
    scene = load(SCENES / "paper.toml")  # obstacles: removed for the estimate
    got = estimate(scene, 2, "random")
    base = open_scene(scene)
    base = dataclasses.replace(base, policy=dataclasses.replace(base.policy, frontier="random"))
    loop = [run(dataclasses.replace(base, seed=scene.seed + k)) for k in range(2)]
    assert got.counts == tuple(sum(s.dropped for s in d.ships) for d in loop)
    assert got.mission_times == tuple(float(d.mission_time_s) for d in loop)
    assert got.exhausted == 0 and got.policy == "random"


def test_the_open_scene_has_no_obstacles_and_a_supply_in_the_manifest_cycle():
    scene = load(SCENES / "paper.toml")
    base = open_scene(scene)
    assert base.obstacles == () and all(len(s.robots) == SUPPLY_PER_SHIP for s in base.ships)
    assert manifest_period(scene.ships[0].robots) == 3
    assert base.ships[0].robots[:3] == scene.ships[0].robots[:3]


def test_estimate_json_and_table(tmp_path, capsys):
    js = tmp_path / "e.json"
    assert main(["estimate", str(SCENES / "paper-open.toml"), "--seeds", "2", "--policy", "first",
                 "--json", str(js)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == HEADER
    doc = json.loads(js.read_text())
    (p,) = doc["policies"]
    assert p["policy"] == "first" and p["seeds"] == [1, 2] and len(p["robots_dropped"]) == 2
    assert lines[2].split()[:2] == ["first", "2"] and float(lines[2].split()[2]) == p["median"]
