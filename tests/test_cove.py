"""scenes/cove.toml: a seabed given as an open Z-up COLLADA sheet (meshes/cove.dae) closed with
close = "below". The file is what its script makes, it lands right side up, and the default
run verifies."""
from __future__ import annotations

import runpy

import numpy as np
import pytest

from tests.conftest import SCENES
from uwcover import pipeline
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.geometry.world import solids_contain
from uwcover.scene import load_scene

pytest.importorskip("collada")  # COLLADA: the site extra

COVE = SCENES / "cove.toml"
SHEET = SCENES / "meshes" / "cove.dae"


def test_the_sheet_is_what_its_script_makes():
    ns = runpy.run_path(str(SCENES / "meshes" / "make_sheet.py"))
    assert ns["collada"](*ns["grid"]()) == SHEET.read_text(encoding="utf-8")
    assert SHEET.stat().st_size < 100_000
    assert "<up_axis>Z_UP</up_axis>" in SHEET.read_text(encoding="utf-8")


def test_the_sheet_lands_right_side_up():
    scene = load_scene(COVE)
    (sheet,) = scene.obstacles
    assert (sheet.close, sheet.pitch, sheet.up_axis) == ("below", 2.5, None)  # the file says Z_UP
    mesh = obstacle_meshes(scene)[0]
    assert mesh.is_watertight and mesh.is_winding_consistent
    ns = runpy.run_path(str(SCENES / "meshes" / "make_sheet.py"))
    # Scene (x, y) is file (x - 100, y - 75). The depth field, ripples aside (0.3 m), at the
    # plain's west edge, in the ridge's crest and in the bay, and just above / below it.
    for x, y in [(10.0, 40.0), (135.0, 75.0), (50.0, 145.0), (180.0, 20.0)]:
        d = float(ns["depth"](np.array(x - 100.0), np.array(y - 75.0)))
        got = solids_contain(scene, [[x, y, d - 1.0], [x, y, d + 1.0]]).tolist()
        assert got == [False, True], (x, y, d)
    # The ridge stands up from the plain: its crest (file x = 32.5 m at y = 0) is more than
    # 10 m shallower than the plain east of it.
    assert ns["depth"](np.array(32.5), np.array(0.0)) < ns["depth"](np.array(70.0), np.array(0.0)) - 10


def test_default_run_verifies():
    # What `uwcover run scenes/cove.toml` does: deploy, verify at 1 m voxels, repair.
    scene = pipeline.load(COVE)
    result = pipeline.deploy(scene)
    assert result.passed, result.verdict.failed_checks
    placed = sum(r.status == "placed" for r in result.deployment.robots)
    assert 15 <= placed <= 30, placed  # 21 (scenes/README.md), of the 40 the ships carry
    los = result.verdict.checks["los_coverage"].figures
    assert los["reachable_hole_volume_m3"] == 0
