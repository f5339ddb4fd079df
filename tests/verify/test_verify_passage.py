"""The body's flood crosses no wall (``verify.passage``): robot positions are joined leaf by
leaf, so a wall thinner than a voxel, which the voxel flood stepped over, seals; a slit the
body fits through stays open. Known answers on tiny scenes, the seabed's knife-edge ridge,
and the slabs' answer equal to the whole grid's."""
from __future__ import annotations

import json

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.passage import LEAVES, _leaf_pairs, leaf_open, piece_radius, slab_body
from uwcover_verify.reach import erosion_radius

HI = (20, 10, 10)
SHIP = ((4.5, 5.5, 0),)


def wall(x0: float, x1: float) -> list[dict]:
    """A wall across the whole workspace between x = x0 and x1 [m]."""
    return [vcases.box((x0, -1, -1), (x1, 11, 11))]


def beyond(v, x: float) -> int:
    cells = v.reach.cells()
    return int((v.grid.centres(cells)[:, 0] > x).sum())


@pytest.mark.parametrize("x0, x1", [(10.0, 10.1), (10.3, 10.35), (10.45, 10.55), (9.9, 10.1)])
def test_a_wall_thinner_than_a_voxel_seals(x0, x1):
    """Walls 5 to 20 cm thick, on a voxel face, through a voxel, over its centre and across
    a face: no voxel centre lies in the 10-20 cm walls but one, so the free space (voxel
    centres) is one component, yet beyond the wall no robot position is reached (the voxel
    flood reached every one of them)."""
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall(x0, x1), body_radius=0.5)
    v = verify.check(vcases.deployment([SHIP[0]], [4.0]), sc, resolution=1.0, los=False)
    assert beyond(v, x1) == 0
    # The side with the ship: every robot position there is reached (x 0..10 minus a body's
    # width at the walls: layers whose leaves keep 0.39 m from the wall and the surface).
    assert beyond(v, -1.0) > 0
    f = v.checks["reachability"].figures
    if x1 - x0 < 0.5 and not (x0 < 10.5 < x1):
        assert f["unreachable_pockets"] == 0        # the voxel centres see no wall


def test_a_slit_the_body_fits_through_stays_open_a_thin_wall_beside_it_does_not_leak():
    """A 4 m wall with a 1.2 m slit (the body, 1 m across, fits), and a second 0.1 m wall
    behind the first with no opening: the slit's far side is reached, the far side of the
    thin wall is not."""
    obstacles = [vcases.box((6, -1, -1), (8, 4.9, 11)), vcases.box((6, 6.1, -1), (8, 11, 11)),
                 vcases.box((14.2, -1, -1), (14.3, 11, 11))]
    sc = vcases.scene(hi=HI, ships=((2.5, 5.5, 0),), obstacles=obstacles, body_radius=0.5)
    v = verify.check(vcases.deployment([(2.5, 5.5, 0)], [4.0]), sc, resolution=1.0, los=False)
    centres = v.grid.centres(v.reach.cells())
    assert np.any((centres[:, 0] > 8) & (centres[:, 0] < 14))
    assert not np.any(centres[:, 0] > 14.3)


def ridge_scene(folder, depth_at_ridge: float):
    """A seabed grid of 2.5 m cells, 30 m deep on both sides of a ridge along x = 10 whose
    vertices are ``depth_at_ridge`` deep: at 0 the ridge meets the sea surface along a line,
    a knife edge 3 m thick at 10 m down (the seabed's fjords)."""
    depth = np.full((9, 5), 30.0)
    depth[4, :] = depth_at_ridge
    np.save(folder / "depth.npy", depth)
    obstacles = [{"type": "heightfield", "file": "depth.npy", "cell": [2.5, 2.5]}]
    return vcases.scene(hi=(20, 10, 32), ships=((4.5, 5.5, 0),), obstacles=obstacles,
                        path=folder / "scene.toml", body_radius=0.5)


@pytest.mark.parametrize("ridge, sealed", [(0.0, True), (1.5, False)])
def test_a_knife_edge_ridge_to_the_surface_seals_a_deeper_one_does_not(tmp_path, ridge, sealed):
    """Ridge vertices at the surface: no way over (the voxel flood stepped across the edge
    near the top, where the rock is thinner than a voxel). Ridge vertices 1.5 m deep: a
    1 m body passes over them (0.5 m from the surface, about 0.5 m above the edge)."""
    sc = ridge_scene(tmp_path, ridge)
    v = verify.check(vcases.deployment([(4.5, 5.5, 5)], [4.0]), sc, resolution=1.0, los=False)
    assert (beyond(v, 11.0) == 0) is sealed
    if not sealed:
        assert beyond(v, 11.0) > 100


