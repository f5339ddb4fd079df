"""Mesh obstacles as they come: close = voxel / hull / surface, zero-volume sheets, COLLADA
(merged vertices, <unit>), and the processed-mesh cache."""
from __future__ import annotations

import runpy

import numpy as np
import pytest
import trimesh

from tests.conftest import SCENES
from tests.obstacles import scene_of
from tests.scene_files import expect_error, with_obstacle, write
from uwcover.geometry import shapes
from uwcover.geometry.shapes import obstacle_meshes, voxel_surface
from uwcover.geometry.world import solids_contain
from uwcover.scene import MeshFile, load_scene

HULL = SCENES / "meshes" / "hull.obj"


def _open_bowl(tmp_path, name="bowl.stl"):
    """A hemisphere shell of radius 10 (open at z = 0), centred at the origin."""
    s = trimesh.creation.icosphere(subdivisions=3, radius=10.0)
    keep = s.triangles_center[:, 2] > 0
    s.update_faces(keep)
    s.remove_unreferenced_vertices()
    s.export(tmp_path / name)
    return tmp_path / name


def test_surface_shell_of_the_open_hull():
    t = 0.5
    raw = trimesh.load(HULL, force="mesh")
    assert not raw.is_watertight
    mesh = obstacle_meshes(scene_of(MeshFile(HULL, 1.0, (100.0, 100.0, 100.0), close="surface",
                                             thickness=t)))[0]
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    # A shell of the sheet's area times its thickness (curvature changes it by well under 5 %).
    assert mesh.volume == pytest.approx(raw.area * t, rel=0.05)
    # It occupies only its shell: the keel's plating is solid, the water inside the hull is not.
    sc = scene_of(MeshFile(HULL, 1.0, (100.0, 100.0, 100.0), close="surface", thickness=t))
    keel = np.array([100.0, 100.0, 104.8])  # hull.obj amidships: keel 6 m x taper 0.8 deep
    got = solids_contain(sc, [keel, keel - [0, 0, 3.0], keel + [0, 0, 1.0]])
    assert got.tolist() == [True, False, False]


def test_surface_blocks_a_ray_through_the_plating():
    from uwcover.geometry.world import World

    world = World(scene_of(MeshFile(HULL, 1.0, (100.0, 100.0, 100.0), close="surface", thickness=0.5)))
    inside = np.array([[100.0, 100.0, 103.0]])  # in the hull, amidships, below the deck edge
    through = np.array([[100.0, 80.0, 103.0]])  # beside the hull: the segment crosses the plating
    above = np.array([[100.0, 100.0, 90.0]])    # above the open deck
    assert world.segments_clear(inside, through).tolist() == [False]
    assert world.segments_clear(inside, above).tolist() == [True]


def test_voxel_close_is_watertight_and_exact_in_voxels(tmp_path):
    bowl = _open_bowl(tmp_path)
    mesh = obstacle_meshes(scene_of(MeshFile(bowl, 1.0, (50.0, 50.0, 50.0), close="voxel", pitch=1.0)))[0]
    assert mesh.is_watertight and mesh.is_winding_consistent
    # The union of whole voxels: the volume is a whole number of cubic pitches.
    assert mesh.volume == pytest.approx(round(mesh.volume), abs=1e-6)
    assert np.all(mesh.bounds[0] < [41.0, 41.0, 51.0]) and np.all(mesh.bounds[1] > [59.0, 59.0, 59.0])


def test_voxel_close_of_a_closed_mesh_fills_it(tmp_path):
    trimesh.creation.icosphere(subdivisions=3, radius=10.0).export(tmp_path / "ball.stl")
    mesh = obstacle_meshes(scene_of(MeshFile(tmp_path / "ball.stl", 1.0, (50.0, 50.0, 50.0),
                                             close="voxel", pitch=1.0)))[0]
    assert mesh.is_watertight
    # The voxels the surface passes through count too: the ball grows by up to a voxel.
    assert 4 / 3 * np.pi * 10.0**3 < mesh.volume < 4 / 3 * np.pi * 11.0**3
    sc = scene_of(MeshFile(tmp_path / "ball.stl", 1.0, (50.0, 50.0, 50.0), close="voxel", pitch=1.0))
    assert solids_contain(sc, [[50.0, 50.0, 50.0], [50.0, 50.0, 62.0]]).tolist() == [True, False]


