"""Obstacle geometry against known answers: analytic volumes, the triangulated seabed against a
brute-force depth, per-obstacle occupancy, mesh files through a scene, the example scenes."""
from __future__ import annotations

import math
import runpy
from pathlib import Path

import numpy as np
import pytest
import trimesh

from uwcover.scene import (
    Box,
    Cylinder,
    Heightfield,
    MeshFile,
    Scene,
    Ship,
    Sphere,
    Workspace,
    load_scene,
    paper_robot,
)
from uwcover.scene.meshes import (
    CYLINDER_SECTIONS,
    SEABED_FLOOR_MARGIN,
    combined_mesh,
    heightfield_solid,
    load_depth_grid,
    obstacle_meshes,
    occupancy,
    solids_contain,
    surface_depth,
)

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
F32 = 2e-5  # [m] float32 spacing of coordinates below 200 m is 1.5e-5: the ray scene's precision


def scene_of(*obstacles, ws_max=(200.0, 200.0, 200.0)) -> Scene:
    return Scene(name="t", path=None, sha256="", seed=0, dt=1.0, time_limit_s=1e6,
                 workspace=Workspace((0.0, 0.0, 0.0), ws_max),
                 ships=(Ship("p1", (1.0, 1.0, 0.0), (paper_robot(1),)),), obstacles=obstacles)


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


def test_overlap_of_two_obstacles_is_inside():
    # A sphere half inside a box: ray parity on the union counts the overlap twice (outside),
    # per-obstacle occupancy does not.
    sc = scene_of(Box((0.0, 0.0, 0.0), (20.0, 20.0, 20.0)), Sphere((20.0, 10.0, 10.0), 6.0))
    # Off the diagonal x = y = z: the rays run along about (1, 1, 1), away from box corners.
    overlap, box_only, sphere_only, free = [17, 10, 10], [5, 8, 3], [23, 10, 10], [30, 10, 10]
    pts = np.array([overlap, box_only, sphere_only, free], dtype=float)
    assert solids_contain(sc, pts).tolist() == [True, True, True, False]
    assert occupancy(sc, pts).tolist() == [[True, True, False, False], [True, False, True, False]]
    from uwcover._open3d import o3d

    union = combined_mesh(sc)
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(union.vertices.astype(np.float32)),
                     o3d.core.Tensor(union.faces.astype(np.uint32)))
    parity = rs.compute_occupancy(o3d.core.Tensor(pts.astype(np.float32)), nsamples=3).numpy()
    assert parity.tolist() == [0, 1, 1, 0]  # why occupancy is per obstacle


def test_no_points_and_no_obstacles():
    assert solids_contain(scene_of(Sphere((5.0, 5.0, 5.0), 1.0)), np.zeros((0, 3))).shape == (0,)
    assert solids_contain(scene_of(), [[5.0, 5.0, 5.0]]).tolist() == [False]
    assert len(combined_mesh(scene_of()).faces) == 0


# --------------------------------------------------------------------------- heightfields


