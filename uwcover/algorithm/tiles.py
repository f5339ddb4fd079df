"""The blueprint of a box too large for one fit (:mod:`.blueprint`), planned tile by tile.

The box is cut into tiles (:func:`tiling`) sized so that a tile holds about
:data:`ROBOTS_PER_TILE` robots of the fleet. Each tile belongs to one ship: tiles are handed
out by a breadth-first search over face-adjacent tiles from the tiles holding the ships (the
nearest ship in tile steps, ties to the lower ship), and fitted in that order, so a tile is
fitted after the tile it was reached from. A tile's robots are its ship's next robots in
drop order. In a tile:

1. The sites already fitted (other tiles', every ship's) within reach of the tile are fixed:
   they count for coverage, and those of the tile's own ship as hosts for reach.
2. A greedy start as in the single plan, over samples of the tile's box grown by a seam
   margin (:data:`SEAM_FRACTION` of the smallest range, clipped to the workspace), each
   robot at the sample that covers the most uncovered samples among those in reach of an
   earlier robot of its ship (fixed or new).
3. The blueprint's fit (the single plan's stages and portable L-BFGS, :func:`_fit`; past
   the first, smoothest stage the soft minimum over each sample's :data:`NEAREST` balls, as
   the tile's samples see a few of its many balls) at a count :data:`TILE_CUT` below the
   greedy's, one more at a time until a count passes, then one fewer at a time, at most
   :data:`TILE_TRIES` counts. A count is kept when the check grid of the grown tile is
   covered to the single plan's slack and every new robot is in reach. If none passes, the
   greedy's sites stand where they cover the check grid, else the greedy's count is fitted,
   else the greedy runs again on the check grid itself, else the plan fails.

Tiles join without holes: every tile covers its own box and the seam margin around it,
against every site already fitted, so the union of the tiles' boxes, which is the workspace,
is covered. Every site is within reach of an earlier site of its ship (the plan's rule,
:func:`.blueprint.in_reach`), so each robot has a host when its turn comes. Deterministic:
no random numbers, and the fit runs on :mod:`.portable`.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Callable

import numpy as np

from uwcover.algorithm import blueprint as bp
from uwcover.algorithm import portable

#: Robots a tile should hold (its size follows): enough for the fit to move sites about,
#: few enough that a fit stays cheap (its cost grows with samples times robots).
ROBOTS_PER_TILE = 12
#: The covering thickness assumed when sizing tiles (balls' volume / water; measured 2 to 2.5
#: on the paper's box).
THICKNESS = 2.2
MAX_TILES = 64           # a box that needs more tiles is left to volume_greedy
SEAM_FRACTION = 0.25     # seam margin / smallest r_dc: how far past its box a tile covers
TILE_SAMPLES = 5000      # samples per tile at most (the spacing grows to keep to this)
TILE_CHECKS = 150_000    # check points per tile at most (as the single plan: its spacing must hold)
TILE_SPOTS = 6000        # candidate sites per tile at most
TILE_CUT = 0.22          # the first count tried in a tile: this share below the greedy's
TILE_TRIES = 3           # counts tried in a tile at most
TILE_ITERATIONS = 60     # L-BFGS iterations per stage in a tile


def tiling(lo, hi, radii: list[list[float]], margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Tiles over the box ``lo, hi`` [m] for a fleet of r_dc ``radii[s]`` [m]: ``(t, 3)`` lows
    and ``(t, 3)`` highs [m], the same count on each axis side by side, lexicographic order.
    A tile is about :data:`ROBOTS_PER_TILE` balls of the fleet's mean volume (r - margin),
    over :data:`THICKNESS`, and no side shorter than twice the largest range."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    side = tile_side(radii, margin)
    n = np.maximum(1, np.round((hi - lo) / side)).astype(int)
    edges = [np.linspace(lo[a], hi[a], n[a] + 1) for a in range(3)]
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), axis=-1).reshape(-1, 3)
    t_lo = np.stack([edges[a][idx[:, a]] for a in range(3)], axis=1)
    t_hi = np.stack([edges[a][idx[:, a] + 1] for a in range(3)], axis=1)
    return t_lo, t_hi


def tile_side(radii: list[list[float]], margin: float) -> float:
    """The side [m] a tile aims at for this fleet (:func:`tiling`)."""
    rs = np.array([r for rr in radii for r in rr], dtype=float)
    ball = float(np.mean(4.0 / 3.0 * math.pi * np.maximum(rs - margin, 0.0) ** 3))
    return max((ROBOTS_PER_TILE * ball / THICKNESS) ** (1.0 / 3.0), 2.0 * float(rs.max()))


def tile_count(lo, hi, radii: list[list[float]], margin: float) -> int:
    """How many tiles :func:`tiling` cuts the box into, without making them."""
    return len(tiling(lo, hi, radii, margin)[0])


def _order(t_lo: np.ndarray, t_hi: np.ndarray, roots: np.ndarray, ships: list[int]) -> list[tuple[int, int]]:
    """``[(tile, ship)]`` in fitting order: a breadth-first search over face-adjacent tiles
    from the tile holding each ship's drop point, all ships at once, ties to the lower ship
    then the lower tile."""
    shape = tuple(len(np.unique(t_lo[:, a])) for a in range(3))
    grid = np.arange(len(t_lo)).reshape(shape)
    where = {int(k): tuple(int(v) for v in np.argwhere(grid == k)[0]) for k in range(len(t_lo))}
    owner: dict[int, int] = {}
    queue: deque[int] = deque()
    for s in ships:
        inside = np.all((roots[s] >= t_lo - 1e-9) & (roots[s] <= t_hi + 1e-9), axis=1)
        k = int(np.flatnonzero(inside)[0])
        if k not in owner:
            owner[k] = s
            queue.append(k)
    order = [(k, owner[k]) for k in queue]
    while queue:
        k = queue.popleft()
        i = where[k]
        for a in range(3):
            for step in (-1, 1):
                j = list(i)
                j[a] += step
                if 0 <= j[a] < shape[a]:
                    nb = int(grid[tuple(j)])
                    if nb not in owner:
                        owner[nb] = owner[k]
                        queue.append(nb)
                        order.append((nb, owner[k]))
    return order


def _box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance [m] from each of ``points: (k, 3)`` to the box (0 inside): ``(k,)``."""
    out = np.maximum(np.maximum(lo - points, 0.0), np.maximum(points - hi, 0.0))
    return np.sqrt((out * out).sum(axis=1))