def test_voxel_surface_repairs_diagonal_contacts():
    # Two cells touching along an edge only, and two touching at a vertex only.
    for cells in ([(0, 0, 0), (1, 1, 0)], [(0, 0, 0), (1, 1, 1)]):
        filled = np.zeros((2, 2, 2), dtype=bool)
        for c in cells:
            filled[c] = True
        mesh = voxel_surface(filled, (0.0, 0.0, 0.0), 2.0)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume >= 2 * 8.0
    one = voxel_surface(np.ones((1, 1, 1), dtype=bool), (1.0, 2.0, 3.0), 0.5)
    assert one.volume == pytest.approx(0.125) and np.allclose(one.bounds, [[1, 2, 3], [1.5, 2.5, 3.5]])


def test_hull_close(tmp_path):
    bowl = _open_bowl(tmp_path)
    mesh = obstacle_meshes(scene_of(MeshFile(bowl, 2.0, (50.0, 50.0, 50.0), close="hull")))[0]
    assert mesh.is_volume
    assert mesh.volume == pytest.approx(2 / 3 * np.pi * 20.0**3, rel=0.02)


def test_zero_volume_sheet_is_reported(tmp_path):
    # A double-sided triangle: each edge in exactly two faces, so trimesh calls it watertight.
    v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 1]])
    sheet = trimesh.Trimesh(v + [100, 100, 100], f, process=False)
    assert sheet.is_watertight
    sheet.export(tmp_path / "sheet.ply")
    err = expect_error(write(tmp_path, with_obstacle({"type": "mesh", "file": "sheet.ply"})),
                       "obstacles[0].file", "encloses no volume")
    assert 'close = "surface"' in err.problem
    # With close = "surface" it is a triangular plate of 50 m^2, 0.4 m thick.
    mesh = obstacle_meshes(scene_of(MeshFile(tmp_path / "sheet.ply", close="surface", thickness=0.4)))[0]
    assert mesh.is_volume and mesh.volume == pytest.approx(20.0, rel=1e-9)


def test_open_mesh_message_names_the_close_modes(tmp_path):
    _open_bowl(tmp_path)
    err = expect_error(write(tmp_path, with_obstacle({"type": "mesh", "file": "bowl.stl",
                                                      "translate": [100, 100, 100]})),
                       "obstacles[0].file", "not a closed (watertight)")
    for mode in ("surface", "voxel", "hull"):
        assert f'"{mode}"' in err.problem


@pytest.mark.parametrize("o,key,word", [
    ({"close": "glue"}, "obstacles[0].close", "must be one of none, voxel, hull, surface"),
    ({"close": "voxel"}, "obstacles[0].pitch", "missing"),
    ({"close": "surface"}, "obstacles[0].thickness", "missing"),
    ({"close": "surface", "thickness": 0.0}, "obstacles[0].thickness", "> 0"),
    ({"close": "voxel", "pitch": -1.0}, "obstacles[0].pitch", "> 0"),
    ({"pitch": 1.0}, "obstacles[0].pitch", 'only to close = "voxel"'),
    ({"close": "hull", "thickness": 1.0}, "obstacles[0].thickness", 'only to close = "surface"'),
    ({"close": "voxel", "pitch": 1e-4}, "obstacles[0].pitch", "raise the pitch"),
])
def test_bad_close_keys(tmp_path, o, key, word):
    _open_bowl(tmp_path)
    doc = with_obstacle({"type": "mesh", "file": "bowl.stl", "translate": [100, 100, 100], **o})
    expect_error(write(tmp_path, doc), key, word)


