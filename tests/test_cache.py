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


def test_the_plan_key_changes_with_each_input_and_with_nothing_else(folder, monkeypatch):
    """The planned placement's entry (uwcover.analysis.planned.plan) is keyed by the box,
    the ships, the fleet, the margin, the resolution, the fit and uwcover's version: each
    changed alone makes the plan again; the same scene read again, with its keys in another
    order, or pickled and read back (as a Dask task carries it to a worker) does not."""
    import pickle

    from tests.conftest import small_scene
    from uwcover.analysis import planned

    base = {"workspace": {"min": [0, 0, 0], "max": [60, 60, 40]},
            "ships": [{"position": [30, 30, 0], "robots": 10}]}
    made = planned.place(small_scene(**base), resolution=10.0, fit=False)
    calls = []
    monkeypatch.setattr(planned, "place", lambda scene, **kw: calls.append(scene) or made)

    def made_again(scene, resolution=5.0, fit=False) -> bool:
        before = len(calls)
        planned.plan(scene, resolution=resolution, fit=fit)
        return len(calls) > before

    scene = small_scene(**base)
    assert made_again(scene)
    # The same inputs: read from the cache.
    assert not made_again(small_scene(**base))
    assert not made_again(small_scene(**dict(reversed(list(base.items())))))
    assert not made_again(pickle.loads(pickle.dumps(scene)))
    # Each input changed alone: made again (and then cached under its own key).
    changed = {
        "box": small_scene(**{**base, "workspace": {"min": [0, 0, 0], "max": [60, 60, 41]}}),
        "ship position": small_scene(**{**base, "ships": [{"position": [31, 30, 0], "robots": 10}]}),
        "fleet size": small_scene(**{**base, "ships": [{"position": [30, 30, 0], "robots": 11}]}),
        "fleet manifest": small_scene(**{**base, "ships": [{"position": [30, 30, 0], "manifest": [
            {"r_dc": r, "speed": 1.0} for r in [50.0, 75.0, 100.0] * 3 + [51.0]]}]}),
        "margin": small_scene(**{**base, "policy": {"margin": 0.25}}),
    }
    assert len({made_again(s) for s in changed.values()}) == 1 and len(calls) == 1 + len(changed)
    assert all(not made_again(s) for s in changed.values())
    assert made_again(scene, resolution=6.0) and not made_again(scene, resolution=6.0)
    assert made_again(scene, fit=True) and not made_again(scene, fit=True)
    monkeypatch.setattr(cache, "__version__", "0.0.0+another")
    assert made_again(scene)
