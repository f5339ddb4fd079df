"""Terrain sheets (close = "below") and mesh placement (up_axis, scale, rotate, translate),
each against a known answer."""
from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from tests.obstacles import scene_of
from tests.scene_files import expect_error, with_obstacle, write
from uwcover.geometry import shapes
from uwcover.geometry.shapes import (
    SHEET_FLOOR_MARGIN,
    fill_from_neighbours,
    obstacle_meshes,
    rotation_matrix,
)
from uwcover.geometry.world import solids_contain
from uwcover.scene import MeshFile, load_scene

WS = (200.0, 200.0, 120.0)  # the workspace box of these scenes: floor at z = 120


def _sheet(tmp_path, z, n=11, size=100.0, name="sheet.ply", drop=()):
    """An open grid sheet over [0, size]^2 with (n - 1)^2 cells, z = ``z(x, y)`` (scene frame,
    depth down), faces up (toward -z); ``drop``: cells (i, j) left out (holes)."""
    g = np.linspace(0.0, size, n)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), z(gx, gy).ravel()])
    idx = np.arange(n * n).reshape(n, n)
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            if (i, j) in drop:
                continue
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            faces += [[a, c, b], [a, d, c]]
    trimesh.Trimesh(v, np.array(faces), process=False).export(tmp_path / name)
    return tmp_path / name


def _below(path, translate=(50.0, 50.0, 0.0), pitch=2.5, **keys):
    return MeshFile(path, translate=translate, close="below", pitch=pitch, **keys)


# --------------------------------------------------------------------------- close = "below"


def test_flat_sheet_is_a_slab_down_to_below_the_workspace_floor(tmp_path):
    # A flat 100 m x 100 m sheet 80 m deep in a workspace whose floor is at 120 m: the solid
    # is the slab from 80 m down to 120 + SHEET_FLOOR_MARGIN = 130 m, exactly over the patch.
    d, L, floor = 80.0, 100.0, WS[2] + SHEET_FLOOR_MARGIN
    path = _sheet(tmp_path, lambda x, y: np.full_like(x, d))
    mesh = obstacle_meshes(scene_of(_below(path, (50.0, 50.0, 0.0)), ws_max=WS))[0]
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(L * L * (floor - d), rel=1e-6)
    assert np.allclose(mesh.bounds, [[50.0, 50.0, d], [150.0, 150.0, floor]], rtol=0, atol=1e-4)
    # Inside the workspace: L * L * (120 - d) of rock, water above it and beside the patch.
    sc = scene_of(_below(path, (50.0, 50.0, 0.0)), ws_max=WS)
    pts = [[100, 100, d + 0.01], [100, 100, 119.9], [51, 149, 100], [100, 100, d - 0.01],
           [49, 100, 100], [100, 151, 119.9], [10, 10, 110]]
    assert solids_contain(sc, pts).tolist() == [True, True, True, False, False, False, False]


def test_tilted_plane(tmp_path):
    # z = 60 + 0.3 x (a plane 60 m deep at x = 0, 90 m at x = 100), translated to z + 5: the
    # grid at any pitch holds the plane exactly, so the volume to the floor at 130 m is
    # L^2 * (130 - mean depth) = 100^2 * (130 - 80).
    path = _sheet(tmp_path, lambda x, y: 60.0 + 0.3 * x)
    sc = scene_of(_below(path, (50.0, 50.0, 5.0), pitch=3.0), ws_max=WS)
    mesh = obstacle_meshes(sc)[0]
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(100.0**2 * (130.0 - 80.0), rel=1e-6)
    # Just above and below the plane at x = 75 m (sheet x = 25: z = 60 + 7.5 + 5).
    assert solids_contain(sc, [[75, 100, 72.4], [75, 100, 72.6]]).tolist() == [False, True]


