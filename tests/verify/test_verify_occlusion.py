"""The proof by box pairs (verify.occlusion): exact answers on tiny scenes, the exhaustive
search's answers on random ones, the rock maps' counts, and its budget."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from uwcover_verify import occlusion
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.occlusion import SolidMap, morton, unseen_by_pairs
from uwcover_verify.sight import segments_blocked


def _box(lo, hi) -> trimesh.Trimesh:
    return trimesh.creation.box(bounds=[lo, hi])


def _shell(lo, hi, t: float) -> trimesh.Trimesh:
    """A closed hollow box: walls ``t`` [m] thick, the room inside sealed."""
    outer, inner = _box(lo, hi), _box(np.add(lo, t), np.subtract(hi, t))
    inner.invert()
    return trimesh.Trimesh(np.vstack([outer.vertices, inner.vertices]),
                           np.vstack([outer.faces, inner.faces + len(outer.vertices)]))


def _exhaustive(grid, targets, observers, r, obstacles) -> np.ndarray:
    """Unobservable by brute force: every observer within range, one ray each."""
    ct, co = grid.centres(targets), grid.centres(observers)
    out = np.ones(len(targets), dtype=bool)
    for i, p in enumerate(ct):
        near = ((co - p) ** 2).sum(axis=1) <= r * r
        if near.any():
            out[i] = segments_blocked(obstacles, co[near], np.repeat(p[None], near.sum(), axis=0)).all()
    return out


def test_one_wall_hides_the_cell_behind_it_and_not_the_one_beside_it():
    """A wall x = 4..6 over y, z = 0..10; an observer at x = 1.5. The target at x = 8.5 behind
    the wall is unobservable; the target at (5.5, 14.5) past its end is seen."""
    grid = make_grid((0, 0, 0), (16, 16, 10), 1.0)
    obs = Obstacles([_box((4, 0, 0), (6, 10, 10))], origin=np.zeros(3))
    targets = np.array([[8, 4, 4], [5, 14, 4]])
    p = unseen_by_pairs(grid, targets, np.array([[1, 4, 4]]), 20.0, obs)
    assert p.unobservable.tolist() == [True, False] and p.observable.tolist() == [False, True]
    assert p.not_shown == 0


def test_out_of_range_is_unobservable_and_in_range_is_seen():
    """No obstacle: the observer 10 m away sees the target at a range of 10 m, not at 9.99 m."""
    grid = make_grid((0, 0, 0), (20, 4, 4), 1.0)
    obs = Obstacles([], origin=np.zeros(3))
    t, o = np.array([[0, 1, 1]]), np.array([[10, 1, 1]])
    assert unseen_by_pairs(grid, t, o, 10.0, obs).observable.tolist() == [True]
    assert unseen_by_pairs(grid, t, o, 9.99, obs).unobservable.tolist() == [True]


def test_a_sealed_room_is_shown_by_few_pairs_not_every_ray():
    """A closed shell: every cell inside is unobservable from the 3,000-odd cells outside,
    shown with far fewer queries than the exhaustive search's rays (a blocked pair ends many
    rays at once)."""
    grid = make_grid((0, 0, 0), (24, 24, 24), 1.0)
    obs = Obstacles([_shell((6, 6, 6), (18, 18, 18), 2.0)], origin=np.zeros(3))
    cells = np.argwhere(np.ones(grid.shape, dtype=bool))
    c = grid.centres(cells)
    inside = np.all((c > 8) & (c < 16), axis=1)
    free = ~obs.contains(c)
    targets, observers = cells[inside], cells[free & ~inside]
    r = 12.0
    p = unseen_by_pairs(grid, targets, observers, r, obs)
    assert p.unobservable.all() and p.not_shown == 0 and len(targets) == 8 ** 3
    rays = sum(int((((grid.centres(observers) - q) ** 2).sum(1) <= r * r).sum()) for q in grid.centres(targets))
    assert p.queries < rays / 5, (p.queries, rays)


@pytest.mark.parametrize("seed, tiles", [(0, 64), (1, 64), (2, 1)])
def test_the_proof_gives_the_exhaustive_search_s_answer(seed, tiles, monkeypatch):
    """Random scenes (a shell with walls 1 to 2.5 m thick and spheres): the proof's
    unobservable cells are exactly the brute force's, every other target is shown seen; with
    one fine map for the up to eight tiles of targets too (the others read the coarse map)."""
    monkeypatch.setattr(occlusion, "FINE_TILES", tiles)
    rng = np.random.default_rng(seed)
    n = 18
    meshes = [_shell((3, 3, 3), (15, 15, 15), rng.uniform(1.0, 2.5))]
    for _ in range(3):
        m = trimesh.creation.icosphere(subdivisions=2, radius=rng.uniform(1.0, 2.5))
        m.apply_translation(rng.uniform(1, n - 1, 3))
        meshes.append(m)
    obs = Obstacles(meshes, origin=np.zeros(3))
    grid = make_grid((0, 0, 0), (n, n, n), 1.0)
    cells = np.argwhere(np.ones(grid.shape, dtype=bool))
    c = grid.centres(cells)
    free = ~obs.contains(c)
    inside = np.all((c > 3) & (c < 15), axis=1)
    pick = rng.random(len(cells))
    targets = cells[free & (inside | (pick < 0.05))]
    observers = cells[free & ~inside & (pick >= 0.05) & (pick < 0.6)]
    r = float(rng.uniform(5.0, 14.0))
    p = unseen_by_pairs(grid, targets, observers, r, obs)
    truth = _exhaustive(grid, targets, observers, r, obs)
    assert np.array_equal(p.unobservable, truth)
    assert np.array_equal(p.observable, ~truth) and p.not_shown == 0
    assert truth.sum() >= (c[free & inside] > 0).all(axis=1).sum() - 1   # the room at least


def test_one_observer_inside_the_room_sees_it_all():
    """Mutation: put one observer in the sealed room; every target in the room within range is
    then observable, found by the proof's rays."""
    grid = make_grid((0, 0, 0), (20, 20, 20), 1.0)
    obs = Obstacles([_shell((4, 4, 4), (16, 16, 16), 2.0)], origin=np.zeros(3))
    targets = np.argwhere(np.ones((8, 8, 8), dtype=bool)) + 6
    outside = np.array([[1, 1, 1], [18, 10, 10], [10, 18, 2]])
    assert unseen_by_pairs(grid, targets, outside, 30.0, obs).unobservable.all()
    inner = np.vstack([outside, [[10, 10, 10]]])
    targets = targets[~np.all(targets == [10, 10, 10], axis=1)]
    p = unseen_by_pairs(grid, targets, inner, 30.0, obs)
    assert p.observable.all() and not p.unobservable.any()


