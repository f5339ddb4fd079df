"""An offline planned placement: the scene's fleet placed by a planner that knows the whole
map, as a reference for how few robots a connected, hole-free network of this fleet can use.

Same ships, same manifest order, each ship's first robot at its drop point (as the engine
puts it). Every other robot goes to a site of a body-centred cubic lattice (cubic spacing
0.4 or 0.5 times the fleet's smallest r_dc, so the greedy has sites to choose from; BCC
because its sites are those of the thinnest lattice covering), chosen by greedy set cover: at each step, over every ship with robots left, the next robot of that ship (its
radius is fixed by the manifest) goes to the site that covers the most uncovered sample
weight of free water, among sites a robot the ship already reaches links to. A sample weighs
(the sites that cover it) ** -rarity: corners, walls and shadows, which few sites reach, are
taken care of early instead of costing a robot each at the end. The greedy runs with each
of :data:`SETTINGS` (lattice spacing, rarity) and the plan with the fewest robots is kept.
A link m -> n needs ||n - m|| <= r_dc of m and a segment clear of obstacles (the engine's and the
verifier's rule), so every robot is reached from its ship's first robot by directed links.
With obstacles a sample counts as covered only along a clear line (line-of-sight coverage).

The samples are coarse (cell centres and nodes on the box's faces, spacing
:data:`SAMPLE_FRACTION` times the smallest r_dc, at most :data:`MAX_SAMPLES`); once they are
covered, the cell centres of the check grid at ``resolution`` (the verifier's voxel
centres) are tested, the ones left uncovered join the samples, and the greedy goes on until
none is left or no reachable site sees what is left (:attr:`PlannedPlacement.uncovered`
counts those: thin water over a rugged seabed leaves some). So the placement is hole-free
at that resolution where its sites reach, which the verifier then judges on its own (``uwcover_verify.check``). Deterministic: no random numbers, ties go to the
lowest ship, then the lowest site.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from uwcover._version import __version__
from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.geometry.world import World
from uwcover.scene import Scene
from uwcover.tol import TOL

#: The greedy's settings tried, (BCC cubic spacing / smallest r_dc, rarity exponent); the plan
#: with the fewest robots is kept (the first of equals). Greedy set cover is sensitive to its
#: sites and weights: on the paper's box these four give 23, 23, 21 and 21 robots.
SETTINGS = ((0.5, 1.0), (0.5, 3.0), (0.4, 1.5), (0.4, 3.0))
SAMPLE_FRACTION = 0.2    # coarse sample spacing / smallest r_dc
MAX_NEW_SAMPLES = 4000   # check points added to the samples per refinement round
MAX_ROUNDS = 50          # refinement rounds (each adds at least one robot)
CHUNK = 200_000          # check points per distance block (bounds memory)
# Ranges shrink by this fraction in the planner's tests, so that a link or a coverage the
# planner counts is never lost to rounding in the verifier's own float64 test.
SHRINK = 1e-9
MAX_SITES = 3000         # lattice sites at most (the spacing grows in a large workspace)
MAX_SAMPLES = 20000      # coarse samples at most (likewise)
MAX_PAIRS = 200_000_000  # sites x samples x ranges the cover tables may hold (bytes, as bool)
WEIGHT_SCALE = 2 ** 40   # a sample seen by one site weighs this much (integer weights; sums
                         # of 1e5 samples stay far below 2**63)
COLUMNS = 1000           # samples per block when gains are updated (bounds the int64 copies)


class PlanTooLarge(ValueError):
    """The cover tables (sites x samples x distinct ranges of the fleet) would exceed
    :data:`MAX_PAIRS`."""


@dataclass(frozen=True)
class PlannedPlacement:
    """The planner's deployment, robots dropped per ship, and the check points at
    ``resolution`` [m] that no robot covers (0: hole-free at that resolution; more only when
    free water is out of every reachable site's sight)."""

    deployment: Deployment
    per_ship: tuple[int, ...]
    uncovered: int
    resolution: float
    method: str = "greedy"       # or "greedy + fit" (:mod:`uwcover.analysis.fitted`)

    @property
    def robots(self) -> int:
        return sum(self.per_ship)



#: The planner's check grid holds at most this many cells: the paper's 200 m box at 1 m is
#: 8,000,000 (about 200 MB of cell centres).
MAX_CHECK_CELLS = 16_000_000
#: The fit's placement is also hole-free on the cell centres at this resolution [m] (the
#: verifier's default), where the one asked is coarser.
FINE_RESOLUTION = 1.0

def bcc_sites(lo, hi, spacing: float) -> np.ndarray:
    """Body-centred cubic lattice sites in the box ``lo``..``hi`` [m], cubic spacing
    ``spacing`` [m], corner sites on the walls (moved ``TOL.wall_inset`` inside):
    ``(n, 3) float`` [m], in lexicographic order."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    inset = TOL.wall_inset
    sites = []
    for shift in (0.0, 0.5):
        axes = [lo[a] + spacing * (np.arange(math.floor((hi[a] - lo[a]) / spacing + 1e-9) + 1) + shift)
                for a in range(3)]
        axes = [ax[ax <= hi[a] + 1e-9] for a, ax in enumerate(axes)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        sites.append(g)
    out = np.clip(np.vstack(sites), lo + inset, hi - inset)
    return out[np.lexsort(out.T[::-1])]


def cell_centres(lo, hi, resolution: float) -> np.ndarray:
    """Centres of the cells at most ``resolution`` [m] wide tiling the box, tiled as the
    verifier's grid is (``ceil(L / h)`` cells an axis): ``(n, 3) float`` [m]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    shape = [max(1, math.ceil((h - l) / resolution - 1e-9)) for l, h in zip(lo, hi)]
    axes = [lo[a] + (np.arange(shape[a]) + 0.5) * (hi[a] - lo[a]) / shape[a] for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _site_count(lo, hi, step: float) -> int:
    """Sites :func:`bcc_sites` makes at cubic spacing ``step`` [m] (at most)."""
    n = [math.floor((h - l) / step + 1e-9) for l, h in zip(lo, hi)]
    return math.prod(k + 1 for k in n) + math.prod(max(k, 1) for k in n)


def _sample_count(lo, hi, step: float) -> int:
    """Cell centres plus face nodes at ``step`` [m] (at most)."""
    n = [max(1, math.ceil((h - l) / step - 1e-9)) for l, h in zip(lo, hi)]
    return math.prod(n) + math.prod(k + 1 for k in n) - math.prod(k - 1 for k in n)


def _step_for(count, lo, hi, step: float, most: int) -> float:
    """``step`` [m], grown by 10 % at a time until ``count(lo, hi, step) <= most``."""
    while count(lo, hi, step) > most:
        step *= 1.1
    return step


def box_surface_nodes(lo, hi, spacing: float) -> np.ndarray:
    """Grid nodes at most ``spacing`` [m] apart on the box's faces, edges and corners
    included: ``(n, 3) float`` [m]. Walls and corners are where a covering thins out first
    (a ball reaches them with its rim only), so the samples include them."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.linspace(lo[a], hi[a], max(1, math.ceil((hi[a] - lo[a]) / spacing - 1e-9)) + 1)
            for a in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    on = np.any(np.isclose(g, lo) | np.isclose(g, hi), axis=1)
    return g[on]


class _Cover:
    """Which sites cover which samples, per radius of the fleet, and the gains: uncovered
    samples each (site, radius) would cover. ``sites: (n, 3)`` [m]."""

    def __init__(self, world: World, sites: np.ndarray, radii: list[float], rarity: float):
        self.world, self.sites, self.radii, self.rarity = world, sites, radii, rarity
        self.tree = cKDTree(sites)
        self.samples = np.zeros((0, 3))
        self.uncovered = np.zeros(0, dtype=bool)
        self.cover = {r: np.zeros((len(sites), 0), dtype=bool) for r in radii}
        self.weight = np.zeros(0, dtype=np.int64)
        self.gain = {r: np.zeros(len(sites), dtype=np.int64) for r in radii}

    def add(self, points: np.ndarray, covered: np.ndarray) -> None:
        """New samples ``points: (k, 3)`` [m], ``covered: (k,) bool`` by robots placed so far."""
        rmax = max(self.radii)
        cols = {r: np.zeros((len(self.sites), len(points)), dtype=bool) for r in self.radii}
        near = self.tree.query_ball_point(points, rmax * (1 - SHRINK))
        pj = np.repeat(np.arange(len(points)), [len(n) for n in near])
        si = np.concatenate([np.asarray(n, dtype=np.int64) for n in near]) if len(points) else np.zeros(0, int)
        if len(si):
            d2 = np.einsum("ij,ij->i", self.sites[si] - points[pj], self.sites[si] - points[pj])
            clear = self.world.segments_clear(self.sites[si], points[pj])
            for r in self.radii:
                ok = clear & (d2 <= (r * (1 - SHRINK)) ** 2)
                cols[r][si[ok], pj[ok]] = True
        # Rare samples weigh more: a point few sites cover (a corner, a sliver at a wall, a
        # shadow) must be taken care of early, or it costs a robot of its own at the end.
        seen = np.maximum(cols[max(self.radii)].sum(axis=0), 1)
        # Integer weights: sums are exact in any order, so the greedy's choices do not hang
        # on rounding (or on the BLAS a machine has).
        w = np.maximum(np.rint(WEIGHT_SCALE * seen.astype(float) ** -self.rarity), 1).astype(np.int64)
        for r in self.radii:
            self.cover[r] = np.hstack([self.cover[r], cols[r]])
            self.gain[r] += _weighted(cols[r], np.flatnonzero(~covered), w)
        self.samples = np.vstack([self.samples, points])
        self.weight = np.concatenate([self.weight, w])
        self.uncovered = np.concatenate([self.uncovered, ~covered])

    def take(self, newly: np.ndarray) -> None:
        """Samples ``newly: (m,) int`` are covered now: lower the gains."""
        newly = newly[self.uncovered[newly]]
        if len(newly):
            self.uncovered[newly] = False
            for r in self.radii:
                self.gain[r] -= _weighted(self.cover[r], newly, self.weight)


def _weighted(table: np.ndarray, columns: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Per row of the bool ``table: (n, m)``, the sum of the integer ``weight: (m,)`` over
    ``columns`` where it is True: ``(n,) int64`` (exact); in blocks of :data:`COLUMNS`."""
    out = np.zeros(len(table), dtype=np.int64)
    for a in range(0, len(columns), COLUMNS):
        c = columns[a:a + COLUMNS]
        out += table[:, c].astype(np.int64) @ weight[c]
    return out


def _covers(world: World, centre: np.ndarray, r: float, points: np.ndarray) -> np.ndarray:
    """Whether a robot at ``centre`` with range ``r`` [m] covers each of ``points: (k, 3)``:
    within range (shrunk by :data:`SHRINK`) and, with obstacles, along a clear line."""
    d = points - centre
    ok = np.einsum("ij,ij->i", d, d) <= (r * (1 - SHRINK)) ** 2
    idx = np.flatnonzero(ok)
    if len(idx) and not world.empty:
        ok[idx] = world.segments_clear(np.broadcast_to(centre, (len(idx), 3)), points[idx])
    return ok


def _links_from(world: World, centre: np.ndarray, r: float, points: np.ndarray) -> np.ndarray:
    """Whether a robot at ``centre`` with range ``r`` links to each of ``points: (k, 3)``:
    the link rule (sender's range, clear segment) is the coverage rule, by assumption A1."""
    return _covers(world, centre, r, points)


class _Network:
    """Placed robots, their directed links, and the robots each ship's first robot reaches."""

    def __init__(self, world: World):
        self.world = world
        self.pos: list[np.ndarray] = []
        self.r: list[float] = []
        self.ship: list[int] = []
        self.out: list[set[int]] = []

    def add(self, pos: np.ndarray, r: float, ship: int) -> int:
        j = len(self.pos)
        self.out.append(set())
        if j:
            others = np.array(self.pos)
            radii = np.array(self.r)
            d = np.linalg.norm(others - pos, axis=1)
            clear = self.world.segments_clear(np.broadcast_to(pos, others.shape), others)
            for i in np.flatnonzero(clear & (d <= radii * (1 - SHRINK))):
                self.out[i].add(j)
            self.out[j].update(int(i) for i in np.flatnonzero(clear & (d <= r * (1 - SHRINK))))
        self.pos.append(np.asarray(pos, float))
        self.r.append(float(r))
        self.ship.append(ship)
        return j

    def search(self, root: int) -> tuple[dict[int, int], dict[int, int]]:
        """Breadth-first from ``root`` along directed links: hops and parent of each robot
        reached."""
        hops, parent = {root: 0}, {root: -1}
        queue = deque([root])
        while queue:
            i = queue.popleft()
            for j in sorted(self.out[i]):
                if j not in hops:
                    hops[j], parent[j] = hops[i] + 1, i
                    queue.append(j)
        return hops, parent

    def edges(self) -> list[list[float]]:
        return [[i, j, float(np.linalg.norm(self.pos[i] - self.pos[j]))]
                for i in range(len(self.out)) for j in sorted(self.out[i])]


def plan(scene: Scene, *, resolution: float = 2.0, fit: bool = True,
         progress: Callable[[str], None] | None = None) -> PlannedPlacement:
    """:func:`place`, kept on disk (:mod:`uwcover.cache`, keyed by the whole scene with the
    files it names, the resolution and ``fit``): a second call for the same scene costs a
    file read, and says so through ``progress``."""
    if not (resolution > 0 and math.isfinite(resolution)):
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    from uwcover import cache

    return cache.remember("planned", (scene, float(resolution), bool(fit)),
                          lambda: place(scene, resolution=resolution, fit=fit, progress=progress),
                          _dump, _load, ".json", say=progress)


def _dump(placed: PlannedPlacement, path) -> None:
    import json

    data = {"deployment": placed.deployment.to_json(), "per_ship": list(placed.per_ship),
            "uncovered": int(placed.uncovered), "resolution": float(placed.resolution),
            "method": placed.method}
    with open(path, "w") as f:
        json.dump(data, f)


def _load(path) -> PlannedPlacement:
    import json

    from uwcover.deployment import from_json

    with open(path) as f:
        data = json.load(f)
    deployment = from_json(data["deployment"], path)
    deployment.scene = data["deployment"]["scene"]   # as the scene was named, not resolved from the cache
    return PlannedPlacement(deployment, tuple(int(n) for n in data["per_ship"]),
                            int(data["uncovered"]), float(data["resolution"]), str(data["method"]))


def place(scene: Scene, *, resolution: float = 2.0, fit: bool = True,
          progress: Callable[[str], None] | None = None) -> PlannedPlacement:
    """Place ``scene``'s fleet with full knowledge of its workspace and obstacles (see the
    module docstring), hole-free at ``resolution`` [m] where the fleet can reach: the best
    of the greedy runs with :data:`SETTINGS` (fewest check points left uncovered, then fewest
    robots), then, with ``fit`` and no obstacles, with fewer robots where the continuous fit
    of :mod:`uwcover.analysis.fitted` finds them, hole-free at :data:`FINE_RESOLUTION` too.

    Raises ``ValueError`` on a resolution that is not a positive number."""
    if not (resolution > 0 and math.isfinite(resolution)):
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    ws = scene.workspace
    cells = math.prod(max(1, math.ceil((h - l) / resolution - 1e-9)) for l, h in zip(ws.min, ws.max))
    if cells > MAX_CHECK_CELLS:  # refused before anything is allocated
        raise ValueError(f"{resolution:g} m gives {cells:,} check cells, more than {MAX_CHECK_CELLS:,}: "
                         f"use a coarser resolution")
    say = progress or (lambda text: None)
    world = World(scene)
    best = None
    for n, (spacing, rarity) in enumerate(SETTINGS, 1):
        got = _greedy(scene, world, resolution, spacing, rarity,
                      lambda text: say(f"planning {n}/{len(SETTINGS)}: {text}"))
        if best is None or (got.uncovered, got.robots) < (best.uncovered, best.robots):
            best = got
    if not fit or best.uncovered or scene.obstacles:
        return best
    from uwcover.analysis.fitted import refine

    checks = cell_centres(world.lo, world.hi, resolution)
    # The policies are judged at 1 m: the fit's placement is held to that too, so that its
    # count compares with theirs (at 2 m alone the paper box's fit left 16 m^3 of 1 m holes).
    fine = FINE_RESOLUTION if resolution > FINE_RESOLUTION else None
    fitted = refine(scene, best.deployment, checks, lambda text: say(f"fewer robots: {text}"), fine=fine)
    if fitted is None:
        return best
    return PlannedPlacement(fitted, tuple(s.dropped for s in fitted.ships), 0, float(resolution), "greedy + fit")


def _greedy(scene: Scene, world: World, resolution: float, spacing: float, rarity: float,
            say: Callable[[str], None]) -> PlannedPlacement:
    """One greedy placement with BCC spacing ``spacing`` times the smallest r_dc and sample
    weights (sites covering it) ** -``rarity``."""
    lo, hi = world.lo, world.hi
    manifests = [[spec.r_dc for spec in ship.robots] for ship in scene.ships]
    r_min = min(min(m) for m in manifests if m)
    radii = sorted({r for m in manifests for r in m})
    # Sized before the tables are built: in a workspace many ranges wide the lattice and the
    # samples thin out to at most MAX_SITES and MAX_SAMPLES (the check grid still judges).
    site_step = _step_for(_site_count, lo, hi, spacing * r_min, MAX_SITES)
    sample_step = _step_for(_sample_count, lo, hi, SAMPLE_FRACTION * r_min, MAX_SAMPLES)
    sites = bcc_sites(lo, hi, site_step)
    samples = np.vstack([cell_centres(lo, hi, sample_step), box_surface_nodes(lo, hi, sample_step)])
    if not world.empty:
        sites = sites[~world.inside(sites)]
        samples = samples[~world.inside(samples)]
    if len(sites) * len(samples) * len(radii) > MAX_PAIRS:
        raise PlanTooLarge(f"the planned placement would need {len(sites):,} sites x "
                           f"{len(samples):,} samples x {len(radii)} ranges, more than {MAX_PAIRS:,} "
                           f"(a fleet of {len(radii)} different ranges)")
    cover = _Cover(world, sites, radii, rarity)
    used = np.zeros(len(sites), dtype=bool)
    net = _Network(world)
    link = []            # per robot: (n_sites,) bool, the sites it links to
    records: list[RobotRecord] = []
    dropped = [0] * len(scene.ships)
    roots: list[int] = []

    def place(ship: int, pos: np.ndarray, host: int | None, site: int | None) -> None:
        spec = scene.ships[ship].robots[dropped[ship]]
        j = net.add(pos, spec.r_dc, ship)
        link.append(_links_from(world, pos, spec.r_dc, sites))
        if site is not None:
            used[site] = True
        if len(cover.samples):
            cover.take(np.flatnonzero(_covers(world, pos, spec.r_dc, cover.samples)))
        dropped[ship] += 1
        if host is None:
            path, hops = [pos], 0
        else:
            h, parent = net.search(roots[ship])
            chain = [host]
            while parent[chain[-1]] >= 0:
                chain.append(parent[chain[-1]])
            path, hops = [net.pos[k] for k in reversed(chain)] + [pos], h[host] + 1
        records.append(RobotRecord(
            id=j, r_dc=spec.r_dc, position=[float(v) for v in pos], ship=ship, index=dropped[ship],
            speed=spec.speed, status="placed", estimate=None, target=[float(v) for v in pos],
            path=[[float(v) for v in p] for p in path], host=host, hops=hops))

    for s, ship in enumerate(scene.ships):  # lines 2-5: each ship's first robot stays at the ship
        if ship.robots:
            roots.append(len(net.pos))
            place(s, np.array(ship.position, float), None, None)
        else:
            roots.append(-1)

    def step() -> bool:
        """Place one robot where it covers the most sample weight, over every ship with
        robots left (its next robot's range is the manifest's); False when none can add
        coverage."""
        best = None
        for s, ship in enumerate(scene.ships):
            if roots[s] < 0 or dropped[s] >= len(ship.robots):
                continue
            hops, _ = net.search(roots[s])
            reach = np.zeros(len(sites), dtype=bool)
            for i in hops:
                reach |= link[i]
            reach &= ~used
            if not reach.any():
                continue
            g = np.where(reach, cover.gain[ship.robots[dropped[s]].r_dc], -1)
            k = int(np.argmax(g))  # the first of equals: the lowest site
            if g[k] > 0 and (best is None or g[k] > best[0]):
                best = (int(g[k]), s, k, hops)
        if best is None:
            return False
        _, s, k, hops = best
        # The host: of the robots the ship reaches that link to the site, the fewest hops out.
        host = min((h, i) for i, h in hops.items() if link[i][k])[1]
        place(s, sites[k], host, k)
        return True

    def placed_pts() -> tuple[np.ndarray, np.ndarray]:
        return np.array(net.pos).reshape(-1, 3), np.array(net.r)

    cover.add(samples, _covered(world, *placed_pts(), samples))
    say(f"{len(sites)} lattice sites, {len(samples)} samples")
    checks = cell_centres(lo, hi, resolution)
    if not world.empty:
        checks = checks[~world.inside(checks)]
    left = 0
    for _ in range(MAX_ROUNDS):
        while cover.uncovered.any() and step():
            pass
        missed = np.flatnonzero(~_covered(world, *placed_pts(), checks))
        left = len(missed)
        say(f"{len(net.pos)} robots, {left} check points uncovered")
        if left == 0:
            break
        # Stride through the missed points (they come in lexicographic order, so a stride
        # samples every hole rather than the first one).
        pick = missed[::max(1, math.ceil(len(missed) / MAX_NEW_SAMPLES))]
        before = len(net.pos)
        cover.add(checks[pick], np.zeros(len(pick), dtype=bool))
        while cover.uncovered.any() and step():
            pass
        if len(net.pos) == before:  # nothing reachable covers what is left
            break
    else:
        left = int((~_covered(world, *placed_pts(), checks)).sum())
    dep = Deployment(
        robots=records, scene=str(scene.path) if scene.path else None,
        scene_sha256=scene.sha256 or None, seed=None,
        engine_version=f"uwcover.analysis.planned {__version__}",
        ships=[ShipRecord(s.name, [float(v) for v in s.position], len(s.robots), dropped[k])
               for k, s in enumerate(scene.ships)],
        edges=net.edges(), status="external", policy="planned")
    return PlannedPlacement(dep, tuple(dropped), left, float(resolution))


def _covered(world: World, centres: np.ndarray, radii: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether any robot ``centres: (n, 3)`` [m] with ranges ``radii: (n,)`` [m] covers each
    of ``points: (k, 3)`` (see :func:`_covers`): ``(k,) bool``."""
    out = np.zeros(len(points), dtype=bool)
    for c, r in zip(centres.reshape(-1, 3), radii):
        for a in range(0, len(points), CHUNK):
            sl = slice(a, a + CHUNK)
            todo = np.flatnonzero(~out[sl]) + a
            if len(todo):
                out[todo] |= _covers(world, c, r, points[todo])
    return out
