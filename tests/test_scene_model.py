"""uwcover/scene/model.py: what good input loads to, field by field (manifests, the paper's rule, defaults)."""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

import pytest

from tests.scene_files import base_doc, write
from uwcover.scene import (
    Delays,
    Faults,
    Noise,
    Policy,
    RobotSpec,
    Scene,
    Sensing,
    Ship,
    Workspace,
    load_scene,
    paper_robot,
)


@pytest.mark.parametrize("count,size", [(5, 2), (1, 2), (7, 3), (4, 1)])
def test_manifest_cycles(tmp_path, count, size):
    specs = [{"r_dc": 10.0 + j, "speed": 1.0 + j} for j in range(size)]
    doc = base_doc()
    doc["ships"][1]["manifest"] = specs
    doc["ships"][1]["robots"] = count
    ship = load_scene(write(tmp_path, doc)).ships[1]
    assert ship.robots == tuple(RobotSpec(10.0 + i % size, 1.0 + i % size) for i in range(count))


def test_manifest_without_count_carries_each_robot_once(tmp_path):
    ship = load_scene(write(tmp_path, base_doc())).ships[1]
    assert ship.robots == (RobotSpec(60.0, 2.0), RobotSpec(70.0, 1.0))


def test_five_robots_from_two_robot_manifest(tmp_path):
    doc = base_doc()
    doc["ships"][1]["robots"] = 5
    a, b = RobotSpec(60.0, 2.0), RobotSpec(70.0, 1.0)
    assert load_scene(write(tmp_path, doc)).ships[1].robots == (a, b, a, b, a)


PAPER = {0: (100.0, 5.0), 1: (50.0, 3.0), 2: (75.0, 2.0)}  # Section 4: i mod 3 -> r_dc, U


@pytest.mark.parametrize("count", [1, 2, 3, 7, 25])
def test_paper_rule(tmp_path, count):
    doc = base_doc()
    doc["ships"][0]["robots"] = count
    ship = load_scene(write(tmp_path, doc)).ships[0]
    assert len(ship.robots) == count
    for i, spec in enumerate(ship.robots, start=1):  # the paper numbers robots from 1
        assert (spec.r_dc, spec.speed) == PAPER[i % 3], i
        assert spec == paper_robot(i)


def test_paper_rule_is_default_manifest(tmp_path):
    doc = base_doc()
    del doc["ships"][0]["manifest"]
    assert load_scene(write(tmp_path, doc)).ships[0].robots[:3] == (
        RobotSpec(50.0, 3.0), RobotSpec(75.0, 2.0), RobotSpec(100.0, 5.0))


@pytest.mark.parametrize("r_d,r_c", [(40.0, 60.0), (70.0, 30.0), (55.5, 55.5), (1e-3, 1e3)])
def test_r_dc_is_min_of_r_d_and_r_c(tmp_path, r_d, r_c):
    doc = base_doc()
    doc["ships"][1]["manifest"] = [{"r_d": r_d, "r_c": r_c, "speed": 1.0}]
    doc["policy"]["margin"] = 0.0
    assert load_scene(write(tmp_path, doc)).ships[1].robots[0].r_dc == min(r_d, r_c)  # eq. 1


@pytest.mark.parametrize("sigma,margin,expected", [
    (1.0, None, 3.0), (2.5, None, 7.5), (0.0, None, 0.0), (2.0, 1.5, 1.5), (2.0, 0.0, 0.0),
    (None, None, 3.0), (None, 10.0, 10.0),
])
def test_margin_default_is_three_sigma(tmp_path, sigma, margin, expected):
    doc = base_doc()
    doc["noise"] = {} if sigma is None else {"placement_sigma": sigma}
    doc["policy"] = {} if margin is None else {"margin": margin}
    scene = load_scene(write(tmp_path, doc))
    assert scene.policy.margin == expected
    assert scene.noise.placement_sigma == (1.0 if sigma is None else sigma)


def test_defaults(tmp_path):
    doc = {"workspace": base_doc()["workspace"], "ships": [{"position": [1.0, 2.0, 0.0], "robots": 2}]}
    path = write(tmp_path, doc, name="bare.toml")
    scene = load_scene(path)
    assert scene == Scene(
        name="bare", path=path, sha256=hashlib.sha256(path.read_bytes()).hexdigest(), seed=0,
        dt=1.0, time_limit_s=1.0e6, workspace=Workspace((0.0, 0.0, 0.0), (200.0, 200.0, 200.0)),
        ships=(Ship("p1", (1.0, 2.0, 0.0), (paper_robot(1), paper_robot(2))),),
        obstacles=(), sensing=Sensing("rotation", 36, 1296), noise=Noise(1.0, 0.1, 0.1, 0.05),
        policy=Policy("first", 3.0), delays=Delays(0.0, 0.0, 30.0), faults=Faults(0, (), True))


def test_cylinder_axis_is_normalised(tmp_path):
    doc = base_doc()
    doc["obstacles"][2]["axis"] = [0.0, 3.0, 4.0]
    assert load_scene(write(tmp_path, doc)).obstacles[2].axis == (0.0, 0.6, 0.8)


def test_sha256_is_of_the_file_bytes(tmp_path):
    path = write(tmp_path, base_doc())
    assert load_scene(path).sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


# --------------------------------------------------------------------------- the documentation


def test_readme_example_loads_as_documented(tmp_path):
    text = (Path(__file__).resolve().parents[1] / "scenes" / "README.md").read_text()
    example = text.split("## A complete example", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    scene = load_scene(write(tmp_path, example, name="example.toml"))
    p1, p2 = scene.ships
    assert [s.r_dc for s in p1.robots[:3]] == [50.0, 75.0, 100.0]
    a, b = RobotSpec(60.0, 2.0), RobotSpec(70.0, 1.5)
    assert p2.robots == (a, b, a, b, a)
    assert scene.policy.margin == 3.0
    assert [o.kind for o in scene.obstacles] == ["sphere", "box", "cylinder"]
    norm = math.hypot(0.3, 1.0)
    assert scene.obstacles[2].axis == (0.3 / norm, 0.0, 1.0 / norm)
    assert (scene.faults.break_count, scene.sensing.steps, scene.seed) == (2, 36, 3)
