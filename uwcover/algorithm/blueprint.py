"""A blueprint: where each robot of the fleet should go to cover the workspace box, planned
before the first drop from what the ships know (the box, their own positions and the robots
they carry, in drop order), and nothing about the obstacles.

It generalises the connected lattice anchored at the first robots: a lattice ignores that
the robots differ (50, 75 and 100 m in the paper's cycle) and that each must be placed
within reach of one already there; the blueprint is fitted to exactly this fleet. The
``blueprint`` policy (:mod:`uwcover.sim.engine`) sends each robot to its site once a placed
robot of its ship can reach it and that robot's sonar finds the way clear, and falls back to
``volume_greedy`` where the obstacles (unknown to the plan) spoil a site, so the run still
ends only when no frontierPoint is left (Theorem 4).

The plan, for a count N of robots (the first robot of every ship at its drop point, then the
ships' robots in turn, each its own ship's next one):

1. A greedy start: each robot in turn to the sample point that covers the most uncovered
   samples, among those within reach of an earlier robot of its ship.
2. Then fewer robots (first 15 % fewer than the greedy needed, then one fewer at a time,
   or one more at a time if that first count fails): keep the first N, move them to close the gaps (L-BFGS on a
   smooth penalty: the squared distance by which each sample lies outside every ball, a
   soft minimum over the balls, plus the squared distance by which each robot lies beyond
   reach of every earlier robot of its ship), and keep the result if a finer check grid is
   covered and every robot is in reach. Stop at the first N that fails.

A box whose greedy start needs more than :data:`MAX_ROBOTS` robots gets no plan (the run is
``volume_greedy``'s), unless :data:`TILED` is set: then, with a fleet larger than that, it is
planned in tiles (:mod:`.tiles`). Every other box gets the plan above.

"In reach" is the engine's rule for a link both ways with room for the placement error:
||c_i - c_j|| <= min(r_i, r_j) - 2 margin.
A site covers with r - margin, so a robot the placement error moves by up to ``margin``
still covers its share. Deterministic: no random numbers; the same box, ships and fleet give
the same sites, to the bit, on every CPU, BLAS kernel and thread count (the fit runs on
:mod:`.portable`). The fit is not robust to its inputs' last bits (a nonconvex problem: a
box corner moved by 1e-9 relative gives other sites), so that is what must hold.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from uwcover.algorithm import portable

log = logging.getLogger(__name__)

#: Sample spacing as a fraction of the smallest radius, and the check grid's (finer).
SAMPLE_FRACTION = 0.16
CHECK_FRACTION = 0.08
MAX_SAMPLES = 20_000     # the spacing grows in a large box to keep to this
MAX_CHECKS = 150_000
MAX_ROBOTS = 48          # a box that needs more is left to volume_greedy
#: Plan a box past :data:`MAX_ROBOTS` in tiles (:mod:`.tiles`). Off: on a 400 x 400 x 200 m
#: box with two ships of 100 paper robots the tiled plan took 74 robots and 71 s, and the run
#: 72 robots against volume_greedy's 64 (``python bench/tiles.py``, docs/placement.md).
TILED = False
#: The smoothing stages of the fit: soft-minimum sharpness [1/m] and reach-penalty weight.
STAGES = ((0.2, 1.0), (1.0, 10.0), (5.0, 100.0), (20.0, 1000.0))
MAX_ITERATIONS = 150     # L-BFGS iterations per stage
GIVE_UP = 4.0            # [m^2] a fit whose first stage ends above this penalty stops there
#: A fitted plan counts as covering when no check point lies more than this share of the
#: margin outside every ball (the rest of the margin is what the placement error may take).
COVER_SLACK = 0.5
FIRST_CUT = 0.3          # the first count tried: this share below the greedy start's
REFINE_ROUNDS = 3        # fits per count, each with the check points left outside added
MAX_NEW_SAMPLES = 2000   # check points added per round


@dataclass(frozen=True)
class Blueprint:
    """``sites: (n, 3)`` [m] in plan order; ``ship: (n,) int`` whose robot goes there;
    ``index: (n,) int`` which of that ship's robots (0 is its first, at the drop point);
    ``radius: (n,)`` [m] its r_dc."""

    sites: np.ndarray
    ship: np.ndarray
    index: np.ndarray
    radius: np.ndarray

    def site_of(self, ship: int, index: int) -> np.ndarray | None:
        """Where robot ``index`` of ``ship`` should go, or None past the plan."""
        k = np.flatnonzero((self.ship == ship) & (self.index == index))
        return self.sites[int(k[0])].copy() if len(k) else None

    @property
    def robots(self) -> int:
        return len(self.sites)


def plan_order(radii: list[list[float]], count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first ``count`` robots in plan order: every ship's first robot, then the ships'
    robots in turn (ship 0's second, ship 1's second, ...), skipping a ship with none left.
    ``radii[s]``: ship s's r_dc in drop order. -> ``ship, index, radius``, ``(count,)`` each."""
    ship, index, radius = [], [], []
    for s, rs in enumerate(radii):
        if rs:
            ship.append(s), index.append(0), radius.append(rs[0])
    k = 1
    while len(ship) < count and any(len(rs) > k for rs in radii):
        for s, rs in enumerate(radii):
            if len(rs) > k and len(ship) < count:
                ship.append(s), index.append(k), radius.append(rs[k])
        k += 1
    return np.array(ship, dtype=np.int64), np.array(index, dtype=np.int64), np.array(radius, dtype=float)


