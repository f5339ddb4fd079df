"""The verifier's shortcuts for open water give the answers of the full rules.

Robot positions (``verify.reach.robot_positions``) run the body test only on voxels near an
obstacle's bounding box or just under the sea surface, and the refinement of line of sight
(``verify.refine.refine_seen``) lists only voxels near a box: the voxels left out must get
the answer the full rule gives them. Known answers: the body test of every free voxel
(``body_fits``), and the refinement with the shortcut turned off.
"""
from __future__ import annotations

import numpy as np

import uwcover_verify.refine as refine
import vcases
from uwcover_verify.cover import covered_mask
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.reach import body_fits, erosion_radius, near_boxes, robot_positions
from uwcover_verify.sight import seen_mask


def _scene(body_radius=0.5):
    # A sphere on the floor and a box mid-water, in a workspace whose top is the sea surface.
    return vcases.scene(hi=(40, 30, 20), ships=((5, 5, 0),), body_radius=body_radius,
                        obstacles=[vcases.sphere((12, 15, 20), 6.0), vcases.box((26, 8, 6), (31, 14, 11))])


def test_near_boxes_holds_every_centre_within_the_cap_of_a_box():
    sc = _scene()
    grid = make_grid(sc.workspace.min, sc.workspace.max, 1.0)
    obs = Obstacles.from_scene(sc)
    cap = 0.9
    got = near_boxes(grid, obs, cap).reshape(-1)
    p = grid.all_centres()
    want = np.zeros(len(p), dtype=bool)
    wide = np.zeros(len(p), dtype=bool)                # one voxel (1 m) wider
    for lo, hi in obs.boxes:
        want |= np.all((p >= lo - cap) & (p <= hi + cap), axis=1)
        wide |= np.all((p >= lo - cap - 1.0 - 1e-9) & (p <= hi + cap + 1.0 + 1e-9), axis=1)
    assert want.sum() > 1000
    assert not (want & ~got).any()                     # a superset ...
    assert not (got & ~wide).any()                     # ... one voxel wider a side, no more
    assert got.sum() > want.sum()
    assert got.sum() < 0.5 * len(p)


def test_robot_positions_are_the_body_test_of_every_free_voxel():
    sc = _scene(body_radius=2.0)
    for h, dry in ((1.0, 1), (0.5, 3)):
        grid = make_grid(sc.workspace.min, sc.workspace.max, h)
        obs = Obstacles.from_scene(sc)
        t = erosion_radius(2.0, grid.spacing)
        free = ~obs.solid_grid(grid)
        got = robot_positions(grid, obs, free, t)
        want = np.zeros_like(free)
        idx = np.argwhere(free)
        want[tuple(idx.T)] = body_fits(obs, grid.centres(idx), grid.spacing, t)
        assert np.array_equal(got, want)
        # Known figures: the deepest sample of top layer k (sub-box centres three halvings
        # down) lies h (k + 1) - h / 16 deep, against t = 2 - sqrt(3) h / 16: at 1 m layer 0
        # (0.94 m) holds no robot position and layer 1 (1.94 m, t = 1.89 m) is all robot
        # positions; at 0.5 m layers 0 to 2 (up to 1.47 m) none and layer 3 (1.97 m, t =
        # 1.95 m) all, away from the rocks. Beside the rocks free voxels fail.
        full = grid.shape[0] * grid.shape[1]
        assert got[:, :, :dry].sum() == 0
        assert got[:, :, dry].sum() == free[:, :, dry].sum() == full
        assert (free & ~got)[:, :, dry:].sum() > 100


