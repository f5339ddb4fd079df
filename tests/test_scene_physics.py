"""The physics keys of a scene: sensing.ranges, [acoustics], [current], the manifest's energy.
Absent, the scene is what it was; bad values are one InputError naming the file and the key."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.scene_files import DELETE, base_doc, mutate, write
from uwcover.errors import InputError
from uwcover.scene import RobotSpec, load_scene
from uwcover.scene.model import Acoustics, Current


def refused(tmp_path: Path, doc: dict, key: str, word: str) -> None:
    path = write(tmp_path, doc)
    with pytest.raises(InputError) as info:
        load_scene(path)
    err = info.value
    assert err.key == key, str(err)
    assert str(err).startswith(f"{path}: {key}: ") and "\n" not in str(err)
    assert word.lower() in err.problem.lower(), str(err)


def test_absent_keys_leave_the_scene_as_it_was(tmp_path):
    scene = load_scene(write(tmp_path, base_doc()))
    assert scene.acoustics is None and scene.current is None
    assert scene.sensing.ranges == "paper"
    # the manifest's r_d = 80, r_c = 70 robot is collapsed to r_dc = 70 (eq. 1), nothing kept
    assert scene.ships[1].robots[1] == RobotSpec(r_dc=70.0, speed=1.0)
    assert all(r.r_d is None and r.r_c is None and r.energy_j is None
               for s in scene.ships for r in s.robots)


def test_separate_ranges_keep_r_d_and_r_c(tmp_path):
    doc = mutate(base_doc(), "sensing.ranges", "separate")
    scene = load_scene(write(tmp_path, doc))
    spec = scene.ships[1].robots[1]
    assert (spec.r_dc, spec.r_d, spec.r_c) == (70.0, 80.0, 70.0)
    assert (spec.sensing_range, spec.link_range) == (80.0, 70.0)
    r_dc_only = scene.ships[1].robots[0]
    assert (r_dc_only.r_d, r_dc_only.r_c) == (60.0, 60.0)
    paper = scene.ships[0].robots[0]  # the i mod 3 rule: robot 1 is 50 m
    assert (paper.r_dc, paper.r_d, paper.r_c) == (50.0, 50.0, 50.0)


def test_acoustics_parse_with_defaults(tmp_path):
    doc = dict(base_doc(), acoustics={"frequency_khz": 12.0, "source_level_db": 170.0,
                                      "detection_threshold_db": 15.0})
    a = load_scene(write(tmp_path, doc)).acoustics
    assert a == Acoustics(12.0, 170.0, 15.0, spreading=1.5, shipping=0.5, wind_mps=0.0,
                          absorption="thorp")
    doc["acoustics"].update(absorption="francois-garrison", temperature_c=4.0, ph=8.1, wind_mps=6.0)
    a = load_scene(write(tmp_path, doc)).acoustics
    assert (a.absorption, a.temperature_c, a.salinity_ppt, a.ph, a.wind_mps) == (
        "francois-garrison", 4.0, 35.0, 8.1, 6.0)


GOOD_ACOUSTICS = {"frequency_khz": 12.0, "source_level_db": 170.0, "detection_threshold_db": 15.0}


@pytest.mark.parametrize("change, key, word", [
    ({"frequency_khz": DELETE}, "acoustics.frequency_khz", "missing"),
    ({"frequency_khz": 0.0}, "acoustics.frequency_khz", "0.1 .. 500"),
    ({"source_level_db": "loud"}, "acoustics.source_level_db", "number"),
    ({"spreading": 2.5}, "acoustics.spreading", "1 .. 2"),
    ({"shipping": 1.5}, "acoustics.shipping", "0 .. 1"),
    ({"wind_mps": -1.0}, "acoustics.wind_mps", "0 .. 50"),
    ({"absorption": "urick"}, "acoustics.absorption", "thorp"),
    ({"temperature_c": 4.0}, "acoustics.temperature_c", "francois-garrison"),
    ({"bandwidth": 4.0}, "acoustics.bandwidth", "unknown key"),
])
def test_bad_acoustics(tmp_path, change, key, word):
    table = dict(GOOD_ACOUSTICS)
    for k, v in change.items():
        if v is DELETE:
            table.pop(k)
        else:
            table[k] = v
    refused(tmp_path, dict(base_doc(), acoustics=table), key, word)


def test_current_forms(tmp_path):
    doc = dict(base_doc(), current={"velocity": [0.5, 0.0, 0.0]})
    assert load_scene(write(tmp_path, doc)).current == Current(velocity=(0.5, 0.0, 0.0))
    doc["current"] = {"profile": [[0.0, 0.3, 0.0, 0.0], [50.0, 0.1, 0.1, 0.0]]}
    got = load_scene(write(tmp_path, doc)).current
    assert got.kind == "profile" and got.profile[1] == (50.0, 0.1, 0.1, 0.0)
    (tmp_path / "c.nc").write_bytes(b"read by the engine")
    doc["current"] = {"file": "c.nc"}
    got = load_scene(write(tmp_path, doc)).current
    assert got.kind == "file" and got.file == (tmp_path / "c.nc").resolve()


@pytest.mark.parametrize("table, key, word", [
    ({}, "current", "exactly one"),
    ({"velocity": [1.0, 0, 0], "profile": [[0.0, 0, 0, 0]]}, "current", "velocity and profile"),
    ({"velocity": [1.0, 0]}, "current.velocity", "3 numbers"),
    ({"velocity": [25.0, 0, 0]}, "current.velocity[0]", "limit"),
    ({"profile": []}, "current.profile", "non-empty"),
    ({"profile": [[0.0, 0, 0]]}, "current.profile[0]", "[z, u, v, w]"),
    ({"profile": [[5.0, 0, 0, 0], [5.0, 1, 0, 0]]}, "current.profile[1][0]", "increase"),
    ({"profile": [[5.0, 0, 0, 30.0]]}, "current.profile[0][3]", "limit"),
    ({"file": "missing.nc"}, "current.file", "not found"),
    ({"speed": 1.0}, "current.speed", "unknown key"),
])
def test_bad_current(tmp_path, table, key, word):
    refused(tmp_path, dict(base_doc(), current=table), key, word)


def test_current_file_must_be_netcdf(tmp_path):
    (tmp_path / "c.csv").write_text("1,2,3\n")
    refused(tmp_path, dict(base_doc(), current={"file": "c.csv"}), "current.file", "netcdf")


def test_energy_keys(tmp_path):
    doc = mutate(base_doc(), "ships[1].manifest[0].energy_j", 5e5)
    doc = mutate(doc, "ships[1].manifest[0].transit_j_per_m", 40.0)
    spec = load_scene(write(tmp_path, doc)).ships[1].robots[0]
    assert (spec.energy_j, spec.transit_j_per_m, spec.ping_j) == (5e5, 40.0, 0.0)


@pytest.mark.parametrize("entry, key, word", [
    ({"ping_j": 2.0}, "ships[1].manifest[0].ping_j", "needs energy_j"),
    ({"energy_j": 0.0}, "ships[1].manifest[0].energy_j", "> 0"),
    ({"energy_j": 1e6, "transit_j_per_m": -1.0}, "ships[1].manifest[0].transit_j_per_m", ">= 0"),
    ({"energy_j": 1e16}, "ships[1].manifest[0].energy_j", "limit"),
])
def test_bad_energy(tmp_path, entry, key, word):
    doc = base_doc()
    doc["ships"][1]["manifest"][0].update(entry)
    refused(tmp_path, doc, key, word)


def test_bad_ranges(tmp_path):
    refused(tmp_path, mutate(base_doc(), "sensing.ranges", "both"), "sensing.ranges", "paper, separate")
    doc = mutate(base_doc(), "sensing.ranges", "separate")
    doc["ships"][1]["manifest"][1].pop("r_c")
    refused(tmp_path, doc, "ships[1].manifest[1].r_c", "missing")


def test_with_edits_physics_keys(tmp_path):
    scene = load_scene(write(tmp_path, dict(base_doc(), acoustics=dict(GOOD_ACOUSTICS))))
    assert scene.with_(**{"acoustics.wind_mps": 8.0}).acoustics.wind_mps == 8.0
    with pytest.raises(InputError) as info:
        scene.with_(**{"acoustics.shipping": 3.0})
    assert info.value.key == "acoustics.shipping"


# ---- the deployment record: r_d, r_c and energy per robot, written only when set ----------

import json  # noqa: E402

import jsonschema  # noqa: E402

from uwcover import deployment as D  # noqa: E402

SCHEMA = jsonschema.Draft202012Validator(json.loads(
    (Path(D.__file__).parent / "schemas" / "deployment-1.schema.json").read_text()))


def record(**robot) -> dict:
    return {"schema": D.SCHEMA, "robots": [dict({"id": 0, "position": [1.0, 2.0, 3.0], "r_dc": 50.0}, **robot)]}


def test_record_without_new_keys_keeps_its_bytes(tmp_path):
    dep = D.Deployment(robots=[D.RobotRecord(id=0, r_dc=50.0, position=[1.0, 2.0, 3.0])])
    text = json.dumps(dep.to_json())
    for key in ("r_d", "r_c", "energy_used_j", "energy_left_j"):
        assert f'"{key}"' not in text
    # the same keys in the same order as the record before they existed
    assert list(dep.to_json()["robots"][0]) == ["id", "r_dc", "position", "ship", "index", "speed",
                                                "status", "estimate", "target", "path", "t_drop",
                                                "t_arrive", "host", "hops", "replaces", "estimates"]


def test_record_with_ranges_and_energy_round_trips(tmp_path):
    rec = D.RobotRecord(id=0, r_dc=70.0, position=[1.0, 2.0, 3.0], t_arrive=5.0, r_d=80.0, r_c=70.0,
                        energy_used_j=355.0, energy_left_j=9645.0)
    dep = D.Deployment(robots=[rec])
    keys = list(dep.to_json()["robots"][0])
    assert keys[1:4] == ["r_dc", "r_d", "r_c"]
    assert keys[keys.index("t_arrive") + 1:keys.index("t_arrive") + 3] == ["energy_used_j", "energy_left_j"]
    path = tmp_path / "d.json"
    D.write(dep, path)
    SCHEMA.validate(json.loads(path.read_text()))
    back = D.read(path)
    r = back.robots[0]
    assert (r.r_d, r.r_c, r.energy_used_j, r.energy_left_j) == (80.0, 70.0, 355.0, 9645.0)
    assert (back.sensing_radii().tolist(), back.link_radii().tolist()) == ([80.0], [70.0])
    D.write(back, tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_record_without_ranges_reads_r_dc_for_both():
    dep = D.from_json(record())
    assert (dep.sensing_radii().tolist(), dep.link_radii().tolist()) == ([50.0], [50.0])
    one = D.from_json(record(r_d=90.0))  # r_c absent: r_dc
    assert (one.sensing_radii().tolist(), one.link_radii().tolist()) == ([90.0], [50.0])


@pytest.mark.parametrize("robot, key, word, schema_refuses", [
    ({"r_d": 40.0}, "robots[0].r_d", "below r_dc", False),
    ({"r_d": 80.0, "r_c": 60.0}, "robots[0].r_dc", "min(r_d, r_c)", False),
    ({"r_c": -1.0}, "robots[0].r_c", "> 0", True),
    ({"energy_left_j": -1.0}, "robots[0].energy_left_j", ">= 0", True),
    ({"energy_used_j": "lots"}, "robots[0].energy_used_j", "number", True),
])
def test_record_bad_ranges_and_energy(robot, key, word, schema_refuses):
    doc = record(**robot)
    with pytest.raises(InputError) as info:
        D.from_json(doc, "d.json")
    assert info.value.key == key and word in info.value.problem
    # what a schema can say, it says too (r_dc = min(r_d, r_c) is the reader's alone)
    assert (not SCHEMA.is_valid(doc)) == schema_refuses
