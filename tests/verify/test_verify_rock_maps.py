"""The rock maps of the proof by box pairs (verify.occlusion), against brute force: asked by
the box (_Rock), the one flat lookup gives, box for box, the map and the answer of asking the
tiles one by one and each map on its own; a map built is the one built block by block; the
maps a second proof takes from the first answer as its own; and the observers' offsets are
in the order of sorting by distance, then place."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from uwcover_verify import occlusion
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.occlusion import FINE_MARGIN, FINE_TILE, SolidMap, _Rock, rock_maps


def _by_tiles(rock: _Rock, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference: the own tile and then each neighbour in turn (``_CORNERS``' order), on
    the boxes still without a map, and then each map's own :meth:`SolidMap.all_solid` on its
    boxes. Returns the map asked (``len(rock.fine)`` for the coarse map, -1 none) and the
    answer, ``(m,)`` each."""
    out = np.zeros(len(lo), dtype=bool)
    which = np.full(len(lo), -1, dtype=np.int64)
    if rock.fine:
        rel = (0.5 * (lo + hi) - rock.lo) / rock.tile
        tile = np.floor(rel).astype(np.int64)
        frac = (rel - tile) * FINE_TILE
        side = np.where(frac < FINE_MARGIN, -1, 0) + np.where(frac > FINE_TILE - FINE_MARGIN, 1, 0)
        pending = np.arange(len(lo))
        for bits in occlusion._CORNERS:
            ask = pending[np.all((bits == 0) | (side[pending] != 0), axis=1)]
            t = tile[ask] + side[ask] * bits + 1
            inside = np.all((t >= 0) & (t < rock._table.shape), axis=1)
            ask, t = ask[inside], t[inside]
            at = rock._table[t[:, 0], t[:, 1], t[:, 2]]
            ask, at = ask[at >= 0], at[at >= 0]
            ok = np.all((lo[ask] >= rock._lo_w[at]) & (hi[ask] <= rock._hi_w[at]), axis=1)
            which[ask[ok]] = at[ok]
            pending = pending[which[pending] < 0]
        for i, m in enumerate(rock.fine):
            sel = np.flatnonzero(which == i)
            out[sel] = m.all_solid(lo[sel], hi[sel])
    if rock.coarse is not None:
        sel = np.flatnonzero(which < 0)
        sel = sel[rock.coarse.covers(lo[sel], hi[sel])]
        which[sel] = len(rock.fine)
        out[sel] = rock.coarse.all_solid(lo[sel], hi[sel])
    return which, out


