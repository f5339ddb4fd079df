"""The blocked verifier: slabs of x layers give the verdict of the whole grid, bit for bit."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uwcover_verify as verify
import vcases
from uwcover_verify.blocks import DEFAULT_BLOCK_VOXELS, slabs
from uwcover_verify.cover import covered_mask
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.holes import find_holes, label
from uwcover_verify.reach import reachable_space, seed_cells
from uwcover_verify.refine import refine_seen
from uwcover_verify.sight import seen_mask


def same_verdict(a, b) -> None:
    """Equal JSON (every figure, hole, centroid and box) and equal hole voxel lists."""
    assert json.dumps(a.to_json()) == json.dumps(b.to_json())
    for x, y in ((a.holes, b.holes), (a.los_holes, b.los_holes)):
        if x is None:
            assert y is None
            continue
        assert x.holes == y.holes
        assert np.array_equal(x.cells, y.cells) and np.array_equal(x.component, y.component)


def whole_grid(dep, sc, h):
    """The voxel checks on whole-grid arrays, with the whole-grid functions: the reference."""
    grid = make_grid(sc.workspace.min, sc.workspace.max, h)
    placed = dep.placed()
    c = np.array([r.position for r in placed], dtype=float).reshape(-1, 3)
    r = np.array([r.r_dc for r in placed], dtype=float)
    obs = Obstacles.from_scene(sc)
    free = ~obs.solid_grid(grid)
    cov = covered_mask(grid, c, r)
    ships = np.array([s.position for s in sc.ships], dtype=float)
    reach = reachable_space(grid, free, seed_cells(grid, free, ships))
    seen, stats = seen_mask(grid, free, cov, c, r, obs, cull=False)
    seen, _ = refine_seen(grid, free, seen, c, r, obs, covered=cov)
    _, pockets = label(free & ~reach)
    return {"holes": find_holes(grid, free & ~cov, reach), "los_holes": find_holes(grid, free & ~seen, reach),
            "free": int(free.sum()), "reach": int(reach.sum()), "pockets": pockets}


def matches_whole_grid(v, ref) -> None:
    vv = v.grid.voxel_volume
    for name in ("holes", "los_holes"):
        got, want = getattr(v, name), ref[name]
        assert got.holes == want.holes
        assert np.array_equal(got.cells, want.cells) and np.array_equal(got.component, want.component)
    f = v.checks["reachability"].figures
    assert f["free_volume_m3"] == ref["free"] * vv and f["reachable_volume_m3"] == ref["reach"] * vv
    assert f["unreachable_pockets"] == ref["pockets"]


@pytest.fixture(scope="module")
def paper():
    from uwcover.sim.engine import run
    from uwcover.scene import load_scene

    from uwcover.pipeline import LITERAL

    # The paper's Algorithm 1 alone (0.2's defaults close the wall hole these tests need).
    sc = load_scene(vcases.ROOT / "scenes" / "paper.toml").with_(**LITERAL)
    return sc, run(sc)


def test_paper_scene_in_slabs_equals_the_whole_grid(paper):
    sc, dep = paper
    one = verify.check(dep, sc, resolution=2.0)
    assert one.blocks == 1
    # Algorithm 1 on the paper scene at 2 m: one 40 m^3 hole, 6 line-of-sight holes (11
    # without the refinement near the spheres, which joins some of them: the water of rock
    # voxels beside the spheres makes their seen neighbours unseen).
    assert [h.volume_m3 for h in one.holes.holes] == [40.0]
    assert len(one.los_holes.holes) == 6
    matches_whole_grid(one, whole_grid(dep, sc, 2.0))
    for block in (100 * 100 * 7, 100 * 100 * 2):   # 15 slabs of 7 layers; 50 slabs of two
        v = verify.check(dep, sc, resolution=2.0, block_voxels=block)
        assert v.blocks == math.ceil(100 / (block // 10_000))
        same_verdict(one, v)


def tube():
    """A 60 x 10 x 10 tube, spheres of 16 m at x = 10 and x = 50: one gap around x = 30,
    between x = 24.35 and 35.65 at the tube's corners (see test_verify_coverage); at 1 m the
    corner centres at x = 24.5 and 35.5 are 15.8 m from a robot, so the gap's cells span
    x = 25 .. 35."""
    sc = vcases.scene(hi=(60, 10, 10), ships=((30, 5, 0),))
    return sc, vcases.deployment([(10, 5, 5), (50, 5, 5)], [16.0, 16.0])


@pytest.mark.parametrize("layers", [30, 5, 1])
def test_a_hole_across_slab_faces_is_one_hole(layers):
    sc, dep = tube()
    one = verify.check(dep, sc, resolution=1.0, los=False)
    v = verify.check(dep, sc, resolution=1.0, los=False, block_voxels=layers * 10 * 10)
    # 30 layers: the face at x = 30 cuts the gap in two; 5: the slab 30..35 lies inside the
    # gap and its piece touches both faces; 1: every layer is a slab.
    assert v.blocks == 60 // layers
    (hole,) = v.holes.holes
    assert hole.centroid == pytest.approx((30.0, 5.0, 5.0), abs=1e-9)   # symmetric about x = 30
    assert hole.bbox_min == (25.0, 0.0, 0.0) and hole.bbox_max == (35.0, 10.0, 10.0)
    same_verdict(one, v)


POCKET_R = 3.0


def pocket_scene():
    """A 40 m cube. A wall y = 19..21 for x < 30 makes the free space a U around it (the two
    arms meet only at x > 30), and a closed 10 m shell (1 m thick) at x = 5..15 seals an
    8 x 8 x 8 m pocket holding one robot. Ship at (5, 5, 0)."""
    shell = []
    lo, hi = np.array([5.0, 25.0, 10.0]), np.array([15.0, 35.0, 20.0])
    for a in range(3):
        for side in (0, 1):
            plo, phi = lo.copy(), hi.copy()
            if side == 0:
                phi[a] = lo[a] + 1
            else:
                plo[a] = hi[a] - 1
            shell.append(vcases.box(plo, phi))
    sc = vcases.scene(hi=(40, 40, 40), ships=((5, 5, 0),),
                      obstacles=[vcases.box((0, 19, 0), (30, 21, 40))] + shell)
    robots = [(5, 5, 0), (5, 10, 20), (20, 10, 20), (35, 20, 20), (20, 30, 30), (5, 32, 0), (10, 30, 15)]
    dep = vcases.deployment(robots, [9.0] * (len(robots) - 1) + [POCKET_R])
    return sc, dep


def test_reachability_across_slabs_joins_the_u_and_excuses_the_sealed_pocket():
    sc, dep = pocket_scene()
    one = verify.check(dep, sc, resolution=1.0, coarse=True)   # the pocket's robot is small
    reach = one.checks["reachability"]
    assert reach.figures["unreachable_pockets"] == 1
    assert reach.figures["unreachable_volume_m3"] == 8 ** 3      # centres 6.5 .. 13.5 per axis
    # Both arms of the U are reachable: the cube less the wall (30 x 2 x 40), the shell
    # (10^3 - 8^3) and the pocket.
    assert reach.figures["reachable_volume_m3"] == 40 ** 3 - 2400 - (1000 - 512) - 512
    assert [w["robot"] for w in reach.where] == [6]               # the robot in the pocket
    # The pocket's robot (3 m) covers the centres within 3 m of it, all inside the pocket;
    # the rest of the pocket is one unreachable hole, reported and not failed.
    offsets = np.arange(-3.5, 4.0)
    inside = sum(1 for a in offsets for b in offsets for c in offsets if a * a + b * b + c * c <= POCKET_R ** 2)
    (pocket_hole,) = [h for h in one.holes.holes if not h.reachable]
    assert pocket_hole.voxels == 8 ** 3 - inside
    assert pocket_hole.centroid == pytest.approx((10.0, 30.0, 15.0))
    matches_whole_grid(one, whole_grid(dep, sc, 1.0))
    # Slabs of 4 layers: the pocket spans three slabs; each arm of the U is its own piece in
    # every slab with x < 30, joined only through the slabs beyond the wall's end.
    for block in (4 * 40 * 40, 40 * 40):
        same_verdict(one, verify.check(dep, sc, resolution=1.0, block_voxels=block, coarse=True))


def test_default_block_holds_the_paper_scene_at_1_m_in_one_slab():
    grid = make_grid((0, 0, 0), (200, 200, 200), 1.0)
    assert slabs(grid, DEFAULT_BLOCK_VOXELS) == [(0, 200)]
    site = make_grid((0, 0, 0), (1200, 1200, 200), 1.0)          # 288 M voxels
    parts = slabs(site, DEFAULT_BLOCK_VOXELS)
    assert len(parts) == 18 and max(b - a for a, b in parts) * 1200 * 200 <= DEFAULT_BLOCK_VOXELS
    assert slabs(site, 1) == [(x, x + 1) for x in range(1200)]    # never less than one layer


def test_block_voxels_must_be_a_positive_whole_number():
    sc, dep = tube()
    for bad in (0, -5, 2.5):
        with pytest.raises(ValueError, match="block_voxels"):
            verify.check(dep, sc, resolution=2.0, block_voxels=bad)


coord = st.floats(0, 20, allow_nan=False)
obstacle = st.one_of(
    st.builds(lambda c, r: vcases.sphere(c, r), st.tuples(coord, coord, coord), st.floats(1, 6)),
    st.builds(lambda a, s: vcases.box(a, np.array(a) + np.array(s)),
              st.tuples(coord, coord, coord), st.tuples(*[st.floats(0.5, 8)] * 3)),
)


def _clear_of_ship(o: dict) -> bool:
    ship = np.array([10.0, 10.0, 0.0])
    if o["type"] == "sphere":
        return np.linalg.norm(np.asarray(o["center"]) - ship) > o["radius"] + 0.1
    return not all(lo - 0.1 <= s <= hi + 0.1 for lo, hi, s in zip(o["min"], o["max"], ship))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacles=st.lists(obstacle, max_size=3),
       robots=st.lists(st.tuples(coord, coord, coord, st.floats(1, 12)), min_size=1, max_size=5),
       h=st.floats(0.8, 2.5), layers=st.integers(1, 12))
def test_random_scenes_in_random_slabs_equal_the_whole_grid(obstacles, robots, h, layers):
    sc = vcases.scene(hi=(20, 20, 20), ships=((10, 10, 0),), obstacles=[o for o in obstacles if _clear_of_ship(o)])
    dep = vcases.deployment([r[:3] for r in robots], [r[3] for r in robots])
    # Slabs must agree with the whole grid however coarse the voxels are for the robots.
    one = verify.check(dep, sc, resolution=h, coarse=True)
    _, ny, nz = one.grid.shape
    v = verify.check(dep, sc, resolution=h, block_voxels=layers * ny * nz, coarse=True)
    assert v.blocks == math.ceil(one.grid.shape[0] / layers)
    same_verdict(one, v)
