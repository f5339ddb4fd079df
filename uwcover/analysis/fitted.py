"""The planned placement with fewer robots: the greedy's robots (:mod:`.planned`) moved by the
blueprint's continuous fit (:func:`uwcover.algorithm.blueprint.fit`), made to see the
obstacles, one robot fewer at a time for as long as the exact test still passes.

Greedy set cover over lattice sites leaves a robot or three more than a placement that is
free to move every robot (on the open paper box the greedy needs 21, the fit 19). The fit
knows the whole map, as the greedy does:

- **Line of sight:** a sample a robot cannot see (the segment between them hits rock) gets
  that robot's range added to its distance outside the robot's ball, so the robot does not
  count for it; who sees what is worked out again after every fit, from where the robots
  went.
- **Rock:** a robot closer than :data:`CLEARANCE` to rock is pushed out along the gradient
  of the signed distance (:meth:`uwcover.geometry.world.World.clearance`).
- **Links:** a robot must stay within range (less :data:`MARGIN`) of a robot placed before it
  to which it has a clear line: the directed rule of the greedy, which also lets a robot of
  the other ship host.

Each count is kept only if the exact test passes: every check point at ``resolution`` (the
verifier's voxel centres) within range of a robot along a clear line, every robot out of
rock and reached from its ship's first robot by directed links over robots placed before it.
One robot fewer means the last robot of one ship; the ships are tried with the smallest
such robot first. Deterministic: no random numbers.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from uwcover._version import __version__
from uwcover.algorithm.blueprint import fit, grid
from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.geometry.world import World
from uwcover.scene import Scene
from uwcover.tol import TOL

SAMPLE_FRACTION = 0.16   # fit samples' spacing / smallest r_dc
MAX_SAMPLES = 20_000
MARGIN = 0.5             # [m] the fit covers and links with r less this; the exact test uses r
GRAZE = 3.0              # [m] a sight line this close to rock counts as blocked in the fit
TRUST = 15.0             # [m] a robot moves at most about this far in one fit
CLEARANCE = 2.0          # [m] robots are pushed this far off rock
REPEL_WEIGHT = 1000.0     # [1/m^2 of penalty per m^2 of intrusion]
ROUNDS = 4               # fits per count, each with the check points left uncovered added
MAX_NEW_SAMPLES = 2000   # check points added per round
MAX_ROBOTS = 48          # a greedy plan with more is kept as it is (the fit's cost)
SHRINK = 1e-9            # ranges shrink by this in the exact test, as the greedy's do
CHUNK = 200_000


def covered(world: World, sites: np.ndarray, radius: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether some robot at ``sites: (n, 3)`` [m] with range ``radius: (n,)`` [m] sees each
    of ``points: (k, 3)``: within range (shrunk by :data:`SHRINK`) along a clear line. ``(k,) bool``."""
    out = np.zeros(len(points), dtype=bool)
    tree = cKDTree(points)
    for c, r in zip(sites, radius):
        idx = np.asarray(tree.query_ball_point(c, r * (1 - SHRINK)), dtype=np.int64)
        idx = idx[~out[idx]]
        for a in range(0, len(idx), CHUNK):
            part = idx[a:a + CHUNK]
            out[part] |= world.segments_clear(np.broadcast_to(c, (len(part), 3)), points[part])
    return out


