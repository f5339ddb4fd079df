"""The planned placement's continuous fit (uwcover.analysis.fitted): fewer robots than the
greedy on boxes where the greedy is known to spend more, the verifier's PASS on the result,
the greedy's plan kept where there are obstacles, and the host chains with exact answers."""
from __future__ import annotations

import numpy as np

import uwcover_verify as verify
from tests.scene_files import to_toml, tiny_doc
from uwcover.analysis import fitted
from uwcover.analysis.planned import place, plan
from uwcover.pipeline import load


def box_scene(tmp_path, side: float):
    doc = tiny_doc("box", robots=20)
    doc["workspace"] = {"min": [0.0, 0.0, 0.0], "max": [side] * 3}
    doc["ships"] = [{"name": "p1", "position": [20.0, 20.0, 0.0], "robots": 20, "manifest": "paper"}]
    path = tmp_path / "box.toml"
    path.write_text(to_toml(doc))
    return load(path)


def test_the_fit_needs_fewer_robots_than_the_greedy_and_passes_the_verifier(tmp_path):
    """A 120 m cube, one ship of the paper's 50/75/100 m cycle. Measured at 3 m: the greedy
    set cover takes 6 robots, the fit 5 (a 140 m cube, 9 and 6 or 7, proved the same at ten
    times the cost: the fit's first count, 15 % under the greedy's, and the count below it
    that fails are tried in both). The fit must need fewer than the greedy, cover every check
    point and pass the verifier at 3 m and 1 m."""
    scene = box_scene(tmp_path, 120.0)
    greedy = plan(scene, resolution=3.0, fit=False)
    fit = plan(scene, resolution=3.0)
    assert greedy.robots == 6
    assert fit.robots <= 5 and fit.uncovered == 0
    v = verify.check(fit.deployment, scene, resolution=3.0)
    assert v.passed, v.summary()
    # Held to 1 m cells as well (planned.FINE_RESOLUTION): the verifier's default passes too.
    v = verify.check(fit.deployment, scene, resolution=1.0)
    assert v.passed, v.summary()
    # The ship drops a prefix of its manifest, the first robot at the ship.
    robots = fit.deployment.robots
    assert [r.index for r in robots] == list(range(1, fit.robots + 1))
    assert [r.r_dc for r in robots] == [s.r_dc for s in scene.ships[0].robots[:fit.robots]]
    assert robots[0].position == list(scene.ships[0].position)
    assert fit.deployment.engine_version.startswith("uwcover.analysis.fitted")


def test_the_fit_is_deterministic(tmp_path):
    scene = box_scene(tmp_path, 120.0)   # measured: greedy 6, fit 5
    a, b = place(scene, resolution=3.0), place(scene, resolution=3.0)   # not from the cache
    assert a.robots == 5
    assert a.deployment.to_json() == b.deployment.to_json()


def test_with_obstacles_the_greedy_plan_stands(tmp_path):
    """A 20 m rock in a 120 m cube (a 6-robot greedy plan round it; a 140 m cube, 9 robots,
    proved the same at twice the cost): the fit refuses a scene with obstacles, so the plan
    with the fit asked for is the greedy's, byte for byte."""
    doc = tiny_doc("rock", robots=20, obstacles=[{"type": "box", "min": [50.0, 50.0, 50.0], "max": [70.0, 70.0, 70.0]}])
    doc["workspace"] = {"min": [0.0, 0.0, 0.0], "max": [120.0, 120.0, 120.0]}
    doc["ships"] = [{"name": "p1", "position": [20.0, 20.0, 0.0], "robots": 20, "manifest": "paper"}]
    path = tmp_path / "rock.toml"
    path.write_text(to_toml(doc))
    scene = load(path)
    greedy = plan(scene, resolution=4.0, fit=False).deployment
    assert fitted.refine(scene, greedy, np.zeros((1, 3))) is None
    assert plan(scene, resolution=4.0).deployment.to_json() == greedy.to_json()


def test_hosts_follow_directed_links_over_robots_placed_before():
    from tests.obstacles import scene_of
    from uwcover.geometry.world import World

    world = World(scene_of())
    sites = np.array([[10.0, 10.0, 0.0], [10.0, 10.0, 45.0], [10.0, 10.0, 90.0], [10.0, 90.0, 90.0]])
    radius = np.array([50.0, 50.0, 50.0, 50.0])
    ship = np.zeros(4, dtype=np.int64)
    roots = np.array([True, False, False, False])
    got = fitted.hosts(world, sites[:3], radius[:3], ship[:3], roots[:3])
    assert got == [(-1, []), (0, [0]), (1, [0, 1])]
    # The fourth is 80 m from the third: no robot placed before it reaches it.
    assert fitted.hosts(world, sites, radius, ship, roots) is None
    # With a 100 m range the third reaches it (its chain runs through the first two).
    radius[2] = 100.0
    assert fitted.hosts(world, sites, radius, ship, roots)[3] == (2, [0, 1, 2])


def test_the_estimate_reports_the_fitted_plan_and_how_it_was_made(tmp_path, capsys):
    """The 120 m cube of the first test (greedy 6, fit 5 at 3 m; the estimate's open copy of
    the scene gives the same): the estimate's planned placement is the fitted one, verified,
    and its table line says so, as on the 140 m cube at a tenth of the cost."""
    import json

    from uwcover.cli import main

    box_scene(tmp_path, 120.0)
    js = tmp_path / "e.json"
    assert main(["estimate", str(tmp_path / "box.toml"), "--seeds", "1", "--policy", "first",
                 "--resolution", "3", "--json", str(js)]) == 0
    planned = json.loads(js.read_text())["obstacles_removed"]["planned"]
    assert planned["method"] == "greedy + fit" and planned["robots"] <= 5 and planned["verdict"] == "pass"
    line = [x for x in capsys.readouterr().out.splitlines() if "planned placement" in x][0]
    assert line.split()[4] == str(planned["robots"]) and line.endswith("greedy + fit")


def test_missed_fine_finds_the_cells_no_ball_holds():
    # Brute force on a 10 x 8 x 6 m box at 1 m (480 cell centres) against two balls, one of
    # them centred on a cell centre with a radius just short of its neighbours (1 m away).
    from uwcover.analysis.planned import cell_centres

    lo, hi = np.zeros(3), np.array([10.0, 8.0, 6.0])
    sites = np.array([[2.5, 2.5, 2.5], [8.0, 6.0, 3.0]])
    radius = np.array([0.999, 4.0])
    got = fitted.missed_fine(sites, radius, lo, hi, 1.0)
    cells = cell_centres(lo, hi, 1.0)
    inside = (np.linalg.norm(cells[:, None] - sites[None], axis=2) <= radius).any(axis=1)
    assert len(cells) == 480 and len(got) == int((~inside).sum())
    assert {tuple(p) for p in got.tolist()} == {tuple(p) for p in cells[~inside].tolist()}
    assert not any(np.allclose(p, [2.5, 2.5, 2.5]) for p in got)     # its own centre is held
    assert any(np.allclose(p, [3.5, 2.5, 2.5]) for p in got)         # 1 m off is not