def test_floor_follows_a_sheet_deeper_than_the_workspace(tmp_path):
    path = _sheet(tmp_path, lambda x, y: np.full_like(x, 150.0))
    mesh = obstacle_meshes(scene_of(_below(path), ws_max=WS))[0]
    assert mesh.bounds[1][2] == pytest.approx(150.0 + SHEET_FLOOR_MARGIN, abs=1e-9)
    assert mesh.volume == pytest.approx(100.0**2 * SHEET_FLOOR_MARGIN, rel=1e-6)


def test_sheet_with_a_hole_is_refused_naming_the_columns(tmp_path):
    # Cell (4, 5) of the 10 m grid is cut out: x 40..50, y 50..60 m in the file, 90..100 and
    # 100..110 in the scene. At pitch 2.5 m its 3 x 3 inner columns meet no triangle; the
    # columns on its rim lie on the neighbours' edges and do.
    path = _sheet(tmp_path, lambda x, y: np.full_like(x, 80.0), drop={(4, 5)})
    doc = with_obstacle({"type": "mesh", "file": "sheet.ply", "close": "below", "pitch": 2.5,
                         "translate": [50.0, 50.0, 0.0]})
    err = expect_error(write(tmp_path, doc), "obstacles[0].close", "sheet.ply has 1 hole")
    assert "9 columns of the 2.5 m grid" in err.problem
    assert "x 92.5 to 97.5 m, y 102.5 to 107.5 m" in err.problem
    assert "fill_holes = true" in err.problem
    # Filled from its neighbours, the flat sheet is whole again: exactly the slab.
    doc["obstacles"][0]["fill_holes"] = True
    scene = load_scene(write(tmp_path, doc))
    assert scene.obstacles[0].fill_holes is True
    mesh = obstacle_meshes(scene)[0]
    assert mesh.volume == pytest.approx(100.0**2 * (210.0 - 80.0), rel=1e-6)  # floor 200 + 10


def test_two_holes_counted(tmp_path):
    path = _sheet(tmp_path, lambda x, y: np.full_like(x, 80.0), drop={(2, 2), (7, 7), (7, 8)})
    with pytest.raises(Exception) as info:
        obstacle_meshes(scene_of(_below(path), ws_max=WS))
    # 3 x 3 inner columns in cell (2, 2); 3 x 7 in cells (7, 7) and (7, 8), whose shared edge
    # has no triangle either.
    assert "has 2 holes" in str(info.value) and "30 columns" in str(info.value)
    assert str(info.value).count("\n") == 0


def test_columns_beyond_the_outline_are_water(tmp_path):
    # A triangular patch: the half of the square with x + y <= 100 (file frame). Beyond the
    # diagonal there is no seabed: water down to the workspace floor, except within one cell
    # of the outline, where the surface falls to below the floor.
    g = np.array([[0.0, 0.0, 80.0], [100.0, 0.0, 80.0], [0.0, 100.0, 80.0]])
    trimesh.Trimesh(g, [[0, 2, 1]], process=False).export(tmp_path / "tri.ply")
    sc = scene_of(_below(tmp_path / "tri.ply", (50.0, 50.0, 0.0), pitch=2.0), ws_max=WS)
    mesh = obstacle_meshes(sc)[0]
    assert mesh.is_watertight
    inside = [[50 + 30, 50 + 30, 100], [50 + 10, 50 + 80, 119], [50 + 47, 50 + 47, 81]]
    beyond = [[50 + 60, 50 + 60, 119], [50 + 99, 50 + 99, 100], [50 + 52, 50 + 52, 119]]
    assert solids_contain(sc, inside + beyond).tolist() == [True] * 3 + [False] * 3
    # Seen at 100 m deep, the rock's footprint is the triangle's 5000 m^2, within one cell
    # (2 m) along the 141 m diagonal: counted on a 1 m lattice of the patch.
    g = np.arange(50.5, 150.0, 1.0)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 100.0)])
    area = float(solids_contain(sc, pts).sum())
    assert abs(area - 5000.0) <= 100 * math.sqrt(2) * 2.0
    # The volume: the triangle times 130 - 80, the other half of the box as the 5 m slab
    # below the workspace floor (125 to 130 m), and the rim within a cell of the diagonal.
    assert abs(mesh.volume - (5000 * 50 + 5000 * 5)) <= 100 * math.sqrt(2) * 2.0 * 55


