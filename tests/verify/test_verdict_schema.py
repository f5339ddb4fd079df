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
