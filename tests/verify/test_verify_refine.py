"""Line of sight under refinement: a seen voxel near a surface with an unseen sub-centre is
a hole, cross-checked against analytic geometry (a box plate and one robot)."""
from __future__ import annotations

import itertools

import numpy as np

import uwcover_verify as verify
import vcases
from uwcover import pipeline

# One robot left of a plate that covers half the y range: behind the plate's edge a shadow
# wedge whose boundary runs between voxel centres and between their first sub-centres (only
# the second level of refinement finds it). Coordinates avoid grazing cases.
ROBOT = np.array([1.3, 4.9, 5.1])
LO, HI = np.array([3.0, 5.77, -1.0]), np.array([3.2, 11.0, 11.0])
SIGHT_TFAR = 1.0 - 1e-5


def _case():
    sc = vcases.scene(hi=(10, 10, 10), ships=((1.3, 4.9, 0.0),), obstacles=[vcases.box(LO, HI)])
    return sc, vcases.deployment([ROBOT], [30.0])


def _hits_box(p, q, tfar=SIGHT_TFAR) -> bool:
    """Whether the segment p -> p + tfar (q - p) meets the closed box [LO, HI] (slabs)."""
    d = q - p
    t0, t1 = 0.0, tfar
    for a in range(3):
        if abs(d[a]) < 1e-15:
            if not LO[a] <= p[a] <= HI[a]:
                return False
            continue
        u, v = (LO[a] - p[a]) / d[a], (HI[a] - p[a]) / d[a]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
    return t0 <= t1


def _box_distance(p) -> float:
    return float(np.linalg.norm(np.maximum(np.maximum(LO - p, p - HI), 0.0)))


def _inside(p) -> bool:
    return bool(np.all(p >= LO) and np.all(p <= HI))


def test_refinement_finds_the_shadow_between_centres_as_the_geometry_does():
    sc, dep = _case()
    v = verify.check(dep, sc, resolution=1.0)
    got = {tuple(c) for c in v.los_holes.cells.tolist()}
    band = float(np.sqrt(3.0)) / 2   # half the voxel diagonal: the voxels the plate may cut
    want, added, unsure = set(), set(), set()
    offsets = [np.array(o) for o in itertools.product((-0.25, 0.25), repeat=3)]
    for cell in itertools.product(range(10), repeat=3):
        c = np.array(cell) + 0.5
        if _inside(c):
            continue
        if _hits_box(ROBOT, c):
            want.add(cell)
            continue
        d = _box_distance(c)
        if abs(d - band) < 1e-3:
            unsure.add(cell)
            continue
        if d > band:
            continue
        # Level 1: the eight sub-centres a quarter voxel off; level 2: for each of them whose
        # box (half the voxel) the plate may cut, its eight an eighth off; each judged when
        # in the centre's water.
        points = []
        for o in offsets:
            s = c + o
            if not _hits_box(c, s):
                points.append(s)
            e = _box_distance(s) - band / 2
            if abs(e) < 1e-3:
                unsure.add(cell)
            elif e < 0:
                points += [s + o2 / 2 for o2 in offsets if not _hits_box(c, s + o2 / 2)]
        if any(_hits_box(ROBOT, s) for s in points):
            want.add(cell)
            added.add(cell)
    assert added, "the case must hold a voxel whose centre is seen and a sub-centre is not"
    assert got - unsure == want - unsure
    figures = v.checks["los_coverage"].figures
    assert figures["refined_voxels_unseen"] == len(added)
    assert not v.passed


def test_the_repair_is_handed_the_unseen_sub_centre_not_the_seen_centre():
    sc, dep = _case()
    v = verify.check(dep, sc, resolution=1.0)
    cells, witness = v.los_witness
    assert len(cells) == v.checks["los_coverage"].figures["refined_voxels_unseen"] > 0
    # Each witness lies in its voxel, a quarter voxel from the centre on every axis (level 1)
    # or an eighth from such a point (level 2), and the robot's segment to it crosses the
    # plate while the one to the centre does not.
    centres = v.grid.centres(cells)
    off = np.abs(witness - centres)
    assert np.all(np.isclose(off, 0.25) | np.isclose(off, 0.125) | np.isclose(off, 0.375))
    for c, w in zip(centres, witness):
        assert _hits_box(ROBOT, w) and not _hits_box(ROBOT, c)
    points = pipeline.hole_points(v, line_of_sight=True, per_hole=10_000)
    pts = {tuple(np.round(p, 9)) for p in points}
    assert all(tuple(np.round(w, 9)) in pts for w in witness)


def test_without_obstacles_nothing_is_refined():
    sc = vcases.scene(hi=(10, 10, 10), ships=((1.3, 4.9, 0.0),))
    v = verify.check(vcases.deployment([ROBOT], [30.0]), sc, resolution=1.0)
    f = v.checks["los_coverage"].figures
    assert f["refined_voxels_checked"] == 0 and f["refined_voxels_unseen"] == 0
    assert v.checks["los_coverage"].status == "pass"