def brute_depth(depth, cell, origin, x, y):
    """Depth of the triangulated surface by looping over triangles (diagonal (i,j)-(i+1,j+1))."""
    nx, ny = depth.shape
    for i in range(nx - 1):
        for j in range(ny - 1):
            p = lambda a, b: (origin[0] + a * cell[0], origin[1] + b * cell[1], depth[a, b])  # noqa: E731
            for tri in ((p(i, j), p(i + 1, j), p(i + 1, j + 1)), (p(i, j), p(i + 1, j + 1), p(i, j + 1))):
                (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = tri
                det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
                l1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / det
                l2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / det
                if l1 >= -1e-12 and l2 >= -1e-12 and l1 + l2 <= 1 + 1e-12:
                    return z0 + l1 * (z1 - z0) + l2 * (z2 - z0)
    return math.nan


def test_heightfield_solid_is_a_closed_volume():
    rng = np.random.default_rng(1)
    mesh = heightfield_solid(rng.uniform(10, 90, (7, 5)), (3.0, 4.0), (-5.0, 2.0), 120.0)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    assert mesh.volume > 0
    assert mesh.euler_number == 2


@pytest.mark.parametrize("shape,cell", [((2, 2), (1.0, 1.0)), ((11, 7), (2.5, 4.0)), ((40, 3), (0.5, 10.0))])
def test_flat_seabed_volume_is_exact(shape, cell):
    depth, floor = 35.0, 70.0
    mesh = heightfield_solid(np.full(shape, depth), cell, (3.0, -4.0), floor)
    area = (shape[0] - 1) * cell[0] * (shape[1] - 1) * cell[1]
    assert mesh.volume == pytest.approx(area * (floor - depth), rel=1e-12)


def test_tilted_plane_volume_is_analytic():
    # depth = a + b x + c y is linear: the triangles reproduce it exactly, and the solid's volume
    # is area * (floor - depth at the centroid of the rectangle).
    a, b, c, cell, origin, shape, floor = 40.0, 0.3, -0.2, (2.0, 3.0), (10.0, 20.0), (16, 9), 150.0
    x = origin[0] + cell[0] * np.arange(shape[0])
    y = origin[1] + cell[1] * np.arange(shape[1])
    depth = a + b * x[:, None] + c * y[None, :]
    mesh = heightfield_solid(depth, cell, origin, floor)
    lx, ly = cell[0] * (shape[0] - 1), cell[1] * (shape[1] - 1)
    xc, yc = origin[0] + lx / 2, origin[1] + ly / 2
    assert mesh.volume == pytest.approx(lx * ly * (floor - (a + b * xc + c * yc)), rel=1e-12)


def test_bumpy_volume_is_the_sum_of_triangle_prisms():
    rng = np.random.default_rng(5)
    d = rng.uniform(20, 80, (9, 13))
    cell, floor = (3.0, 2.0), 100.0
    mesh = heightfield_solid(d, cell, (0.0, 0.0), floor)
    # Each cell: two triangles of area A/2 under floor minus the mean of their three depths.
    A = cell[0] * cell[1]
    za, zb, zc, zd = d[:-1, :-1], d[1:, :-1], d[1:, 1:], d[:-1, 1:]
    expected = np.sum(A * floor - A / 6 * (2 * za + zb + 2 * zc + zd))
    assert mesh.volume == pytest.approx(expected, rel=1e-12)


def _bumpy():
    rng = np.random.default_rng(11)
    depth = 60 + 15 * rng.standard_normal((14, 10))
    return depth, (7.0, 5.0), (12.0, -8.0)


def test_surface_depth_matches_brute_force():
    depth, cell, origin = _bumpy()
    rng = np.random.default_rng(12)
    xy = np.column_stack([rng.uniform(origin[0], origin[0] + 13 * cell[0], 300),
                          rng.uniform(origin[1], origin[1] + 9 * cell[1], 300)])
    xy = np.vstack([xy, [origin[0] + 13 * cell[0], origin[1] + 9 * cell[1]], origin])  # corners
    expected = [brute_depth(depth, cell, origin, x, y) for x, y in xy]
    assert np.allclose(surface_depth(depth, cell, origin, xy), expected, rtol=0, atol=1e-9)
    outside = surface_depth(depth, cell, origin, [[origin[0] - 1, origin[1]], [origin[0], 1e3]])
    assert np.isnan(outside).all()


@pytest.mark.parametrize("aligned", [False, True])
def test_occupancy_just_above_and_below_a_bumpy_seabed(tmp_path, aligned):
    depth, cell, origin = _bumpy()
    np.save(tmp_path / "g.npy", depth)
    sc = scene_of(Heightfield(tmp_path / "g.npy", cell, origin))
    rng = np.random.default_rng(13)
    if aligned:  # grid nodes, cell edges and diagonals: rays meet vertices and edges there
        u, v = np.meshgrid(np.arange(0.5, 12.6, 0.5), np.arange(0.5, 8.6, 0.5), indexing="ij")
        xy = np.column_stack([origin[0] + cell[0] * u.ravel(), origin[1] + cell[1] * v.ravel()])
    else:
        xy = np.column_stack([rng.uniform(origin[0], origin[0] + 13 * cell[0], 400),
                              rng.uniform(origin[1], origin[1] + 9 * cell[1], 400)])
    z = np.array([brute_depth(depth, cell, origin, x, y) for x, y in xy])
    delta = 0.01  # [m], 500 times the float32 precision of the ray scene
    below = solids_contain(sc, np.column_stack([xy, z + delta]))
    above = solids_contain(sc, np.column_stack([xy, z - delta]))
    assert below.all(), f"{(~below).sum()} of {len(z)} points under the seabed came out free"
    assert not above.any(), f"{above.sum()} of {len(z)} points over the seabed came out solid"
    floor = max(depth.max(), 200.0) + SEABED_FLOOR_MARGIN
    assert not solids_contain(sc, np.column_stack([xy, np.full(len(xy), floor + delta)])).any()


def test_load_depth_grid_converts_to_float(tmp_path):
    np.save(tmp_path / "g.npy", np.array([[1, 2], [3, 4]], dtype=np.int16))
    grid = load_depth_grid(Heightfield(tmp_path / "g.npy", (1.0, 1.0)), "s.toml", "obstacles[0]")
    assert grid.dtype == np.float64 and grid.tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_rewritten_grid_is_read_again(tmp_path):
    path = tmp_path / "g.npy"
    sc = scene_of(Heightfield(path, (10.0, 10.0)))
    np.save(path, np.full((3, 3), 100.0))
    first = obstacle_meshes(sc)[0].volume
    np.save(path, np.full((3, 3), 150.0))
    second = obstacle_meshes(sc)[0].volume
    assert (first, second) == pytest.approx((400.0 * 110.0, 400.0 * 60.0), rel=1e-12)


# --------------------------------------------------------------------------- mesh files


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


# --------------------------------------------------------------------------- the example scenes


def test_seabed_scene_volume_is_the_grid_integral():
    scene = load_scene(SCENES / "seabed.toml")
    (seabed,) = scene.obstacles
    mesh = obstacle_meshes(scene)[0]
    assert mesh.is_watertight and mesh.is_volume
    d = load_depth_grid(seabed, "seabed.toml", "obstacles[0]")
    assert d.shape == (120, 91)
    floor = max(d.max(), scene.workspace.max[2]) + SEABED_FLOOR_MARGIN
    dx, dy = seabed.cell
    area = (d.shape[0] - 1) * dx * (d.shape[1] - 1) * dy
    assert (area, scene.workspace.max[:2]) == (297.5 * 225.0, (297.5, 225.0))  # grid = workspace
    trapezoid = area * floor - np.trapezoid(np.trapezoid(d, dx=dy, axis=1), dx=dx)
    # Split along (i, j)-(i+1, j+1), a cell's surface lies A/12 (za - zb + zc - zd) deeper on
    # average than the trapezoid rule's: that is the whole difference, below 1e-5 of the volume.
    za, zb, zc, zd = d[:-1, :-1], d[1:, :-1], d[1:, 1:], d[:-1, 1:]
    diagonal = dx * dy / 12 * np.sum(za - zb + zc - zd)
    assert mesh.volume == pytest.approx(trapezoid - diagonal, rel=1e-12)
    assert mesh.volume == pytest.approx(trapezoid, rel=1e-5)
    # Both ships float: the seabed is deeper than z = 0 under them.
    ships = np.array([s.position for s in scene.ships])
    assert (surface_depth(d, seabed.cell, seabed.origin, ships[:, :2]) > 50.0).all()
    assert not solids_contain(scene, ships).any()
    assert d.max() < scene.workspace.max[2]  # the deepest point lies inside the workspace


def test_seabed_grid_is_the_documented_transform_of_the_sample_data():
    from matplotlib import cbook

    with cbook.get_sample_data("topobathy.npz") as data:
        topo = np.asarray(data["topo"], dtype=np.float64)
    with np.load(SCENES / "grids" / "georgia.npz") as f:
        depth = f["depth"]
    assert np.array_equal(depth, np.maximum(-topo / 5.0, -5.0).T.astype(np.float32))
    assert depth.max() == pytest.approx(1437.0 / 5, abs=1e-4)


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