def _clear_wide(world: World, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each segment ``a -> b`` (``(n, 3)`` each) and the four beside it,
    :data:`GRAZE` to its sides, all miss rock: ``(n,) bool``. The fit moves robots by metres;
    a line it counts on must not fall into a shadow on the way."""
    ok = world.segments_clear(a, b)
    u = b - a
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
    side = np.cross(u, np.where(np.abs(u[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]]))
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-9)
    other = np.cross(u, side)
    for shift in (side, -side, other, -other):
        todo = np.flatnonzero(ok)
        ok[todo] = world.segments_clear(a[todo] + GRAZE * shift[todo], b[todo] + GRAZE * shift[todo])
    return ok


def _blocked_offset(world: World, points: np.ndarray, sites: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """``(k, n)`` [m]: robot n's range where it is within range of point k but its line to
    it is not clear (:func:`_clear_wide`), else 0 (beyond range the ball's own distance
    already says "not covered")."""
    diff = points[:, None, :] - sites[None]
    near = np.einsum("knd,knd->kn", diff, diff) <= (radius[None, :] + MARGIN) ** 2
    k, n = np.nonzero(near)
    offset = np.zeros((len(points), len(sites)))
    if len(k):
        blocked = ~_clear_wide(world, sites[n], points[k])
        offset[k[blocked], n[blocked]] = radius[n[blocked]]
    return offset


def _links(world: World, sites: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """``(n, n) bool``: a's range reaches b along a clear line (the link rule)."""
    d = np.linalg.norm(sites[:, None] - sites[None], axis=2)
    link = d <= radius[:, None] * (1 - SHRINK)
    np.fill_diagonal(link, False)
    a, b = np.nonzero(link)
    link[a, b] = world.segments_clear(sites[a], sites[b])
    return link


def _reached(link: np.ndarray, root: int, before: int) -> dict[int, int]:
    """Robots among the first ``before`` that ``root`` reaches along ``link``, each with its
    parent (-1 for the root), breadth first."""
    parent, queue = {root: -1}, deque([root])
    while queue:
        i = queue.popleft()
        for k in np.flatnonzero(link[i, :before]):
            if int(k) not in parent:
                parent[int(k)] = i
                queue.append(int(k))
    return parent


def _reach(world: World, sites: np.ndarray, radius: np.ndarray, ship: np.ndarray,
           roots: np.ndarray) -> np.ndarray:
    """``(n, n) bool``: the robots that may host robot i in the fit: placed before it,
    reached from its ship's first robot now, and with a clear line to it; all the reached ones for a robot with no clear line to any, so
    that the fit pulls it back rather than lets it go. Any ship's robot may host, as in the
    greedy: the ships' networks join. First robots (``roots: (n,) bool``) have no host."""
    n = len(sites)
    link = _links(world, sites, radius)
    first = {int(ship[k]): k for k in range(n) if roots[k]}
    out = np.zeros((n, n), dtype=bool)
    for j in range(n):
        if not roots[j]:
            out[j, list(_reached(link, first[int(ship[j])], j))] = True
    i, j = np.nonzero(out)
    clear = out.copy()
    if len(i):
        clear[i, j] = world.segments_clear(sites[i], sites[j])
    lost = ~clear.any(axis=1)
    clear[lost] = out[lost]
    return clear


def _repel(world: World, start: np.ndarray) -> Callable[[np.ndarray], tuple[float, np.ndarray]] | None:
    """The fit's extra penalty on the free sites ``(m, 3)``: rock closer than
    :data:`CLEARANCE`, and a move from ``start`` longer than :data:`TRUST` (who sees what was
    worked out at ``start``; far from it, that no longer holds)."""
    if world.empty:
        return None

    def repel(free: np.ndarray) -> tuple[float, np.ndarray]:
        sd, unit = world.clearance(free)
        short = np.maximum(CLEARANCE - sd, 0.0)
        move = free - start
        length = np.maximum(np.linalg.norm(move, axis=1), 1e-9)
        far = np.maximum(length - TRUST, 0.0)
        value = REPEL_WEIGHT * float(short @ short + far @ far)
        grad = -2.0 * REPEL_WEIGHT * short[:, None] * unit + 2.0 * REPEL_WEIGHT * (far / length)[:, None] * move
        return value, grad

    return repel


def hosts(world: World, sites: np.ndarray, radius: np.ndarray, ship: np.ndarray,
          roots: np.ndarray) -> list[tuple[int, list[int]]] | None:
    """For each robot in order, the host and the chain of robots from its ship's first robot
    to the host, along directed links (sender's range, clear line) over robots placed before
    it: ``[(host, chain)]``, ``(-1, [])`` for a first robot; None if some robot has none."""
    link = _links(world, sites, radius)
    first = {int(ship[k]): k for k in range(len(sites)) if roots[k]}
    out: list[tuple[int, list[int]]] = []
    for j in range(len(sites)):
        if roots[j]:
            out.append((-1, []))
            continue
        parent = _reached(link, first[int(ship[j])], j)
        chains = {}
        for i in (i for i in parent if link[i, j]):
            chain = [i]
            while parent[chain[-1]] >= 0:
                chain.append(parent[chain[-1]])
            chains[i] = chain[::-1]
        if not chains:
            return None
        best = min(chains, key=lambda i: (len(chains[i]), i))
        out.append((best, chains[best]))
    return out


def refine(scene: Scene, world: World, deployment: Deployment, checks: np.ndarray,
           say: Callable[[str], None] = lambda text: None) -> Deployment | None:
    """The greedy's ``deployment`` (hole-free on ``checks: (k, 3)`` [m], the check points in
    free water) with as few robots as the fit reaches, or None when it saves none or the plan
    is larger than :data:`MAX_ROBOTS`."""
    recs = [r for r in deployment.robots if r.status == "placed"]
    if len(recs) > MAX_ROBOTS:
        return None
    # Fixed rows first: the ships' first robots stay at the drop points.
    recs = sorted(recs, key=lambda r: (r.index != 1, deployment.robots.index(r)))
    sites = np.array([r.position for r in recs], dtype=float)
    ship = np.array([r.ship for r in recs], dtype=np.int64)
    index = np.array([r.index for r in recs], dtype=np.int64)
    radius = np.array([r.r_dc for r in recs], dtype=float)
    n_roots = int((index == 1).sum())
    lo, hi = world.lo, world.hi
    samples = grid(lo, hi, SAMPLE_FRACTION * float(radius.min()), MAX_SAMPLES)
    if not world.empty:
        samples = samples[~world.inside(samples)]

    def passes(trial: np.ndarray, keep: np.ndarray) -> np.ndarray | str:
        """The check points ``trial`` leaves uncovered (empty: it passes), or what is wrong
        when a robot is in rock or not reached."""
        if not world.empty and np.any(world.clearance(trial[n_roots:])[0] <= 0):
            return "rock"
        if hosts(world, trial, radius[keep], ship[keep], index[keep] == 1) is None:
            return "cut off"
        return np.flatnonzero(~covered(world, trial, radius[keep], checks))

    def attempt(keep: np.ndarray, what: str) -> np.ndarray | None:
        trial, points = sites[keep], samples
        r, s = radius[keep], ship[keep]
        broken = False
        for k in range(ROUNDS):
            offset = _blocked_offset(world, points, trial, r) if not world.empty else None
            earlier = _reach(world, trial, r, s, index[keep] == 1)
            limit = np.broadcast_to(r[None, :] - MARGIN, earlier.shape)
            trial = fit(trial[:n_roots], trial[n_roots:], r, s, MARGIN, points, lo, hi,
                        offset=offset, reach=(earlier, limit),
                        repel=_repel(world, trial[n_roots:].copy()))
            # The box is a soft penalty in the fit: a robot a hair outside goes onto the wall.
            trial[n_roots:] = np.clip(trial[n_roots:], lo + TOL.wall_inset, hi - TOL.wall_inset)
            missed = passes(trial, keep)
            say(f"{what}, fit {k + 1}/{ROUNDS}: " + (f"a robot {missed}" if isinstance(missed, str)
                                                     else f"{len(missed):,} check points uncovered"))
            if isinstance(missed, str):   # in rock or cut off: once more from here, with new lines
                if broken:
                    return None
                broken = True
                continue
            broken = False
            if len(missed) == 0:
                return trial
            pick = missed[::max(1, math.ceil(len(missed) / MAX_NEW_SAMPLES))]
            points = np.vstack([points, checks[pick]])
        return None

    keep = np.ones(len(recs), dtype=bool)
    saved = 0
    while True:
        # One robot fewer: the last robot of a ship, the smallest such robot first.
        lasts = []
        for s in np.unique(ship[keep]):
            mine = np.flatnonzero(keep & (ship == s))
            last = mine[np.argmax(index[mine])]
            if index[last] > 1 and int(keep.sum()) - 1 > n_roots:
                lasts.append((radius[last], int(s), int(last)))
        found = None
        for _, s, last in sorted(lasts):
            trial_keep = keep.copy()
            trial_keep[last] = False
            got = attempt(trial_keep, f"fitting {int(trial_keep.sum())} robots (ship {s} one fewer)")
            if got is not None:
                found = (trial_keep, got)
                break
        if found is None:
            break
        keep, fitted = found
        sites = sites.copy()
        sites[keep] = fitted
        saved += 1
    if saved == 0:
        return None
    return _deployment(scene, world, deployment, sites[keep], ship[keep], index[keep], radius[keep], recs,
                       np.flatnonzero(keep))


def _deployment(scene: Scene, world: World, greedy: Deployment, sites, ship, index, radius, recs,
                rows) -> Deployment:
    """The fitted robots as a deployment file, with the greedy's ships and bookkeeping."""
    chains = hosts(world, sites, radius, ship, index == 1)
    hops = {}
    records = []
    for j, (host, chain) in enumerate(chains):
        pos = [float(v) for v in sites[j]]
        rec = recs[rows[j]]
        path = [[float(v) for v in sites[k]] for k in chain] + [pos]
        hops[j] = 0 if host < 0 else len(chain)
        records.append(RobotRecord(
            id=j, r_dc=float(radius[j]), position=pos, ship=int(ship[j]), index=int(index[j]),
            speed=rec.speed, status="placed", estimate=None, target=pos,
            path=path if host >= 0 else [pos], host=None if host < 0 else int(host), hops=hops[j]))
    d = np.linalg.norm(sites[:, None] - sites[None], axis=2)
    edges = []
    for a in range(len(sites)):
        for b in range(len(sites)):
            if a != b and d[a, b] <= radius[a] * (1 - SHRINK) and world.segments_clear(sites[a], sites[b])[0]:
                edges.append([a, b, float(d[a, b])])
    counts = [int((ship == k).sum()) for k in range(len(scene.ships))]
    return Deployment(
        robots=records, scene=greedy.scene, scene_sha256=greedy.scene_sha256, seed=None,
        engine_version=f"uwcover.analysis.fitted {__version__}",
        ships=[ShipRecord(s.name, [float(v) for v in s.position], len(s.robots), counts[k])
               for k, s in enumerate(scene.ships)],
        edges=edges, status="external", policy="planned")