def test_below_translate_is_free_and_the_workspace_sets_the_floor(tmp_path):
    path = _sheet(tmp_path, lambda x, y: 70.0 + 5 * np.sin(x / 17.0) * np.cos(y / 23.0))
    shapes._sheet_columns.cache_clear()
    a = obstacle_meshes(scene_of(_below(path, (50.0, 50.0, 0.0)), ws_max=WS))[0]
    b = obstacle_meshes(scene_of(_below(path, (60.0, 40.0, 5.0)), ws_max=(200.0, 200.0, 150.0)))[0]
    assert shapes._sheet_columns.cache_info().hits == 1 and shapes._sheet_columns.cache_info().misses == 1
    top_a = a.vertices[a.vertices[:, 2] < 100]
    top_b = b.vertices[b.vertices[:, 2] < 100]
    assert np.allclose(top_b, top_a + [10.0, -10.0, 5.0], rtol=0, atol=1e-9)
    assert a.bounds[1][2] == 130.0 and b.bounds[1][2] == 160.0


def test_sheet_top_is_the_shallowest_hit(tmp_path):
    # Two parallel sheets (a sheet and a stray copy 20 m deeper) close below the upper one.
    one = _sheet(tmp_path, lambda x, y: np.full_like(x, 60.0), name="a.ply")
    two = _sheet(tmp_path, lambda x, y: np.full_like(x, 80.0), name="b.ply")
    both = trimesh.util.concatenate([trimesh.load(one), trimesh.load(two)])
    both.export(tmp_path / "both.ply")
    mesh = obstacle_meshes(scene_of(_below(tmp_path / "both.ply"), ws_max=WS))[0]
    assert mesh.volume == pytest.approx(100.0**2 * (130.0 - 60.0), rel=1e-6)


def test_a_vertical_sheet_has_nothing_below_it(tmp_path):
    v = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 0.0, 10.0]])
    trimesh.Trimesh(v + 100, [[0, 1, 2]], process=False).export(tmp_path / "wall.ply")
    doc = with_obstacle({"type": "mesh", "file": "wall.ply", "close": "below", "pitch": 1.0})
    expect_error(write(tmp_path, doc), "obstacles[0].close", "covers no area seen from above")


def test_fill_from_neighbours():
    top = np.full((5, 5), 10.0)
    top[:, 3:] = 20.0
    holes = np.zeros((5, 5), dtype=bool)
    holes[2, 2] = True
    top[2, 2] = np.nan
    got = fill_from_neighbours(top, holes)
    assert got[2, 2] == pytest.approx((5 * 10.0 + 3 * 20.0) / 8, abs=1e-12)
    assert np.array_equal(np.delete(got.ravel(), 12), np.delete(top.ravel(), 12))


@pytest.mark.parametrize("o,key,word", [
    ({"close": "below"}, "obstacles[0].pitch", "missing"),
    ({"close": "below", "pitch": 0.0}, "obstacles[0].pitch", "> 0"),
    ({"close": "hull", "fill_holes": True}, "obstacles[0].fill_holes", 'only to close = "below"'),
    ({"close": "below", "pitch": 1.0, "fill_holes": 1}, "obstacles[0].fill_holes", "true or false"),
    ({"close": "hull", "pitch": 1.0}, "obstacles[0].pitch", 'close = "voxel" or close = "below"'),
    ({"close": "below", "pitch": 1e-3}, "obstacles[0].pitch", "raise the pitch"),
])
def test_bad_below_keys(tmp_path, o, key, word):
    _sheet(tmp_path, lambda x, y: np.full_like(x, 80.0))
    doc = with_obstacle({"type": "mesh", "file": "sheet.ply", **o})
    expect_error(write(tmp_path, doc), key, word)


