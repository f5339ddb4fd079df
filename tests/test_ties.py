"""Choices that hang on a length or a score give the same answer when the inputs move by
their last bits (uwcover.tol's tie bins): the lower index or id wins a tie."""
from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from uwcover.algorithm.frontier import choose
from uwcover.algorithm.repair import toward
from uwcover.tol import TOL, length_bin, length_bins, nearest, score_key

from tests.test_graph import _graph


def test_nearest_takes_the_first_of_lengths_within_a_tie_bin():
    assert nearest(np.array([10.0, 10.0 - 1e-12, 9.0])) == 2
    assert nearest(np.array([10.0, 10.0 - 1e-12])) == 0
    assert nearest(np.array([10.0 + 1e-12, 10.0])) == 0
    assert nearest(np.array([10.0, 10.0 - 2 * TOL.tie])) == 1


def test_scalar_and_array_bins_agree_on_halves():
    xs = np.array([0.5, 1.5, 2.5, -0.5, 3.4999, 3.5001]) * TOL.tie
    assert [length_bin(float(x)) for x in xs] == length_bins(xs).tolist() == [0, 2, 2, 0, 3, 4]


@given(st.floats(1.0, 500.0), st.integers(0, 3), st.sampled_from([-1, 1]))
def test_a_last_bit_never_moves_a_length_out_of_its_bin_away_from_the_edges(x, ulps, sign):
    centre = (round(x / TOL.tie)) * TOL.tie  # a length in the middle of its bin
    moved = centre + sign * ulps * np.spacing(centre) * 1000
    assert length_bin(moved) == length_bin(centre)


def test_score_key_equates_sums_taken_in_another_order():
    w = np.random.default_rng(3).uniform(0.5, 2.0, 1000)
    a, b = float(np.sum(w)), float(sum(w[::-1].tolist()))
    assert a != b  # the premise: the order changes the last bits
    assert score_key(np.array([a]))[0] == score_key(np.array([b]))[0]


def test_nearest_ship_choice_in_a_mirror_symmetric_case_is_the_first_candidate():
    ship = np.array([0.0, 0.0, 0.0])
    cands = np.array([[3.0, 4.0, 0.0], [4.0, 3.0, 0.0]]) * (1 + np.array([[0.0], [1e-15]]))
    rng = np.random.default_rng(0)
    assert choose("nearest_ship", cands, rng=rng, ship=ship) == 0
    assert choose("nearest_ship", cands[::-1], rng=rng, ship=ship) == 0


def test_paths_equal_but_for_rounding_go_through_the_lower_ids():
    # 0 -> 2 -> 3 is shorter than 0 -> 1 -> 3 by 1e-13 m: a tie, so through 1.
    g = _graph([(0, 1, 10.0), (1, 3, 10.0), (0, 2, 10.0), (2, 3, 10.0 - 1e-13)])
    assert dict((n, p) for n, _, p in g.search(0))[3] == [0, 1, 3]
    # Shorter by 1e-5 m (ten tie bins): a real difference, through 2.
    g = _graph([(0, 1, 10.0), (1, 3, 10.0), (0, 2, 10.0), (2, 3, 10.0 - 1e-5)])
    assert dict((n, p) for n, _, p in g.search(0))[3] == [0, 2, 3]
    # The order within a hop layer: equal lengths, the lower id first.
    g = _graph([(0, 2, 5.0), (0, 1, 5.0 + 1e-13)])
    assert [n for n, _, _ in g.search(0)] == [0, 1, 2]


def test_repair_toward_prefers_the_first_host_of_a_symmetric_pair():
    p = np.array([50.0, 50.0, 50.0])
    est = np.array([[20.0, 50.0, 50.0], [80.0, 50.0 + 1e-5, 50.0]])
    clear = lambda a, b: np.ones(len(a), dtype=bool)  # noqa: E731
    host, _ = toward(p, 20.0, est, est, np.array([15.0, 15.0]), clear, False)
    assert host == 0
    host, _ = toward(p, 20.0, est[::-1], est[::-1], np.array([15.0, 15.0]), clear, False)
    assert host == 0
