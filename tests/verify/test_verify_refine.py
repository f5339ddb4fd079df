"""Line of sight under refinement: a seen voxel near a surface with an unseen sub-centre is
a hole, cross-checked against analytic geometry (a box plate and one robot)."""
from __future__ import annotations

import itertools

import numpy as np

import uwcover_verify as verify
import vcases
from uwcover import pipeline
from uwcover_verify.geometry import Obstacles

# One robot left of a plate that covers half the y range: behind the plate's edge a shadow
# wedge whose boundary runs between voxel centres and between their first sub-centres (only
# the second level of refinement finds it). Coordinates avoid grazing cases.
ROBOT = np.array([1.3, 4.9, 5.1])
LO, HI = np.array([3.0, 5.77, -1.0]), np.array([3.2, 11.0, 11.0])
SIGHT_TFAR = 1.0 - 1e-5


def _case():
    sc = vcases.scene(hi=(10, 10, 10), ships=((1.3, 4.9, 0.0),), obstacles=[vcases.box(LO, HI)])
    return sc, vcases.deployment([ROBOT], [30.0])


def _hits_box(p, q, tfar=SIGHT_TFAR, lo=LO, hi=HI) -> bool:
    """Whether the segment p -> p + tfar (q - p) meets the closed box [lo, hi] (slabs)."""
    d = q - p
    t0, t1 = 0.0, tfar
    for a in range(3):
        if abs(d[a]) < 1e-15:
            if not lo[a] <= p[a] <= hi[a]:
                return False
            continue
        u, v = (lo[a] - p[a]) / d[a], (hi[a] - p[a]) / d[a]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
    return t0 <= t1


def _box_distance(p) -> float:
    return float(np.linalg.norm(np.maximum(np.maximum(LO - p, p - HI), 0.0)))


def _inside(p) -> bool:
    return bool(np.all(p >= LO) and np.all(p <= HI))


def _points(c, unsure, slack):
    """The points judged in the box of the 1 m voxel centred at ``c``: level 1, the eight
    sub-centres a quarter voxel off; level 2, for each of them whose box (half the voxel) the
    plate may cut, its eight an eighth off (0.25 m boxes: REFINE_TO). A point is judged when
    it is water (outside the plate) and farther than the slack from it."""
    band = float(np.sqrt(3.0)) / 2
    offsets = [np.array(o) for o in itertools.product((-0.25, 0.25), repeat=3)]
    out = []
    for o in offsets:
        s = c + o
        for p in [s] + ([s + o2 / 2 for o2 in offsets] if _box_distance(s) <= band / 2 else []):
            d = _box_distance(p)
            if abs(d - slack) < 1e-3:
                unsure.add(tuple(int(v) for v in np.floor(c)))
            if not _inside(p) and d > slack:
                out.append(p)
        if abs(_box_distance(s) - band / 2) < 1e-3:
            unsure.add(tuple(int(v) for v in np.floor(c)))
    return out


def test_refinement_finds_the_shadow_between_centres_as_the_geometry_does():
    sc, dep = _case()
    v = verify.check(dep, sc, resolution=1.0)
    slack = Obstacles.from_scene(sc).cull_slack
    got = {tuple(c) for c in v.los_holes.cells.tolist()}
    band = float(np.sqrt(3.0)) / 2   # half the voxel diagonal: the voxels the plate may cut
    want, added, unsure, from_rock = set(), set(), set(), set()
    cells = list(itertools.product(range(10), repeat=3))
    seen = {cell for cell in cells if not _inside(np.array(cell) + 0.5)
            and not _hits_box(ROBOT, np.array(cell) + 0.5)}
    for cell in cells:
        c = np.array(cell) + 0.5
        d = _box_distance(c)
        if abs(d - band) < 1e-3:
            unsure.add(cell)
            continue
        if _inside(c):
            # A rock voxel the plate may cut: its water is answered for by its seen free
            # neighbours (26), each made unseen by an unseen point in it.
            if d > band:
                continue
            around = {tuple(np.add(cell, o)) for o in itertools.product((-1, 0, 1), repeat=3)} - {cell}
            if not around & seen:
                continue
            if any(_hits_box(ROBOT, p) for p in _points(c, unsure, slack)):
                from_rock |= around & seen
            continue
        if cell not in seen:
            want.add(cell)
            continue
        if d <= band and any(_hits_box(ROBOT, p) for p in _points(c, unsure, slack)):
            want.add(cell)
            added.add(cell)
    want |= from_rock
    added |= from_rock
    assert added, "the case must hold a voxel whose centre is seen and a refined point is not"
    assert got - unsure == want - unsure
    figures = v.checks["los_coverage"].figures
    assert figures["refined_voxels_unseen"] == len(added)
    assert not v.passed


