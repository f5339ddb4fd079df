"""uwcover/algorithm/directions.py: the Q sensing directions of eqs. 2-4 (rotation) and the Fibonacci sphere."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.algorithm.directions import fibonacci_directions, rotation_directions


def test_rotation_scheme_counts_match_the_paper_grid_less_duplicates():
    # 36 angles each: 17 theta pairs x 36 psi + 2 poles; the paper's example Q = 18 * 18: 8 x 18 + 2.
    assert rotation_directions(36).shape == (614, 3)
    assert rotation_directions(18).shape == (162, 3)


def test_rotation_scheme_first_vector_is_eq4_at_pi_over_18():
    d = rotation_directions(36)
    a = np.pi / 18
    # psi = theta = pi/18: R(psi) R(theta) [1, 0, 0] = [c c, s c, -s]
    np.testing.assert_allclose(d[0], [np.cos(a) ** 2, np.sin(a) * np.cos(a), -np.sin(a)], atol=1e-15)


@pytest.mark.parametrize("dirs", [rotation_directions(36), fibonacci_directions(500)])
def test_directions_are_unit_and_distinct(dirs):
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    gram = dirs @ dirs.T - 2 * np.eye(len(dirs))
    assert gram.max() < 1 - 1e-9  # no two equal


def test_rotation_scheme_reaches_both_poles():
    d = rotation_directions(36)
    assert np.isclose(d[:, 2].max(), 1.0) and np.isclose(d[:, 2].min(), -1.0)


def test_fibonacci_sphere_is_balanced():
    d = fibonacci_directions(2000)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=2e-3)