def grid(lo: np.ndarray, hi: np.ndarray, spacing: float, most: int) -> np.ndarray:
    """Nodes of a grid over the box, faces, edges and corners included, spacing at least
    ``spacing`` [m] and at most ``most`` nodes: ``(k, 3)`` [m]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    while True:
        n = np.maximum(1, np.ceil((hi - lo) / spacing).astype(int)) + 1
        if int(np.prod(n)) <= most:
            break
        spacing *= 1.1
    axes = [np.linspace(lo[i], hi[i], n[i]) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _reach_matrix(ship: np.ndarray, radius: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """``earlier[i, j]``: j is an earlier robot of i's ship; ``limit[i, j]`` their reach [m]:
    min(r_i, r_j) less the margin twice, once for the engine's own margin and once for the
    placement errors between plan and network (a host a metre or two off its site must still
    reach the next site)."""
    n = len(ship)
    earlier = (ship[:, None] == ship[None, :]) & (np.arange(n)[None, :] < np.arange(n)[:, None])
    return earlier, np.minimum(radius[:, None], radius[None, :]) - 2.0 * margin


def greedy(roots: np.ndarray, ship: np.ndarray, radius: np.ndarray, margin: float,
           samples: np.ndarray) -> np.ndarray | None:
    """Step 1: sites for the robots in plan order (the first robot of each ship at ``roots``
    ``(s, 3)``), each at the sample point covering the most uncovered samples among those in
    reach of an earlier robot of its ship, until every sample is covered. -> ``(m, 3)`` [m]
    for the first m robots, or None if the fleet runs out first."""
    from scipy.spatial import cKDTree

    n_roots = len(roots)
    sites = [np.asarray(r, dtype=float) for r in roots]
    uncovered = np.ones(len(samples), dtype=bool)
    for c, r in zip(sites, radius[:n_roots]):
        uncovered &= np.linalg.norm(samples - c, axis=1) > r - margin
    earlier, limit = _reach_matrix(ship, radius, margin)
    for i in range(n_roots, len(ship)):
        if not uncovered.any():
            return np.array(sites)
        hosts = np.flatnonzero(earlier[i, :i])
        d = np.linalg.norm(samples[:, None, :] - np.array(sites)[hosts][None], axis=2)
        ok = np.flatnonzero((d <= limit[i, hosts]).any(axis=1))
        if len(ok) == 0:
            return None
        left = samples[uncovered]
        gain = cKDTree(left).query_ball_point(samples[ok], radius[i] - margin, return_length=True)
        best = samples[ok[int(np.argmax(gain))]]
        sites.append(best.copy())
        uncovered &= np.linalg.norm(samples - best, axis=1) > radius[i] - margin
    return np.array(sites) if not uncovered.any() else None


def _penalty(x: np.ndarray, fixed: np.ndarray, radius: np.ndarray, margin: float, samples: np.ndarray,
             earlier: np.ndarray, limit: np.ndarray, lo: np.ndarray, hi: np.ndarray, beta: float,
             lam: float) -> tuple[float, np.ndarray]:
    """Step 2's smooth penalty and its gradient in ``x`` (the free sites, flattened). Built
    from :mod:`.portable`'s kernels, so its bits do not depend on the CPU or BLAS."""
    c = np.vstack([fixed, x.reshape(-1, 3)])
    rows = np.flatnonzero(outside(samples, c, radius - margin))
    diff = samples[rows, None, :] - c[None]
    dist = np.sqrt((diff * diff).sum(axis=2)) + 1e-9
    out, coef = soft_cover_rows(dist - (radius - margin), dist, beta)
    # The rows left out are zero in the value and in the gradient: the full-length sum and
    # the sum over rows added one after another give the bits of every row computed.
    full = np.zeros(len(samples))
    full[rows] = out
    grad = -(coef[:, :, None] * diff).sum(axis=0)
    return reach_and_box(c, len(fixed), earlier, limit, lo, hi, beta, lam, portable.dot(full, full), grad)


