"""Limits that bound the work, checked before it starts: the scene file's bytes, values and
dotted keys (so the largest allowed scene parses in about 2 s), the obstacle count, the steps
a whole run may take, files named inside a file that are FIFOs, devices or directories
(refused by stat, never opened), and a .npy header that claims more cells than allowed
(refused from the header, before anything is allocated)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tests.scene_files import expect_error, tiny_doc, to_toml, write
from uwcover.errors import InputError
from uwcover.scene import load_scene, parse_scene
from uwcover.scene.load import (MAX_KEY_PARTS, MAX_OBSTACLES, MAX_RUN_STEPS, MAX_SCENE_BYTES,
                                MAX_SCENE_VALUES)

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))


def refused(path: Path, key: str, words: str) -> InputError:
    with pytest.raises(InputError) as info:
        load_scene(path)
    err = info.value
    assert (err.path, err.key) == (str(path), key), str(err)
    assert words in err.problem, str(err)
    assert "\n" not in str(err)
    return err


def test_the_limits_are_the_documented_ones():
    assert (MAX_SCENE_BYTES, MAX_SCENE_VALUES, MAX_KEY_PARTS) == (2 * 2**20, 250_000, 16)
    assert (MAX_OBSTACLES, MAX_RUN_STEPS) == (1_000, 20_000_000)


def test_a_scene_over_the_byte_limit_is_refused_unread(tmp_path):
    p = write(tmp_path, "# " + "x" * MAX_SCENE_BYTES + "\n")
    refused(p, "", "larger than the limit of 2 MB")


def test_a_key_of_millions_of_elements_is_refused_before_parsing(tmp_path, monkeypatch):
    # The case, scaled to fit the byte limit: one array of a million elements (a
    # million commas, one "=" and one "["). Counted, never parsed: the parser is not called.
    p = write(tmp_path, "x = [" + "0," * 1_000_000 + "]\n")

    def parse(text):
        raise AssertionError("the scene was parsed")

    monkeypatch.setattr(tomllib, "loads", parse)
    refused(p, "", "holds 1,000,002 values or more; the limit is 250,000")


def test_a_deep_dotted_key_is_refused_naming_its_line(tmp_path):
    p = write(tmp_path, 'name = "x"\n' + "a" + ".b" * MAX_KEY_PARTS + " = 1\n")
    refused(p, "line 2", "a dotted key of more than 16 parts")
    p = write(tmp_path, "[" + ".".join(["t"] * 40) + "]\n", name="header.toml")
    refused(p, "line 1", "a dotted key of more than 16 parts")
    # A long array of floats (dots, no key) is no dotted key.
    ok = tiny_doc(obstacles=[{"type": "sphere", "center": [30.5, 30.5, 40.5], "radius": 1.5}])
    assert load_scene(write(tmp_path, to_toml(ok), name="ok.toml")).obstacles


def test_the_largest_allowed_scene_of_the_slowest_kind_is_parsed_whole(tmp_path):
    # The slowest kind of content per value measured: table headers with 15-part keys, as
    # many as the limits allow. The limits admit it (it is parsed whole, then refused as an
    # unknown key, not by a limit); how long that takes is measured by bench/hostile.py
    # ("scene limits"), not here: timings belong in benchmarks.
    lines, n = [], 0
    while True:
        line = f"[a{n}" + ".b" * 14 + "]\n"
        if (n + 1) * (len(line) + 0) > MAX_SCENE_BYTES or (n + 1) * 15 > MAX_SCENE_VALUES:
            break
        lines.append(line)
        n += 1
    p = write(tmp_path, "".join(lines))
    refused(p, "a0", "unknown key")
    assert n > 16_000, n


def test_an_obstacle_count_over_the_limit_is_refused():
    spheres = [{"type": "sphere", "center": [30.0, 30.0, 40.0], "radius": 0.5}] * (MAX_OBSTACLES + 1)
    with pytest.raises(InputError, match=r"obstacles: 1,001 obstacles; the limit is 1,000"):
        parse_scene(tiny_doc(obstacles=spheres))
    assert len(parse_scene(tiny_doc(obstacles=spheres[:MAX_OBSTACLES])).obstacles) == 1_000


def test_steps_of_a_whole_run_are_bounded_before_it_starts():
    paper = load_scene(ROOT / "scenes" / "paper.toml")
    with pytest.raises(InputError) as info:
        paper.with_(dt=1e-4)  # 1.7e6 steps a crossing, 50 robots
    err = info.value
    assert err.key == "dt"
    assert "50 robots each crossing the workspace (346 m at 2 m/s) take 1.73e+06 steps" in err.problem
    assert "8.66e+07 in all, more than the limit of 20,000,000 a run: raise dt (to 0.00043 s" in err.problem
    assert paper.with_(dt=1e-3).dt == 1e-3  # 8.7e6 in all: allowed


@pytest.mark.parametrize("make, words", [
    (lambda p: p.mkdir(), "is a directory, not a regular file"),
    (lambda p: os.mkfifo(p), "is a FIFO (named pipe), not a regular file"),
    (None, "is a character device, not a regular file"),
    (lambda p: None, "file not found"),
])
def test_a_mesh_path_that_is_no_file_says_what_it_is(tmp_path, make, words):
    target = tmp_path / "rock.stl"
    if make is None:
        target = Path("/dev/null")
    else:
        make(target)
    doc = tiny_doc(obstacles=[{"type": "mesh", "file": str(target)}])
    err = expect_error(write(tmp_path, to_toml(doc)), "obstacles[0].file", words)
    assert str(target) in err.problem


def test_a_deployment_whose_scene_is_a_fifo_is_refused_without_blocking(tmp_path):
    (tmp_path / "tiny.toml").write_text(to_toml(tiny_doc()))
    out = tmp_path / "o"
    ok = subprocess.run([sys.executable, "-m", "uwcover", "run", str(tmp_path / "tiny.toml"), "--out",
                         str(out), "--resolution", "4", "--no-plot", "--no-record", "-q"],
                        capture_output=True, text=True, timeout=60, env=ENV)
    assert ok.returncode == 0, ok.stderr
    doc = json.loads((out / "deployment.json").read_text())
    fifo = tmp_path / "scene.fifo"
    os.mkfifo(fifo)
    doc["scene"] = str(fifo)
    dep = tmp_path / "dep.json"
    dep.write_text(json.dumps(doc))
    for argv in (["verify", str(dep), "--resolution", "4"], ["plot", str(dep), "-o", str(tmp_path / "f.png")]):
        res = subprocess.run([sys.executable, "-m", "uwcover", *argv], capture_output=True, text=True,
                             timeout=30, env=ENV)
        assert res.returncode == 2, res.stderr
        assert res.stderr.strip().endswith(f"{dep}: scene: {fifo} is a FIFO (named pipe), not a regular file")


def npy_header_only(path: Path, shape) -> None:
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": shape})


@pytest.mark.parametrize("suffix", [".npy", ".npz"])
def test_a_grid_header_claiming_100000_by_100000_is_refused_from_the_header(tmp_path, suffix):
    grid = tmp_path / f"seabed{suffix}"
    if suffix == ".npy":
        npy_header_only(grid, (100_000, 100_000))
    else:
        import zipfile

        with zipfile.ZipFile(grid, "w") as z, z.open("depth.npy", "w") as member:
            np.lib.format.write_array_header_1_0(
                member, {"descr": "<f8", "fortran_order": False, "shape": (100_000, 100_000)})
    doc = tiny_doc(obstacles=[{"type": "heightfield", "file": grid.name, "cell": [1.0, 1.0]}])
    err = expect_error(write(tmp_path, to_toml(doc)), "obstacles[0].file",
                       "100,000 x 100,000 array (10,000,000,000 cells, 74.5 GiB); the limit is "
                       "50,000,000 cells")
    # The file is its header alone: the header decided, no data was read or allocated.
    assert grid.stat().st_size < 1000 and "\n" not in str(err)
