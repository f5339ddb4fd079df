"""One rule for every verdict: every entry point refuses the same coarse input (20 m voxels for
a fleet whose smallest r_dc is 40 m, so at most 10 m voxels judge it) with the same words, and
a sweep row on coarse voxels is never ``passed``."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

import uwcover
import uwcover_verify as verify
from tests.scene_files import tiny_doc, to_toml
from uwcover import deployment as dio
from uwcover.cli import main as uwcover_main
from uwcover.sweep.task import run_task
from uwcover_verify.cli import main as verify_main
from uwcover_verify.resolution import COARSE_FRACTION, CoarseResolution, coarse_problem

R_DC = 40.0      # [m] every robot of the fleet
COARSE = 20.0    # [m] > COARSE_FRACTION * R_DC = 10 m
#: The words every entry point says, whatever it calls the setting.
WORDS = (f"{COARSE:g} m voxels are coarser than a quarter of the smallest r_dc ({R_DC:g} m): "
         "holes smaller than a voxel would go unseen")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 60 m cube with a fleet of 40 m robots, and the engine's deployment of it."""
    from uwcover.pipeline import load
    from uwcover.sim.engine import run

    folder = tmp_path_factory.mktemp("coarse")
    doc = tiny_doc("coarse")
    doc["ships"][0]["manifest"] = [{"r_dc": R_DC, "speed": 1.0}]
    scene_path = folder / "scene.toml"
    scene_path.write_text(to_toml(doc))
    scene = load(scene_path)
    dep = run(scene)
    dep_path = folder / "deployment.json"
    dio.write(dep, dep_path)
    assert {r.r_dc for r in dep.placed()} == {R_DC} and len(dep.placed()) >= 2
    return folder, scene_path, scene, dio.read(dep_path), dep_path


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_the_rule_and_its_words():
    assert COARSE > COARSE_FRACTION * R_DC
    assert coarse_problem(COARSE_FRACTION * R_DC, [R_DC]) is None     # exactly a quarter: fine
    assert coarse_problem(COARSE, [R_DC, 2 * R_DC]).startswith(WORDS)  # the smallest decides
    assert coarse_problem(COARSE, []) is None                          # no robot, nothing to judge


def test_every_entry_point_refuses_the_same_coarse_input(files, tmp_path, capsys):
    folder, scene_path, scene, dep, dep_path = files
    said: dict[str, str] = {}

    # The command lines: exit 2, one line.
    assert verify_main([str(dep_path), "--resolution", str(COARSE), "--quiet"]) == 2
    said["verify"] = one_line(capsys.readouterr().err)
    out = tmp_path / "run"
    assert uwcover_main(["run", str(scene_path), "--out", str(out), "--resolution", str(COARSE),
                         "--no-plot", "-q"]) == 2
    said["run"] = one_line(capsys.readouterr().err)
    assert not out.exists()
    sweep = tmp_path / "s.sweep.toml"
    sweep.write_text(f'scenes = ["{scene_path}"]\n[axes]\nseed = {{count = 2}}\nresolution = {COARSE}\n')
    rows = tmp_path / "rows.parquet"
    assert uwcover_main(["sweep", str(sweep), "--out", str(rows)]) == 2
    said["sweep"] = one_line(capsys.readouterr().err)
    assert not rows.exists()
    assert uwcover_main(["estimate", str(scene_path), "--seeds", "1", "--resolution", str(COARSE)]) == 2
    said["estimate"] = one_line(capsys.readouterr().err)
    assert capsys.readouterr().out == ""   # refused before any run: no table

    # The Python API and the pytest plugin's helper: a ValueError (InputError) with the words.
    calls = {
        "verify.check": lambda: verify.check(dep, scene, resolution=COARSE),
        "uwcover.verify": lambda: uwcover.verify(dep, scene, resolution=COARSE),
        "uwcover.deploy": lambda: uwcover.deploy(scene, resolution=COARSE),
        "assert_no_holes": lambda: verify.assert_no_holes(dep, scene, resolution=COARSE),
        "seed_tasks (stats, estimate)": lambda: __import__("uwcover.sweep.studies", fromlist=["x"]).seed_tasks(
            scene, 2, (None,), verify=True, resolution=COARSE),
    }
    for name, call in calls.items():
        with pytest.raises(CoarseResolution) as info:
            call()
        assert isinstance(info.value, ValueError)
        said[name] = str(info.value)

    for name, line in said.items():
        assert WORDS in line, f"{name}: {line}"
    # Each names the setting as its caller spells it.
    assert said["verify"].endswith("Use --resolution 10 or less, or --coarse to accept an inconclusive verdict")
    assert said["run"].endswith("Use --resolution 10 or less, or --coarse to accept an inconclusive verdict")
    assert f"{sweep}: axes.resolution: " in said["sweep"] and "Use resolution = 10 or less" in said["sweep"]
    assert said["estimate"].endswith("Use --resolution 10 or less")
    assert said["assert_no_holes"].endswith("Use resolution 10 or less")


