"""The claims' hash grid (uwcover.sim.claims.ClaimIndex) against the scan it replaced: every
moving robot's claim tested for every host, in the order they were made."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.sim.claims import ClaimIndex, claim_arrays, claims_near, unclaimed


def scan_near(claims: dict, center: np.ndarray, r_dc: float) -> list:
    """The old ``claims_near``: one test over the arrays of every claim, in order."""
    values = list(claims.values())
    if not values:
        return values
    centres = np.array([t for t, _ in values], dtype=float).reshape(-1, 3)
    radii = np.array([r for _, r in values], dtype=float)
    d = centres - center
    near = np.sqrt(np.einsum("ij,ij->i", d, d)) < radii + r_dc + 1e-6 * (1.0 + r_dc)
    return [values[k] for k in np.flatnonzero(near)]


def same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


@pytest.mark.parametrize("seed", range(6))
def test_index_answers_what_the_scan_answers_through_claims_and_arrivals(seed):
    rng = np.random.default_rng(seed)
    n = 300
    index, plain = ClaimIndex(40.0, n), {}
    held = 0
    for _ in range(1500):
        op = rng.random()
        if op < 0.45 or not plain:
            key = int(rng.integers(n))
            if rng.random() < 0.05:   # a target held for a refusal
                held += 1
                key = -held
            claim = (rng.uniform(-50.0, 450.0, 3), float(rng.choice([20.0, 30.0, 40.0])))
            if key in plain:
                del plain[key]
            plain[key] = claim
            index[key] = claim
        elif op < 0.8:
            key = list(plain)[int(rng.integers(len(plain)))]
            assert index.pop(key) is plain.pop(key)
        else:
            center = rng.uniform(0.0, 400.0, 3)
            r_dc = float(rng.choice([20.0, 30.0, 40.0]))
            assert same(index.near(center, r_dc), scan_near(plain, center, r_dc))
        assert list(index) == list(plain) and len(index) == len(plain)
        assert index.holds_refusal() == any(k < 0 for k in plain)


def test_a_claim_just_within_reach_is_found_and_one_just_beyond_is_not():
    index = ClaimIndex(30.0, 10)
    index[3] = (np.array([100.0, 0.0, 0.0]), 30.0)
    assert index.near(np.array([100.0 - 60.0 + 1e-9, 0.0, 0.0]), 30.0)
    assert not index.near(np.array([100.0 - 60.0 - 1e-3, 0.0, 0.0]), 30.0)


def test_view_unpacks_as_the_arrays_the_volume_policies_read():
    claims = {4: (np.array([1.0, 2.0, 3.0]), 5.0), -1: (np.array([0.0, 0.0, 0.0]), 2.0),
              2: (np.array([9.0, 9.0, 9.0]), 3.0)}
    view = claim_arrays(claims)
    values, centres, radii = view
    assert same(values, list(claims.values()))
    assert centres.tolist() == [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [9.0, 9.0, 9.0]]
    assert radii.tolist() == [5.0, 2.0, 3.0]
    assert same(view[0], values)
    assert same(claims_near(view, np.array([1.0, 2.0, 3.0]), 1.0), scan_near(claims, np.array([1.0, 2.0, 3.0]), 1.0))
    pts = np.array([[1.0, 2.0, 3.0], [50.0, 0.0, 0.0]])
    assert unclaimed(pts, claims_near(view, np.zeros(3), 100.0)).tolist() == [False, True]
