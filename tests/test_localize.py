"""uwcover/algorithm/localize.py: relative positions from USBL (eqs. 8-9) chained to the ship (Theorem 2)."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.algorithm.localize import chain, relative_position


@settings(max_examples=100, deadline=None)
@given(st.tuples(*[st.floats(-100, 100)] * 3), st.tuples(*[st.floats(-100, 100)] * 3))
def test_noise_free_relative_position_is_exact(n, m):
    n, m = np.array(n), np.array(m)
    nm = n - m
    rel = relative_position(np.arctan2(nm[1], nm[0]), float(np.linalg.norm(nm)), n[2], m[2])
    # eq. 8 recovers the horizontal range from rng^2 - dz^2: nearly vertical pairs cancel, so
    # the error bound is sqrt(eps) * |nm| (about 1.5e-8 |nm|), not eps.
    tol = 1e-9 + 1e-7 * float(np.linalg.norm(nm))
    np.testing.assert_allclose(rel, nm, rtol=0, atol=tol)
    np.testing.assert_allclose(chain(m, rel), n, rtol=0, atol=tol + 1e-12 * float(np.abs(m).max()))
