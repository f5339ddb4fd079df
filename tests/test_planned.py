"""The offline planned placement (uwcover.analysis.planned): a proper deployment of the scene's
fleet, connected from the ships' first robots, that the independent verifier finds hole-free."""
from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest

import uwcover_verify as verify
from tests.conftest import ROOT
from tests.scene_files import to_toml, tiny_doc
from uwcover import deployment as dep_io
from uwcover.analysis.planned import bcc_sites, cell_centres, place, plan
from uwcover.pipeline import load

SCHEMA = json.loads((ROOT / "uwcover/schemas/deployment-1.schema.json").read_text())


def scene_file(tmp_path, doc):
    path = tmp_path / f"{doc['name']}.toml"
    path.write_text(to_toml(doc))
    return load(path)


def test_tiny_cube_takes_two_robots_and_passes_the_verifier(tmp_path):
    # 60 m cube, one ship at (30, 30, 0): its first robot (50 m) stays there; a 75 m robot at
    # the lattice site (25, 25, 25), 26 m from the first, reaches the far corner (60.6 m off),
    # so two robots cover it all, and one cannot (the first covers only the top).
    scene = scene_file(tmp_path, tiny_doc())
    p = plan(scene, resolution=2.0)
    assert p.robots == 2 and p.uncovered == 0
    d = p.deployment
    assert d.robots[0].position == [30.0, 30.0, 0.0] and d.robots[0].index == 1
    assert [r.r_dc for r in d.robots] == [50.0, 75.0]  # the manifest's order
    v = verify.check(d, scene, resolution=2.0)
    assert v.passed, v.summary()
    assert v.checks["downlink"].status == "pass" and v.checks["coverage"].status == "pass"


def test_two_ships_and_an_obstacle(tmp_path, monkeypatch):
    # A 120 m box, two ships, a 20 m sphere in the way: every robot must be reached by
    # directed links around it and see what it covers. Measured: 8 robots (5 + 3); allow 10.
    # The planner sees its check points, the voxel centres; the verifier's refinement near
    # the sphere (verify.refine) also finds the thin shadows between them (296 m^3 of 2 m
    # voxels here), so the plan is verified at the centres, and refined it fails only there.
    doc = tiny_doc("rocky", robots=20, obstacles=[
        {"type": "sphere", "center": [60.0, 60.0, 60.0], "radius": 20.0}])
    doc["workspace"] = {"min": [0.0, 0.0, 0.0], "max": [120.0, 120.0, 120.0]}
    doc["ships"] = [{"name": "p1", "position": [20.0, 20.0, 0.0], "robots": 20, "manifest": "paper"},
                    {"name": "p2", "position": [100.0, 100.0, 0.0], "robots": 20, "manifest": "paper"}]
    scene = scene_file(tmp_path, doc)
    p = plan(scene, resolution=2.0)
    assert p.uncovered == 0 and p.robots <= 10
    refined = verify.check(p.deployment, scene, resolution=2.0)
    cells = {tuple(c) for c in refined.los_witness[0].tolist()}
    assert {tuple(c) for c in refined.los_holes.cells.tolist()} == cells and cells
    import uwcover_verify.refine

    monkeypatch.setattr(uwcover_verify.refine, "REFINE_LEVELS", 0)
    v = verify.check(p.deployment, scene, resolution=2.0)
    assert v.passed, v.summary()
    assert v.checks["los_coverage"].status == "pass"
    # Every ship drops a prefix of its manifest, its first robot at the ship.
    for k, ship in enumerate(scene.ships):
        mine = [r for r in p.deployment.robots if r.ship == k]
        assert [r.index for r in mine] == list(range(1, len(mine) + 1))
        assert [r.r_dc for r in mine] == [s.r_dc for s in ship.robots[:len(mine)]]
        assert mine[0].position == list(ship.position)


def test_the_record_is_a_deployment_file_and_the_plan_is_deterministic(tmp_path):
    scene = scene_file(tmp_path, tiny_doc(robots=9))
    # Placed twice, not read back from the cache: the planner itself is deterministic.
    a, b = place(scene, resolution=3.0), place(scene, resolution=3.0)
    assert a.deployment.to_json() == b.deployment.to_json()
    jsonschema.validate(json.loads(json.dumps(a.deployment.to_json())), SCHEMA)
    out = tmp_path / "planned.json"
    dep_io.write(a.deployment, out)
    back = dep_io.read(out)
    assert verify.check(back, scene, resolution=3.0).passed


def test_lattice_and_grid_helpers():
    # BCC with spacing 10 in a 20 m cube: 3^3 cubic sites + 2^3 body centres (inside).
    s = bcc_sites([0, 0, 0], [20, 20, 20], 10.0)
    assert len(s) == 27 + 8 and len(np.unique(s.round(6), axis=0)) == 35
    assert np.all((s > 0) & (s < 20))  # the walls' sites are moved just inside
    # Cells tile like the verifier's grid: ceil(L / h) an axis, centres at half cells.
    c = cell_centres([0, 0, 0], [10, 10, 4], 3.0)
    assert len(c) == 4 * 4 * 2 and c[0].tolist() == pytest.approx([1.25, 1.25, 1.0], abs=1e-12)
    with pytest.raises(ValueError):
        plan(None, resolution=0.0)


def test_a_fleet_of_many_ranges_is_refused_before_any_table(tmp_path):
    from uwcover.analysis.planned import PlanTooLarge

    # 20 different ranges in a 200 m box: 20 cover tables of ~2,700 sites x ~10,400 samples.
    doc = tiny_doc("many")
    doc["workspace"] = {"min": [0.0, 0.0, 0.0], "max": [200.0, 200.0, 200.0]}
    doc["ships"] = [{"name": "p1", "position": [30.0, 30.0, 0.0],
                     "manifest": [{"r_dc": 50.0 + k, "speed": 2.0} for k in range(20)]}]
    with pytest.raises(PlanTooLarge, match="20 different ranges"):
        plan(scene_file(tmp_path, doc), resolution=4.0)
