"""Limits that bound the work, checked before it: robots in deployments and CSVs (the scene
format's 100,000), the bytes read of a deployment or CSV, the tasks of a sweep; and JSON a
reader must refuse (duplicate keys, 5000-digit integers, lone surrogates) with exit 2, one
line naming the file and the key, while a UTF-8 byte order mark is accepted."""
from __future__ import annotations

import json

import pytest

from tests.scene_files import tiny_doc, to_toml
from uwcover import deployment as dio
from uwcover.errors import InputError
from uwcover.scene.load import MAX_ROBOTS as SCENE_MAX_ROBOTS
from uwcover_verify.cli import main as verify_main

ROBOT = {"r_dc": 50.0, "position": [30.0, 30.0, 10.0]}


def doc(robots: int = 2, **extra) -> dict:
    return {"schema": dio.SCHEMA, "robots": [dict(ROBOT, id=k) for k in range(robots)], **extra}


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(to_toml(tiny_doc()))
    return path


@pytest.fixture
def built(monkeypatch):
    """How many RobotRecords the readers build."""
    made = [0]

    class Counting(dio.RobotRecord):
        def __init__(self, *a, **k):
            made[0] += 1
            super().__init__(*a, **k)

    monkeypatch.setattr(dio, "RobotRecord", Counting)
    return made