def _boxes(rng: np.random.Generator, rock: _Rock, lo: np.ndarray, hi: np.ndarray,
           n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random boxes over ``lo``..``hi`` [m] and a little past it: points, thin and
    large boxes, and boxes whose faces lie exactly on the fine maps' windows."""
    c = rng.uniform(lo - 2.0, hi + 2.0, size=(n, 3))
    e = rng.choice([0.0, 0.1, 0.5, 1.0, 3.0, 8.0], size=(n, 3)) * rng.uniform(0.0, 1.0, size=(n, 3))
    e[rng.random(n) < 0.2] = 0.0
    blo, bhi = c - e, c + e
    if rock.fine:      # faces on a window: the window tests' equality
        k = rng.integers(0, len(rock.fine), size=n // 4)
        axis = rng.integers(0, 3, size=n // 4)
        rows = np.arange(n // 4)
        blo[rows, axis] = rock._lo_w[k, axis]
        bhi[rows, axis] = np.maximum(bhi[rows, axis], blo[rows, axis])
        rows2 = rows + n // 4
        bhi[rows2, axis] = rock._hi_w[k, axis]
        blo[rows2, axis] = np.minimum(blo[rows2, axis], bhi[rows2, axis])
    return blo, bhi


@pytest.fixture(scope="module")
def seabed_like():
    """Rock with a floor of bumps and a ridge, targets in three clusters (several tiles, some
    side by side, one on the grid's edge), and their maps."""
    rng = np.random.default_rng(7)
    meshes = [trimesh.creation.box(bounds=[(0, 0, 0), (80, 70, 6)]),
              trimesh.creation.box(bounds=[(30, 10, 0), (36, 60, 20)])]
    for p in rng.uniform((5, 5, 4), (75, 65, 8), size=(6, 3)):
        s = trimesh.creation.icosphere(subdivisions=2, radius=float(rng.uniform(3, 7)))
        s.apply_translation(p)
        meshes.append(s)
    obs = Obstacles(meshes, origin=np.zeros(3))
    grid = make_grid((0, 0, 0), (80, 70, 30), 1.0)
    targets = np.concatenate([np.argwhere(np.ones((6, 6, 4), dtype=bool)) + (12, 14, 6),
                              np.argwhere(np.ones((4, 10, 3), dtype=bool)) + (37, 28, 8),
                              np.argwhere(np.ones((3, 3, 3), dtype=bool)) + (77, 0, 7)])
    return grid, rock_maps(grid, obs, targets, 12.0), targets


def test_the_flat_lookup_is_the_tile_by_tile_one(seabed_like):
    grid, rock, _targets = seabed_like
    assert len(rock.fine) >= 4 and rock.coarse is not None
    rng = np.random.default_rng(1)
    lo, hi = _boxes(rng, rock, np.asarray(grid.lo, dtype=float), np.asarray(grid.hi, dtype=float), 40_000)
    which, want = _by_tiles(rock, lo, hi)
    assert np.array_equal(rock.which_axes(lo.T.copy(), hi.T.copy()), which)
    got = rock.solid(lo, hi)
    assert np.array_equal(got, want)
    # The boxes reach every kind of answer: each fine map, the coarse map, none; solid or not.
    assert set(range(len(rock.fine) + 1)) | {-1} == set(which.tolist())
    assert 0 < want.sum() < len(want)


def test_boxes_near_the_tiles_own_maps(seabed_like):
    """Boxes about the targets, as the proof asks them: most go to a fine map or a neighbour's."""
    grid, rock, targets = seabed_like
    rng = np.random.default_rng(2)
    c = grid.centres(targets[rng.integers(0, len(targets), size=20_000)]) + rng.normal(0, 3.0, size=(20_000, 3))
    e = rng.exponential(0.7, size=(20_000, 3))
    which, want = _by_tiles(rock, c - e, c + e)
    assert (which < len(rock.fine)).mean() > 0.5
    assert np.array_equal(rock.which_axes((c - e).T.copy(), (c + e).T.copy()), which)
    assert np.array_equal(rock.solid(c - e, c + e), want)


def test_without_fine_maps_and_with_an_empty_axis():
    """The coarse map alone; and a map with no cells along an axis, whose table has one
    layer there (asked as the map itself asks it)."""
    grid = make_grid((0, 0, 0), (8, 8, 8), 1.0)
    solid = np.zeros((8, 8, 8), dtype=bool)
    solid[2:6, 2:6, 2:6] = True
    rng = np.random.default_rng(3)
    for coarse in (SolidMap(np.zeros(3), 1.0, solid), SolidMap(np.zeros(3), 1.0, np.zeros((0, 8, 8), dtype=bool))):
        rock = _Rock(grid, {}, coarse)
        c = rng.uniform(-1, 9, size=(5_000, 3))
        c[:500, 0] = 0.0
        e = rng.uniform(0, 2, size=(5_000, 3)) * (rng.random((5_000, 1)) < 0.7)
        e[:500, 0] = 0.0
        which, want = _by_tiles(rock, c - e, c + e)
        assert np.array_equal(rock.solid(c - e, c + e), want)
        assert np.array_equal(rock.which_axes((c - e).T.copy(), (c + e).T.copy()), which)
    assert not _Rock(grid, {}, None).solid(np.zeros((3, 3)), np.ones((3, 3))).any()


def _build_block_by_block(obstacles, lo, spacing: float, shape) -> np.ndarray:
    """The reference for :meth:`SolidMap.build`: the same blocks and questions, each solid
    block written into the cells one at a time."""
    from uwcover_verify.reach import clearance

    shape = np.asarray(shape, dtype=np.int64)
    solid = np.zeros(tuple(shape), dtype=bool)
    slack = obstacles.cull_slack
    size = min(1 << int(np.ceil(np.log2(max(1, int(shape.max()))))), occlusion.BLOCK_CELLS)
    corner = np.stack(np.meshgrid(*[np.arange(0, int(n), size) for n in shape], indexing="ij"),
                      -1).reshape(-1, 3).astype(np.int64)
    while len(corner):
        centre = lo + (corner + 0.5 * size) * spacing
        half = 0.5 * np.sqrt(3.0) * size * spacing
        d = clearance(obstacles, centre, half + 2 * slack + 1e-9, surface=False)
        whole = d >= half + slack
        inside = np.zeros(len(corner), dtype=bool)
        if whole.any():
            inside[whole] = obstacles.contains(centre[whole])
        for c in corner[whole & inside]:
            solid[c[0]:c[0] + size, c[1]:c[1] + size, c[2]:c[2] + size] = True
        if size == 1:
            break
        rest = corner[~whole]
        size //= 2
        sub = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64) * size
        corner = (rest[:, None, :] + sub[None]).reshape(-1, 3)
        corner = corner[np.all(corner < shape, axis=1)]
    return solid


@pytest.mark.parametrize("shape", [(40, 37, 23), (64, 64, 64), (5, 70, 9), (1, 1, 1)])
def test_the_map_is_the_one_built_block_by_block(shape):
    """Random spheres and a slab on maps whose edges are and are not powers of two."""
    rng = np.random.default_rng(sum(shape))
    meshes = [trimesh.creation.box(bounds=[(0, 0, 0), (20, 20, 3.3)])]
    for p in rng.uniform((0, 0, 2), (20, 20, 12), size=(4, 3)):
        s = trimesh.creation.icosphere(subdivisions=2, radius=float(rng.uniform(1.5, 4)))
        s.apply_translation(p)
        meshes.append(s)
    obs = Obstacles(meshes, origin=np.zeros(3))
    lo, spacing = np.array([0.13, -0.4, 0.7]), 0.31
    m = SolidMap.build(obs, lo, spacing, shape)
    want = _build_block_by_block(obs, lo, spacing, shape)
    assert np.array_equal(m._table[1:, 1:, 1:], want.astype(np.int32).cumsum(0).cumsum(1).cumsum(2))
    assert m.cells == int(want.sum())


def test_a_second_proof_reuses_the_maps_and_answers_the_same(monkeypatch):
    """The voxels' proof leaves its fine maps, the points' proof over the same obstacles
    takes those of its tiles (the same tables) and keeps none; its answer is that of a proof
    over fresh obstacles."""
    grid = make_grid((0, 0, 0), (40, 40, 20), 1.0)
    meshes = [trimesh.creation.box(bounds=[(10, 0, 0), (13, 40, 20)])]
    obs = Obstacles(meshes, origin=np.zeros(3))
    targets = np.argwhere(np.ones((4, 6, 4), dtype=bool)) + (14, 10, 6)
    observers = np.argwhere(np.ones((5, 40, 20), dtype=bool))
    first = occlusion.unseen_by_pairs(grid, targets, observers, 30.0, obs)
    assert first.unobservable.all()
    assert len(occlusion._LAST_MAPS[obs]) == 2          # the targets' two tiles
    points = grid.centres(targets) + 0.1
    built = []
    build = SolidMap.build.__func__
    monkeypatch.setattr(SolidMap, "build", classmethod(lambda cls, *a: built.append(a[2]) or build(cls, *a)))
    again = occlusion.unseen_by_pairs(grid, targets, observers, 30.0, obs, points=points)
    assert built == [1.0] and obs not in occlusion._LAST_MAPS     # the coarse map alone
    fresh = occlusion.unseen_by_pairs(grid, targets, observers, 30.0, Obstacles(meshes, origin=np.zeros(3)),
                                      points=points)
    for f in ("unobservable", "observable"):
        assert np.array_equal(getattr(again, f), getattr(fresh, f))
    assert (again.queries, again.pairs_blocked, again.rays) == (fresh.queries, fresh.pairs_blocked, fresh.rays)


@pytest.mark.parametrize("spacing, r", [((1.0, 1.0, 1.0), 3.0), ((0.7, 1.3, 0.45), 4.1), ((2.0, 2.0, 1.0), 0.5)])
def test_observer_offsets_sort_as_by_distance_then_place(spacing, r):
    """The offsets nearest first, ties in C order: the order of sorting by (distance, x, y, z)."""
    from uwcover_verify.sight import observer_offsets

    off = observer_offsets(spacing, r)
    s = np.asarray(spacing)
    k = np.floor(r / s).astype(int)
    g = np.stack(np.meshgrid(*[np.arange(-n, n + 1) for n in k], indexing="ij"), -1).reshape(-1, 3)
    d2 = (g[:, 0] * s[0]) ** 2 + (g[:, 1] * s[1]) ** 2 + (g[:, 2] * s[2]) ** 2
    g, d2 = g[(d2 <= r * r) & np.any(g != 0, axis=1)], d2[(d2 <= r * r) & np.any(g != 0, axis=1)]
    assert np.array_equal(off, g[np.lexsort((g[:, 2], g[:, 1], g[:, 0], d2))])
