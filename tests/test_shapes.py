"""uwcover/geometry/shapes.py: each obstacle as a closed mesh: analytic volumes, mesh files, example scenes."""
from __future__ import annotations

import math
import runpy

import numpy as np
import pytest
import trimesh

from tests.conftest import SCENES
from tests.obstacles import scene_of
from uwcover.geometry.shapes import CYLINDER_SECTIONS, obstacle_meshes
from uwcover.geometry.world import solids_contain
from uwcover.scene import Box, Cylinder, Heightfield, MeshFile, Sphere, load_scene


# --------------------------------------------------------------------------- primitives


def test_icosphere_volume_within_inscribed_polyhedron_bound():
    r, c = 7.5, (20.0, 30.0, 40.0)
    mesh = obstacle_meshes(scene_of(Sphere(c, r)))[0]
    assert mesh.is_watertight and mesh.is_volume
    # Vertices lie on the sphere, so the solid is inscribed: it holds the ball of radius rho*r,
    # rho = the smallest distance from the centre to a face plane (0.99886 at subdivision 4).
    assert np.allclose(np.linalg.norm(mesh.vertices - c, axis=1), r, rtol=1e-12)
    n = mesh.face_normals
    rho = np.min(np.einsum("ij,ij->i", n, mesh.triangles[:, 0] - c)) / r
    assert 0.9988 < rho < 1.0
    exact = 4.0 / 3.0 * math.pi * r**3
    # Tolerance: rho^3 = 0.99659, i.e. the volume is at most 0.35 % short, never over.
    assert rho**3 * exact <= mesh.volume < exact
    assert mesh.volume == pytest.approx(exact, rel=3.5e-3)


def test_box_volume_is_exact():
    mesh = obstacle_meshes(scene_of(Box((1.0, -2.0, 3.0), (4.5, 8.0, 3.25))))[0]
    assert mesh.is_volume
    assert mesh.volume == pytest.approx(3.5 * 10.0 * 0.25, rel=1e-12)
    assert np.array_equal(mesh.bounds, [[1.0, -2.0, 3.0], [4.5, 8.0, 3.25]])


def test_cylinder_volume_is_the_inscribed_prism():
    r, h, n = 6.0, 11.0, CYLINDER_SECTIONS
    mesh = obstacle_meshes(scene_of(Cylinder((50.0, 50.0, 50.0), r, h)))[0]
    assert mesh.is_volume
    prism = n / 2 * math.sin(2 * math.pi / n) * r**2 * h  # a regular n-gon inscribed in the circle
    assert mesh.volume == pytest.approx(prism, rel=1e-12)
    # Tolerance against pi r^2 h: 1 - (n / 2pi) sin(2pi / n) = 0.1606 % for n = 64, never over.
    exact = math.pi * r**2 * h
    assert exact * (1 - 1.61e-3) < mesh.volume < exact


def test_tilted_cylinder_respects_centre_and_axis():
    c = np.array([80.0, 90.0, 100.0])
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    r, h, eps = 10.0, 30.0, 0.01
    sc = scene_of(Cylinder(tuple(c), r, h, tuple(axis)))
    perp = np.cross(axis, [0.0, 0.0, 1.0])
    perp /= np.linalg.norm(perp)
    apothem = r * math.cos(math.pi / CYLINDER_SECTIONS)  # inscribed polygon: nearest side
    inside = [c, c + axis * (h / 2 - eps), c - axis * (h / 2 - eps),
              c + perp * (apothem - eps), c + axis * (h / 2 - eps) + perp * (apothem - eps)]
    outside = [c + axis * (h / 2 + eps), c - axis * (h / 2 + eps), c + perp * (r + eps),
               c + np.cross(axis, perp) * (r + eps)]
    got = solids_contain(sc, np.array(inside + outside))
    assert got.tolist() == [True] * len(inside) + [False] * len(outside)
    # The same cylinder along z would contain c + (0, 0, h/2 - eps): the axis really turned it.
    assert solids_contain(sc, [c + [0.0, 0.0, h / 2 - eps]]).tolist() == [False]


# --------------------------------------------------------------------------- mesh and grid files


