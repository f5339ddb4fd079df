"""uwcover estimate: Section 4.1's robot count, as a small sweep; the same numbers as a plain
loop of engine runs on the open scene."""
from __future__ import annotations

import dataclasses
import json

import pytest

from tests.conftest import SCENES
from uwcover.analysis.estimate import HEADER, SUPPLY_PER_SHIP, manifest_period, open_scene
from uwcover.analysis.thickness import covering_thickness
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
    ws = base.workspace  # each row's covering thickness is that of its run's placed robots
    assert got.thickness == tuple(covering_thickness(d.positions(), d.radii(), ws.min, ws.max) for d in loop)
    assert all(2.0 < t < 5.0 for t in got.thickness)  # Algorithm 1 gives about 3.3 here
    assert got.exhausted == 0 and got.policy == "random"


def test_the_open_scene_has_no_obstacles_and_a_supply_in_the_manifest_cycle():
    scene = load(SCENES / "paper.toml")
    base = open_scene(scene)
    assert base.obstacles == () and all(len(s.robots) == SUPPLY_PER_SHIP for s in base.ships)
    assert manifest_period(scene.ships[0].robots) == 3
    assert base.ships[0].robots[:3] == scene.ships[0].robots[:3]


def figure(lines: list[str], label: str) -> str:
    """The first word after ``label`` on the one line that starts with it."""
    (line,) = [x.strip() for x in lines if x.strip().startswith(label)]
    return line[len(label):].split()[0]


def test_estimate_json_and_table(tmp_path, capsys):
    js = tmp_path / "e.json"
    # --no-fit: the greedy alone (the fit takes about 85 s here; tests/test_fitted.py tests it).
    assert main(["estimate", str(SCENES / "paper-open.toml"), "--seeds", "2", "--policy", "first",
                 "--no-fit", "--json", str(js)]) == 0
    lines = capsys.readouterr().out.splitlines()
    doc = json.loads(js.read_text())
    (p,) = doc["policies"]
    assert p["policy"] == "first" and p["seeds"] == [1, 2] and len(p["robots_dropped"]) == 2
    # The limits come first, the Monte Carlo table last (its rows end the output).
    assert lines[-2] == HEADER
    row = lines[-1].split()
    assert row[:2] == ["first", "2"] and float(row[2]) == p["median"]
    assert float(row[-1]) == pytest.approx(p["median_covering_thickness"], abs=0.005)
    assert len(p["covering_thickness"]) == 2
    # The paper's figure for its Section 4.1 workspace, the bounds, the planned placement.
    text = "\n".join(lines)
    assert doc["paper_robots"] == 32 and figure(lines, "paper (Section 4.1, Figure 4)") == "32"
    lim = doc["obstacles_removed"]
    assert lim["bounds"]["ball_volume_bound"] == 5 and lim["bounds"]["bcc_covering_bound"] == 6
    assert lim["bounds"]["free_volume_m3"] == 8.0e6 and lim["bounds"]["free_volume_exact"]
    planned = lim["planned"]
    assert planned["verdict"] == "pass" and planned["uncovered_check_points"] == 0
    assert planned["method"] == "greedy"
    assert sum(planned["robots_per_ship"]) == planned["robots"] <= 23  # measured 21
    assert figure(lines, "planned placement (full map)") == str(planned["robots"])
    assert f"{planned['robots']}   verifier PASS at 2 m, covering thickness" in text
    assert figure(lines, "ball-volume bound") == "5" and figure(lines, "BCC covering bound") == "6"
    # The link bound (hand-computed in tests/test_bounds.py): 6, at most the planned count.
    assert figure(lines, "link bound") == "6" == str(lim["bounds"]["link_bound"])
    assert lim["bounds"]["link_bound"] <= planned["robots"]
    assert "obstacles_known" not in doc  # the open scene has none to know


def test_estimate_of_a_scene_with_obstacles_prints_both_workspaces_and_no_paper_figure(capsys):
    assert main(["estimate", str(SCENES / "paper.toml"), "--seeds", "1", "--no-plan"]) == 0
    out = capsys.readouterr().out
    assert "paper (Section 4.1" not in out  # the paper's 32 belongs to paper-open alone
    assert "with the scene's 6 obstacles known:" in out
    assert "balls' volume >= 7,715,866 m^3 of free water" in out  # 8e6 minus six whole spheres
    assert "planned placement" not in out


def test_estimate_bad_resolution_exits_2(capsys):
    assert main(["estimate", str(SCENES / "paper-open.toml"), "--seeds", "1", "--resolution", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resolution" in err[0] and "positive" in err[0]


def test_estimate_too_fine_a_plan_grid_is_refused_before_allocating(capsys):
    # 200 m / 0.01 m = 20,000 cells an axis: 8e12 cells, far above the planner's limit.
    assert main(["estimate", str(SCENES / "paper-open.toml"), "--seeds", "1", "--resolution", "0.01"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("uwcover: --resolution: 0.01 m gives 8,000,000,000,000 check cells")
