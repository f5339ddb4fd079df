"""The real-site scenes (harbour, wreck, cave, kelp, shallow): each loads, deploys and verifies
at a coarse verifier resolution, and shows what it was made to show."""
from __future__ import annotations

import pytest

from tests.conftest import SCENES
from uwcover import pipeline


def _run(name: str, resolution: float):
    scene = pipeline.load(SCENES / f"{name}.toml")
    return scene, pipeline.deploy(scene, resolution=resolution)


def test_harbour_pilings():
    scene, result = _run("harbour", 4.0)
    assert [o.kind for o in scene.obstacles].count("cylinder") == 22
    assert result.passed, result.verdict.failed_checks


def test_wreck_open_hull_as_a_shell():
    scene, result = _run("wreck", 4.0)
    hull = scene.obstacles[1]
    assert (hull.close, hull.thickness) == ("surface", 0.5)
    assert result.passed, result.verdict.failed_checks


def test_cave_pocket_is_an_unreachable_hole_not_a_failure():
    _, result = _run("cave", 2.0)
    checks = result.verdict.checks
    assert result.passed, result.verdict.failed_checks
    assert checks["coverage"].status == "pass"
    assert checks["reachability"].figures["unreachable_pockets"] == 1
    # 12 x 12 x 8 m = 1152 m^3, as whole 2 m voxels
    assert checks["reachability"].figures["unreachable_volume_m3"] == pytest.approx(1152.0, rel=0.25)
    # Sonar ranges reach through the rock, so geometric coverage includes the pocket; the
    # line-of-sight coverage finds it as a hole, unreachable, and does not fail on it.
    los = checks["los_coverage"].figures
    assert checks["los_coverage"].status == "pass"
    assert los["unreachable_hole_volume_m3"] > 0 and los["reachable_hole_volume_m3"] == 0


def test_kelp_forest():
    scene, result = _run("kelp", 4.0)
    assert [o.kind for o in scene.obstacles].count("cylinder") == 300
    # What it is (seed 4): the default run verifies after its repair rounds.
    assert result.passed, result.verdict.failed_checks
    assert len(result.rounds) >= 1


def test_shallow_site_wall_and_floor_holes_closed():
    # 2 m voxels: the water is 1 to 6 m deep, and 4 m voxels leave no free voxel at the drop point.
    _, result = _run("shallow", 2.0)
    assert result.passed, result.verdict.failed_checks
    cov = result.verdict.checks["coverage"].figures
    assert cov["hole_volume_m3"] == 0 and cov["covered_fraction"] == 1.0
