"""The planned placement with fewer robots: the greedy's robots (:mod:`.planned`) moved by the
blueprint's continuous fit (:func:`uwcover.algorithm.blueprint.fit`), one robot fewer at a
time for as long as the exact test still passes.

Greedy set cover over lattice sites spends robots that a placement free to move every robot
does not: on the paper's open box the greedy needs 21, the fit 16. The fit here differs from
the blueprint's in what it may assume, as the greedy does: the placement is exact (the
balls cover with r less :data:`MARGIN`, not less the placement error), and a link is one way
(the sender's range, less :data:`MARGIN`, reaching a robot of its ship placed after it).

Each count is kept only if the exact test passes: every check point at the resolution (the
verifier's voxel centres) within some robot's range, every robot in the box and reached from
its ship's first robot by directed links over robots placed before it. One robot fewer
means the last robot of one ship; the ships are tried with the smallest such robot first.
With a finer
grid asked for (``fine``: the planned placement asks for 1 m, the grid the policies are
judged on), the fewest count found is then held to its cell centres too: fitted again with
the cells it leaves out (:data:`FINE_ROUNDS` fits), and where it still leaves some, the count
before it, one robot more at a time. Deterministic: no random numbers.

Open water only. With obstacles, coverage needs a clear line, and who sees what changes as
the fit moves the robots; a fit that worked that out again after every move (lines that
graze rock counted as blocked, robots kept off rock and their links' lines clear, moves of a
few metres per fit) did not save one robot on the paper's six spheres in 160 s, so there the
greedy's plan stands.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from uwcover._version import __version__
from uwcover.algorithm.blueprint import fit, grid
from uwcover.analysis.planned import SHRINK, _covered, _Network
from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.geometry.world import World
from uwcover.scene import Scene
from uwcover.tol import TOL

SAMPLE_FRACTION = 0.16   # fit samples' spacing / smallest r_dc
MAX_SAMPLES = 20_000
MARGIN = 0.5             # [m] the fit covers and links with r less this; the exact test uses r
ROUNDS = 3               # fits per count, each with the check points left uncovered added
MAX_NEW_SAMPLES = 2000   # check points added per round
MAX_ROBOTS = 48          # a greedy plan with more is kept as it is (the fit's cost)
FINE_ROUNDS = 4          # fits per count held to the finer grid


def hosts(world: World, sites: np.ndarray, radius: np.ndarray, ship: np.ndarray,
          roots: np.ndarray) -> list[tuple[int, list[int]]] | None:
    """For each robot in order, its host and the chain of robots from its ship's first robot
    to the host, along directed links (the greedy's :class:`~uwcover.analysis.planned._Network`
    rule, in ``world``) over robots placed before it, fewest hops: ``[(host, chain)]``,
    ``(-1, [])`` for a first robot (``roots: (n,) bool``); None if some robot has no host."""
    net = _Network(world)
    first: dict[int, int] = {}
    out: list[tuple[int, list[int]]] = []
    for j, (pos, r, s) in enumerate(zip(sites, radius, ship)):
        net.add(pos, float(r), int(s))
        if roots[j]:
            first[int(s)] = j
            out.append((-1, []))
            continue
        _, parent = net.search(first[int(s)])
        if j not in parent:
            return None
        chain = [parent[j]]
        while parent[chain[-1]] >= 0:
            chain.append(parent[chain[-1]])
        out.append((chain[0], chain[::-1]))
    return out


def missed_fine(sites: np.ndarray, radius: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                resolution: float) -> np.ndarray:
    """The cell centres at ``resolution`` [m] over the box (the verifier's voxel centres,
    :func:`~uwcover.analysis.planned.cell_centres`) inside no ball of ``sites: (n, 3)`` [m],
    ``radius: (n,)`` [m] (shrunk as the planner's own test is): ``(k, 3)`` [m]. Open water;
    made a slab of cells at a time, so a fine grid is never held whole."""
    shape = [max(1, math.ceil((h - l) / resolution - 1e-9)) for l, h in zip(lo, hi)]
    axes = [lo[a] + (np.arange(shape[a]) + 0.5) * (hi[a] - lo[a]) / shape[a] for a in range(3)]
    yz = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), axis=-1).reshape(-1, 2)
    r2 = (radius * (1 - SHRINK)) ** 2
    out = []
    for x in axes[0]:
        # only the balls that reach this slab
        near = np.abs(sites[:, 0] - x) <= radius
        left = np.ones(len(yz), dtype=bool)
        for c, rr in zip(sites[near], r2[near]):
            dy, dz = yz[:, 0] - c[1], yz[:, 1] - c[2]
            left &= (x - c[0]) ** 2 + dy * dy + dz * dz > rr
        if left.any():
            out.append(np.column_stack([np.full(int(left.sum()), x), yz[left]]))
    return np.vstack(out) if out else np.zeros((0, 3))


def refine(scene: Scene, deployment: Deployment, checks: np.ndarray,
           say: Callable[[str], None] = lambda text: None, *, fine: float | None = None) -> Deployment | None:
    """The greedy's ``deployment`` of ``scene`` (hole-free on ``checks: (k, 3)`` [m]) with as
    few robots as the fit reaches; None when the fit saves none, the scene has obstacles or
    the plan is larger than :data:`MAX_ROBOTS`. With ``fine`` [m], a count is kept only if
    the cell centres at that resolution are covered too (:func:`missed_fine`)."""
    recs = [r for r in deployment.robots if r.status == "placed"]
    if scene.obstacles or len(recs) > MAX_ROBOTS:
        return None
    # Fixed rows first: the ships' first robots stay at the drop points.
    order = sorted(range(len(recs)), key=lambda k: (recs[k].index != 1, k))
    recs = [recs[k] for k in order]
    sites = np.array([r.position for r in recs], dtype=float)
    ship = np.array([r.ship for r in recs], dtype=np.int64)
    index = np.array([r.index for r in recs], dtype=np.int64)
    radius = np.array([r.r_dc for r in recs], dtype=float)
    n_roots = int((index == 1).sum())
    lo = np.array(scene.workspace.min, dtype=float)
    hi = np.array(scene.workspace.max, dtype=float)
    samples = grid(lo, hi, SAMPLE_FRACTION * float(radius.min()), MAX_SAMPLES)
    world = World(scene)

    def attempt(keep: np.ndarray, what: str, start: np.ndarray | None = None, fine_too: bool = False,
                rounds: int = ROUNDS) -> np.ndarray | None:
        trial, points = (sites[keep] if start is None else start), samples
        r, s, roots = radius[keep], ship[keep], index[keep] == 1
        n = len(trial)
        # May link: an earlier robot of the same ship, within the sender's range.
        earlier = (s[:, None] == s[None, :]) & (np.arange(n)[None, :] < np.arange(n)[:, None])
        limit = np.broadcast_to(r[None, :] - MARGIN, (n, n))
        for k in range(rounds):
            if fine_too and k == 0:   # a plan that passed at the resolution: judged first
                missed = missed_fine(trial, r, lo, hi, fine)
                say(f"{what}: {len(missed):,} cells uncovered at {fine:g} m")
                if len(missed) == 0:
                    return trial
                points = np.vstack([points, missed[::max(1, math.ceil(len(missed) / MAX_NEW_SAMPLES))]])
            trial = fit(trial[:n_roots], trial[n_roots:], r, s, MARGIN, points, lo, hi, reach=(earlier, limit))
            # The box is a soft penalty in the fit: a robot a hair outside goes onto the wall.
            trial[n_roots:] = np.clip(trial[n_roots:], lo + TOL.wall_inset, hi - TOL.wall_inset)
            if hosts(world, trial, r, s, roots) is None:
                say(f"{what}, fit {k + 1}/{rounds}: a robot cut off")
                return None
            missed = checks[~_covered(world, trial, r, checks)]
            say(f"{what}, fit {k + 1}/{rounds}: {len(missed):,} check points uncovered")
            if len(missed) == 0 and fine_too:
                missed = missed_fine(trial, r, lo, hi, fine)
                say(f"{what}, fit {k + 1}/{rounds}: {len(missed):,} cells uncovered at {fine:g} m")
            if len(missed) == 0:
                return trial
            pick = missed[::max(1, math.ceil(len(missed) / MAX_NEW_SAMPLES))]
            points = np.vstack([points, pick])
        return None

    keep = np.ones(len(recs), dtype=bool)
    history = [(keep, sites)]     # each count that passed at the resolution, fewest last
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
            got = attempt(trial_keep, f"{int(trial_keep.sum())} robots (ship {s} one fewer)")
            if got is not None:
                found = (trial_keep, got)
                break
        if found is None:
            break
        keep, fitted = found
        sites = sites.copy()
        sites[keep] = fitted
        history.append((keep, sites))
    if fine is not None:
        # Held to the finer grid too: the fewest count first, its sites fitted again with
        # the fine cells it leaves out, then one robot more at a time (the count before).
        for keep, sites in reversed(history):
            got = attempt(keep, f"{int(keep.sum())} robots at {fine:g} m", start=sites[keep], fine_too=True,
                          rounds=FINE_ROUNDS)
            if got is not None:
                refitted = not np.array_equal(got, sites[keep])
                sites = sites.copy()
                sites[keep] = got
                break
        else:
            return None
        if int(keep.sum()) == len(recs) and not refitted:   # the greedy's own plan passes
            return None
    elif int(keep.sum()) == len(recs):
        return None
    rows = np.flatnonzero(keep)
    return _deployment(scene, world, deployment, sites[keep], ship[keep], index[keep], radius[keep],
                       [recs[k] for k in rows])


def _deployment(scene: Scene, world: World, greedy: Deployment, sites: np.ndarray, ship: np.ndarray, index: np.ndarray,
                radius: np.ndarray, recs: list[RobotRecord]) -> Deployment:
    """The fitted robots as a deployment file, with the greedy's scene and bookkeeping."""
    records = []
    for j, (host, chain) in enumerate(hosts(world, sites, radius, ship, index == 1)):
        pos = [float(v) for v in sites[j]]
        path = [[float(v) for v in sites[k]] for k in chain] + [pos]
        records.append(RobotRecord(
            id=j, r_dc=float(radius[j]), position=pos, ship=int(ship[j]), index=int(index[j]),
            speed=recs[j].speed, status="placed", estimate=None, target=pos,
            path=path if host >= 0 else [pos], host=None if host < 0 else int(host),
            hops=0 if host < 0 else len(chain)))
    net = _Network(world)
    for pos, r, s in zip(sites, radius, ship):
        net.add(pos, float(r), int(s))
    counts = [int((ship == k).sum()) for k in range(len(scene.ships))]
    return Deployment(
        robots=records, scene=greedy.scene, scene_sha256=greedy.scene_sha256, seed=None,
        engine_version=f"uwcover.analysis.fitted {__version__}",
        ships=[ShipRecord(s.name, [float(v) for v in s.position], len(s.robots), counts[k])
               for k, s in enumerate(scene.ships)],
        edges=net.edges(), status="external", policy="planned")
