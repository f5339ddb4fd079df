"""uwcover/deployment.py: the robots' ``estimates`` by localization method, written, read back,
validated by the reader and the JSON Schema alike; files without them stay valid."""
from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from uwcover.deployment import ESTIMATE_METHODS, Deployment, RobotRecord, from_json, read, write
from uwcover.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
VALIDATOR = jsonschema.Draft202012Validator(
    json.loads((ROOT / "uwcover" / "schemas" / "deployment-1.schema.json").read_text()))


def _doc(estimates) -> dict:
    return {"schema": "uwcover.deployment/1",
            "robots": [{"id": 0, "r_dc": 10.0, "position": [1.0, 2.0, 3.0], "estimates": estimates}]}


def test_engine_writes_all_three_and_they_read_back(tmp_path, paper_run):
    dep, _ = paper_run
    placed = dep.placed()
    assert placed and all(set(r.estimates) == set(ESTIMATE_METHODS) for r in placed)
    for r in placed:
        assert r.estimates["chain"] == r.estimate  # the chain is what the engine navigates with
        if r.host is None:  # a first robot: literally the ship's GPS, and the fit's anchor
            ship = dep.ships[r.ship].position
            assert r.estimates["literal"] == ship and r.estimates["cooperative"] == ship
    assert all(r.estimates is None for r in dep.robots if r.status == "in_ship")
    path = tmp_path / "dep.json"
    write(dep, path)
    data = json.loads(path.read_text())
    assert VALIDATOR.is_valid(data)
    back = read(path)
    assert [r.estimates for r in back.robots] == [r.estimates for r in dep.robots]
    for method in ESTIMATE_METHODS:
        np.testing.assert_array_equal(back.estimates(method), dep.estimates(method))
    np.testing.assert_array_equal(back.estimates(), back.estimates("chain"))


def test_files_without_estimates_stay_valid():
    doc = _doc(None)
    del doc["robots"][0]["estimates"]
    assert VALIDATOR.is_valid(doc)
    dep = from_json(doc)
    assert dep.robots[0].estimates is None
    assert np.isnan(dep.estimates("cooperative")).all()


def test_some_methods_only_read_back_in_the_known_order():
    dep = from_json(_doc({"cooperative": [1, 2, 3.5], "literal": [0, 0, 0]}))
    assert list(dep.robots[0].estimates) == ["literal", "cooperative"]
    assert dep.estimates("cooperative").tolist() == [[1.0, 2.0, 3.5]]
    assert np.isnan(dep.estimates("chain")).all()


@pytest.mark.parametrize("estimates, key, problem", [
    ({"chain": [1, 2]}, "robots[0].estimates.chain", "must be [x, y, z]"),
    ({"chain": [1, 2, 3, 4]}, "robots[0].estimates.chain", "must be [x, y, z]"),
    ({"chain": [1, math.nan, 3]}, "robots[0].estimates.chain[1]", "must be finite"),
    ({"chain": [1, 2, math.inf]}, "robots[0].estimates.chain[2]", "must be finite"),
    ({"chain": [1, "2", 3]}, "robots[0].estimates.chain[1]", "must be a number"),
    ({"chain": None}, "robots[0].estimates.chain", "missing (required)"),
    ({"kalman": [1, 2, 3]}, "robots[0].estimates.kalman", "unknown localization method"),
    ([[1, 2, 3]], "robots[0].estimates", "must be an object"),
    ({"chain": [1, 2, 3e8]}, "robots[0].estimates.chain[2]", "beyond the limit"),
])
def test_bad_estimates_are_refused_in_one_line_by_reader_and_schema(tmp_path, estimates, key, problem):
    path = tmp_path / "bad.json"
    # NaN and infinity are not JSON; Python's reader accepts them, so the reader must refuse.
    path.write_text(json.dumps(_doc(estimates)))
    with pytest.raises(InputError) as err:
        read(path)
    assert err.value.key == key and problem in err.value.problem
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"{path}: {key}: ")
    if all(math.isfinite(v) for vs in (estimates.values() if isinstance(estimates, dict) else [])
           if isinstance(vs, list) for v in vs if isinstance(v, (int, float))):
        assert not VALIDATOR.is_valid(_doc(estimates))


def test_written_record_keeps_bytes_for_the_same_estimates(tmp_path):
    rec = RobotRecord(id=0, r_dc=10.0, position=[1.0, 2.0, 3.0], estimate=[1.0, 2.0, 3.25],
                      estimates={"literal": [1.0, 2.0, 4.0], "chain": [1.0, 2.0, 3.25],
                                 "cooperative": [1.0, 2.0, 3.0]})
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    write(Deployment(robots=[rec]), a)
    write(read(a), b)
    assert a.read_bytes() == b.read_bytes()
    assert '"cooperative": [1.0, 2.0, 3.0]' in a.read_text()


def test_engine_cooperative_is_exact_without_usbl_noise():
    """Noise-free fixes (placement noise kept): the fit over them gives every true position."""
    from tests.conftest import small_scene
    from uwcover.sim.engine import run

    dep = run(small_scene(noise={"bearing_sigma_deg": 0.0, "range_sigma": 0.0, "depth_sigma": 0.0}))
    assert len(dep.placed()) > 10
    np.testing.assert_allclose(dep.estimates("cooperative"), dep.positions(), rtol=0, atol=1e-9)
    # literal is off by the placement noise the fixes see through.
    assert np.nanmax(np.linalg.norm(dep.estimates("literal") - dep.positions(), axis=1)) > 0.5



def test_engine_passes_the_elevation_readings_to_the_fit():
    """Exact bearing, depth and elevation fix each relative position whatever the range says:
    with 5 m of range noise the fit still lands on the true positions, which it can only do
    if the engine recorded every elevation reading and handed it over."""
    from tests.conftest import small_scene
    from uwcover.sim.engine import run

    noise = {"bearing_sigma_deg": 0.0, "range_sigma": 5.0, "depth_sigma": 0.0, "elevation_sigma_deg": 0.0}
    dep = run(small_scene(noise=noise))
    assert len(dep.placed()) > 10
    np.testing.assert_allclose(dep.estimates("cooperative"), dep.positions(), rtol=0, atol=1e-6)
    # the chain, which has no use for the elevation, is off by the range noise
    assert np.nanmax(np.linalg.norm(dep.estimates("chain") - dep.positions(), axis=1)) > 1.0
