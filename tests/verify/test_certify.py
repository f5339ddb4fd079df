"""The certified verifier: octree hole-volume brackets and the power-diagram certificate.

Known answers are analytic volumes (ball, half and eighth ball, lens of two balls, boxes);
property tests check the certificates against brute-force point tests on random configurations.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uwcover_verify.certify import all_free, certify, power_certificate

LO = np.zeros(3)
HI = np.ones(3)


def ball(r: float) -> float:
    return 4.0 / 3.0 * math.pi * r**3


def clearance(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(m,) min over spheres of |p - c| - r: > 0 means the point is outside every sphere."""
    if len(centers) == 0:
        return np.full(len(points), np.inf)
    d = np.linalg.norm(points[:, None, :] - np.asarray(centers)[None, :, :], axis=2)
    return (d - np.asarray(radii)[None, :]).min(axis=1)


def in_cells(cert, cell_lo: np.ndarray, cell_hi: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(m,) bool: which points lie in one of the given octree leaves. Every leaf is a union of
    cells of the finest level processed, so paint that grid."""
    h = cert.finest_edge
    shape = tuple(int(round(v)) for v in (cert.box_hi - cert.box_lo) / h)
    grid = np.zeros(shape, dtype=bool)
    i0 = np.rint((cell_lo - cert.box_lo) / h).astype(int)
    i1 = np.rint((cell_hi - cert.box_lo) / h).astype(int)
    for a, b in zip(i0, i1):
        grid[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = True
    idx = np.minimum(((points - cert.box_lo) / h).astype(int), np.array(shape) - 1)
    return grid[idx[:, 0], idx[:, 1], idx[:, 2]]


def bracket_ok(cert, truth: float, rel: float = 1e-9) -> bool:
    slack = rel * cert.box_volume
    return cert.hole_volume_lower - slack <= truth <= cert.hole_volume_upper + slack


def partition_ok(cert) -> bool:
    parts = (cert.covered_free_volume + cert.covered_mixed_volume + cert.solid_volume
             + cert.hole_volume_lower + cert.undecided_volume)
    return abs(parts - cert.box_volume) <= 1e-9 * cert.box_volume


# ------------------------------------------------------------------------- known answers: octree


def test_one_sphere_holding_the_box_passes():
    cert = certify([[0.5, 0.5, 0.5]], [0.9], LO, HI, 0.05)  # half diagonal 0.866 < 0.9
    assert cert.passed
    assert cert.hole_volume_upper == 0.0
    assert cert.covered_free_volume == pytest.approx(1.0, rel=1e-12)
    assert cert.n_hole == cert.n_undecided == 0
    # Short of the half diagonal: the corner cells [0.95, 1]^3 (nearest point 0.779 away) are
    # certain holes.
    cert = certify([[0.5, 0.5, 0.5]], [0.75], LO, HI, 0.05)
    assert not cert.passed and cert.n_hole > 0


@pytest.mark.parametrize(
    "center, r, inside",
    [
        ((0.5, 0.5, 0.5), 0.3, ball(0.3)),            # wholly inside the box
        ((0.5, 0.5, 0.0), 0.3, ball(0.3) / 2),        # centred on a face: half a ball
        ((0.0, 0.0, 0.0), 0.5, ball(0.5) / 8),        # centred on a corner: an eighth
    ],
)
def test_one_sphere_bracket_holds_the_analytic_hole_and_shrinks(center, r, inside):
    truth = 1.0 - inside
    widths = []
    for eps in (0.1, 0.05, 0.025):
        cert = certify([center], [r], LO, HI, eps)
        assert bracket_ok(cert, truth), (eps, cert.hole_volume_lower, truth, cert.hole_volume_upper)
        assert partition_ok(cert)
        assert (cert.finest_edge <= eps).all()
        widths.append(cert.hole_volume_upper - cert.hole_volume_lower)
        # Undecided cells straddle the sphere, so they lie in the shell |x - c| in r -+ diag:
        # the width is at most that shell's volume.
        d = math.sqrt(3.0) * eps
        assert widths[-1] <= ball(r + d) - ball(max(r - d, 0.0))
        assert not cert.passed
    # Halving eps halves the width (the shell is one cell thick), give or take.
    assert widths[1] < 0.65 * widths[0] and widths[2] < 0.65 * widths[1], widths


def test_two_spheres_with_a_gap():
    centers = np.array([[0.3, 0.5, 0.5], [0.7, 0.5, 0.5]])
    radii = np.array([0.15, 0.15])
    cert = certify(centers, radii, LO, HI, 0.02)
    assert bracket_ok(cert, 1.0 - 2 * ball(0.15))
    assert cert.hole_volume_upper - cert.hole_volume_lower < 0.04
    # The gap's midpoint is in a certain-hole cell, the spheres' centres in none.
    probe = np.array([[0.5, 0.5, 0.5], [0.3, 0.5, 0.5], [0.7, 0.5, 0.5]])
    assert in_cells(cert, cert.hole_lo, cert.hole_hi, probe).tolist() == [True, False, False]
    power = power_certificate(centers, radii, LO, HI)
    assert not power.covered and power.witness_clearance > 0.0


def test_two_overlapping_spheres_lens():
    r, d = 0.25, 0.3
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12.0
    centers = np.array([[0.5 - d / 2, 0.5, 0.5], [0.5 + d / 2, 0.5, 0.5]])
    cert = certify(centers, [r, r], LO, HI, 0.02)
    assert bracket_ok(cert, 1.0 - (2 * ball(r) - lens))
    assert partition_ok(cert)


def test_no_spheres_everything_is_a_certain_hole():
    cert = certify(np.zeros((0, 3)), np.zeros(0), LO, [2.0, 1.0, 0.5], 0.1)
    assert cert.hole_volume_lower == pytest.approx(1.0, rel=1e-12)
    assert cert.hole_volume_upper == pytest.approx(1.0, rel=1e-12)
    assert not cert.passed


def test_non_unit_box_and_offset_coordinates():
    # A box far from the origin, in hundreds of metres: the same bracket, scaled.
    lo = np.array([1000.0, -500.0, 20.0])
    hi = lo + np.array([200.0, 100.0, 100.0])
    c = lo + np.array([100.0, 50.0, 50.0])
    cert = certify([c], [40.0], lo, hi, 2.0)
    assert bracket_ok(cert, 200.0 * 100.0 * 100.0 - ball(40.0))
    assert (cert.finest_edge <= 2.0).all()


# ------------------------------------------------------------------------ obstacles via classify


def box_classify(o_lo, o_hi):
    """classify for one solid box obstacle [o_lo, o_hi]: free = interiors disjoint."""
    o_lo, o_hi = np.asarray(o_lo, float), np.asarray(o_hi, float)

    def classify(c_lo, c_hi):
        free = ((c_hi <= o_lo) | (c_lo >= o_hi)).any(axis=1)
        solid = ((c_lo >= o_lo) & (c_hi <= o_hi)).all(axis=1)
        return free, solid

    return classify


def test_solid_box_is_not_a_hole():
    # Grid-aligned obstacle, no spheres: every cell is free or solid, the bracket is a point.
    cert = certify(np.zeros((0, 3)), np.zeros(0), LO, HI, 1 / 16,
                   box_classify([0.25] * 3, [0.75] * 3))
    assert cert.solid_volume == pytest.approx(0.125, rel=1e-12)
    assert cert.hole_volume_lower == pytest.approx(0.875, rel=1e-12)
    assert cert.hole_volume_upper == pytest.approx(0.875, rel=1e-12)
    # Off-grid obstacle and a sphere clear of it.
    o_lo, o_hi = np.full(3, 0.2), np.full(3, 0.6)
    cert = certify([[0.8, 0.8, 0.8]], [0.15], LO, HI, 0.02, box_classify(o_lo, o_hi))
    assert bracket_ok(cert, 1.0 - 0.4**3 - ball(0.15))
    assert cert.solid_volume <= 0.4**3 <= cert.box_volume - cert.free_volume_lower
    assert partition_ok(cert)
    assert not in_cells(cert, cert.hole_lo, cert.hole_hi, np.array([[0.4, 0.4, 0.4]]))[0]


def test_solid_slab_makes_an_uncovered_box_pass():
    # The sphere holds [0,1]^2 x [0, 0.75] (farthest corner 0.8004 < 0.84) but not the top
    # corners (0.9437): a hole without the slab z >= 0.72, none with it.
    center, r = [[0.5, 0.5, 0.375]], [0.84]
    assert not certify(center, r, LO, HI, 1 / 16).passed

    def slab(c_lo, c_hi):
        return c_hi[:, 2] <= 0.72, c_lo[:, 2] >= 0.72

    cert = certify(center, r, LO, HI, 1 / 16, slab)
    assert cert.passed and cert.hole_volume_upper == 0.0
    # 16^3 cells of 1/16: z in [0, 0.6875] free and covered, the layer [0.6875, 0.75] mixed and
    # covered, z >= 0.75 solid.
    assert cert.covered_free_volume == pytest.approx(0.6875, rel=1e-12)
    assert cert.covered_mixed_volume == pytest.approx(0.0625, rel=1e-12)
    assert cert.solid_volume == pytest.approx(0.25, rel=1e-12)
    assert cert.coverage_fraction_bounds[0] == pytest.approx(0.6875 / 0.75, rel=1e-12)


def test_classify_contract_and_memory_bound():
    with pytest.raises(ValueError, match="both free and solid"):
        certify([[0.5] * 3], [0.3], LO, HI, 0.1,
                lambda a, b: (np.ones(len(a), bool), np.ones(len(a), bool)))
    with pytest.raises(ValueError, match="bool arrays"):
        certify([[0.5] * 3], [0.3], LO, HI, 0.1, lambda a, b: (np.ones(3, bool), np.ones(3, bool)))
    with pytest.raises(ValueError, match="raise eps"):
        certify([[0.5] * 3], [0.3], LO, HI, 0.001, max_cells=100_000)
    with pytest.raises(ValueError, match="eps"):
        certify([[0.5] * 3], [0.3], LO, HI, 0.0)
    with pytest.raises(ValueError, match="radii"):
        certify([[0.5] * 3], [-0.3], LO, HI, 0.1)


def test_to_json_is_plain_json_and_deterministic():
    a = certify([[0.3, 0.5, 0.5], [0.7, 0.5, 0.5]], [0.15, 0.15], LO, HI, 0.05)
    b = certify([[0.3, 0.5, 0.5], [0.7, 0.5, 0.5]], [0.15, 0.15], LO, HI, 0.05, chunk=97)
    text = json.dumps(a.to_json(max_boxes=5), allow_nan=False)
    data = json.loads(text)
    assert data["holes"]["count"] == a.n_hole and data["holes"]["listed"] == 5
    assert data["hole_volume_upper"] == a.hole_volume_upper
    # Chunking changes nothing but the order in which cells are visited.
    assert json.dumps(b.to_json(None)) == json.dumps(a.to_json(None))
    p = power_certificate([[0.5] * 3, [0.5] * 3], [0.3, 0.3], LO, HI)
    json.dumps(p.to_json(), allow_nan=False)
    assert p.to_json()["cell_excess"][1] is None  # a duplicate owns no cell


# ------------------------------------------------------------------ known answers: power diagram


def octant_centers() -> np.ndarray:
    g = np.array([0.25, 0.75])
    return np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T


def test_power_certificate_covering_then_one_removed():
    centers = octant_centers()
    radii = np.full(8, 0.45)                 # octant half diagonal sqrt(3)/4 = 0.433
    cert = power_certificate(centers, radii, LO, HI)
    assert cert.covered
    assert cert.worst_excess == pytest.approx(math.sqrt(3) / 4 - 0.45, abs=1e-9)
    assert cert.volume_rel_error < 1e-6
    np.testing.assert_allclose(cert.cell_volume, 0.125, rtol=1e-9)
    assert certify(centers, radii, LO, HI, 0.05).passed
    # Starting each cell from one neighbour, the refinement must find the other bisectors.
    few = power_certificate(centers, radii, LO, HI, neighbours=1)
    np.testing.assert_allclose(few.cell_volume, 0.125, rtol=1e-9)
    assert few.rounds > 8
    # 3 mm short of the octant half diagonal: the box corners and centre are 3 mm gaps, thinner
    # than the octree's cells.
    thin = power_certificate(centers, np.full(8, 0.43), LO, HI)
    assert not thin.covered
    assert thin.worst_excess == pytest.approx(math.sqrt(3) / 4 - 0.43, abs=1e-9)
    assert thin.witness_clearance == pytest.approx(math.sqrt(3) / 4 - 0.43, abs=1e-9)
    octree = certify(centers, np.full(8, 0.43), LO, HI, 0.05)
    assert not octree.passed and octree.n_hole == 0
    # Drop the sphere of the (0, 0, 0) octant: the corner is 0.433 + 0.25... from the others.
    cert = power_certificate(centers[1:], radii[1:], LO, HI)
    assert not cert.covered
    w = cert.witness
    assert ((w >= LO) & (w <= HI)).all()
    assert clearance(w[None, :], centers[1:], radii[1:])[0] > 0.0
    assert cert.witness_clearance == pytest.approx(
        clearance(w[None, :], centers[1:], radii[1:])[0], abs=1e-12)
    # The farthest point from the remaining spheres is the box corner at the origin.
    np.testing.assert_allclose(w, [0.0, 0.0, 0.0], atol=1e-9)
    assert cert.volume_rel_error < 1e-6


def test_power_certificate_degenerate_inputs():
    centers = octant_centers()
    radii = np.full(8, 0.45)
    extra_c = np.vstack([centers, centers[0], centers[1], [[0.3, 0.3, 0.3]], [[5.0, 5.0, 5.0]]])
    # a duplicate, a concentric smaller sphere, a sphere inside another, one far outside the box
    extra_r = np.concatenate([radii, [0.45, 0.2, 0.05, 1.0]])
    cert = power_certificate(extra_c, extra_r, LO, HI)
    assert cert.covered
    assert cert.volume_rel_error < 1e-6
    assert np.isnan(cert.cell_excess[8]) and np.isnan(cert.cell_excess[9])
    assert cert.cell_volume[8] == cert.cell_volume[9] == 0.0
    assert cert.cell_volume[11] == 0.0        # outside the box, no clipped cell
    # The concentric larger sphere wins whatever the order.
    cert = power_certificate([[0.5] * 3, [0.5] * 3], [0.1, 0.9], LO, HI)
    assert cert.covered and cert.cell_volume.tolist() == pytest.approx([0.0, 1.0], rel=1e-9)
    # No sphere at all.
    cert = power_certificate(np.zeros((0, 3)), np.zeros(0), LO, HI)
    assert not cert.covered and cert.witness_clearance == math.inf


# ------------------------------------------------------------------------------ property tests

coord = st.integers(0, 20).map(lambda k: k / 20)      # a lattice: duplicates and ties happen
radius = st.integers(0, 12).map(lambda k: k / 20)
spheres = st.lists(st.tuples(coord, coord, coord, radius), min_size=1, max_size=6)
edge = st.sampled_from([0.5, 0.75, 1.0, 1.3])
boxes = st.tuples(edge, edge, edge).map(np.array)
PROPS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow])


def unpack(s, hi) -> tuple[np.ndarray, np.ndarray]:
    """Lattice coordinates scaled to the box [0, hi]."""
    a = np.array(s, dtype=float)
    return a[:, :3] * hi, a[:, 3]


@PROPS
@given(spheres, boxes, st.integers(0, 2**32 - 1))
def test_octree_agrees_with_brute_force_points(s, hi, seed):
    centers, radii = unpack(s, hi)
    cert = certify(centers, radii, LO, hi, 0.05)
    rng = np.random.default_rng(seed)
    n = 20_000
    points = rng.uniform(LO, hi, (n, 3))
    outside = clearance(points, centers, radii) > 0.0
    in_hole = in_cells(cert, cert.hole_lo, cert.hole_hi, points)
    in_undecided = in_cells(cert, cert.undecided_lo, cert.undecided_hi, points)
    # Pointwise and exact: certain holes are uncovered, every uncovered point is in a hole or
    # an undecided cell (so covered cells hold no uncovered point).
    assert outside[in_hole].all()
    assert (in_hole | in_undecided)[outside].all()
    # The Monte-Carlo hole volume sits in the bracket, within 5 standard errors.
    vol = float(np.prod(hi))
    p = outside.mean()
    se = math.sqrt(max(p * (1 - p), 1.0 / n) / n)
    assert cert.hole_volume_lower / vol - 5 * se <= p <= cert.hole_volume_upper / vol + 5 * se
    assert partition_ok(cert)
    assert cert.passed == (cert.hole_volume_upper == 0.0)


@PROPS
@given(spheres, boxes, st.integers(0, 2**32 - 1))
def test_power_certificate_agrees_with_brute_force_points(s, hi, seed):
    centers, radii = unpack(s, hi)
    cert = power_certificate(centers, radii, LO, hi)
    assert cert.volume_rel_error < 1e-6
    rng = np.random.default_rng(seed)
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    points = np.vstack([rng.uniform(LO, hi, (20_000, 3)), corners * hi])
    if cert.covered:
        assert (clearance(points, centers, radii) <= 0.0).all()
    else:
        w = cert.witness
        assert ((w >= LO) & (w <= hi)).all()
        assert clearance(w[None, :], centers, radii)[0] > 0.0
    # Pruned neighbour sets give the same cells as all spheres.
    full = power_certificate(centers, radii, LO, hi, neighbours=None)
    few = power_certificate(centers, radii, LO, hi, neighbours=1)
    for other in (full, few):
        assert other.covered == cert.covered
        np.testing.assert_allclose(other.cell_volume, cert.cell_volume, atol=1e-9)
        np.testing.assert_allclose(other.cell_excess, cert.cell_excess, atol=1e-9)
    # The octree is sound: it passes only covered boxes and finds holes only in uncovered ones.
    octree = certify(centers, radii, LO, hi, 0.1)
    assert not octree.passed or cert.covered
    assert not cert.covered or octree.n_hole == 0