def _greedy(fixed: np.ndarray, fixed_r: np.ndarray, hosts: np.ndarray, host_r: np.ndarray,
            supply: np.ndarray, margin: float, samples: np.ndarray, spots: np.ndarray) -> np.ndarray | None:
    """Step 2: sites for the ship's next robots (r_dc ``supply: (m,)``), each at the spot of
    ``spots: (q, 3)`` covering the most uncovered ``samples`` among those in reach of a host
    (``hosts: (h, 3)``, the ship's fixed sites, ``host_r``) or of an earlier new robot; where
    no spot in reach gains, the one nearest what is left (a relay). ``fixed`` (every ship's,
    ``fixed_r``) counts for coverage. -> ``(k, 3)`` [m] for the first k robots once every
    sample is covered (k may be 0), or None if the supply runs out or no spot is in reach."""
    from scipy.spatial import cKDTree

    uncovered = np.ones(len(samples), dtype=bool)
    for c, r in zip(fixed, fixed_r):
        uncovered &= np.linalg.norm(samples - c, axis=1) > r - margin
    h_pos, h_r = [np.asarray(p, float) for p in hosts], [float(r) for r in host_r]
    sites: list[np.ndarray] = []
    for r in supply:
        if not uncovered.any():
            return np.array(sites).reshape(-1, 3)
        if not h_pos:
            return None
        hp, hr = np.array(h_pos), np.array(h_r)
        limit = np.minimum(hr, r) - 2.0 * margin
        d = np.linalg.norm(spots[:, None, :] - hp[None], axis=2)
        ok = np.flatnonzero((d <= limit[None]).any(axis=1))
        if len(ok) == 0:
            return None
        left = cKDTree(samples[uncovered])
        gain = left.query_ball_point(spots[ok], r - margin, return_length=True)
        if int(np.max(gain)) > 0:
            k = ok[int(np.argmax(gain))]
        else:  # a relay: a step towards the water left uncovered
            k = ok[int(np.argmin(left.query(spots[ok])[0]))]
        best = spots[k].copy()
        sites.append(best)
        h_pos.append(best), h_r.append(float(r))
        uncovered &= np.linalg.norm(samples - best, axis=1) > r - margin
    return np.array(sites).reshape(-1, 3) if not uncovered.any() else None