@pytest.mark.parametrize("ext", ["stl", "obj", "ply", "glb", "off"])
def test_mesh_file_through_a_scene_is_scaled_then_translated(tmp_path, ext):
    # A 2 x 4 x 6 box with one corner at the origin: every coordinate is exact in float32.
    box = trimesh.creation.box(extents=[2.0, 4.0, 6.0])
    box.apply_translation([1.0, 2.0, 3.0])
    box.export(tmp_path / f"part.{ext}")
    (tmp_path / "s.toml").write_text(f"""
[workspace]
min = [0, 0, 0]
max = [100, 100, 100]
[[ships]]
position = [5, 5, 0]
robots = 1
[[obstacles]]
type = "mesh"
file = "part.{ext}"
scale = 2.5
translate = [10, 20, 30]
""")
    scene = load_scene(tmp_path / "s.toml")
    assert scene.obstacles[0] == MeshFile(tmp_path / f"part.{ext}", 2.5, (10.0, 20.0, 30.0))
    mesh = obstacle_meshes(scene)[0]
    assert np.array_equal(mesh.bounds, [[10.0, 20.0, 30.0], [15.0, 30.0, 45.0]])
    assert mesh.volume == pytest.approx(2.5**3 * 48.0, rel=1e-12)
    pts = [[12.5, 25.0, 37.5], [15.0 + 1e-3, 25.0, 37.5], [12.5, 20.0 - 1e-3, 37.5]]
    assert solids_contain(scene, pts).tolist() == [True, False, False]


def test_inside_out_mesh_file_is_turned_outward(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=3.0)
    sphere.invert()
    sphere.export(tmp_path / "inv.stl")
    sc = scene_of(MeshFile(tmp_path / "inv.stl", 1.0, (50.0, 50.0, 50.0)))
    mesh = obstacle_meshes(sc)[0]
    assert mesh.is_volume
    assert mesh.volume == pytest.approx(trimesh.creation.icosphere(2, 3.0).volume, rel=1e-6)


def test_rewritten_grid_is_read_again(tmp_path):
    path = tmp_path / "g.npy"
    sc = scene_of(Heightfield(path, (10.0, 10.0)))
    np.save(path, np.full((3, 3), 100.0))
    first = obstacle_meshes(sc)[0].volume
    np.save(path, np.full((3, 3), 150.0))
    second = obstacle_meshes(sc)[0].volume
    assert (first, second) == pytest.approx((400.0 * 110.0, 400.0 * 60.0), rel=1e-12)


# --------------------------------------------------------------------------- the example scenes


def test_rocks_scene_meshes():
    scene = load_scene(SCENES / "rocks.toml")
    meshes = obstacle_meshes(scene)
    assert [o.kind for o in scene.obstacles] == ["box", "mesh", "mesh", "mesh"]
    assert all(m.is_watertight and m.is_volume for m in meshes)
    rock_file = trimesh.load(SCENES / "meshes" / "rock.stl", force="mesh")
    for o, m in zip(scene.obstacles[1:3], meshes[1:3]):
        assert m.volume == pytest.approx(o.scale**3 * rock_file.volume, rel=1e-9)
        assert np.allclose(m.bounds, o.scale * rock_file.bounds + o.translate, rtol=0, atol=1e-4)
    # The arch: a 60 x 20 x 30 m block less a semicircular tunnel of radius 18 m whose arc is
    # the inscribed 32-gon (the rectangle's corners at 45 and 135 degrees are arc vertices
    # already), 0.16 % smaller than the round tunnel. The OBJ stores 8 decimals.
    w, h, r, t = 60.0, 30.0, 18.0, 20.0
    full_tunnel, polygon_tunnel = math.pi * r**2 / 2, 32 / 2 * r**2 * math.sin(math.pi / 32)
    assert meshes[3].volume == pytest.approx(t * (w * h - polygon_tunnel), rel=1e-9)
    assert meshes[3].volume > t * (w * h - full_tunnel)
    assert np.array_equal(meshes[3].bounds, [[120.0, 90.0, 122.0], [180.0, 110.0, 152.0]])
    # Feet sunk into the seabed: a point in the overlap is solid; the tunnel is free water.
    assert solids_contain(scene, [[125.0, 100.0, 151.0], [150.0, 100.0, 145.0]]).tolist() == [True, False]


def test_example_meshes_are_what_the_script_makes():
    ns = runpy.run_path(str(SCENES / "meshes" / "make_meshes.py"))
    rock = trimesh.load(SCENES / "meshes" / "rock.stl", force="mesh")
    made = ns["rock"]()
    assert rock.volume == pytest.approx(made.volume, rel=1e-6)  # the file stores float32
    from scipy.spatial import cKDTree

    gap, _ = cKDTree(rock.vertices).query(made.vertices)
    assert len(rock.vertices) == len(made.vertices) and gap.max() < 1e-6
    arch = trimesh.load(SCENES / "meshes" / "arch.obj", force="mesh")
    assert arch.volume == pytest.approx(ns["arch"]().volume, rel=1e-9)
