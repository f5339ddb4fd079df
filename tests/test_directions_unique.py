"""uwcover/algorithm/directions.py: dropping repeated directions keeps what np.unique kept."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.directions import rotation_directions, unique_directions
from uwcover.tol import TOL


def _reference(v):
    keys = np.round(v, TOL.direction_decimals) + 0.0
    _, first = np.unique(keys, axis=0, return_index=True)
    return v[np.sort(first)]


def test_unique_directions_keeps_the_first_of_each_in_input_order():
    rng = np.random.default_rng(3)
    for _ in range(100):
        base = rng.normal(size=(int(rng.integers(1, 40)), 3))
        base /= np.linalg.norm(base, axis=1, keepdims=True)
        # repeats, repeats within rounding, and signed zeros
        v = base[rng.integers(0, len(base), size=int(rng.integers(1, 120)))]
        v = v + rng.choice([0.0, 1e-12, -1e-12], size=v.shape)
        v[rng.random(v.shape) < 0.05] = -0.0
        got = unique_directions(v)
        want = _reference(v)
        assert got.shape == want.shape and (got == want).all()


def test_unique_directions_small_cases():
    v = np.array([[1.0, 0, 0], [0.0, -0.0, 1], [1.0, 0, 0], [0.0, 0, 1]])
    assert unique_directions(v).tolist() == [[1.0, 0, 0], [0.0, -0.0, 1]]
    assert unique_directions(v[:1]).tolist() == [[1.0, 0, 0]]
    assert unique_directions(np.zeros((0, 3))).shape == (0, 3)


def test_rotation_directions_count():
    # the module's figure: steps = 36 gives 614 distinct directions
    assert len(rotation_directions(36)) == 614
