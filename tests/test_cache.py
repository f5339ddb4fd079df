"""Plans kept on disk (uwcover.cache): made once for the same inputs, made again when any
input, the code or the entry's bytes change; never a wrong entry, never a failed run."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uwcover import cache


def _counting(value):
    calls = []

    def make():
        calls.append(1)
        return value
    return make, calls


def _dump(v, path):
    Path(path).write_text(json.dumps(v))


def _load(path):
    return json.loads(Path(path).read_text())


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("UWCOVER_CACHE", str(tmp_path / "c"))
    return tmp_path / "c"


def test_the_same_key_is_made_once_and_another_key_again(folder):
    make, calls = _counting([1.5, 2])
    said = []
    assert cache.remember("k", (1.0, "a"), make, _dump, _load, ".json") == [1.5, 2]
    assert cache.remember("k", (1.0, "a"), make, _dump, _load, ".json", say=said.append) == [1.5, 2]
    assert len(calls) == 1 and said and "from the cache" in said[0]
    # The next float after 1.0 is another key (floats by their bits), as is another kind.
    cache.remember("k", (float(np.nextafter(1.0, 2.0)), "a"), make, _dump, _load, ".json")
    cache.remember("other", (1.0, "a"), make, _dump, _load, ".json")
    assert len(calls) == 3
    assert len(list((folder / "k").glob("*.json"))) == 2


def test_edited_code_is_another_key(folder, monkeypatch):
    make, calls = _counting(7)
    cache.remember("k", 1, make, _dump, _load, ".json")
    monkeypatch.setattr(cache, "_SOURCE", ["an edited planner"])
    cache.remember("k", 1, make, _dump, _load, ".json")
    assert len(calls) == 2


def test_a_torn_entry_is_made_again_and_replaced(folder):
    make, calls = _counting({"a": 1})
    cache.remember("k", 1, make, _dump, _load, ".json")
    (entry,) = (folder / "k").glob("*.json")
    entry.write_text('{"a": ')     # cut short
    assert cache.remember("k", 1, make, _dump, _load, ".json") == {"a": 1}
    assert len(calls) == 2 and json.loads(entry.read_text()) == {"a": 1}


def test_off_and_an_unwritable_folder_leave_the_result_uncached(tmp_path, monkeypatch):
    make, calls = _counting(3)
    monkeypatch.setenv("UWCOVER_CACHE", "off")
    assert cache.remember("k", 1, make, _dump, _load, ".json") == 3
    assert cache.remember("k", 1, make, _dump, _load, ".json") == 3
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("UWCOVER_CACHE", str(blocker))
    assert cache.remember("k", 1, make, _dump, _load, ".json") == 3
    assert len(calls) == 3


def test_a_file_named_in_the_key_is_keyed_by_its_bytes(tmp_path):
    mesh = tmp_path / "rock.stl"
    mesh.write_bytes(b"solid a")
    first = cache.fingerprint({"mesh": mesh, "scale": 2.0})
    mesh.write_bytes(b"solid b")
    assert cache.fingerprint({"mesh": mesh, "scale": 2.0}) != first
    with pytest.raises(TypeError, match="cannot key"):
        cache.fingerprint(object())


def test_the_blueprint_and_the_planned_placement_come_back_whole(folder):
    """The entries' decoders give back what was made: the blueprint's arrays bit for bit,
    None for a fleet it cannot plan, and the planned placement's record as its JSON."""
    from tests.conftest import small_scene
    from uwcover.algorithm.blueprint import blueprint, fit_blueprint
    from uwcover.analysis.planned import place, plan

    args = ([0, 0, 0], [60, 60, 30], [[30, 30, 0]], [[25.0, 30.0] * 6], 2.0)   # 6 robots
    made = blueprint(*args)
    again = blueprint(*args)
    assert made.robots == 6 and made is not again and np.array_equal(made.sites, again.sites)
    assert again.sites.dtype == np.float64 and np.array_equal(again.ship, made.ship)
    assert np.array_equal(again.index, made.index) and np.array_equal(again.radius, made.radius)
    assert np.array_equal(fit_blueprint(*args).sites, again.sites)
    assert blueprint([0, 0, 0], [50, 50, 50], [[25, 25, 0]], [[4.0] * 10], 3.0) is None
    assert blueprint([0, 0, 0], [50, 50, 50], [[25, 25, 0]], [[4.0] * 10], 3.0) is None
    assert len(list((folder / "blueprint").glob("*.npz"))) == 2
    scene = small_scene(workspace={"min": [0, 0, 0], "max": [60, 60, 40]},
                        ships=[{"position": [30, 30, 0], "robots": 10}])
    a, b = plan(scene, resolution=5.0, fit=False), plan(scene, resolution=5.0, fit=False)
    assert b.deployment.to_json() == a.deployment.to_json() == place(scene, resolution=5.0, fit=False).deployment.to_json()
    assert (b.per_ship, b.uncovered, b.resolution, b.method) == (a.per_ship, a.uncovered, a.resolution, a.method)
    assert len(list((folder / "planned").glob("*.json"))) == 1
    # Another seed is another scene: its own entry (the plan's record names its seed).
    plan(scene.with_(seed=scene.seed + 1), resolution=5.0, fit=False)
    assert len(list((folder / "planned").glob("*.json"))) == 2
