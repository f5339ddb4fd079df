"""The reachable positions' map answers without making every slab's bits.

``ReachMap.count`` and ``ReachMap.digest`` read the slabs' pieces alone, and a question about
a few cells makes the bits of their slabs only: on a big grid the relabelling of every slab
was the client's own serial work after the slabs (``verify.blocks``). Known answers: the
packed map of the whole grid, made the old way, on a wall with a 2 m slit that seals a 2 m
body's far side (``test_verify_body.py``), in slabs of three x layers.
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

import uwcover_verify as verify
import vcases

HI = (40.0, 20.0, 20.0)
SHIP = ((5.0, 10.0, 0.0),)
SLAB = 3 * 20 * 20            # three x layers of the 1 m grid


def _slit_wall() -> list[dict]:
    return [vcases.box((18, -1, -1), (22, 9, 21)), vcases.box((18, 11, -1), (22, 21, 21))]


def _verdict(body_radius: float):
    sc = vcases.scene(hi=HI, ships=SHIP, obstacles=_slit_wall(), body_radius=body_radius)
    dep = vcases.deployment([(5, 10, 0), (12, 10, 10), (30, 10, 10)], [10.0, 10.0, 10.0])
    return sc, dep, verify.check(dep, sc, resolution=1.0, block_voxels=SLAB)


def _fresh(reach):
    """The map as the scan leaves it, before any question (the verdict's own holes asked some)."""
    out = copy.copy(reach)
    out._bits, out._packed = {}, None
    return out


@pytest.fixture(scope="module", params=[2.0, 0.0], ids=["body", "no body"])
def verdict(request):
    return _verdict(request.param)


def test_the_count_needs_no_slab_bits_and_equals_the_whole_map(verdict):
    _, _, v = verdict
    reach = _fresh(v.reach)
    assert v.blocks == 14 and not reach._bits and reach._packed is None
    n = reach.count()
    assert not reach._bits and reach._packed is None
    every = int(np.unpackbits(reach.packed(), axis=2, count=v.grid.shape[2]).sum())
    assert n == every > 0
    # The verdict's figure is the same count.
    assert v.checks["reachability"].figures["robot_positions_volume_m3"] == pytest.approx(n * 1.0, abs=1e-9)


def test_the_far_side_is_sealed_for_the_body_and_open_without(verdict):
    """What the count counts: with the 2 m body no position past the wall is reachable."""
    sc, _, v = verdict
    cells = v.reach.cells()
    far = int(np.count_nonzero(v.grid.centres(cells)[:, 0] > 22))
    assert (far == 0) if sc.sensing.body_radius == 2.0 else (far > 0)


def test_a_few_cells_make_their_slab_only_and_answer_as_the_whole_map(verdict):
    sc, _, v = verdict
    reach = _fresh(v.reach)
    cells = np.array([[4, 10, 5], [5, 10, 10], [4, 0, 0], [3, 19, 19]], dtype=np.int64)   # slab 1
    got = reach.contains(cells)
    assert sorted(reach._bits) == [1]
    window = reach.cells_in((30, 0, 0), (31, 20, 20))                                    # slab 10
    assert sorted(reach._bits) == [1, 10]
    whole = _verdict(sc.sensing.body_radius)[2].reach
    whole.packed()
    assert np.array_equal(got, whole.contains(cells)) and got[:2].all()
    assert np.array_equal(window, whole.cells_in((30, 0, 0), (31, 20, 20)))
    every = np.argwhere(np.ones(v.grid.shape, dtype=bool))
    assert np.array_equal(reach.contains(every), whole.contains(every))


def test_the_digest_follows_the_kept_pieces_and_nothing_else(verdict):
    _, _, v = verdict
    reach = _fresh(v.reach)
    first = reach.digest()
    assert reach.digest() == first and not reach._bits and reach._packed is None
    # Mutation: one piece flipped between reachable and not is another map, another digest.
    reach._reach = reach._reach.copy()
    reach._reach[reach._comp[0]] = not reach._reach[reach._comp[0]]
    assert reach.digest() != first
