"""The plans' fit computes the coverage term only for the samples no ball holds
(``blueprint.outside``): the penalty and its gradient must be those of every row computed."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.algorithm import blueprint as bp


def test_one_ball_holds_a_sample_only_by_the_margin():
    rho = np.array([10.0])
    c = np.array([[0.0, 0.0, 0.0]])
    samples = np.array([[10.0 - 2 * bp.HELD_BY, 0, 0],    # held by twice the margin: skipped
                        [0, 10.0 - 0.5 * bp.HELD_BY, 0],  # inside, by less: computed
                        [0, 0, 10.5],                       # outside: computed
                        [0, 0, 0]])                          # the centre: skipped
    assert bp.outside(samples, c, rho).tolist() == [False, True, True, False]


def test_a_ball_smaller_than_the_margin_holds_nothing():
    assert bp.outside(np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.5 * bp.HELD_BY])).tolist() == [True]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 9), beta=st.sampled_from([0.2, 1.0, 5.0, 20.0]))
def test_the_penalty_is_every_rows_penalty(seed, n, beta):
    rng = np.random.default_rng(seed)
    lo, hi = np.zeros(3), np.array([100.0, 80.0, 60.0])
    samples = bp.grid(lo, hi, 6.0, 5000)
    radius = rng.choice([20.0, 30.0, 40.0], size=n)
    fixed = rng.uniform(lo, hi, size=(1, 3))
    x = rng.uniform(lo - 5.0, hi + 5.0, size=(n - 1, 3)).reshape(-1)
    ship = np.zeros(n, dtype=np.int64)
    earlier, limit = bp._reach_matrix(ship, radius, 3.0)
    args = (fixed, radius, 3.0, samples, earlier, limit, lo, hi, beta, 10.0)
    value, grad = bp._penalty(x, *args)
    want_value, want_grad = bp.penalty_every_row(x, *args)
    held = ~bp.outside(samples, np.vstack([fixed, x.reshape(-1, 3)]), radius - 3.0)
    assert held.any() and (~held).any()          # both kinds of row are in play
    # The rows skipped are zero rows: the sums are the same sums (to the last bit on any one
    # machine; compared here within a tolerance far below the fit's scale).
    np.testing.assert_allclose(value, want_value, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(grad, want_grad, rtol=1e-12, atol=1e-12)


def test_the_fit_gives_the_sites_of_every_row_computed(monkeypatch):
    lo, hi = np.zeros(3), np.array([160.0, 120.0, 80.0])
    radii = [[50.0, 75.0, 100.0] * 5]
    roots = np.array([[20.0, 20.0, 0.0]])
    plan = bp.fit_blueprint(lo, hi, roots, radii, 3.0)
    monkeypatch.setattr(bp, "_penalty", bp.penalty_every_row)
    want = bp.fit_blueprint(lo, hi, roots, radii, 3.0)
    assert plan is not None and want is not None
    assert plan.robots == want.robots
    np.testing.assert_allclose(plan.sites, want.sites, rtol=0, atol=1e-9)