def test_surface_refuses_non_manifold_sheets(tmp_path):
    # Three triangles on one edge.
    v = np.array([[0, 0, 0], [10, 0, 0], [5, 5, 0], [5, -5, 0], [5, 0, 5]], dtype=float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    trimesh.Trimesh(v + 100, f, process=False).export(tmp_path / "fin.ply")
    doc = with_obstacle({"type": "mesh", "file": "fin.ply", "close": "surface", "thickness": 0.2})
    expect_error(write(tmp_path, doc), "obstacles[0].file", 'try close = "voxel"')


# --------------------------------------------------------------------------- COLLADA

def _dae(tmp_path, mesh, unit=None, name="part.dae"):
    text = trimesh.exchange.dae.export_collada(mesh).decode()
    if unit is not None:
        import re

        text, n = re.subn(r"<unit[^>]*/>", f'<unit meter="{unit}" name="u"/>', text)
        if n == 0:
            text = text.replace("<asset>", f'<asset><unit meter="{unit}" name="u"/>', 1)
    (tmp_path / name).write_text(text)
    return tmp_path / name


def test_collada_vertices_merged_and_unit_honoured(tmp_path):
    box = trimesh.creation.box(extents=[200.0, 400.0, 600.0])  # centimetres
    box.apply_translation([100.0, 200.0, 300.0])
    path = _dae(tmp_path, box, unit=0.01)
    raw = trimesh.load(path, force="mesh")
    assert "<up_axis>Y_UP</up_axis>" in path.read_text()  # what trimesh writes
    mesh = obstacle_meshes(scene_of(MeshFile(path, 1.0, (10.0, 20.0, 30.0))))[0]
    assert mesh.is_volume and len(mesh.vertices) == 8
    # Y_UP: the file's (x, y, z) is the scene's (x, -z, -y): x 0..2, y -6..0, z -4..0 m.
    assert np.allclose(mesh.bounds, [[10.0, 14.0, 26.0], [12.0, 20.0, 30.0]], rtol=0, atol=1e-9)
    assert mesh.volume == pytest.approx(48.0, rel=1e-9)
    # Read in the scene's own frame instead, it keeps the file's numbers.
    same = obstacle_meshes(scene_of(MeshFile(path, 1.0, (10.0, 20.0, 30.0), up_axis="Z_DOWN")))[0]
    assert np.allclose(same.bounds, [[10.0, 20.0, 30.0], [12.0, 24.0, 36.0]], rtol=0, atol=1e-9)
    # Without a unit element the file is in metres.
    plain = _dae(tmp_path, trimesh.creation.box(extents=[2.0, 2.0, 2.0]), name="m.dae")
    text = plain.read_text()
    import re

    plain.write_text(re.sub(r"<unit[^>]*/>", "", text))
    assert obstacle_meshes(scene_of(MeshFile(plain)))[0].volume == pytest.approx(8.0)


def test_collada_without_pycollada_names_the_extra(tmp_path, monkeypatch):
    import builtins

    path = _dae(tmp_path, trimesh.creation.box(extents=[2.0, 2.0, 2.0]), name="nopkg.dae")
    real = builtins.__import__

    def no_collada(name, *a, **k):
        if name == "collada" or name.startswith("collada."):
            raise ImportError("no collada")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_collada)
    shapes._processed_mesh.cache_clear()
    with pytest.raises(Exception) as err:
        obstacle_meshes(scene_of(MeshFile(path, 1.0, (50.0, 50.0, 50.0))))
    assert "uwcover[site]" in str(err.value) and "pycollada" in str(err.value)


# --------------------------------------------------------------------------- the cache

def test_processed_mesh_cache_keys_on_close_pitch_and_bytes(tmp_path):
    bowl = _open_bowl(tmp_path)
    shapes._processed_mesh.cache_clear()
    a = obstacle_meshes(scene_of(MeshFile(bowl, 1.0, (50.0, 50.0, 50.0), close="voxel", pitch=1.0)))[0]
    b = obstacle_meshes(scene_of(MeshFile(bowl, 1.0, (60.0, 50.0, 50.0), close="voxel", pitch=1.0)))[0]
    assert shapes._processed_mesh.cache_info().hits == 1  # same file, keys: the translation is free
    assert np.allclose(b.vertices - a.vertices, [10.0, 0.0, 0.0])
    c = obstacle_meshes(scene_of(MeshFile(bowl, 1.0, (50.0, 50.0, 50.0), close="voxel", pitch=2.0)))[0]
    d = obstacle_meshes(scene_of(MeshFile(bowl, 1.0, (50.0, 50.0, 50.0), close="hull")))[0]
    assert shapes._processed_mesh.cache_info().misses == 3
    assert len({round(m.volume, 6) for m in (a, c, d)}) == 3
    trimesh.creation.icosphere(subdivisions=2, radius=5.0).export(bowl)  # rewritten: read again
    e = obstacle_meshes(scene_of(MeshFile(bowl, 1.0, (50.0, 50.0, 50.0), close="hull")))[0]
    assert e.volume < d.volume / 4


def test_hull_file_is_what_the_script_makes():
    ns = runpy.run_path(str(SCENES / "meshes" / "make_meshes.py"))
    stored = trimesh.load(HULL, force="mesh")
    assert stored.area == pytest.approx(ns["hull"]().area, rel=1e-9)
    assert np.array_equal(np.load(SCENES / "meshes" / "shallow.npy"), ns["shallow"]())
    cave = trimesh.load(SCENES / "meshes" / "cave.stl", force="mesh")
    assert cave.is_volume and cave.volume == pytest.approx(40 * 40 * 20 - 12 * 12 * 8, rel=1e-9)


def test_scene_reads_close_keys(tmp_path):
    scene = load_scene(SCENES / "wreck.toml")
    assert scene.obstacles[1] == MeshFile(HULL, 1.0, (50.0, 30.0, 25.0), "surface", None, 0.5)
