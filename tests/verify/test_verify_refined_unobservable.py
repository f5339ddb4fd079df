"""Water that only the refinement sees is set apart when no reachable position sees it.

At 1 m the verdict judges the water inside rock voxels by refined points (``verify.refine``):
a rock voxel's water that no robot sees makes its seen free neighbours unseen. Those
neighbours are robot positions, so the search by voxel centres never asked whether that
water could be seen at all, and water no robot could ever see failed the verdict (the
films over the seabed's tidal flats). Now each such voxel is set apart when every point
that failed it is shown unobservable (``verify.sight.unobservable_points``), and fails as
before when one of them is not.

The scene: water at x < 10 m (13 x 4 x 5 m workspace, 1 m voxels, the default 0.5 m body),
rock at x >= 10 but for a thin layer of water at z = 1.8..2.05 m inside it. Its only
refined points (z = 1.875) lie in the rock voxels at x = 10..11, z = 1..2, which make the
12 seen voxels at x = 9.5, z = 0.5..2.5 unseen. Sealed by a plate at x = 10..10.3, every
segment from the water to the layer crosses rock: unobservable, set apart, the verdict
passes. Open (no plate), the layer's mouth at x = 10 is seen from the open water (a
reachable position at (7.5, 2.5, 1.5) sees (10.125, 2.125, 1.875) through it), though no
robot does: the 12 voxels fail.
"""
from __future__ import annotations

import numpy as np
import pytest

import uwcover_verify as verify
import vcases
from uwcover_verify.geometry import Obstacles
from uwcover_verify.sight import segments_blocked, unobservable_points

HI = (13.0, 4.0, 5.0)
SHIP = ((2.0, 2.0, 0.0),)
# The root at the ship, one robot mid-water, two beside the rock face above and below the
# layer: none of them within range of the layer, or with a clear line to it through its mouth.
ROBOTS = [(2.0, 2.0, 0.0), (3.6, 2.0, 2.5), (8.8, 2.0, 0.6), (8.8, 2.0, 4.4)]
R = 6.5
# Within a voxel's 12: x = 9.5, y = 0.5..3.5, z = 0.5..2.5.
BESIDE = {(9, j, k) for j in range(4) for k in range(3)}


def _scene(sealed: bool):
    rock = [vcases.box((10, -1, -1), (14, 5, 1.8)), vcases.box((10, -1, 2.05), (14, 5, 6))]
    if sealed:
        rock.append(vcases.box((10, -1, 1.8), (10.3, 5, 2.05)))
    return vcases.scene(hi=HI, ships=SHIP, obstacles=rock)


def _check(sealed: bool):
    sc = _scene(sealed)
    dep = vcases.deployment(ROBOTS, [R] * len(ROBOTS))
    return sc, verify.check(dep, sc, resolution=1.0)


@pytest.fixture(scope="module")
def sealed():
    return _check(True)


@pytest.fixture(scope="module")
def open_layer():
    return _check(False)


def test_a_sealed_layer_is_unobservable_and_the_deployment_passes(sealed):
    _, v = sealed
    assert v.passed, v.failed_checks
    cells = {tuple(int(x) for x in c) for c in v.unobservable.cells}
    assert cells == BESIDE
    obs = v.observability
    assert obs["voxels"] == 12 and obs["volume_m3"] == pytest.approx(12.0, abs=1e-9)
    # Four rock voxels (y = 0.5..3.5) with 3 x 4 points of the layer each (x = 10.375..10.875;
    # the plate holds x = 10.125).
    assert obs["refined_voxels_asked"] == 12 and obs["refined_points_asked"] == 48
    assert obs["not_shown_voxels"] == 0


def test_an_open_layer_is_seen_through_its_mouth_and_fails(open_layer):
    sc, v = open_layer
    assert "los_coverage" in v.failed_checks
    failing = {tuple(int(x) for x in c) for h, c in zip(v.los_holes.component, v.los_holes.cells)
               if v.los_holes.holes[h].reachable}
    assert failing == BESIDE and not len(v.unobservable.cells)
    assert v.observability["refined_points_asked"] == 64
    # The witness of the brute force: a reachable position in range with a clear line.
    obs = Obstacles.from_scene(sc)
    at, p = np.array([[7.5, 2.5, 1.5]]), np.array([[10.125, 2.125, 1.875]])
    assert v.reach.contains(v.grid.cell_of(at)).all() and np.linalg.norm(at - p) <= R
    assert not segments_blocked(obs, at, p)[0]
    # ... and no robot sees it: out of range of two, blocked for the two beside the face.
    rob = np.array(ROBOTS)
    near = np.linalg.norm(rob - p, axis=1) <= R
    assert near.sum() == 2 and segments_blocked(obs, rob[near], np.repeat(p, 2, axis=0)).all()


def test_points_match_a_brute_force_over_every_reachable_position(open_layer):
    """The search for points against every reachable position tried: the same answer for
    points in the layer, at its mouth and in the open water."""
    sc, v = open_layer
    obs = Obstacles.from_scene(sc)
    pts = np.array([[10.125, y, 1.875] for y in (0.125, 1.625, 3.875)]
                   + [[10.625, 1.125, 1.875], [10.875, 2.875, 1.875], [12.375, 2.0, 1.875]]
                   + [[5.3, 1.1, 2.2]])
    got = unobservable_points(v.reach, pts, R, obs)
    every = v.grid.centres(v.reach.cells())
    want = []
    for p in pts:
        near = every[np.linalg.norm(every - p, axis=1) <= R]
        want.append(bool(segments_blocked(obs, near, np.broadcast_to(p, near.shape)).all()))
    assert got.unobservable.tolist() == want
    assert want[:3] == [False] * 3 and want[-1] is False and want[5] is True
    # Without the budget the proof by box pairs decides them alike.
    proved = unobservable_points(v.reach, pts, R, obs, budget=0)
    assert proved.unobservable.tolist() == want and proved.not_shown == 0 and proved.proof_queries > 0


def test_a_memo_over_checks_asks_no_point_twice():
    sc = _scene(True)
    dep = vcases.deployment(ROBOTS, [R] * len(ROBOTS))
    memo: dict = {}
    first = verify.check(dep, sc, resolution=1.0, observed=memo)
    again = verify.check(dep, sc, resolution=1.0, observed=memo)
    assert first.observability["refined_points_asked"] == 48 and first.observability["rays_cast"] > 0
    assert again.observability["refined_points_asked"] == 0 and again.observability["rays_cast"] == 0
    assert again.passed and np.array_equal(again.unobservable.cells, first.unobservable.cells)
