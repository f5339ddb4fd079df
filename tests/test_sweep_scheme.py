"""uwcover.sweep: the ``scheme`` setting on a scene file written for the other scheme.

A rotation scene file gives ``steps``; a task (or sweep axis) asking for ``fibonacci`` must
run the Fibonacci set of its ``q``, not fail on the file's ``steps`` (the scene format refuses
a count that the scheme would ignore). The 120 m cube below drops 8 to 10 robots, and the
count depends on the direction set, so the right set is visible in the figures."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import SCENES
from tests.scene_files import tiny_doc, to_toml
from uwcover.errors import InputError
from uwcover.pipeline import deploy, load
from uwcover.sweep.spec import load_sweep
from uwcover.sweep.task import run_task, task_scene, with_settings


def cube(tmp_path: Path, name: str = "cube", sensing: dict | None = None) -> Path:
    doc = tiny_doc(name=name, robots=30)
    doc["workspace"] = {"min": [0.0, 0.0, 0.0], "max": [120.0, 120.0, 120.0]}
    if sensing is not None:
        doc["sensing"] = sensing
    path = tmp_path / f"{name}.toml"
    path.write_text(to_toml(doc))
    return path


def task(path: Path, **settings) -> dict:
    return {"label": path.name, "scene_file": str(path), "scene_sha256": load(path).sha256,
            "verify": False, **settings}


def test_fibonacci_task_on_a_rotation_file_runs_the_fibonacci_set(tmp_path):
    rotation_file = cube(tmp_path)  # sensing.steps = 12
    row = run_task(task(rotation_file, scheme="fibonacci", q=64))
    assert row["error"] is None
    assert (row["scheme"], row["q"]) == ("fibonacci", 64)
    # the same figures as a file written for Fibonacci with q = 64
    direct = deploy(load(cube(tmp_path, "fib", {"scheme": "fibonacci", "q": 64})), verify=False,
                    repair=False).deployment
    assert row["robots_dropped"] == sum(s.dropped for s in direct.ships) == 10
    assert row["mission_time_s"] == pytest.approx(direct.mission_time_s)
    # and not the rotation set's
    assert run_task(task(rotation_file))["robots_dropped"] == 8


def test_the_other_count_is_dropped_only_when_the_settings_do_not_give_it(tmp_path):
    rotation_file = cube(tmp_path)
    base = load(rotation_file)
    assert with_settings(base, {"scheme": "fibonacci"}).sensing.q == 1296  # the default q
    assert with_settings(base, {"scheme": "rotation"}).sensing.steps == 12  # kept: it applies
    with pytest.raises(InputError, match="sensing.steps: does not apply"):
        with_settings(base, {"scheme": "fibonacci", "q": 64, "steps": 12})
    fib_file = cube(tmp_path, "fib", {"scheme": "fibonacci", "q": 64})
    assert task_scene(task(fib_file, scheme="rotation", steps=18)).sensing.steps == 18


def test_a_sweep_file_may_vary_the_scheme_of_a_rotation_scene(tmp_path):
    (tmp_path / "paper-open.toml").write_bytes((SCENES / "paper-open.toml").read_bytes())
    path = tmp_path / "s.sweep.toml"
    path.write_text('scenes = ["paper-open.toml"]\n[axes]\nscheme = ["rotation", "fibonacci"]\n')
    sweep = load_sweep(path)
    assert [t["scheme"] for t in sweep.tasks] == ["rotation", "fibonacci"]
    assert task_scene(sweep.tasks[1]).sensing.scheme == "fibonacci"