def penalty_every_row(x: np.ndarray, fixed: np.ndarray, radius: np.ndarray, margin: float, samples: np.ndarray,
                      earlier: np.ndarray, limit: np.ndarray, lo: np.ndarray, hi: np.ndarray, beta: float,
                      lam: float) -> tuple[float, np.ndarray]:
    """:func:`_penalty` by its definition, every sample's row computed: the reference the
    tests and ``bench/penalty.py`` hold it to (the fit itself skips the zero rows)."""
    c = np.vstack([fixed, x.reshape(-1, 3)])
    diff = samples[:, None, :] - c[None]
    dist = np.sqrt((diff * diff).sum(axis=2)) + 1e-9
    value, coef = soft_cover(dist - (radius - margin), dist, beta)
    grad = -(coef[:, :, None] * diff).sum(axis=0)
    return reach_and_box(c, len(fixed), earlier, limit, lo, hi, beta, lam, value, grad)


#: [m] A sample counts as held by a ball (and its row of the penalty is skipped) only this
#: far inside it: far above the rounding of the BLAS product that finds them, so the skipped
#: rows are exactly the zero rows, on every machine (:func:`outside`).
HELD_BY = 1e-3


def outside(samples: np.ndarray, c: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Which of ``samples (k, 3)`` no ball (centres ``c (n, 3)``, radii ``rho (n,)`` [m])
    holds by :data:`HELD_BY` or more: ``(k,) bool``. A sample a ball holds has a soft minimum
    below zero (it is below the minimum), so it adds nothing to the coverage term; near the
    fit's end most are held, and the exponentials of their rows were most of its cost. The
    squared distances come from one matrix product (fast, its last bits the BLAS kernel's),
    which is why a sample must be held by a margin no rounding reaches."""
    d2 = (samples * samples).sum(axis=1)[:, None] + (c * c).sum(axis=1)[None] - 2.0 * (samples @ c.T)
    held = np.maximum(rho - HELD_BY, 0.0)
    return ~(d2 < held * held).any(axis=1)


def soft_cover(d: np.ndarray, dist: np.ndarray, beta: float) -> tuple[float, np.ndarray]:
    """The penalty's coverage term: each sample's soft minimum over its balls of ``d (k, n)``
    [m] (distance to a ball's centre ``dist (k, n)`` [m] less its covering radius), squared
    where positive and summed. Returns the value and ``coef (k, n)``, the factor of each
    sample-to-centre offset in the gradient."""
    out, coef = soft_cover_rows(d, dist, beta)
    return portable.dot(out, out), coef


def soft_cover_rows(d: np.ndarray, dist: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`soft_cover` row by row: each sample's soft minimum where positive, ``(k,)``
    [m], and ``coef (k, n)``."""
    m = d.min(axis=1, keepdims=True)
    w = portable.exp(-beta * (d - m))
    z = w.sum(axis=1, keepdims=True)
    soft = m[:, 0] - portable.log(z[:, 0]) / beta
    out = np.maximum(soft, 0.0)
    return out, (2.0 * out)[:, None] * (w / z) / dist


def reach_and_box(c: np.ndarray, n_fixed: int, earlier: np.ndarray, limit: np.ndarray,
                  lo: np.ndarray, hi: np.ndarray, beta: float, lam: float, value: float,
                  grad: np.ndarray) -> tuple[float, np.ndarray]:
    """The penalty's reach and box terms, added to the coverage term's ``value`` and
    ``grad (n, 3)`` (changed in place) at the sites ``c (n, 3)`` [m], the first ``n_fixed``
    of them fixed: each robot beyond every earlier robot of its ship (``earlier (n, n)
    bool``, ``limit (n, n)`` [m]) pays, and each free site outside the box ``lo, hi``.
    Returns the value and the gradient in the free sites, flattened."""
    dv = c[:, None, :] - c[None]
    dd = np.sqrt((dv * dv).sum(axis=2)) + 1e-9
    e = np.where(earlier, dd - limit, np.inf)
    has = earlier.any(axis=1)
    if has.any():
        em = np.where(has, e.min(axis=1), 0.0)
        we = np.where(earlier, portable.exp(-beta * np.where(earlier, e - em[:, None], 0.0)), 0.0)
        ze = np.where(has, we.sum(axis=1), 1.0)
        se = np.where(has, em - portable.log(ze) / beta, 0.0)
        over = np.maximum(se, 0.0)
        value += lam * portable.dot(over, over)
        pull = ((2.0 * lam * over)[:, None] * (we / ze[:, None]) / dd)[:, :, None] * dv
        grad += pull.sum(axis=1)
        grad -= pull.sum(axis=0)
    free = c[n_fixed:]
    below, above = np.minimum(free - lo, 0.0), np.maximum(free - hi, 0.0)
    value += 10.0 * (portable.dot(below.ravel(), below.ravel()) + portable.dot(above.ravel(), above.ravel()))
    grad_free = grad[n_fixed:] + 20.0 * (below + above)
    return value, grad_free.reshape(-1)


def fit(fixed: np.ndarray, start: np.ndarray, radius: np.ndarray, ship: np.ndarray, margin: float,
        samples: np.ndarray, lo: np.ndarray, hi: np.ndarray, *,
        reach: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Step 2 for one count: the free sites ``start: (m, 3)`` moved to cover ``samples`` with
    the robots in reach; the first ``fixed: (s, 3)`` stay. -> all sites ``(s + m, 3)`` [m].

    ``reach`` replaces the engine's pairs ``(earlier, limit)`` (``(n, n)`` bool: i may be
    placed within ``limit[i, j]`` [m] of j) for a planner with another link rule
    (:mod:`uwcover.analysis.fitted`: one-way links, no placement error).

    The minimiser is :func:`.portable.lbfgs`, not scipy's L-BFGS-B (which calls BLAS), so
    the same inputs give the same sites on every machine and thread count."""
    earlier, limit = _reach_matrix(ship, radius, margin) if reach is None else reach
    x = np.asarray(start, dtype=float).reshape(-1)
    for stage, (beta, lam) in enumerate(STAGES):
        def fun(v: np.ndarray, beta: float = beta, lam: float = lam) -> tuple[float, np.ndarray]:
            return _penalty(v, fixed, radius, margin, samples, earlier, limit, lo, hi, beta, lam)

        x, value = portable.lbfgs(fun, x, max_iterations=MAX_ITERATIONS)
        # A count the fit can meet reaches a zero penalty within the first, smoothest stage
        # (measured on the paper's box: 0.00 m^2 where it met the count, 8 m^2 where not).
        if stage == 0 and value > GIVE_UP:
            break
    return np.vstack([fixed, x.reshape(-1, 3)])


def gaps(sites: np.ndarray, radius: np.ndarray, margin: float, points: np.ndarray) -> np.ndarray:
    """How far each of ``points: (k, 3)`` lies outside every ball of radius r - margin [m]
    (negative inside): ``(k,)``."""
    worst = np.full(len(points), np.inf)
    for c, r in zip(sites, radius):
        worst = np.minimum(worst, np.linalg.norm(points - c, axis=1) - (r - margin))
    return worst


def in_reach(sites: np.ndarray, radius: np.ndarray, ship: np.ndarray, margin: float,
             lo: np.ndarray, hi: np.ndarray) -> bool:
    """Every site in the box and in reach (:func:`_reach_matrix`, exactly) of an earlier robot
    of its ship (a ship's first robot excepted)."""
    if np.any(sites < lo - 1e-9) or np.any(sites > hi + 1e-9):
        return False
    earlier, limit = _reach_matrix(ship, radius, margin)
    dd = np.linalg.norm(sites[:, None] - sites[None], axis=2)
    return bool(np.all(((dd <= limit) & earlier).any(axis=1) | ~earlier.any(axis=1)))


def blueprint(lo, hi, roots, radii: list[list[float]], margin: float,
              say: Callable[[str], None] | None = None) -> Blueprint | None:
    """:func:`fit_blueprint`, kept on disk (:mod:`uwcover.cache`): the same box, ships,
    fleet and margin give the entry a first call made, on any later run. Where there is no
    plan, why is told to ``say`` (and logged), from the entry too."""
    from uwcover import cache

    key = ([float(v) for v in lo], [float(v) for v in hi],
           [[float(v) for v in r] for r in np.asarray(roots, dtype=float).reshape(-1, 3)],
           [[float(r) for r in rs] for rs in radii], float(margin), bool(TILED))

    def make() -> tuple[Blueprint | None, str]:
        notes: list[str] = []
        plan = fit_blueprint(lo, hi, roots, radii, margin, say=notes.append)
        return plan, next((n for n in notes if n.startswith("no blueprint")), "")

    plan, note = cache.remember("blueprint", key, make, _dump, _load, ".npz")
    if plan is None and note:
        log.info("%s", note)
        if say:
            say(note)
    return plan


def _dump(entry: tuple[Blueprint | None, str], path) -> None:
    plan, note = entry
    with open(path, "wb") as f:
        if plan is None:
            np.savez(f, none=np.ones(1, dtype=bool), note=np.array(note))
        else:
            np.savez(f, sites=plan.sites, ship=plan.ship, index=plan.index, radius=plan.radius)


def _load(path) -> tuple[Blueprint | None, str]:
    with np.load(path, allow_pickle=False) as z:
        if "none" in z.files:
            return None, str(z["note"]) if "note" in z.files else ""
        return Blueprint(z["sites"], z["ship"], z["index"], z["radius"]), ""


def _too_few(samples: np.ndarray, radius: np.ndarray, margin: float) -> bool:
    """Whether balls of radius r - margin (``radius: (n,)`` [m]) cannot hold every node of the
    grid ``samples`` between them, so that the greedy start would surely return None: a ball
    of radius rho holds at most vol(rho + d / 2) / (sx sy sz) nodes of a grid of spacings
    s and cell diagonal d. False where the grid is flat (no bound is made)."""
    axes = [np.unique(samples[:, a]) for a in range(3)]
    if min(len(ax) for ax in axes) < 2:
        return False
    s = np.array([ax[1] - ax[0] for ax in axes])
    half = 0.5 * float(np.sqrt((s * s).sum()))
    held = sum(4.0 / 3.0 * math.pi * (max(float(r) - margin, 0.0) + half) ** 3 for r in radius) / float(np.prod(s))
    return held < len(samples)


def fit_blueprint(lo, hi, roots, radii: list[list[float]], margin: float, *,
                  say: Callable[[str], None] = lambda text: None) -> Blueprint | None:
    """The plan for ships at ``roots: (s, 3)`` [m] carrying robots of r_dc ``radii[s]`` [m] in
    drop order, over the box ``lo, hi``: the fewest robots this planner finds (steps 1 and 2
    of the module's docstring). Where the greedy start needs more robots than
    :data:`MAX_ROBOTS` and the fleet has more, the box is planned in tiles
    (:func:`uwcover.algorithm.tiles.fit_tiled`, up to its :data:`~uwcover.algorithm.tiles.MAX_TILES`).
    None when there is no plan, and why is told to ``say``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    roots = np.asarray(roots, dtype=float).reshape(-1, 3)
    smallest = min(min(rs) for rs in radii if rs)
    fleet = sum(len(rs) for rs in radii)
    total = min(fleet, MAX_ROBOTS)
    ship, index, radius = plan_order(radii, total)
    n_roots = int((index == 0).sum())
    samples = grid(lo, hi, SAMPLE_FRACTION * smallest, MAX_SAMPLES)
    start = None if _too_few(samples, radius, margin) else greedy(roots, ship, radius, margin, samples)
    if start is None:
        if fleet > MAX_ROBOTS and TILED:
            from uwcover.algorithm.tiles import fit_tiled

            say(f"the box needs more than {MAX_ROBOTS} robots for one fit: planned in tiles")
            return fit_tiled(lo, hi, roots, radii, margin, say=say)
        if fleet > MAX_ROBOTS:
            say(f"no blueprint: the box needs more than {MAX_ROBOTS} robots for one fit; "
                f"volume_greedy places every robot")
        else:
            say(f"no blueprint: the fleet's {fleet} robots do not cover the box from the ships; "
                f"volume_greedy places every robot")
        return None
    checks = grid(lo, hi, CHECK_FRACTION * smallest, MAX_CHECKS)

    def attempt(n: int, init: np.ndarray) -> np.ndarray | None:
        trial, points = init[:n], samples
        for _ in range(REFINE_ROUNDS):  # the check points the fit left out join its samples
            trial = fit(roots, trial[n_roots:], radius[:n], ship[:n], margin, points, lo, hi)
            if not in_reach(trial, radius[:n], ship[:n], margin, lo, hi):
                return None
            out = gaps(trial, radius[:n], margin, checks)
            if out.max() <= COVER_SLACK * margin:
                return trial
            worst = np.argsort(-out)[:MAX_NEW_SAMPLES]
            points = np.vstack([points, checks[worst[out[worst] > 0]]])
        return None

    # The greedy start is a fifth or so above what the fit reaches: try that far down first,
    # then one robot fewer at a time; if the first try fails, one more at a time up to it.
    best, n = start, max(n_roots + 1, int(round(len(start) * (1.0 - FIRST_CUT))))
    trial = attempt(n, start)
    while trial is None and n < len(start) - 1:
        n += 1
        trial = attempt(n, start)
    while trial is not None:
        best = trial
        if n - 1 <= n_roots:
            break
        n -= 1
        trial = attempt(n, best)
    n = len(best)
    return Blueprint(best, ship[:n], index[:n], radius[:n])
