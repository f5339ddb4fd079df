"""Verdict files validate against the published JSON Schema, failing and passing alike."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

import uwcover_verify as verify
from uwcover.sim.engine import run
from uwcover.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = json.loads((ROOT / "uwcover_verify/schemas/verdict-1.schema.json").read_text())


@pytest.fixture(scope="module")
def paper_verdict():
    scene = load_scene(ROOT / "scenes/paper.toml")
    return verify.check(run(scene), scene, resolution=4.0).to_json()


def test_a_real_verdict_validates(paper_verdict):
    jsonschema.validate(json.loads(json.dumps(paper_verdict)), SCHEMA)


def test_the_schema_rejects_a_bad_status_and_a_missing_check(paper_verdict):
    bad = json.loads(json.dumps(paper_verdict))
    bad["checks"]["coverage"]["status"] = "ok"
    with pytest.raises(jsonschema.ValidationError, match="'ok'"):
        jsonschema.validate(bad, SCHEMA)
    bad = json.loads(json.dumps(paper_verdict))
    del bad["checks"]["downlink"]
    with pytest.raises(jsonschema.ValidationError, match="downlink"):
        jsonschema.validate(bad, SCHEMA)


def test_a_verdict_without_line_of_sight_validates_and_a_run_check_still_needs_its_figures():
    """``los=False`` leaves ``los_coverage`` not applicable with no figures: valid. A check
    that ran must carry its hole figures."""
    scene = load_scene(ROOT / "scenes/paper-open.toml")
    verdict = verify.check(run(scene), scene, resolution=8.0, los=False).to_json()
    assert verdict["checks"]["los_coverage"]["status"] == "not_applicable"
    jsonschema.validate(json.loads(json.dumps(verdict)), SCHEMA)
    bad = json.loads(json.dumps(verdict))
    bad["checks"]["coverage"]["figures"].pop("hole_volume_m3")
    with pytest.raises(jsonschema.ValidationError, match="hole_volume_m3"):
        jsonschema.validate(bad, SCHEMA)