def test_the_escape_hatches_still_give_an_inconclusive_verdict(files, capsys):
    _, _, _, _, dep_path = files
    assert verify_main([str(dep_path), "--resolution", str(COARSE), "--coarse"]) in (0, 1)
    assert "the verdict is inconclusive" in capsys.readouterr().out


def test_a_task_on_coarse_voxels_is_an_error_row_never_passed(files):
    """However a task was built (not through a sweep file), its row cannot pass on coarse voxels."""
    _, scene_path, scene, _, _ = files
    task = {"label": scene_path.name, "scene_file": str(scene_path), "scene_sha256": scene.sha256,
            "seed": 1, "verify": True, "resolution": COARSE}
    row = run_task(task)
    assert row["passed"] is None and row["status"] is None     # no engine run, no verdict
    assert row["error"].startswith("CoarseResolution: ") and WORDS in row["error"]
    fine = run_task(dict(task, resolution=COARSE_FRACTION * R_DC))
    assert fine["error"] is None and fine["passed"] in (True, False)


def test_a_sweep_refuses_the_default_resolution_when_the_fleet_is_small(tmp_path):
    """Without a resolution axis the tasks verify at 1 m: a fleet of 2 m robots needs 0.5 m."""
    from uwcover.sweep.spec import load_sweep

    doc = tiny_doc("small")
    doc["ships"][0]["manifest"] = [{"r_dc": 2.0, "speed": 1.0}]
    doc["policy"] = {"margin": 1.0}   # the default margin (3 m) is refused beside 2 m robots
    (tmp_path / "small.toml").write_text(to_toml(doc))
    sweep = tmp_path / "s.sweep.toml"
    sweep.write_text('scenes = ["small.toml"]\n[axes]\nseed = [1, 2]\n')
    with pytest.raises(CoarseResolution) as info:
        load_sweep(sweep)
    assert info.value.key == "axes"
    assert "the default resolution, 1 m voxels are coarser than a quarter of the smallest r_dc (2 m)" \
        in info.value.problem and "(scene small)" in info.value.problem
    sweep.write_text('scenes = ["small.toml"]\n[axes]\nseed = [1, 2]\nverify = false\n')
    assert len(load_sweep(sweep).tasks) == 2          # nothing verified, nothing to refuse
    sweep.write_text('scenes = ["small.toml"]\n[axes]\nseed = [1, 2]\nresolution = [0.5, 1.0]\n')
    with pytest.raises(CoarseResolution) as info:
        load_sweep(sweep)
    assert info.value.key == "axes.resolution[1]"


def test_stats_gives_no_verdict_to_pass(files, tmp_path):
    """``uwcover stats`` runs the engine alone: its rows carry no verdict, so no coarse PASS."""
    import pyarrow.parquet as pq

    _, scene_path, _, _, _ = files
    js, rows = tmp_path / "stats.json", tmp_path / "rows.parquet"
    assert uwcover_main(["stats", str(scene_path), "--seeds", "1", "--json", str(js), "--out", str(rows)]) == 0
    table = pq.read_table(rows)
    assert table.column("verify").to_pylist() == [False] and table.column("passed").to_pylist() == [None]
    assert "passed" not in json.loads(js.read_text())["policies"][0]
