"""NormalSolver (the ordering kept across Levenberg-Marquardt steps) against solve_normal
(the ordering computed for every factorization): the same answers, bit for bit."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import diags, random as sparse_random

from uwcover.algorithm.localize import NormalSolver, cooperative, solve_normal


def normal_matrices(seed: int, p: int, count: int):
    """``count`` damped normal matrices J^T J + lam diag(J^T J) of one sparse pattern."""
    rng = np.random.default_rng(seed)
    pattern = sparse_random(3 * p, p, density=min(1.0, 6.0 / p), random_state=seed, format="csr")
    pattern.data[:] = 1.0
    for _ in range(count):
        jac = pattern.copy()
        jac.data = rng.normal(size=jac.nnz)
        normal = (jac.T @ jac).tocsc()
        d = np.maximum(normal.diagonal(), 1e-12)
        yield (normal + diags(float(rng.choice([1e-3, 1e-1, 10.0])) * d)).tocsc(), rng.normal(size=p)


@pytest.mark.parametrize("seed,p", [(0, 50), (1, 300), (2, 1200)])
def test_kept_ordering_solves_bit_for_bit(seed, p):
    solve = NormalSolver()
    for a, b in normal_matrices(seed, p, 4):
        want = solve_normal(a.copy(), b)
        got = solve(a.copy(), b)
        assert got.tobytes() == want.tobytes()


def test_a_new_pattern_gets_a_new_ordering():
    solve = NormalSolver()
    for seed, p in ((3, 200), (4, 250), (3, 200)):
        for a, b in normal_matrices(seed, p, 2):
            assert solve(a.copy(), b).tobytes() == solve_normal(a.copy(), b).tobytes()


def test_cooperative_fit_of_a_chain_is_unchanged_by_the_kept_ordering(monkeypatch):
    # A small network's fit, once with the ordering kept and once recomputed every step.
    rng = np.random.default_rng(5)
    n = 60
    truth = rng.uniform(0.0, 200.0, (n, 3))
    obs, tgt = [], []
    for i in range(1, n):
        for j in rng.choice(i, size=min(i, 3), replace=False):
            obs.append(int(j))
            tgt.append(i)
    obs, tgt = np.array(obs), np.array(tgt)
    d = truth[tgt] - truth[obs] + rng.normal(0.0, 0.1, (len(obs), 3))
    slant = np.linalg.norm(d, axis=1)
    init = truth + rng.normal(0.0, 1.0, truth.shape)
    args = (init, np.array([0]), truth[:1], obs, tgt, d, slant)
    kw = dict(bearing_sigma=np.radians(0.1), range_sigma=0.1, depth_sigma=0.05)
    kept = cooperative(*args, **kw)

    class EveryTime:
        def __call__(self, a, b):
            return solve_normal(a, b)
    import uwcover.algorithm.localize as localize
    monkeypatch.setattr(localize, "NormalSolver", EveryTime)
    assert cooperative(*args, **kw).tobytes() == kept.tobytes()