def test_slabs_give_the_whole_grids_answer_with_the_wall_on_a_slab_face():
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall(9.95, 10.05) + [vcases.sphere((15, 5, 5), 2.2)],
                      body_radius=0.5)
    dep = vcases.deployment([SHIP[0], (15, 8.5, 2)], [4.0, 4.0])
    one = verify.check(dep, sc, resolution=1.0)
    for block in (10 * 10, 3 * 10 * 10, 10 * 10 * 10):      # slab faces at x = 10 among them
        many = verify.check(dep, sc, resolution=1.0, block_voxels=block)
        assert many.blocks > 1
        assert json.dumps(many.to_json()) == json.dumps(one.to_json())
        assert np.array_equal(many.reach.packed(), one.reach.packed())


def test_leaf_open_is_every_leaf_centre_by_brute_force():
    """The open leaves of voxels round a box agree leaf by leaf with exact distances (leaves
    within float32's slack of ``t``, where either answer is the rule's, are not asked)."""
    sc = vcases.scene(hi=(10, 10, 10), ships=((1, 1, 0),), obstacles=[vcases.box((4.3, 3.7, 2.2), (6.1, 5.2, 7.9))])
    obs = Obstacles.from_scene(sc)
    grid = make_grid((0, 0, 0), (10, 10, 10), 1.0)
    t = piece_radius(erosion_radius(0.5, grid.spacing), grid.spacing)
    cells = np.argwhere(~obs.solid_grid(grid))
    centres = grid.centres(cells)
    full, part, leaves = leaf_open(obs, centres, grid.spacing, t)
    got = np.zeros((len(cells), LEAVES, LEAVES, LEAVES), dtype=bool)
    got[full] = True
    got[part] = leaves
    off = (np.arange(LEAVES) + 0.5) / LEAVES - 0.5
    lo, hi = np.array([4.3, 3.7, 2.2]), np.array([6.1, 5.2, 7.9])
    ii, jj, kk = np.meshgrid(off, off, off, indexing="ij")
    sub = np.stack([ii, jj, kk], axis=-1).reshape(-1, 3)
    pts = (centres[:, None, :] + sub[None]).reshape(-1, 3)
    inside = np.all((pts > lo) & (pts < hi), axis=1)
    dist = np.linalg.norm(np.maximum(np.maximum(lo - pts, pts - hi), 0.0), axis=1)
    clear = np.where(inside, 0.0, np.minimum(dist, pts[:, 2]))
    want = (clear >= t).reshape(got.shape)
    sure = (np.abs(clear - t) > obs.cull_slack).reshape(got.shape)
    assert np.array_equal(got[sure], want[sure])
    assert got.sum() > 0 and (~got).sum() > 0


def test_leaf_pairs_meet_across_a_face_only_where_both_leaves_are_open():
    """Two face layers of leaves: one open leaf each, at (1, 1) and at (2, 2): 26-neighbours
    across the face; at (1, 1) and (3, 1): two apart, no join."""
    a = np.zeros((1, LEAVES, LEAVES), dtype=np.int64)
    b = np.zeros((1, LEAVES, LEAVES), dtype=np.int64)
    a[0, 1, 1], b[0, 2, 2] = 7, 9
    assert _leaf_pairs(a, b).tolist() == [[7, 9]]
    b[0, 2, 2], b[0, 3, 1] = 0, 9
    assert _leaf_pairs(a, b).tolist() == []


def test_a_seed_in_a_split_voxel_takes_the_piece_of_its_own_side():
    """A 5 cm wall through a voxel beside its centre, a 0.25 m body (t = 0.142 m): the voxel
    holds open leaves on both sides, in two pieces, and a point either side of the wall in
    that voxel stands for the piece of its side."""
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=wall(10.55, 10.6), body_radius=0.25)
    obs = Obstacles.from_scene(sc)
    grid = make_grid((0, 0, 0), HI, 1.0)
    free = ~obs.solid_grid(grid)
    t = erosion_radius(0.25, grid.spacing)
    cell = np.array([[10, 5, 5], [10, 5, 5], [3, 5, 5], [17, 5, 5]])
    pts = np.array([[10.2, 5.5, 5.5], [10.9, 5.5, 5.5], [3.5, 5.5, 5.5], [17.5, 5.5, 5.5]])
    body, (piece,) = slab_body(grid, obs, free, t, [(cell, pts)])
    assert body.n >= 2
    assert piece[0] == piece[2] and piece[1] == piece[3] and piece[0] != piece[1]
