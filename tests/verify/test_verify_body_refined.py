"""The refined body test: a voxel is a robot position when some sample of it (its centre and
the centres of its sub-boxes, three halvings) has clearance (distance to rock, depth below the
sea surface) at least ``t = b - rho / 8`` (``verify.reach``). Known answers on tiny scenes:
a slit narrower than ``2 t`` (and than the robot) seals while one a robot fits through stays
open, water thinner
than the body holds no robot and is unobservable, and a brute-force evaluation of the rule
with exact distances to a box agrees voxel for voxel.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.reach import BODY_LEVELS, body_fits, erosion_radius

T_HALF = 0.5 - math.sqrt(3) / 16     # a 0.5 m body on 1 m voxels: 0.3917 m


def slit(width: float, centre: float = 10.5) -> list[dict]:
    """A wall 4 m thick across x = 18..22, whole height, open only in a slit of ``width``
    [m] about y = ``centre`` (every z)."""
    return [vcases.box((18, -1, -1), (22, centre - width / 2, 21)),
            vcases.box((18, centre + width / 2, -1), (22, 21, 21))]


def beyond(v) -> int:
    cells = v.reach.cells()
    return int((v.grid.centres(cells)[:, 0] > 22).sum())


def test_the_erosion_radius_is_the_body_less_the_finest_sub_boxes_half_diagonal():
    assert BODY_LEVELS == 3
    assert erosion_radius(0.5, (1, 1, 1)) == pytest.approx(T_HALF, abs=1e-12)
    assert erosion_radius(0.05, (1, 1, 1)) == 0.0           # finer than the samples resolve


@pytest.mark.parametrize("width, sealed", [(0.5, True), (0.7, True), (1.2, False)])
def test_a_slit_narrower_than_twice_the_erosion_radius_seals_a_wider_one_does_not(width, sealed):
    """A 0.5 m body (1 m across) on 1 m voxels. The 0.5 m and 0.7 m slits hold voxel centres
    (y = 10.5) but no point 0.3917 m from both walls; the 1.2 m slit holds the body (0.6 m
    from both walls). (Slits between 0.78 m and 1 m stay open: the grid's side of doubt.)"""
    sc = vcases.scene(hi=(40, 20, 20), ships=((5, 10, 0),), obstacles=slit(width), body_radius=0.5)
    # A 4 m range: the water beyond the slit is searched for observers (no robot position
    # there) within 4 m only, which keeps the test quick.
    v = verify.check(vcases.deployment([(5, 10, 0)], [4.0]), sc, resolution=1.0, los=False)
    f = v.checks["reachability"].figures
    assert f["erosion_m"] == pytest.approx(T_HALF, abs=1e-12)
    assert f["unreachable_pockets"] == 0            # one free component either way
    assert (beyond(v) == 0) is sealed
    if not sealed:   # beyond the wall every free voxel is a robot position: 18 x 20 x 20
        assert beyond(v) == 18 * 20 * 20
    # Without a body the slit's voxels are a way in.
    sc0 = vcases.scene(hi=(40, 20, 20), ships=((5, 10, 0),), obstacles=slit(width), body_radius=0.0)
    assert beyond(verify.check(vcases.deployment([(5, 10, 0)], [4.0]), sc0, resolution=1.0, los=False)) > 0


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Exact distance [m] from points ``(n, 3)`` outside the box to it."""
    return np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=1)


def test_body_fits_is_the_rule_by_brute_force():
    """Every free voxel of a 1 m grid round a box (and under the surface): the rule worked out
    with exact distances at all 1 + 8 + 64 + 512 samples, against Open3D's pruned search. Voxels
    with a sample within 1 mm of t are left out (float32 decides those)."""
    lo, hi = np.array([6.0, 6.0, 3.0]), np.array([9.0, 10.0, 6.0])
    sc = vcases.scene(hi=(16, 16, 10), ships=((2, 2, 0),), obstacles=[vcases.box(lo, hi)], body_radius=0.9)
    grid = make_grid(sc.workspace.min, sc.workspace.max, 1.0)
    obs = Obstacles.from_scene(sc)
    free = ~obs.solid_grid(grid)
    cells = np.argwhere(free)
    centres = grid.centres(cells)
    t = erosion_radius(0.9, grid.spacing)            # 0.792 m: a band of voxels fails
    samples, level = [np.zeros(3)], [np.zeros(3)]
    for k in range(1, BODY_LEVELS + 1):
        q = 1.0 / 2 ** (k + 1)
        level = [a + np.array(sg) * q for a in level for sg in itertools.product((-1, 1), repeat=3)]
        samples += level
    assert len(samples) == sum(8 ** k for k in range(BODY_LEVELS + 1))
    clear = np.stack([np.minimum(_box_distance(centres + o, lo, hi), centres[:, 2] + o[2]) for o in samples],
                     axis=1)
    want = (clear >= t).any(axis=1)
    sure = (np.abs(clear - t) > 1e-3).all(axis=1)
    got = body_fits(obs, centres, grid.spacing, t)
    assert sure.sum() > 0.9 * len(cells)
    assert np.array_equal(got[sure], want[sure])
    # Known cells (t = 0.792 m): beside the box's face x = 6 the voxel 0.5 m off (centre
    # x = 5.5) holds a sample 0.9375 m off (x = 5 + 1/16); the top layer's deepest sample is
    # 0.9375 m down; and at the box's edge (x = 5.5, z = 2.5) the corner sample is 1.3 m off.
    for c, fits in (((5.5, 8.5, 4.5), True), ((5.5, 8.5, 0.5), True), ((5.5, 8.5, 2.5), True)):
        assert body_fits(obs, np.array([c]), grid.spacing, t)[0] == fits
    # The whole rule fails a voxel only when every sample is within t: a 1.9 m body (t = 1.792
    # m) by the face, where no sample is more than 0.9375 m off.
    t_big = erosion_radius(1.9, grid.spacing)
    assert not body_fits(obs, np.array([(5.5, 8.5, 4.5)]), grid.spacing, t_big)[0]


THIN = (12.0, 4.0, 3.0)


def thin_water_scene():
    """A plate of rock from x = 6 on, 0.2 m under the surface: water thinner than a 0.5 m
    robot over it, deep water (3 m) to the west."""
    return vcases.scene(hi=THIN, ships=((2, 2, 0),), obstacles=[vcases.box((6, -1, 0.2), (13, 5, 4))],
                        body_radius=0.5)


def test_water_thinner_than_the_body_is_unobservable_where_no_position_sees_it():
    """At 0.25 m voxels the film over the plate (centres z = 0.125, 24 x 16 of them) is free
    water joined to the deep water, but no robot position: its samples lie under 0.25 m
    deep, under t = 0.473 m. Two deep robots (no root at the surface) see none of it. A film
    cell is observable when some reachable position within 8 m has a clear segment to it: the
    plate spans every y, so the segment clears it exactly when it crosses x = 6 above z = 0.2.
    That brute force over the verifier's reachable positions gives the unobservable cells,
    voxel for voxel (cells where a segment grazes the plate's edge within 1e-6 m are left to
    float32)."""
    sc = thin_water_scene()
    pts = [(2.0, 2.0, 1.5), (5.0, 2.0, 1.5)]    # 8 m reaches every corner (7.43 m at most)
    v = verify.check(vcases.deployment(pts, [8.0, 8.0], first=()), sc, resolution=0.25)
    un = v.observability
    assert un["erosion_m"] == pytest.approx(0.5 - math.sqrt(3) * 0.25 / 16, abs=1e-12)
    assert un["not_shown_voxels"] == 0
    obs = v.grid.centres(v.reach.cells())
    assert obs[:, 0].max() < 6 and obs[:, 2].min() == pytest.approx(0.375)
    film_cells = np.argwhere(np.ones(v.grid.shape, dtype=bool))
    film_cells = film_cells[(film_cells[:, 2] == 0) & (film_cells[:, 0] >= 24)]
    film = v.grid.centres(film_cells)                                   # (384, 3)
    assert len(film) == 24 * 16
    xp, xc = film[:, None, 0], obs[None, :, 0]
    cross = 0.125 + (obs[None, :, 2] - 0.125) * (xp - 6.0) / (xp - xc)
    near = np.linalg.norm(film[:, None, :] - obs[None, :, :], axis=2) <= 8.0
    sure = (~near | (np.abs(cross - 0.2) > 1e-6)).all(axis=1)
    seen = (near & (cross < 0.2)).any(axis=1)
    un_cells = {tuple(c) for c in v.unobservable.cells.tolist()}
    assert all(c[2] == 0 and c[0] >= 24 for c in un_cells)
    got = np.array([tuple(c) in un_cells for c in film_cells.tolist()])
    assert np.array_equal(got[sure], ~seen[sure])
    assert (sure & ~seen).sum() >= 100 and (sure & seen).sum() >= 16   # both kinds are there
    assert un["volume_m3"] == pytest.approx(len(un_cells) * 0.25 ** 3, abs=1e-9)
    # The observable part of the film still fails: nobody is there to see it.
    assert v.checks["los_coverage"].status == "fail"
    assert v.checks["coverage"].status == "pass"


def test_a_robot_in_water_thinner_than_its_body_fails_reachability():
    sc = thin_water_scene()
    pts = [(2.0, 2.0, 0.0), (4.0, 2.0, 1.5), (9.0, 2.0, 0.1)]
    v = verify.check(vcases.deployment(pts, [10.0, 10.0, 10.0]), sc, resolution=0.25, los=False)
    reach = v.checks["reachability"]
    assert reach.status == "fail"
    assert [w["robot"] for w in reach.where] == [2]
    assert "body does not fit" in reach.where[0]["problem"]
