"""uwcover/geometry/heightfield.py: reading depth grids, the triangulated seabed and its closed solid."""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import SCENES
from tests.obstacles import brute_depth, bumpy_seabed
from tests.scene_files import with_obstacle, write
from uwcover.geometry.heightfield import SEABED_FLOOR_MARGIN, heightfield_solid, load_depth_grid, surface_depth
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.geometry.world import solids_contain
from uwcover.scene import Heightfield, load_scene


# --------------------------------------------------------------------------- the solid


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


def test_surface_depth_matches_brute_force():
    depth, cell, origin = bumpy_seabed()
    rng = np.random.default_rng(12)
    xy = np.column_stack([rng.uniform(origin[0], origin[0] + 13 * cell[0], 300),
                          rng.uniform(origin[1], origin[1] + 9 * cell[1], 300)])
    xy = np.vstack([xy, [origin[0] + 13 * cell[0], origin[1] + 9 * cell[1]], origin])  # corners
    expected = [brute_depth(depth, cell, origin, x, y) for x, y in xy]
    assert np.allclose(surface_depth(depth, cell, origin, xy), expected, rtol=0, atol=1e-9)
    outside = surface_depth(depth, cell, origin, [[origin[0] - 1, origin[1]], [origin[0], 1e3]])
    assert np.isnan(outside).all()


# --------------------------------------------------------------------------- the grid file


def test_load_depth_grid_converts_to_float(tmp_path):
    np.save(tmp_path / "g.npy", np.array([[1, 2], [3, 4]], dtype=np.int16))
    grid = load_depth_grid(Heightfield(tmp_path / "g.npy", (1.0, 1.0)), "s.toml", "obstacles[0]")
    assert grid.dtype == np.float64 and grid.tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_npz_with_several_arrays_and_a_key(tmp_path):
    np.savez(tmp_path / "g.npz", other=np.zeros((3, 3)), depth=np.full((4, 6), 150.0))
    doc = with_obstacle({"type": "heightfield", "file": "g.npz", "key": "depth", "cell": [50.0, 40.0]})
    scene = load_scene(write(tmp_path, doc))
    # Floor at max(150, 200) + 10: the solid spans 150 m x 200 m x (210 - 150) m.
    assert obstacle_meshes(scene)[0].volume == pytest.approx(150.0 * 200.0 * 60.0, rel=1e-12)


# --------------------------------------------------------------------------- the example scene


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