def _reach(n_fixed: int, fixed_host: np.ndarray, radius: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The fit's ``(earlier, limit)`` over fixed rows then the tile's new robots: a new robot
    may link to a fixed host of its ship (``fixed_host: (n_fixed,) bool``) or to an earlier
    new robot; fixed rows need nothing (they are in reach already)."""
    n = len(radius)
    earlier = np.zeros((n, n), dtype=bool)
    new = np.arange(n_fixed, n)
    earlier[new[:, None], np.arange(n)[None, :]] = (
        (np.arange(n)[None, :] < new[:, None]) & np.concatenate([fixed_host, np.ones(n - n_fixed, bool)])[None, :])
    return earlier, np.minimum(radius[:, None], radius[None, :]) - 2.0 * margin


def _reached(sites: np.ndarray, earlier: np.ndarray, limit: np.ndarray, n_fixed: int,
             lo: np.ndarray, hi: np.ndarray) -> bool:
    """Every new site in ``lo, hi`` and within ``limit`` of one of its ``earlier`` rows."""
    new = sites[n_fixed:]
    if np.any(new < lo - 1e-9) or np.any(new > hi + 1e-9):
        return False
    dd = np.linalg.norm(sites[:, None] - sites[None], axis=2)
    return bool(np.all(((dd <= limit) & earlier).any(axis=1)[n_fixed:]))


def fit_tiled(lo, hi, roots, radii: list[list[float]], margin: float,
              say: Callable[[str], None] = lambda text: None) -> bp.Blueprint | None:
    """The plan over the box ``lo, hi`` [m], tile by tile (the module's docstring), for ships
    at ``roots: (s, 3)`` [m] with robots of r_dc ``radii[s]`` [m] in drop order; None, with the
    reason told to ``say``, past :data:`MAX_TILES` tiles, when a ship runs out of robots or
    when a tile cannot be covered from its ship's robots."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    roots = np.asarray(roots, dtype=float).reshape(-1, 3)
    ships = [s for s, rs in enumerate(radii) if rs]
    t_lo, t_hi = tiling(lo, hi, radii, margin)
    if len(t_lo) > MAX_TILES:
        say(f"no blueprint: the box needs {len(t_lo)} tiles, more than {MAX_TILES}; "
            f"volume_greedy places every robot")
        return None
    smallest = min(min(rs) for rs in radii if rs)
    seam = SEAM_FRACTION * smallest
    reach_max = max(max(rs) for rs in radii if rs)
    sites = [roots[s] for s in ships]
    ship = [s for s in ships]
    index = [0 for _ in ships]
    radius = [float(radii[s][0]) for s in ships]
    used = {s: 1 for s in ships}
    order = _order(t_lo, t_hi, roots, ships)
    for done, (k, s) in enumerate(order, 1):
        g_lo, g_hi = np.maximum(t_lo[k] - seam, lo), np.minimum(t_hi[k] + seam, hi)
        samples = bp.grid(g_lo, g_hi, bp.SAMPLE_FRACTION * smallest, TILE_SAMPLES)
        checks = bp.grid(g_lo, g_hi, bp.CHECK_FRACTION * smallest, TILE_CHECKS)
        all_sites, all_r, all_s = np.array(sites), np.array(radius), np.array(ship)
        near = _box_distance(all_sites, g_lo, g_hi) <= all_r + 1e-9
        # hosts for the tile's robots: the ship's sites that can reach into the grown tile
        host = (all_s == s) & (_box_distance(all_sites, g_lo, g_hi) <= reach_max)
        keep = near | host
        fixed, fixed_r, fixed_host = all_sites[keep], all_r[keep], host[keep]
        supply = np.array(radii[s][used[s]:], dtype=float)
        # Sites may lie past the seam, up to a range out (into tiles fitted already), so that
        # the ship's robots there can hand on to this tile.
        s_lo, s_hi = np.maximum(t_lo[k] - reach_max, lo), np.minimum(t_hi[k] + reach_max, hi)
        spots = bp.grid(s_lo, s_hi, bp.SAMPLE_FRACTION * smallest, TILE_SPOTS)
        start = _greedy(fixed, fixed_r, fixed[fixed_host], fixed_r[fixed_host], supply, margin, samples, spots)
        if start is None:
            why = "runs out of robots or has none in reach" if len(supply) else "has no robot left"
            say(f"no blueprint: tile {done}/{len(order)} (ship {s}) {why}; volume_greedy places every robot")
            return None
        best = _tile_fit(fixed, fixed_r, fixed_host, start, supply, margin, samples, checks, s_lo, s_hi)
        if best is None:  # the greedy again, on the check grid itself: each point within r - margin
            best = _greedy(fixed, fixed_r, fixed[fixed_host], fixed_r[fixed_host], supply, margin, checks, spots)
        if best is None:
            say(f"no blueprint: tile {done}/{len(order)} (ship {s}) not covered; volume_greedy places every robot")
            return None
        for c in best:
            sites.append(c), ship.append(s), index.append(used[s]), radius.append(float(radii[s][used[s]]))
            used[s] += 1
        say(f"blueprint tile {done}/{len(order)}: {len(best)} robots of ship {s}, {len(sites)} in all")
    return bp.Blueprint(np.array(sites), np.array(ship, dtype=np.int64), np.array(index, dtype=np.int64),
                        np.array(radius, dtype=float))


def _tile_fit(fixed: np.ndarray, fixed_r: np.ndarray, fixed_host: np.ndarray, start: np.ndarray,
              supply: np.ndarray, margin: float, samples: np.ndarray, checks: np.ndarray,
              lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """Step 3: the tile's new sites ``(k, 3)`` [m], the fewest of :data:`TILE_TRIES` counts from
    :data:`TILE_CUT` below the greedy's ``start`` that the fit gets to cover ``checks``; the
    greedy's own sites when none does and they cover; else None."""
    nf = len(fixed)

    def covers(trial: np.ndarray, r: np.ndarray) -> np.ndarray:
        return bp.gaps(trial, r, margin, checks)

    def attempt(n: int, init: np.ndarray) -> np.ndarray | None:
        r = np.concatenate([fixed_r, supply[:n]])
        earlier, limit = _reach(nf, fixed_host, r, margin)
        trial, points = np.vstack([fixed, init[:n]]), samples
        for _ in range(bp.REFINE_ROUNDS):
            trial = _fit(fixed, trial[nf:], r, margin, points, lo, hi, (earlier, limit))
            if not _reached(trial, earlier, limit, nf, lo, hi):
                return None
            out = covers(trial, r)
            if out.max() <= bp.COVER_SLACK * margin:
                return trial[nf:]
            worst = np.argsort(-out)[:bp.MAX_NEW_SAMPLES]
            points = np.vstack([points, checks[worst[out[worst] > 0]]])
        return None

    g = len(start)
    if g == 0:
        return start
    # As the single plan: from TILE_CUT below the greedy's count up until a count passes,
    # then down one at a time from there (each try from the last that passed).
    n = max(1, int(round(g * (1.0 - TILE_CUT))))
    best, tries = None, 0
    while best is None and n < g and tries < TILE_TRIES:
        best, tries = attempt(n, start), tries + 1
        n += 0 if best is not None else 1
    while best is not None and n > 1 and tries < TILE_TRIES:
        fewer, tries = attempt(n - 1, best), tries + 1
        if fewer is None:
            break
        best, n = fewer, n - 1
    if best is not None:
        return best
    r = np.concatenate([fixed_r, supply[:g]])
    if covers(np.vstack([fixed, start]), r).max() <= bp.COVER_SLACK * margin:
        return start
    return attempt(g, start)

#: Balls per sample in the tile's penalty: the soft minimum runs over the NEAREST balls to
#: each sample (by distance less radius), not all; the far ones weigh below e^-30 at the
#: stages past the first.
NEAREST = 6


def _sparse_penalty(x: np.ndarray, fixed: np.ndarray, radius: np.ndarray, margin: float, samples: np.ndarray,
                    earlier: np.ndarray, limit: np.ndarray, lo: np.ndarray, hi: np.ndarray, beta: float,
                    lam: float, to_fixed: tuple[np.ndarray, np.ndarray]) -> tuple[float, np.ndarray]:
    """:func:`.blueprint._penalty` with the coverage term's soft minimum over the
    :data:`NEAREST` balls of each sample: the same value where the rest weigh nothing, at
    a fraction of the cost (a tile's samples see a few of its balls). ``to_fixed``: the
    samples' offsets ``(k, s, 3)`` and distances ``(k, s)`` to the fixed sites, made once a
    fit. Portable kernels only."""
    c = np.vstack([fixed, x.reshape(-1, 3)])
    n = len(c)
    free = samples[:, None, :] - c[None, len(fixed):]
    full = np.concatenate([to_fixed[0], free], axis=1)
    dist_all = np.concatenate([to_fixed[1], np.sqrt((free * free).sum(axis=2)) + 1e-9], axis=1)
    d_all = dist_all - (radius - margin)
    k = min(NEAREST, n)
    nb = np.argpartition(d_all, k - 1, axis=1)[:, :k] if k < n else np.broadcast_to(np.arange(n), (len(samples), n))
    rows = np.arange(len(samples))[:, None]
    d, dist = d_all[rows, nb], dist_all[rows, nb]
    diff = full[rows, nb]
    value, coef = bp.soft_cover(d, dist, beta)
    contrib = coef[:, :, None] * diff                       # (k, K, 3): d value / d sample
    grad = np.zeros((n, 3))
    flat = nb.reshape(-1)
    for a in range(3):  # bincount adds in index order: the same sum on every machine
        grad[:, a] = -np.bincount(flat, weights=contrib[:, :, a].reshape(-1), minlength=n)
    return bp.reach_and_box(c, len(fixed), earlier, limit, lo, hi, beta, lam, value, grad)


def _fit(fixed: np.ndarray, start: np.ndarray, radius: np.ndarray, margin: float, samples: np.ndarray,
         lo: np.ndarray, hi: np.ndarray, reach: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """:func:`.blueprint.fit` on :func:`_sparse_penalty` (its first, smoothest stage on the
    full penalty, where every ball weighs): all sites ``(s + m, 3)`` [m]."""
    earlier, limit = reach
    x = np.asarray(start, dtype=float).reshape(-1)
    off = samples[:, None, :] - fixed[None]
    to_fixed = (off, np.sqrt((off * off).sum(axis=2)) + 1e-9)
    for stage, (beta, lam) in enumerate(bp.STAGES):
        def fun(v: np.ndarray, beta: float = beta, lam: float = lam, stage: int = stage) -> tuple[float, np.ndarray]:
            if stage == 0:
                return bp._penalty(v, fixed, radius, margin, samples, earlier, limit, lo, hi, beta, lam)
            return _sparse_penalty(v, fixed, radius, margin, samples, earlier, limit, lo, hi, beta, lam, to_fixed)

        x, value = portable.lbfgs(fun, x, max_iterations=TILE_ITERATIONS)
        if stage == 0 and value > bp.GIVE_UP:
            break
    return np.vstack([fixed, x.reshape(-1, 3)])