def test_past_the_budget_nothing_is_shown():
    grid = make_grid((0, 0, 0), (20, 20, 20), 1.0)
    obs = Obstacles([_shell((4, 4, 4), (16, 16, 16), 2.0)], origin=np.zeros(3))
    targets = np.argwhere(np.ones((8, 8, 8), dtype=bool)) + 6
    observers = np.argwhere(np.ones((4, 20, 20), dtype=bool))
    p = unseen_by_pairs(grid, targets, observers, 30.0, obs, budget=5)
    assert not p.unobservable.any() and p.not_shown == len(targets)


def test_the_rock_map_holds_exactly_the_cells_inside_a_box():
    """A box x, y, z = 1.1..4.9 m on 0.5 m cells: the cells wholly inside are those of
    1.5..4.5 (6 per axis); boxes inside it are all solid, one reaching out is not."""
    obs = Obstacles([_box((1.1, 1.1, 1.1), (4.9, 4.9, 4.9))], origin=np.zeros(3))
    m = SolidMap.build(obs, np.zeros(3), 0.5, (12, 12, 12))
    assert m.cells == 6 ** 3
    lo = np.array([[1.6, 1.6, 1.6], [1.5, 1.5, 1.5], [1.4, 2.0, 2.0]])
    hi = np.array([[4.4, 4.4, 4.4], [4.49, 4.49, 4.49], [3.0, 3.0, 3.0]])
    assert m.all_solid(lo, hi).tolist() == [True, True, False]


def test_morton_codes_order_octants_first():
    cells = np.array([[1, 1, 1], [0, 0, 0], [2, 0, 0], [0, 0, 1], [1, 0, 0]])
    assert morton(cells).tolist() == [7, 0, 32, 1, 4]
    assert occlusion._ranges(np.array([2, 7]), np.array([4, 8])).tolist() == [2, 3, 7]