def refused(path, capsys, *extra) -> str:
    """``verify`` on ``path``: exit 2, one line naming the file; that line."""
    assert verify_main([str(path), "--resolution", "4", "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith(f"verify: {path}: "), err
    return err


def test_the_robot_limit_is_the_scene_formats():
    assert dio.MAX_ROBOTS == SCENE_MAX_ROBOTS == 100_000


def test_600050_robots_are_refused_while_parsing_before_any_robot_is_built(tmp_path, capsys, built, scene_file):
    path = tmp_path / "many.json"
    path.write_text(json.dumps(doc(600_050, scene=str(scene_file))))
    err = refused(path, capsys)
    assert "robots: more than 100,000 robots (parsing stopped at robot 100,001)" in err
    assert built[0] == 0   # no robot record was built (how long it takes: bench/hostile_verdicts.py)
    # One robot under the limit reads (the limit is the count, not a guess).
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps(doc(3)))
    assert len(dio.read(ok).robots) == 3 and built[0] == 3   # the counter counts


def test_robots_without_r_dc_are_counted_too(tmp_path, built):
    path = tmp_path / "no_rdc.json"
    path.write_text(json.dumps({"schema": dio.SCHEMA, "robots": [{}] * (SCENE_MAX_ROBOTS + 1)}))
    with pytest.raises(InputError) as info:
        dio.read(path)
    assert info.value.key == "robots" and "100,001 robots; the limit is 100,000" in info.value.problem
    assert built[0] == 0


def test_a_200000_row_csv_is_refused_before_any_row_is_parsed(tmp_path, capsys, built, scene_file):
    path = tmp_path / "robots.csv"
    path.write_text("x,y,z,r_dc\n" + "30,30,10,50\n" * 200_000)
    err = refused(path, capsys, "--scene", str(scene_file))
    assert "200,001 lines of robots; the limit is 100,000 robots" in err
    assert built[0] == 0
    # Without a header, 100,001 rows are one too many as well.
    path.write_text("30,30,10,50\n" * (SCENE_MAX_ROBOTS + 1))
    with pytest.raises(InputError, match=r"more than 100,000 robots"):
        dio.read_robots_csv(path)


@pytest.mark.parametrize("reader, limit", [(dio.read, "MAX_FILE_BYTES"), (dio.read_robots_csv, "MAX_CSV_BYTES")])
def test_reading_stops_one_byte_past_the_limit(monkeypatch, reader, limit):
    """/dev/urandom never ends: the call returns only because reading stops at limit + 1."""
    monkeypatch.setattr(dio, limit, 2**20)
    with pytest.raises(InputError) as info:
        reader("/dev/urandom")
    assert info.value.path == "/dev/urandom"
    assert "larger than the limit of 1 MB" in info.value.problem
    assert "reading stopped at 1,048,577 bytes" in info.value.problem


def test_the_stated_byte_limits():
    assert dio.MAX_FILE_BYTES == 256 * 2**20 and dio.MAX_CSV_BYTES == 64 * 2**20


@pytest.mark.parametrize("text, key, words", [
    ('{"schema": "uwcover.deployment/1", "robots": [{"id": 0, "r_dc": 50.0, "r_dc": 5.0, '
     '"position": [1, 1, 1]}]}', "r_dc", "given twice in one object"),
    ('{"schema": "uwcover.deployment/1", "schema": "uwcover.deployment/1", "robots": []}', "schema",
     "given twice"),
    ('{"schema": "uwcover.deployment/1", "robots": [{"r_dc": ' + "7" * 5000 + ', "position": [1, 1, 1]}]}',
     "robots[0].r_dc", "an integer of 5,000 digits is beyond the limit"),
    ('{"schema": "uwcover.deployment/1", "seed": -' + "7" * 5000 + ', "robots": []}',
     "seed", "got an integer of 5,000 digits"),
    ('{"schema": "uwcover.deployment/1", "scene": "a\\ud800b.toml", "robots": []}', "scene",
     "lone UTF-16 surrogate"),
    ('{"schema": "uwcover.deployment/1", "robots": [], "ships": [{"name": "\\udfff", "position": [0, 0, 0], '
     '"robots": 1}]}', "name", "lone UTF-16 surrogate"),
    ('{"schema": "uwcover.deployment/1", "robots": [], "pings": {"\\ud83d": 1}}', "\\ud83d",
     "lone UTF-16 surrogate"),
])
def test_json_a_reader_cannot_trust_is_exit_2_naming_the_key(tmp_path, capsys, text, key, words):
    path = tmp_path / "d.json"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        dio.read(path)
    assert info.value.key == key and words in info.value.problem, str(info.value)
    err = refused(path, capsys, "--scene", "tiny")
    assert f": {key}: " in err and words in err


def test_a_surrogate_pair_is_text_and_reads(tmp_path):
    path = tmp_path / "d.json"
    path.write_text('{"schema": "uwcover.deployment/1", "robots": [], '
                    '"ships": [{"name": "\\ud83d\\udc1f", "position": [0, 0, 0], "robots": 1}]}')
    assert dio.read(path).ships[0].name == "\U0001f41f"


def test_a_byte_order_mark_is_accepted_in_csv_and_json(tmp_path, capsys, scene_file):
    csv = tmp_path / "robots.csv"
    csv.write_bytes(b"\xef\xbb\xbfx,y,z,r_dc\n30,30,10,50\n20,20,20,75\n")
    dep = dio.read_robots_csv(csv)
    assert [(r.position, r.r_dc) for r in dep.robots] == [([30.0, 30.0, 10.0], 50.0), ([20.0, 20.0, 20.0], 75.0)]
    assert verify_main([str(csv), "--scene", str(scene_file), "--resolution", "4", "--quiet"]) in (0, 1)
    js = tmp_path / "d.json"
    js.write_bytes(b"\xef\xbb\xbf" + json.dumps(doc(2)).encode())
    assert len(dio.read(js).robots) == 2
    capsys.readouterr()


# -- sweeps ----------------------------------------------------------------------------------

def test_a_billion_seeds_are_refused_by_the_task_limit_before_any_scene_is_read(tmp_path, monkeypatch):
    import uwcover.pipeline
    from uwcover.sweep import spec

    loaded = []
    monkeypatch.setattr(uwcover.pipeline, "load", lambda p: loaded.append(p))
    (tmp_path / "tiny.toml").write_text(to_toml(tiny_doc()))
    sweep = tmp_path / "s.sweep.toml"
    sweep.write_text('scenes = ["tiny.toml"]\n[axes]\nseed = {count = 1000000000}\n')
    with pytest.raises(InputError) as info:
        spec.load_sweep(sweep)
    assert loaded == []   # refused from the axes' sizes, before any scene is read
    assert info.value.key == "axes" and f"the limit is {spec.MAX_TASKS:,}" in info.value.problem
    assert spec.MAX_TASKS == 100_000
    # The product counts: 2 scenes x 500 seeds x 101 margins is 101,000 tasks.
    sweep.write_text('scenes = ["tiny.toml", "tiny.toml"]\n[axes]\nseed = {count = 500}\n'
                     f"margin = {[1.0 + k / 100 for k in range(101)]}\n")
    with pytest.raises(InputError, match="more than 100,000 tasks"):
        spec.load_sweep(sweep)
    assert loaded == []


def test_the_sweep_cli_refuses_it_with_exit_2(tmp_path, capsys):
    from uwcover.cli import main

    (tmp_path / "tiny.toml").write_text(to_toml(tiny_doc()))
    sweep = tmp_path / "s.sweep.toml"
    sweep.write_text('scenes = ["tiny.toml"]\n[axes]\nseed = {start = 5, count = 1000000000}\n')
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "r.parquet")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{sweep}: axes: more than 100,000 tasks" in err


def test_a_sweep_file_is_read_only_to_its_limit(monkeypatch):
    from uwcover.sweep import spec

    monkeypatch.setattr(spec, "MAX_SWEEP_BYTES", 2**20)
    with pytest.raises(InputError, match="larger than the limit of 1 MB for a sweep file"):
        spec.load_sweep("/dev/urandom")
