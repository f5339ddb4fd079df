"""The command line on real files: exit codes 0 / 1 / 2, CSV input, the scene hash, the JSON."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import vcases
from uwcover import deployment as dio
from uwcover.scene import load_scene
from uwcover_verify.cli import main

SCENE = """\
name = "lattice"
seed = 1

[workspace]
min = [0.0, 0.0, 0.0]
max = [60.0, 60.0, 60.0]

[[ships]]
name = "p1"
position = [30.0, 30.0, 0.0]
robots = 125
manifest = [{ r_dc = 16.0, speed = 2.0 }]

[[obstacles]]
type = "sphere"
center = [22.5, 22.5, 22.5]
radius = 6.0
"""


@pytest.fixture
def files(tmp_path: Path):
    """A scene file and a passing deployment file that names it (with its hash)."""
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(SCENE)
    scene = load_scene(scene_path)
    _, dep = vcases.lattice_case()
    dep.scene, dep.scene_sha256 = str(scene_path), scene.sha256
    dep_path = tmp_path / "run" / "deployment.json"
    dio.write(dep, dep_path)
    return scene_path, dep_path, dep


def run_cli(*argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_passing_deployment_exits_0_and_writes_the_verdict(files, tmp_path, capsys):
    _, dep_path, dep = files
    out_json = tmp_path / "verdict.json"
    code, out, err = run_cli(dep_path, "--resolution", "3", "--json", out_json, capsys=capsys)
    assert code == 0, out + err
    assert out.startswith("verify: PASS")
    assert err == ""                       # not a terminal: no progress lines
    data = json.loads(out_json.read_text())
    assert data["schema"] == "uwcover.verdict/1" and data["passed"] is True and data["failed"] == []
    assert set(data["checks"]) == {"coverage", "los_coverage", "reachability", "downlink", "uplink", "consistency",
                                   "symmetric", "localization", "safe_paths"}
    assert data["inputs"]["grid_shape"] == [20, 20, 20]
    assert data["inputs"]["robots_placed"] == len(dep.robots)
    assert data["checks"]["coverage"]["figures"]["hole_volume_m3"] == 0


def test_failing_deployment_exits_1_with_the_holes_in_the_json(files, tmp_path, capsys):
    scene_path, dep_path, dep = files
    dep = dio.read(dep_path)
    # Every robot of the far corner's 2 x 2 x 2 block of lattice points: a hole opens there.
    dep.robots = [r for r in dep.robots if min(r.position) < 45]
    bad_path = tmp_path / "bad.json"
    dio.write(dep, bad_path)
    out_json = tmp_path / "v.json"
    code, out, err = run_cli(bad_path, "--resolution", "2", "--no-los", "--json", out_json, capsys=capsys)
    assert code == 1
    assert "coverage      FAIL" in out
    data = json.loads(out_json.read_text())
    assert data["passed"] is False and "coverage" in data["failed"]
    assert data["checks"]["los_coverage"]["status"] == "not_applicable"
    hole = data["checks"]["coverage"]["where"][0]
    assert hole["bbox_max"] == [60, 60, 60] and hole["reachable"] and hole["fails"]
    assert all(c > 45 for c in hole["centroid"])
    # Same inputs, same bytes.
    again = tmp_path / "v2.json"
    assert main([str(bad_path), "--resolution", "2", "--no-los", "--json", str(again)]) == 1
    assert again.read_bytes().replace(b"v2.json", b"") == out_json.read_bytes().replace(b"v.json", b"")


def test_csv_deployment_needs_scene_and_then_runs(files, tmp_path, capsys):
    scene_path, _, dep = files
    csv = tmp_path / "robots.csv"
    csv.write_text("x,y,z,r_dc\n" + "".join(f"{r.position[0]},{r.position[1]},{r.position[2]},{r.r_dc}\n"
                                            for r in dep.robots))
    code, out, err = run_cli(csv, capsys=capsys)
    assert code == 2 and "--scene" in err and len(err.strip().splitlines()) == 1
    out_json = tmp_path / "v.json"
    code, out, err = run_cli(csv, "--scene", scene_path, "--resolution", "3", "--json", out_json, capsys=capsys)
    assert code == 0, out + err
    data = json.loads(out_json.read_text())
    assert data["checks"]["localization"]["status"] == "not_applicable"
    assert data["checks"]["downlink"]["figures"]["root_rule"].startswith("within own r_dc")
    # The robot at the ship and its five lattice neighbours 15 m away (the rock is far).
    near = [k for k, r in enumerate(dep.robots)
            if sum((a - b) ** 2 for a, b in zip(r.position, (30, 30, 0))) <= 16 ** 2]
    assert len(near) == 6
    assert data["checks"]["downlink"]["figures"]["roots"] == near


def test_scene_hash_mismatch_is_bad_input_unless_forced(files, capsys):
    scene_path, dep_path, _ = files
    scene_path.write_text(SCENE + "# edited after the run\n")
    code, out, err = run_cli(dep_path, "--resolution", "3", capsys=capsys)
    assert code == 2 and out == ""
    assert "scene_sha256" in err and "--force" in err and len(err.strip().splitlines()) == 1
    code, out, err = run_cli(dep_path, "--resolution", "3", "--force", capsys=capsys)
    assert code == 0 and "warning" in err and out.startswith("verify: PASS")


@pytest.mark.parametrize("spoil, key", [
    (lambda d: d.update(schema="uwcover.deployment/2"), "schema"),
    (lambda d: d["robots"][3].update(r_dc=-5.0), "robots[3].r_dc"),
    (lambda d: d["robots"][3].update(r_dc=float("nan")), "robots[3].r_dc"),
])
def test_bad_deployment_files_exit_2_naming_the_key(files, tmp_path, capsys, spoil, key):
    _, dep_path, _ = files
    data = json.loads(dep_path.read_text())
    spoil(data)
    bad = dep_path.parent / "bad.json"
    bad.write_text(json.dumps(data))     # json writes NaN as the bare token NaN
    code, out, err = run_cli(bad, capsys=capsys)
    assert code == 2 and out == ""
    assert err.startswith(f"verify: {bad}: {key}: ") and len(err.strip().splitlines()) == 1


def test_unreadable_and_missing_files_exit_2(files, tmp_path, capsys):
    _, dep_path, _ = files
    code, _, err = run_cli(tmp_path / "nope.json", capsys=capsys)
    assert code == 2 and "cannot read deployment file" in err
    (tmp_path / "junk.json").write_text("{not json")
    code, _, err = run_cli(tmp_path / "junk.json", capsys=capsys)
    assert code == 2 and "not valid JSON" in err
    code, _, err = run_cli(dep_path, "--scene", tmp_path / "none.toml", capsys=capsys)
    assert code == 2 and "cannot read scene file" in err


def test_bad_flags_exit_2(files, capsys):
    _, dep_path, _ = files
    for argv in (["--resolution", "0"], ["--resolution", "nan"], ["--hole-tolerance", "-1"],
                 ["--max-loc-error", "x"], ["--bogus"], ["--resolution", "0.001"]):
        code, out, err = run_cli(dep_path, *argv, capsys=capsys)
        assert code == 2, argv
        assert "Traceback" not in err
    assert "voxels" in err                # the last one: too fine a grid, said in one line


def test_thresholds_reach_the_checks(files, tmp_path, capsys):
    _, dep_path, _ = files
    out_json = tmp_path / "v.json"
    code, _, _ = run_cli(dep_path, "--resolution", "3", "--max-loc-error", "0.1", "--json", out_json,
                         capsys=capsys)
    assert code == 1
    data = json.loads(out_json.read_text())
    assert data["failed"] == ["localization"]
    assert data["checks"]["localization"]["figures"]["threshold_m"] == 0.1


def test_python_dash_m_verify(files, tmp_path):
    _, dep_path, _ = files
    rrd = tmp_path / "v.rrd"
    proc = subprocess.run([sys.executable, "-m", "verify", str(dep_path), "--resolution", "3",
                           "--rrd", str(rrd)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "verify: PASS" in proc.stdout and rrd.stat().st_size > 0
    proc = subprocess.run([sys.executable, "-m", "verify", str(tmp_path / "missing.json")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_progress_goes_to_a_terminal_stderr_only(files, capsys, monkeypatch):
    _, dep_path, _ = files
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code, out, err = run_cli(dep_path, "--resolution", "3", capsys=capsys)
    assert code == 0
    assert "verify: line of sight" in err and "verify: done" in err and "ETA" in err
    assert "verify: line of sight" not in out and "ETA" not in out
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code, out, err = run_cli(dep_path, "--resolution", "3", "--quiet", capsys=capsys)
    assert code == 0 and err == "" and out == ""


def test_slab_flags_bound_memory_and_keep_the_verdict(files, tmp_path, capsys):
    _, dep_path, _ = files
    dep = dio.read(dep_path)
    dep.robots = [r for r in dep.robots if min(r.position) < 45]  # a hole in the far corner
    path = tmp_path / "run" / "holed.json"
    dio.write(dep, path)
    verdicts = {}
    for name, argv in (("one", []), ("layers", ["--block-voxels", "1_200"]), ("memory", ["--max-memory", "1G"])):
        out_json = tmp_path / f"{name}.json"
        code, out, _ = run_cli(path, "--resolution", "3", "--json", out_json, *argv, capsys=capsys)
        assert code == 1
        verdicts[name] = out_json.read_bytes()
        if name == "layers":      # 20 x 20 x 20 voxels, 1200 a slab: 3 layers, 7 slabs
            assert "in 7 slabs" in out
    assert verdicts["one"] == verdicts["layers"] == verdicts["memory"]
    assert json.loads(verdicts["one"])["checks"]["coverage"]["figures"]["hole_components"] == 1
    for argv in (["--block-voxels", "0"], ["--block-voxels", "x"], ["--max-memory", "10M"],
                 ["--max-memory", "lots"], ["--block-voxels", "5", "--max-memory", "2G"]):
        code, _, err = run_cli(path, *argv, capsys=capsys)
        assert code == 2, argv
        assert "Traceback" not in err


def test_scene_flag_takes_a_bundled_name_as_uwcover_run_does(tmp_path, capsys):
    """``--scene paper-open`` is the bundled scene; an unknown name is one line, exit 2."""
    # Eight 100 m robots on the 2 x 2 x 2 grid of 100 m spacing cover the 200 m box.
    rows = "\n".join(f"{x},{y},{z},100" for x in (50, 150) for y in (50, 150) for z in (50, 150))
    csv = tmp_path / "grid.csv"
    csv.write_text("x,y,z,r_dc\n" + rows + "\n")
    out = tmp_path / "v.json"
    assert main([str(csv), "--scene", "paper-open", "--resolution", "8", "--coarse", "--json", str(out)]) in (0, 1)
    verdict = json.loads(out.read_text())
    assert verdict["checks"]["coverage"]["status"] == "pass"
    from uwcover import bundled

    assert verdict["inputs"]["scene_sha256"] == load_scene(bundled.resolve("paper-open")).sha256
    capsys.readouterr()
    assert main([str(csv), "--scene", "no-such-scene", "--resolution", "8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no bundled scene 'no-such-scene'" in err[0] and "paper-open" in err[0]