def test_refinement_is_the_same_without_the_box_shortcut(monkeypatch):
    sc = _scene()
    grid = make_grid(sc.workspace.min, sc.workspace.max, 1.0)
    obs = Obstacles.from_scene(sc)
    centers = np.array([(4.0, 4.0, 4.0), (20.0, 15.0, 10.0), (35.0, 25.0, 15.0), (20.0, 2.0, 18.0)])
    radii = np.array([14.0, 16.0, 12.0, 10.0])
    free = ~obs.solid_grid(grid)
    covered = covered_mask(grid, centers, radii)
    seen, _ = seen_mask(grid, free, covered, centers, radii, obs)
    fast, ref = refine.refine_seen(grid, free, seen, centers, radii, obs, covered=covered)
    monkeypatch.setattr(refine, "near_boxes", lambda g, o, cap: np.ones(g.shape, dtype=bool))
    slow, ref2 = refine.refine_seen(grid, free, seen, centers, radii, obs, covered=covered)
    assert ref.checked > 500 and ref.rays > 1000
    assert len(ref.cells) > 0                            # shadows near the rocks are found
    assert np.array_equal(fast, slow)
    assert (ref.checked, ref.rays) == (ref2.checked, ref2.rays)
    assert np.array_equal(ref.cells, ref2.cells) and np.array_equal(ref.witness, ref2.witness)


def test_each_robot_is_handed_every_refined_point_within_its_range():
    rng = np.random.default_rng(7)
    pts = rng.uniform((-30.0, 10.0, 0.0), (170.0, 90.0, 50.0), (20000, 3))
    cols = refine._columns(pts)
    for c, r in (((0.0, 50.0, 20.0), 40.0), ((100.0, 11.0, 5.0), 24.9), ((300.0, 50.0, 0.0), 10.0),
                 ((60.0, 60.0, 25.0), 1000.0)):
        c = np.asarray(c)
        got = cols.near(c, r)
        assert len(np.unique(got)) == len(got)                 # each point once
        within = np.flatnonzero(np.sum((pts - c) ** 2, axis=1) <= r * r)
        assert np.isin(within, got).all()                      # every point in range ...
        # ... and none farther than a column (25 m) past the square of half side r.
        assert (np.abs(pts[got, :2] - c[:2]) <= r + refine.COLUMN).all()
    assert len(cols.near(np.array([300.0, 50.0, 0.0]), 10.0)) == 0
    assert len(cols.near(np.array([60.0, 60.0, 25.0]), 1000.0)) == len(pts)


def test_seed_voxels_in_open_water_are_the_window_rules():
    # Drop points and robots all over the scene: beside the rocks, inside them, under the
    # surface and in open water. seed_cells_near answers the points far from every box
    # without building their window of columns; its answers must be the window rule's for
    # every point, and the shortcut must have taken the open-water ones (and none near a box).
    from uwcover_verify import reach

    sc = _scene()
    obs = Obstacles.from_scene(sc)
    rng = np.random.default_rng(7)
    points = np.vstack([rng.uniform((0, 0, 0), (40, 30, 20), size=(300, 3)),
                        [[12, 15, 13.6], [26.0, 8.0, 6.0], [5, 5, 0.0], [5, 5, 0.3], [35, 25, 19.9]]])
    for h in (1.0, 0.5):
        grid = make_grid(sc.workspace.min, sc.workspace.max, h)
        t = erosion_radius(0.5, grid.spacing)
        nx, ny, _ = grid.shape
        k = reach.seed_reach(grid, t)

        def window_rule(cell, cells):
            i, j = int(cell[0]), int(cell[1])
            win = grid.window(max(0, i - k), min(nx, i + k + 1), max(0, j - k), min(ny, j + k + 1))
            free = robot_positions(win, obs, ~obs.solid_grid(win), t)
            c = cells - win.offset
            return free[c[:, 0], c[:, 1], c[:, 2]]

        want = reach._seeds(grid, None, points, window_rule, reach=k)
        np.testing.assert_array_equal(reach.seed_cells_near(grid, obs, points, t), want)
        fast = reach._open_water(grid, obs, grid.cell_of(points), t)
        assert 50 < fast.sum() < len(points) - 50          # both paths are taken
        c = grid.centres(grid.cell_of(points[fast]))
        for lo, hi in obs.boxes:                            # none within the cap of a box
            assert not np.all((c >= lo - 1.0) & (c <= hi + 1.0), axis=1).any()
        assert (c[:, 2] >= t).all()                         # none at the surface