def test_the_water_of_a_rock_voxel_is_judged():
    """A plate 0.3 m thick whose voxels' centres on its layer (x = 3.5) are rock: the water
    between its faces and those voxels' faces (x = 3.65 .. 4) is looked at by no centre.
    Behind the plate from the robot, that water is unseen: the refined points in the rock
    voxels find it (and only they: see the mutation below), each witness past the plate's
    far face on a segment the plate blocks."""
    lo, hi = np.array([3.35, -1.0, -1.0]), np.array([3.65, 5.6, 11.0])
    sc = vcases.scene(hi=(10, 10, 10), ships=((1.5, 7.5, 0.0),), obstacles=[vcases.box(lo, hi)])
    dep = vcases.deployment([(1.5, 7.5, 5.5)], [30.0])
    v = verify.check(dep, sc, resolution=1.0)
    f = v.checks["los_coverage"].figures
    assert f["refined_voxels_unseen"] > 0 and not v.passed
    cells, witness = v.los_witness
    # Each witness is water behind the plate from the robot, on the far side of x = 3.65.
    assert np.all(witness[:, 0] > 3.65)
    for w in witness:
        assert _hits_box(np.array([1.5, 7.5, 5.5]), w, lo=lo, hi=hi)


def test_the_repair_is_handed_the_unseen_sub_centre_not_the_seen_centre():
    sc, dep = _case()
    v = verify.check(dep, sc, resolution=1.0)
    cells, witness = v.los_witness
    assert len(cells) == v.checks["los_coverage"].figures["refined_voxels_unseen"] > 0
    # Each witness lies in its voxel or in a rock neighbour's, a quarter voxel from that
    # voxel's centre on every axis (level 1) or an eighth from such a point (level 2), and the
    # robot's segment to it crosses the plate while the one to the centre does not.
    centres = v.grid.centres(cells)
    off = np.abs(witness - centres) % 1.0
    assert np.all(np.isclose(off, 0.25) | np.isclose(off, 0.125) | np.isclose(off, 0.375)
                  | np.isclose(off, 0.625) | np.isclose(off, 0.75) | np.isclose(off, 0.875))
    assert np.all(np.abs(witness - centres) < 1.5)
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


def test_without_the_rock_voxels_the_shadow_past_the_plate_is_missed(monkeypatch):
    """The mutation of the case above: judging only the seen free voxels' own boxes passes it."""
    import uwcover_verify.refine as refine

    lo, hi = np.array([3.35, -1.0, -1.0]), np.array([3.65, 5.6, 11.0])
    sc = vcases.scene(hi=(10, 10, 10), ships=((1.5, 7.5, 0.0),), obstacles=[vcases.box(lo, hi)])
    dep = vcases.deployment([(1.5, 7.5, 5.5)], [30.0])
    real = refine._rock_beside

    def no_rock(*args):
        cells, dist, mine = real(*args)
        return cells[:0], dist[:0], mine[:0]

    monkeypatch.setattr(refine, "_rock_beside", no_rock)
    v = verify.check(dep, sc, resolution=1.0)
    assert v.checks["los_coverage"].figures["refined_voxels_unseen"] == 0


def test_the_finest_boxes_are_a_quarter_metre_for_voxels_up_to_one_metre():
    """1 m voxels halve twice (0.25 m boxes), 0.5 m once, 0.25 m not at all: near a surface
    the verdicts at 1 m, 0.5 m and 0.25 m judge the same points. 2 m voxels stop at a quarter
    of themselves; a 0.3 m voxel halves once (0.15 m boxes, the first halving under 0.25 m)."""
    from uwcover_verify.refine import refine_levels

    got = {h: refine_levels(np.full(3, h)) for h in (1.0, 0.5, 0.25, 0.2, 2.0, 4.0, 0.3, 0.75)}
    assert got == {1.0: 2, 0.5: 1, 0.25: 0, 0.2: 0, 2.0: 2, 4.0: 2, 0.3: 1, 0.75: 2}
    # A spacing a few ulps off a power of two halves as the exact one does.
    assert refine_levels(np.full(3, np.nextafter(1.0, 2.0))) == 2
    assert refine_levels(np.array([1.0, 0.5, 0.5])) == 2   # the widest axis decides
