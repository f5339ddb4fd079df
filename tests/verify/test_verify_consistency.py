"""The record's consistency is its own check: recorded edges exist (range, line of sight,
weight), paths start at their ship, ships are the scene's, times are ordered, hosts exist;
a first robot counts as a root only at its ship's drop point; the scene hash covers the files
the scene names."""
from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import pytest

import uwcover_verify as verify
from uwcover import deployment as dio
from tests.scene_files import tiny_doc, to_toml
from uwcover.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]
SCENE = to_toml(tiny_doc("rocky", robots=8, obstacles=[
    {"type": "mesh", "file": "rock.stl", "scale": 0.3, "translate": [45.0, 45.0, 45.0]}]))


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    from uwcover.sim.engine import run
    from uwcover.files import referenced_files_sha256

    folder = tmp_path_factory.mktemp("consistency")
    shutil.copy(ROOT / "scenes" / "meshes" / "rock.stl", folder / "rock.stl")
    (folder / "scene.toml").write_text(SCENE)
    scene = load_scene(folder / "scene.toml")
    dep = run(scene)
    dep.files_sha256 = referenced_files_sha256(scene)
    dio.write(dep, folder / "deployment.json")
    return folder, scene, dio.read(folder / "deployment.json")


def consistency(dep, scene):
    return verify.check(dep, scene, resolution=4.0, los=False).checks["consistency"]


def test_an_engine_run_is_consistent(case):
    _, scene, dep = case
    c = consistency(dep, scene)
    assert c.status == "pass" and c.enforced, c.note
    assert c.figures["edges_recorded"] == len(dep.edges) > 0


def second(dep):
    return next(r for r in dep.robots if r.status == "placed" and r.index != 1)


@pytest.mark.parametrize("spoil, kind", [
    (lambda d: d.edges.append([d.robots[0].id, second(d).id, 1.0]), "edges"),
    (lambda d: setattr(second(d), "position", [59.0, 59.0, 1.0]), "edges"),
    (lambda d: d.edges.append([d.robots[0].id, next(r.id for r in d.robots if r.status == "in_ship"), 5.0]),
     "edges"),
    (lambda d: second(d).path.__setitem__(0, [1.0, 1.0, 1.0]), "paths"),
    (lambda d: setattr(d.ships[0], "position", [31.0, 30.0, 0.0]), "ships"),
    (lambda d: d.ships.append(copy.deepcopy(d.ships[0])), "ships"),
    (lambda d: (setattr(second(d), "t_drop", 50.0), setattr(second(d), "t_arrive", 10.0)), "times"),
    (lambda d: setattr(second(d), "host", 999), "references"),
    (lambda d: setattr(second(d), "ship", 4), "references"),
])
def test_each_contradiction_fails_consistency(case, spoil, kind):
    _, scene, good = case
    dep = copy.deepcopy(good)
    spoil(dep)
    c = consistency(dep, scene)
    assert c.status == "fail" and c.figures[kind] >= 1, c.note
    assert any(w["kind"] == kind for w in c.where)


def test_index_one_does_not_make_a_stray_robot_a_root(case):
    _, scene, good = case
    dep = copy.deepcopy(good)
    stray = second(dep)
    stray.position, stray.index, stray.path = [58.0, 58.0, 58.0], 1, []
    dep.edges = [e for e in dep.edges if stray.id not in (e[0], e[1])]
    v = verify.check(dep, scene, resolution=4.0, los=False)
    assert stray.id not in v.checks["downlink"].figures["roots"]
    assert stray.id in [w["robot"] for w in v.checks["downlink"].where]
    assert any(w["kind"] == "roots" for w in v.checks["consistency"].where)
    assert not v.passed


def test_a_changed_mesh_is_caught_unless_forced_and_old_files_still_read(case, tmp_path, capsys):
    from uwcover_verify.cli import main

    folder, _, _ = case
    work = tmp_path / "w"
    shutil.copytree(folder, work)
    dep = work / "deployment.json"
    assert main([str(dep), "--resolution", "4", "--no-los", "--quiet"]) in (0, 1)
    data = bytearray((work / "rock.stl").read_bytes())
    data[0:8] = b"changed!"  # the binary STL's header: the same mesh, other bytes
    (work / "rock.stl").write_bytes(bytes(data))
    capsys.readouterr()
    assert main([str(dep), "--resolution", "4", "--no-los", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "files_sha256" in err and "rock.stl" in err and "--force" in err
    assert main([str(dep), "--resolution", "4", "--no-los", "--quiet", "--force"]) in (0, 1)
    old = json.loads(dep.read_text())
    del old["files_sha256"]  # a file written before 0.3: only the TOML is compared
    dep.write_text(json.dumps(old))
    assert main([str(dep), "--resolution", "4", "--no-los", "--quiet"]) in (0, 1)


def test_files_sha256_is_written_by_the_run_and_keeps_the_bytes_reproducible(case, tmp_path):
    folder, _, dep = case
    text = (folder / "deployment.json").read_text()
    assert '"files_sha256": {\n  "rock.stl": "' in text
    dio.write(dep, tmp_path / "again.json", relative_to=folder)
    assert (tmp_path / "again.json").read_text() == text
