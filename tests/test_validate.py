"""uwcover/geometry/validate.py: scenes refused for their geometry (mesh and grid files, ships in solids)."""
# Refusals go through uwcover.pipeline.load (expect_error in tests/scene_files.py), which adds
# check_scene to the format's own checks.
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.scene_files import base_doc, expect_error, mutate, with_obstacle, write
from uwcover.scene import load_scene

# --------------------------------------------------------------------------- ships inside an obstacle

# The cases of tests/test_scene_load.py's BAD that only the geometry can find.
BAD = [
    ("ships[0].position", [100.0, 100.0, 100.0], "ships[0].position", "inside obstacles[0] (sphere)"),
    ("ships[1].position", [20.0, 160.0, 160.0], "ships[1].position", "inside obstacles[1] (box)"),
    ("ships[0].position", [150.0, 40.0, 150.0], "ships[0].position", "inside obstacles[2] (cylinder)"),
]


@pytest.mark.parametrize("dotted,value,key,word", BAD, ids=[f"{b[0]}={b[1]!r}"[:60] for b in BAD])
def test_bad_value(tmp_path, dotted, value, key, word):
    expect_error(write(tmp_path, mutate(base_doc(), dotted, value)), key, word)


# --------------------------------------------------------------------------- mesh files


@pytest.mark.parametrize("name,content", [
    ("notes.stl", b"this is a text file, not a mesh\n"),
    ("empty.stl", b"solid empty\nendsolid empty\n"),
    ("zeros.stl", bytes(60)),
    ("blank.obj", b"# nothing here\n"),
    ("junk.ply", b"ply\nformat nonsense\n"),
])
def test_file_that_is_not_a_mesh(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    path = write(tmp_path, with_obstacle({"type": "mesh", "file": name}))
    expect_error(path, "obstacles[0].file", name)


def test_open_mesh_is_rejected(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=5.0)
    mesh.update_faces(np.arange(len(mesh.faces) - 4))  # punch a hole
    mesh.apply_translation([100.0, 100.0, 100.0])
    mesh.export(tmp_path / "open.stl")
    path = write(tmp_path, with_obstacle({"type": "mesh", "file": "open.stl"}))
    expect_error(path, "obstacles[0].file", "not a closed (watertight)")


def test_inconsistently_wound_mesh_is_rejected(tmp_path):
    mesh = trimesh.creation.box(extents=[10.0, 10.0, 10.0])
    faces = mesh.faces.copy()
    faces[0] = faces[0, ::-1]
    trimesh.Trimesh(mesh.vertices + 100.0, faces, process=False).export(tmp_path / "twisted.ply")
    path = write(tmp_path, with_obstacle({"type": "mesh", "file": "twisted.ply"}))
    expect_error(path, "obstacles[0].file", "inconsistently oriented")


def test_ship_inside_mesh_file(tmp_path):
    trimesh.creation.box(extents=[10.0, 10.0, 10.0]).export(tmp_path / "cube.obj")
    doc = with_obstacle({"type": "mesh", "file": "cube.obj", "scale": 2.0,
                         "translate": [50.0, 50.0, 5.0]})
    expect_error(write(tmp_path, doc), "ships[0].position", "inside obstacles[0] (mesh)")
    doc["obstacles"][0]["scale"] = 0.9  # cube now spans z in [0.5, 9.5]: the ship at z = 0 is free
    assert load_scene(write(tmp_path, doc)).obstacles[0].scale == 0.9


# --------------------------------------------------------------------------- heightfield files


def _heightfield(tmp_path, grid, name="seabed.npy", **arrays):
    if arrays:
        np.savez(tmp_path / name, **arrays)
    else:
        np.save(tmp_path / name, grid)
    return {"type": "heightfield", "file": name, "cell": [10.0, 10.0]}


@pytest.mark.parametrize("depth_at_ship,word", [(-5.0, "under the seabed"), (0.0, "on or under")])
def test_ship_on_land(tmp_path, depth_at_ship, word):
    grid = np.full((21, 21), 150.0)
    grid[4:7, 4:7] = depth_at_ship  # an island around the ship at (50, 50)
    doc = with_obstacle(_heightfield(tmp_path, grid))
    err = expect_error(write(tmp_path, doc), "ships[0].position", word)
    assert f"seabed z = {depth_at_ship:g} m" in err.problem


def test_ship_over_water_loads(tmp_path):
    grid = np.full((21, 21), 150.0)
    grid[4:7, 4:7] = 0.5
    scene = load_scene(write(tmp_path, with_obstacle(_heightfield(tmp_path, grid))))
    assert scene.obstacles[0].cell == (10.0, 10.0)


@pytest.mark.parametrize("case,key,word", [
    ("two arrays", "obstacles[0].key", "missing: seabed.npz holds a, b"),
    ("wrong key", "obstacles[0].key", "no array named 'depth'"),
    ("no arrays", "obstacles[0].file", "holds no arrays"),
    ("1-D", "obstacles[0].file", "2-D"),
    ("1 x n", "obstacles[0].file", "at least 2 x 2"),
    ("NaN", "obstacles[0].file", "finite"),
    ("inf", "obstacles[0].file", "finite"),
    ("complex", "obstacles[0].file", "real numbers"),
    ("strings", "obstacles[0].file", "real numbers"),
    ("text", "obstacles[0].file", "not a NumPy"),
    ("key on .npy", "obstacles[0].key", "only a .npz file"),
    ("empty key", "obstacles[0].key", "empty"),
    ("zero cell", "obstacles[0].cell[0]", "> 0"),
    ("negative cell", "obstacles[0].cell[1]", "> 0"),
    ("three cells", "obstacles[0].cell", "list of 2"),
])
def test_bad_heightfield(tmp_path, case, key, word):
    good = np.full((5, 5), 150.0)
    o = {"type": "heightfield", "file": "seabed.npy", "cell": [10.0, 10.0]}
    if case == "two arrays":
        np.savez(tmp_path / "seabed.npz", a=good, b=good)
        o["file"] = "seabed.npz"
    elif case == "wrong key":
        np.savez(tmp_path / "seabed.npz", a=good)
        o.update(file="seabed.npz", key="depth")
    elif case == "no arrays":
        np.savez(tmp_path / "seabed.npz")
        o["file"] = "seabed.npz"
    elif case == "text":
        (tmp_path / "seabed.npy").write_text("0 1 2\n3 4 5\n")
    else:
        grid = {"1-D": good[0], "1 x n": good[:1], "NaN": np.where(np.eye(5) > 0, np.nan, good),
                "inf": np.where(np.eye(5) > 0, np.inf, good), "complex": good + 1j,
                "strings": good.astype(str)}.get(case, good)
        np.save(tmp_path / "seabed.npy", grid)
        if case == "key on .npy":
            o["key"] = "depth"
        elif case == "empty key":
            o["key"] = ""
        elif case == "zero cell":
            o["cell"] = [0.0, 10.0]
        elif case == "negative cell":
            o["cell"] = [10.0, -1.0]
        elif case == "three cells":
            o["cell"] = [10.0, 10.0, 10.0]
    expect_error(write(tmp_path, with_obstacle(o)), key, word)