# --------------------------------------------------------------------------- up_axis

TETRA = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 3.0)]


def _tetra_dae(tmp_path, up: str | None, name="tetra.dae") -> object:
    """A hand-written COLLADA file: one tetrahedron, volume 1, faces outward in its own frame,
    with ``<up_axis>up</up_axis>`` (none when ``up`` is None)."""
    pos = " ".join(f"{c:g}" for v in TETRA for c in v)
    axis = f"<up_axis>{up}</up_axis>" if up else ""
    text = f"""<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
 <asset><unit name="meter" meter="1"/>{axis}</asset>
 <library_geometries><geometry id="g"><mesh>
  <source id="p"><float_array id="pa" count="12">{pos}</float_array>
   <technique_common><accessor source="#pa" count="4" stride="3">
    <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
   </accessor></technique_common></source>
  <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
  <triangles count="4"><input semantic="VERTEX" source="#v" offset="0"/>
   <p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
 </mesh></geometry></library_geometries>
 <library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/></node>
 </visual_scene></library_visual_scenes>
 <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""
    path = tmp_path / name
    path.write_text(text)
    return path


def _vertex_set(mesh) -> set:
    return {tuple(round(c, 9) + 0.0 for c in v) for v in mesh.vertices}


@pytest.mark.parametrize("up,expected", [
    # The file's up axis becomes the scene's -z (up): Z_UP negates z; Y_UP is (x, -z, -y);
    # X_UP is (-y, -z, -x).
    ("Z_UP", {(0, 0, 0), (1, 0, 0), (0, 2, 0), (0, 0, -3)}),
    ("Y_UP", {(0, 0, 0), (1, 0, 0), (0, 0, -2), (0, -3, 0)}),
    ("X_UP", {(0, 0, 0), (0, 0, -1), (-2, 0, 0), (0, -3, 0)}),
    (None, {(0, 0, 0), (1, 0, 0), (0, 0, -2), (0, -3, 0)}),  # no <up_axis>: COLLADA's Y_UP
])
def test_collada_up_axis_lands_exactly(tmp_path, up, expected):
    path = _tetra_dae(tmp_path, up)
    t = np.array([100.0, 100.0, 100.0])
    mesh = obstacle_meshes(scene_of(MeshFile(path, translate=tuple(t))))[0]
    assert _vertex_set(mesh) == {tuple(np.add(v, t)) for v in expected}
    # The up-axis maps mirror coordinates (the scene's x, y, z are east, north, down): the
    # winding is reversed with them, so the solid stays outward with its volume.
    assert mesh.is_volume and mesh.volume == pytest.approx(1.0, abs=1e-12)


def test_scene_up_axis_overrides_the_file(tmp_path):
    path = _tetra_dae(tmp_path, "Y_UP")
    mesh = obstacle_meshes(scene_of(MeshFile(path, up_axis="Z_UP")))[0]
    assert _vertex_set(mesh) == {(0, 0, 0), (1, 0, 0), (0, 2, 0), (0, 0, -3)}
    plain = obstacle_meshes(scene_of(MeshFile(path, up_axis="Z_DOWN")))[0]
    assert _vertex_set(plain) == set(TETRA)
    # Other formats are read in the scene's frame unless told.
    trimesh.Trimesh(TETRA, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).export(tmp_path / "t.stl")
    assert _vertex_set(obstacle_meshes(scene_of(MeshFile(tmp_path / "t.stl")))[0]) == set(TETRA)
    zup = obstacle_meshes(scene_of(MeshFile(tmp_path / "t.stl", up_axis="Z_UP")))[0]
    assert _vertex_set(zup) == {(0, 0, 0), (1, 0, 0), (0, 2, 0), (0, 0, -3)}
    assert zup.volume == pytest.approx(1.0, abs=1e-12)


def test_a_z_up_terrain_sheet_lands_right_side_up(tmp_path):
    # A Z-up sheet at elevation -40 m with a 10 m mound: the scene's seabed is 40 m deep and
    # the mound rises to 30 m deep (up is -z), not down to 50 m.
    path = tmp_path / "zup.dae"
    g = np.linspace(-50.0, 50.0, 21)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    z = -40.0 + 10.0 * np.exp(-(gx**2 + gy**2) / 200.0)
    idx = np.arange(21 * 21).reshape(21, 21)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    sheet = trimesh.Trimesh(np.column_stack([gx.ravel(), gy.ravel(), z.ravel()]),
                            np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])]),
                            process=False)
    text = trimesh.exchange.dae.export_collada(sheet).decode().replace("Y_UP", "Z_UP")
    path.write_text(text)
    sc = scene_of(MeshFile(path, translate=(50.0, 50.0, 0.0), close="below", pitch=1.0),
                  ws_max=(100.0, 100.0, 45.0))
    got = solids_contain(sc, [[50, 50, 30.5], [50, 50, 29.5], [5, 5, 40.5], [5, 5, 39.5]])
    assert got.tolist() == [True, False, True, False]


def test_bad_collada_up_axis_names_the_key(tmp_path):
    _tetra_dae(tmp_path, "W_UP", name="bad.dae")
    doc = with_obstacle({"type": "mesh", "file": "bad.dae", "translate": [100, 100, 100]})
    expect_error(write(tmp_path, doc), "obstacles[0].up_axis", "is not X_UP, Y_UP or Z_UP")
    doc["obstacles"][0]["up_axis"] = "Z_UP"  # the scene's word overrides the file's
    load_scene(write(tmp_path, doc))
    assert len(obstacle_meshes(load_scene(write(tmp_path, doc)))) == 1


# --------------------------------------------------------------------------- rotate, scale, translate


def test_rotate_90_about_z_is_exact():
    r = rotation_matrix((0.0, 0.0, 90.0))
    assert np.abs(r @ [1.0, 0.0, 0.0] - [0.0, 1.0, 0.0]).max() <= 1e-9
    assert np.abs(rotation_matrix((90.0, 0.0, 0.0)) @ [0.0, 1.0, 0.0] - [0.0, 0.0, 1.0]).max() <= 1e-9
    assert np.abs(rotation_matrix((0.0, 90.0, 0.0)) @ [0.0, 0.0, 1.0] - [1.0, 0.0, 0.0]).max() <= 1e-9
    # Fixed axes, x first: x 90 then z 90 takes y to z (about x) and z stays z (about z).
    assert np.abs(rotation_matrix((90.0, 0.0, 90.0)) @ [0.0, 1.0, 0.0] - [0.0, 0.0, 1.0]).max() <= 1e-9
    assert np.abs(rotation_matrix((90.0, 0.0, 90.0)) @ [1.0, 0.0, 0.0] - [0.0, 1.0, 0.0]).max() <= 1e-9
    assert np.allclose(rotation_matrix((0.0, 0.0, 30.0)) @ [1.0, 0.0, 0.0],
                       [math.sqrt(3) / 2, 0.5, 0.0], rtol=0, atol=1e-15)


def _tetra_stl(tmp_path):
    trimesh.Trimesh(TETRA, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).export(tmp_path / "t.stl")
    return tmp_path / "t.stl"


def test_scale_then_rotate_then_translate(tmp_path):
    path = _tetra_stl(tmp_path)
    # (1, 0, 0): scaled by (2, 1, 1) to (2, 0, 0), turned 90 degrees about z to (0, 2, 0),
    # then moved by (10, 20, 30). Translating before the turn would give (-20, 12, 30).
    mesh = obstacle_meshes(scene_of(MeshFile(path, scale=(2.0, 1.0, 1.0), rotate=(0.0, 0.0, 90.0),
                                             translate=(10.0, 20.0, 30.0))))[0]
    got = _vertex_set(mesh)
    assert (10.0, 22.0, 30.0) in got and (8.0, 20.0, 30.0) in got  # (0, 2, 0) -> (-2, 0, 0)
    assert got == {(10, 20, 30), (10, 22, 30), (8, 20, 30), (10, 20, 33)}
    assert mesh.volume == pytest.approx(2.0, abs=1e-12)


def test_a_gazebo_pose_maps_to_rotate_and_translate(tmp_path):
    # Gazebo (Z-up, z = elevation) places a model's vertex v at R v + p with
    # R = Rz(yaw) Ry(pitch) Rx(roll); the scene's point is that with z negated. The keys:
    # up_axis = "Z_UP", rotate = [-roll, -pitch, yaw] (degrees), translate = [x, y, -z].
    roll, pitch, yaw = 10.0, -25.0, 57.0
    p = np.array([30.0, -12.0, -45.0])

    def rot(axis, deg):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
                "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
                "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]

    r = rot("z", yaw) @ rot("y", pitch) @ rot("x", roll)
    gazebo = (np.array(TETRA) @ r.T + p) * [1.0, 1.0, -1.0]
    mesh = obstacle_meshes(scene_of(MeshFile(_tetra_stl(tmp_path), up_axis="Z_UP",
                                             rotate=(-roll, -pitch, yaw),
                                             translate=(p[0], p[1], -p[2]))))[0]
    assert np.abs(np.sort(mesh.vertices, axis=0) - np.sort(gazebo, axis=0)).max() <= 1e-9


def test_scene_reads_placement_keys(tmp_path):
    _tetra_stl(tmp_path)
    doc = with_obstacle({"type": "mesh", "file": "t.stl", "up_axis": "Y_UP",
                         "scale": [4, 4, 1], "rotate": [0, 0, 90.0], "translate": [100, 100, 100]})
    o = load_scene(write(tmp_path, doc)).obstacles[0]
    assert (o.up_axis, o.scale, o.rotate) == ("Y_UP", (4.0, 4.0, 1.0), (0.0, 0.0, 90.0))
    doc["obstacles"][0] = {"type": "mesh", "file": "t.stl", "translate": [100, 100, 100]}
    o = load_scene(write(tmp_path, doc)).obstacles[0]
    assert (o.up_axis, o.scale, o.rotate, o.fill_holes) == (None, 1.0, (0.0, 0.0, 0.0), False)


@pytest.mark.parametrize("o,key,word", [
    ({"rotate": [0, 90]}, "obstacles[0].rotate", "must be a list of 3 numbers, got a list of 2"),
    ({"rotate": [0, "90", 0]}, "obstacles[0].rotate[1]", "must be a number"),
    ({"rotate": [0, float("nan"), 0]}, "obstacles[0].rotate[1]", "must be finite"),
    ({"rotate": [0, 0, 400]}, "obstacles[0].rotate[2]", "-360..360"),
    ({"rotate": 90}, "obstacles[0].rotate", "must be a list of 3 numbers"),
    ({"up_axis": "z_up"}, "obstacles[0].up_axis", "must be one of Z_UP, Y_UP, X_UP, Z_DOWN"),
    ({"up_axis": 2}, "obstacles[0].up_axis", "must be a string"),
    ({"scale": [1, 1]}, "obstacles[0].scale", "must be a list of 3 numbers"),
    ({"scale": [1, 0, 1]}, "obstacles[0].scale[1]", "> 0"),
    ({"scale": [1, float("inf"), 1]}, "obstacles[0].scale[1]", "must be finite"),
    ({"scale": "2"}, "obstacles[0].scale", "a number or a list of 3 numbers"),
    ({"scale": -1.0}, "obstacles[0].scale", "> 0"),
])
def test_bad_placement_keys(tmp_path, o, key, word):
    _tetra_stl(tmp_path)
    doc = with_obstacle({"type": "mesh", "file": "t.stl", "translate": [100, 100, 100], **o})
    expect_error(write(tmp_path, doc), key, word)
