"""Hole points handed to the engine after a run (the repair loop), and how to reach them.

The targets themselves come from the kernels in :mod:`uwcover.algorithm.repair`; this queue
keeps the points still to serve and answers, for one ship, where its next robot should go.

Two ways to answer. Without a map of the water (the engine's own re-linking, or a caller
that passes none) the targets lie on the hosts' clear rays (:meth:`RepairQueue.find`'s
``toward``, ``around``, ``advance`` and the greedy set cover). With ``water`` (points of
reachable water near the holes, which the pipeline takes from the verifier), the queue plans
(:class:`_Plan`): candidate targets anywhere in that water and on clear rays cast from the
hole points themselves, weighted set cover over them (the candidate a host reaches along a
clear line that sees, or covers, the most pending water), and a relay when none reachable
serves any or when one is worth more per robot: a robot sent through the water toward
candidates no host reaches, to the reachable water point nearest them along the water's
links, so the next robot can go on from it (each linked to the last: range and a clear
segment, the engine's link rule), until one sees them. When the plan has nothing to send
and nothing under way can change that, the hosts' rays are tried as without water, and the
points left that no known reachable water sees within range are counted apart
(``unobservable``: the engine's reading of the rule the verifier proves).

A robot is a body (``sensing.body_radius``): with ``fits`` (the engine's
:class:`~uwcover.sim.body.Body`) planned targets and relay stops are only where it fits
(clear of rock by its radius), the observers of what is left too, and a point whose target
would not fit is given up (:meth:`RepairQueue.drop`) rather than served by a robot that stops
short of it.
"""
from __future__ import annotations

import numpy as np

from uwcover.algorithm import repair
from uwcover.algorithm.directions import fibonacci_directions

REPAIR_DIRECTIONS = 4096  # about 3 degrees apart: the repair loop's search for a way through
GREEDY_DIRS = 256  # candidate directions around each host for line-of-sight repair
#: Planned repair: pending points that score candidates (a spread sample), at most.
PLAN_POINTS = 1024
#: Directions of the candidates cast from each scoring point, and their distances, as
#: shares of the shortest reach in the fleet (min(r_d, r_c) - margin).
PLAN_RAY_DIRS = 24
PLAN_RAY_SHARES = (0.2, 0.45, 0.8)
#: Rays spent scoring candidates in one round, at most (candidates are thinned to fit).
PLAN_RAYS = 4_000_000
#: Best-scoring candidates tried per robot (reachability and a robust score), at most.
PLAN_TRIES = 4000
#: Goals a relay weighs; and, for water given without its links, the neighbours each water
#: point is joined to along clear segments instead.
RELAY_GOALS = 32
ROADMAP_NEIGHBOURS = 24
#: Hubs a relay follows past the last one the network reaches, along the water's own way
#: between them (``Water.trace``), looking for the farthest point a robot reaches. Hubs are a
#: block of a few voxels apart: 12 of them let a relay look some tens of metres up a channel
#: (as far as a clear link goes), not one block or two.
ONWARD_HUBS = 12
#: Candidates a planned repair step asks at once at first (:meth:`_Plan._robust`); each next
#: block twice the last, up to 16 times this.
ROBUST_BLOCK = 8
#: Repair points given up in a row (no body fits at their target) before a ship waits.
FIT_TRIES = 32


class RepairQueue:
    """Pending hole points ``(3,)`` [m]; with ``see``, a robot must also see its point."""

    def __init__(self) -> None:
        self.points: list[np.ndarray] = []
        self.see = False
        self.rounds = 0
        self.unserved = 0
        self.relays = 0        # robots sent as relays (planned repair), over all rounds
        self.unobservable = 0  # points left that no known reachable water sees (planned repair)
        self._fine: np.ndarray | None = None
        self._ring: np.ndarray | None = None
        self._water: repair.Water | None = None
        self._weights: dict[bytes, float] = {}
        self._plan: _Plan | None = None
        # Whether a robot's body fits at each point, ``(n, 3) -> (n,) bool`` (the engine's
        # :class:`~uwcover.sim.body.Body`), or None: planned targets are kept where it does.
        self.fits = None
        # Whether a robot's body fits along each leg, ``(n, 3), (n, 3) -> (n,) bool``
        # (:meth:`~uwcover.sim.body.Body.legs_fit`), or None: planned targets behind a slit
        # are not chosen only for the leg to stop short of them.
        self.legs = None

    def reset(self, points: np.ndarray, see: bool, water=None,
              weights: np.ndarray | None = None) -> None:
        """New points to serve; with ``water`` (a :class:`~uwcover.algorithm.repair.Water`, or
        points ``(m, 3)`` [m] of reachable water near them) the queue plans (see the module
        docstring), counting each point as ``weights (k,)`` (the water it stands for, [m^3];
        default 1 each)."""
        self.points = [np.asarray(p, dtype=float) for p in np.asarray(points).reshape(-1, 3)]
        self.see = see
        self.rounds += 1
        if water is not None and not isinstance(water, repair.Water):
            water = repair.Water(np.asarray(water, dtype=float).reshape(-1, 3), np.zeros((0, 2), dtype=np.int64))
        self._water = water
        self._plan = None
        w = np.ones(len(self.points)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
        self._weights = {p.tobytes(): float(x) for p, x in zip(self.points, w)}

    def extend(self, points: np.ndarray) -> None:
        """Add points to serve with the current ``see`` (the engine's own re-linking)."""
        self.points.extend(np.asarray(p, dtype=float) for p in np.asarray(points).reshape(-1, 3))

    def __bool__(self) -> bool:
        return bool(self.points)

    def give_back(self, point: np.ndarray) -> None:
        """A point handed out for a robot that was not sent (its target refused): pending
        again, unless it still is (planned repair keeps its points until they are served)."""
        p = np.asarray(point, dtype=float)
        if not any(np.array_equal(p, q) for q in self.points):
            self.points.append(p)

    def find(self, r_new: float, hosts: list, paths: list[list[int]], claims, dirs: np.ndarray,
             clear, lo: np.ndarray, hi: np.ndarray, margin: float):
        """The first pending point no moving robot will cover, and how to reach it: straight
        toward it, else from around it, else a step closer (the point then stays pending).
        Points no robot can approach are dropped. ``hosts``: robots the ship's search
        reaches (with ``est``, ``pos``, ``id`` and ``reach`` or ``r_dc``), ``paths`` their search paths,
        ``claims``: ``(target_est, r)`` of moving robots. Returns (host id, path, offset, the
        point) or ``None``."""
        if not self.points:
            return None
        if self._water is not None:
            found = self._planned(r_new, hosts, paths, claims, clear, lo, hi, margin)
            if found is not None or self._plan is None or not self._plan.fallback:
                return found
            # Nothing planned serves what is left: the hosts' rays (below) may still.
        if self._fine is None:
            self._fine = fibonacci_directions(REPAIR_DIRECTIONS)
        est = np.array([h.est for h in hosts])
        pos = np.array([h.pos for h in hosts])
        span = np.array([_reach(h) for h in hosts]) - margin
        if self.see and len(self.points) > 1:
            found = self._greedy(r_new, est, pos, span, claims, clear, lo, hi, margin)
            if found is not None:
                k, best, offset = found
                return hosts[best].id, paths[best], offset, self.points.pop(k)
        k = 0
        while k < len(self.points):
            p = self.points[k]
            if any(np.linalg.norm(p - t) < r for t, r in claims):
                k += 1  # a moving robot will cover it, or it stays pending for the next one
                continue
            found = (repair.toward(p, r_new, est, pos, span, clear, self.see)
                     or repair.around(p, r_new, est, pos, span, dirs, clear, self.see, lo, hi))
            if found is None:
                found = repair.advance(p, est, pos, span, self._fine, clear, lo, hi, max(margin, 1.0))
                if found is None:
                    self.points.pop(k)
                    self.unserved += 1
                    continue
            else:
                self.points.pop(k)
            best, offset = found
            return hosts[best].id, paths[best], offset, p
        return None

    def find_fitting(self, body, geofence, r_new: float, hosts: list, paths: list[list[int]], claims,
                     dirs: np.ndarray, clear, lo: np.ndarray, hi: np.ndarray, margin: float):
        """:meth:`find`, kept where a robot's ``body`` (:class:`~uwcover.sim.body.Body`) fits:
        a point whose target (in truth, where ``geofence(start, target)`` stops the robot)
        lies closer to rock than the body's radius, so that the robot would stop more than a
        step short of it, is dropped as unserved and the next asked. (Sent anyway, the robot
        would stop short, leave the point pending, and the next robot would be sent to the
        same place: a fleet spent on one spot.) After :data:`FIT_TRIES` points given up in a
        row it answers ``None`` this time (each ask costs a search)."""
        by_id = {h.id: h for h in hosts}
        for _ in range(FIT_TRIES):
            if not self.points:
                return None
            self.fits = body.fits if body.radius > 0 else None
            self.legs = body.legs_fit if body.radius > 0 else None
            found = self.find(r_new, list(hosts), [list(p) for p in paths], list(claims), dirs, clear,
                              lo, hi, margin)
            if found is None or body.radius <= 0:
                return found
            host, _, offset, point = found
            m = by_id[host]
            target = geofence(m.pos, m.pos + offset)
            if np.linalg.norm(body.stop(m.pos, target) - target) <= body.STEP:
                return found
            self.drop(point, m.est + offset)
        return None

    def _greedy(self, r_new: float, est: np.ndarray, pos: np.ndarray, span: np.ndarray, claims,
                clear, lo: np.ndarray, hi: np.ndarray, margin: float) -> tuple[int, int, np.ndarray] | None:
        """Line-of-sight holes: of candidate targets around the reachable hosts (``GREEDY_DIRS``
        directions at full and half span, on a clear line from the host), the one that sees
        the most pending points (greedy set cover: one robot serves as much shadow as it can),
        seen robustly: from the target and from points ``margin`` around it.
        Returns (index of a point it sees, host index, offset) or ``None`` when no candidate
        sees any point."""
        open_ = [k for k, p in enumerate(self.points)
                 if not any(np.linalg.norm(p - t) < r for t, r in claims)]
        if not open_:
            return None
        if self._ring is None:
            self._ring = fibonacci_directions(GREEDY_DIRS)
        pts = np.array([self.points[k] for k in open_])
        host = np.repeat(np.arange(len(est)), 2 * len(self._ring))
        reach = np.concatenate([np.concatenate([s * self._ring, 0.5 * s * self._ring]) for s in span])
        c_est = est[host] + reach
        keep = np.all((c_est >= lo) & (c_est <= hi), axis=1)
        d = np.linalg.norm(c_est[:, None, :] - pts[None, :, :], axis=2)      # (c, p)
        keep &= (d < r_new).any(axis=1)
        host, reach, c_est, d = host[keep], reach[keep], c_est[keep], d[keep]
        if not len(host):
            return None
        c_pos = pos[host] + reach
        ok = clear(pos[host], c_pos)
        host, reach, c_est, c_pos, d = host[ok], reach[ok], c_est[ok], c_pos[ok], d[ok]
        ci, pi = np.nonzero(d < r_new)
        if not len(ci):
            return None
        # A robot lands up to about the margin from its target (placement noise): a point
        # counts as seen only if it is seen from the target and from six points a margin away.
        # Seeing is physics: the true target against the hole point (the verifier's truth).
        seen = np.ones(len(ci), dtype=bool)
        for shift in np.vstack([np.zeros(3), np.eye(3), -np.eye(3)]) * margin:
            seen &= clear(c_pos[ci] + shift, pts[pi])
        score = np.bincount(ci[seen], minlength=len(host))
        best = int(np.argmax(score))
        if score[best] == 0:
            return None
        first = int(pi[seen & (ci == best)][0])
        return open_[first], int(host[best]), reach[best]

    def drop(self, point: np.ndarray, target: np.ndarray | None = None) -> None:
        """Give up a pending point (no robot's body fits where it would have to go): removed
        from the queue (if still pending) and counted unserved. ``target`` [m] (localized):
        where the robot would have gone; a planned relay does not go within a metre of it
        again this round."""
        n = len(self.points)
        self.points = [p for p in self.points if not np.array_equal(p, point)]
        self.unserved += n - len(self.points)
        if target is not None and self._plan is not None:
            self._plan.banned.append(np.asarray(target, dtype=float))

    def served_by(self, est: np.ndarray, pos: np.ndarray, r_dc: float, clear) -> None:
        """Drop the points a robot that just arrived covers (or sees)."""
        if self.points:
            self.points = [p for p in self.points
                           if not repair.covers(p, est, pos, r_dc, clear, self.see)]

    # ---- planned repair (with a map of the water) ----------------------------------------

    def _planned(self, r_new: float, hosts: list, paths: list[list[int]], claims, clear,
                 lo: np.ndarray, hi: np.ndarray, margin: float):
        """:meth:`find` with the water: the best target by set cover, or a relay when one is
        worth more per robot."""
        if self._plan is None:
            self._plan = _Plan(self._water, self.see, clear, lo, hi, margin, self.fits, self.legs)
        plan = self._plan
        pts = np.array(self.points)
        weight = np.array([self._weights.get(p.tobytes(), 1.0) for p in self.points])
        avail = np.ones(len(pts), dtype=bool)
        for t, r in claims:  # a moving robot will cover these, or they stay for the next one
            avail &= np.linalg.norm(pts - t, axis=1) >= r
        if not avail.any():
            return None
        # The best target that serves (a set cover step), unless a relay toward water worth
        # more per robot is on offer: a large shadow only relays reach must not wait until
        # every small one in reach is served and the fleet is spent.
        found = plan.serve(pts, avail, weight, r_new, hosts, clear)
        # A relay is worth at most half its goal's score (the relay and the robot after it);
        # when the best target already serves that much, no relay can win: skip the search.
        relay = None
        if found is None or found[3] < 0.5 * plan.best_hub_score(pts, avail, r_new):
            relay = plan.relay(pts, avail, weight, r_new, hosts, clear)
        if relay is not None and (found is None or relay[3] > found[3]):
            found = relay
            self.relays += 1
        if found is not None and found[4] >= 0:
            plan.dead[found[4]] = True   # one robot a candidate: a second would see the same
        if found is None:
            plan.fallback = not claims   # only when waiting for an arrival cannot help
            if not claims and not plan.left:   # nothing under way can change the answer
                plan.left = True
                # What is left: water some known reachable position sees, or none
                # (unobservable as far as the engine knows; the verifier decides).
                # Observers: the known reachable water where a robot's body fits (the rule's
                # "reachable position", in the engine's own geometry).
                where = plan.water if self.fits is None else plan.water[self.fits(plan.water)]
                seen = repair.observable(pts[avail], where, plan.r_scan, clear)
                self.unobservable += int((~seen).sum())
            return None
        k, offset, point = found[:3]
        return hosts[k].id, paths[k], offset, point


class _Plan:
    """One round's plan over the water (see the module docstring).

    ``water``: a :class:`~uwcover.algorithm.repair.Water`, reachable water near the holes
    (robot positions, from the caller) and the links the water makes between its points.
    The candidates are the water points (the *hubs*, the relays' stepping stones) and, for a
    spread sample of the pending points (at most :data:`PLAN_POINTS`, the *scoring points*,
    each standing for the pending points nearest it and their weights), points on clear rays
    cast from each (:func:`~uwcover.algorithm.repair.ray_candidates`), from which a robot
    sees it. A candidate's score is the weight of the scoring points it sees (``see``; else
    holds) within the new robot's range less the margin: one ray per pair within the fleet's
    largest range, cast once a round (at most :data:`PLAN_RAYS`; the candidates scored are
    thinned evenly to fit, and the hubs left unscored stay stepping stones). A candidate is
    used once a round, and one that serves nothing robustly (placement noise would lose its
    view) is dropped."""

    def __init__(self, water, see: bool, clear, lo: np.ndarray, hi: np.ndarray,
                 margin: float, fits=None, legs=None):
        self.fits = fits
        self.legs = legs
        self.water = water.points
        self.water_pairs = water.pairs
        self.trace = water.trace
        self._traces: dict[tuple[int, int], np.ndarray] = {}   # (hub, hub) -> the way between
        self.see = see
        self.lo, self.hi = lo, hi
        self.margin = margin
        self.inset = lo + 1e-3, hi - 1e-3   # TOL.wall_inset: targets on a wall are degenerate
        self._ready = False
        self.left = False          # what is left has been counted
        self.fallback = False      # the plan found nothing: the hosts' rays are tried too
        self.r_scan = 0.0
        self._reach: dict[int, np.ndarray] = {}   # host id -> per candidate: 1 reaches, -1 not, 0 unknown
        self.banned: list[np.ndarray] = []   # targets given up this round (RepairQueue.drop)

    def _build(self, pts: np.ndarray, weight: np.ndarray, r_new: float, hosts: list, clear) -> None:
        from scipy.spatial import cKDTree

        span = min([_reach(h) for h in hosts] + [r_new]) - self.margin
        self.r_scan = max([_reach(h) for h in hosts] + [r_new])
        # Scoring points: the pending points, a spread sample (farthest-point order, from the
        # first point given, which the pipeline puts at the largest hole's centroid).
        spts = pts[_spread(pts, PLAN_POINTS)]
        self.sample_points = spts.copy()
        # Each scoring point stands for the pending points nearest it (their weights summed).
        _, owner = cKDTree(spts).query(pts)
        self.sample_weight = np.bincount(owner, weights=weight, minlength=len(spts))
        dirs = fibonacci_directions(PLAN_RAY_DIRS)
        rays, _ = repair.ray_candidates(spts, dirs, np.array(PLAN_RAY_SHARES) * max(span, 1.0), clear,
                                        self.inset[0], self.inset[1])
        inside = np.all((self.water >= self.lo) & (self.water <= self.hi), axis=1)
        water = self.water[inside]
        renum = np.cumsum(inside) - 1
        pairs = self.water_pairs[inside[self.water_pairs].all(axis=1)] if len(self.water_pairs) else self.water_pairs
        pairs = renum[pairs] if len(pairs) else np.zeros((0, 2), dtype=np.int64)
        cand = np.vstack([water, rays]) if len(rays) else water.copy()
        hubs = len(water)
        tree = cKDTree(spts)
        counts = tree.query_ball_point(cand, self.r_scan, return_length=True) if len(cand) else np.zeros(0)
        total = int(np.sum(counts))
        # Candidates that are scored: all while their rays fit PLAN_RAYS, else an even thinning
        # (in order). The hubs stay in the roadmap either way: unscored, a hub is a stepping
        # stone for relays only.
        scored = np.arange(len(cand))
        if total > PLAN_RAYS:
            scored = np.unique(np.linspace(0, len(cand) - 1, max(1, int(len(cand) * PLAN_RAYS / total))).round().astype(int))
            keep = np.union1d(np.arange(hubs), scored)
            scored = np.searchsorted(keep, scored)
            cand = cand[keep]
        self.cand, self.hubs = cand, hubs
        # The water's own links (from outside), else straight clear segments between hubs.
        self.graph = (repair.Water(cand[:hubs], pairs).graph() if len(pairs)
                      else repair.roadmap(cand[:hubs], span, clear, ROADMAP_NEIGHBOURS))
        near = tree.query_ball_point(cand[scored], self.r_scan) if len(scored) else []
        rows = np.repeat(scored, [len(n) for n in near])
        cols = np.concatenate([np.asarray(n, dtype=np.int64) for n in near]) if len(rows) else np.zeros(0, np.int64)
        d = np.linalg.norm(cand[rows] - spts[cols], axis=1) if len(rows) else np.zeros(0)
        if self.see and len(rows):
            ok = clear(cand[rows], spts[cols])
            rows, cols, d = rows[ok], cols[ok], d[ok]
        self.rows, self.cols, self.dist = rows, cols, d
        self.dead = np.zeros(len(cand), dtype=bool)   # candidates that serve nothing robustly
        # Candidates where a robot's body does not fit (rock or the surface within its radius)
        # are neither targets nor relay stops; as hubs they still join the water's way.
        self.unfit = ~self.fits(cand) if self.fits is not None and len(cand) else np.zeros(len(cand), dtype=bool)
        self.dead |= self.unfit
        self.hop = span
        self._ready = True

    def _scores(self, avail_s: np.ndarray, r: float) -> np.ndarray:
        """Each candidate's score: the weight of the available scoring points it sees (or
        holds) within ``r`` [m]."""
        live = avail_s[self.cols] & (self.dist < r)
        score = np.bincount(self.rows[live], weights=self.sample_weight[self.cols[live]],
                            minlength=len(self.cand))
        score[self.dead] = 0
        return score

    def _reaches(self, h, idx: np.ndarray, clear) -> np.ndarray:
        """Which candidates ``idx (n,)`` robot ``h`` reaches: within its reach (``reach`` - margin,
        localized coordinates) along a clear line (in truth) on which its body fits (``legs``,
        when given). Answers are kept per robot and candidate (placed robots do not move)."""
        c = self.cand[idx]
        out = np.linalg.norm(c - h.est, axis=1) <= _reach(h) - self.margin
        todo = np.flatnonzero(out)
        if not len(todo):
            return out
        known = self._reach.get(int(h.id))
        if known is None:
            known = self._reach[int(h.id)] = np.zeros(len(self.cand), dtype=np.int8)  # 0: not asked
        state = known[idx[todo]]
        ask = np.flatnonzero(state == 0)
        if len(ask):
            ends = h.pos + (c[todo[ask]] - h.est)
            ok = clear(np.broadcast_to(h.pos, (len(ask), 3)), ends)
            if self.legs is not None and ok.any():
                ok[ok] = self.legs(np.broadcast_to(h.pos, (int(ok.sum()), 3)), ends[ok])
            state[ask] = np.where(ok, 1, -1)
            known[idx[todo[ask]]] = state[ask]
        out[todo] = state == 1
        return out

    def _hosts_for(self, idx: np.ndarray, hosts: list, clear) -> np.ndarray:
        """For candidates ``idx (n,)``: the first host (search order) that reaches each
        (:meth:`_reaches`), as an index into ``hosts``, -1 for none."""
        out = np.full(len(idx), -1, dtype=np.int64)
        for k, h in enumerate(hosts):
            todo = np.flatnonzero(out < 0)
            if not len(todo):
                break
            out[todo[self._reaches(h, idx[todo], clear)]] = k
        return out

    def _robust(self, landings: np.ndarray, pts: np.ndarray, avail: np.ndarray, r: float, clear) -> list[np.ndarray]:
        """For each of ``landings (c, 3)`` [m], which available points a robot landing there
        serves even a margin off: from the landing point and from six points ``margin`` away
        along the axes, those a robot can come to rest at (inside the box, on a clear line
        from the landing point: placement noise stops short of rock). The sight lines of all
        the landings go to ``clear`` in two calls (one for the six points, one for the
        points served), not a few a landing: each call has a fixed cost."""
        near = [np.flatnonzero(avail & (np.linalg.norm(pts - p, axis=1) < r - self.margin)) for p in landings]
        if not self.see or not len(landings):
            return near
        steps = np.vstack([np.eye(3), -np.eye(3)]) * self.margin
        ends = np.clip(landings[:, None, :] + steps[None], self.inset[0], self.inset[1])      # (c, 6, 3)
        rest = clear(np.repeat(landings, 6, axis=0), ends.reshape(-1, 3)).reshape(-1, 6)
        eyes = [np.vstack([p, e[ok]]) for p, e, ok in zip(landings, ends, rest)]   # where each may rest
        a = np.vstack([np.repeat(v, len(idx), axis=0) for v, idx in zip(eyes, near)])
        b = np.vstack([np.tile(pts[idx], (len(v), 1)) for v, idx in zip(eyes, near)])
        seen = clear(a, b) if len(a) else np.zeros(0, dtype=bool)
        out, at = [], 0
        for v, idx in zip(eyes, near):
            n = len(v) * len(idx)
            out.append(idx[seen[at:at + n].reshape(len(v), len(idx)).all(axis=0)])
            at += n
        return out

    def serve(self, pts: np.ndarray, avail: np.ndarray, weight: np.ndarray, r_new: float, hosts: list, clear):
        """The candidate a host reaches that serves the most available points robustly (a
        greedy set cover step): ``(host index, offset, a point it serves, the weight it
        serves, the candidate)`` or ``None``. Candidates are tried best score first, among
        those within some host's reach."""
        found = self.reachable(pts, avail, weight, r_new, hosts, clear)
        return None if found is None else self.pick(*found, pts, avail, weight, r_new, hosts, clear)

    def reachable(self, pts: np.ndarray, avail: np.ndarray, weight: np.ndarray, r_new: float, hosts: list,
                  clear) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The candidates that serve some available point and some host reaches: their
        indices ``live``, the first host reaching each ``host`` (into ``hosts``), and every
        candidate's score; or ``None``."""
        if not self._ready:
            self._build(pts, weight, r_new, hosts, clear)
        score = self._scores(self._sample_avail(pts, avail), r_new - self.margin)
        live = np.flatnonzero(score > 0)
        if not len(live):
            return None
        est = np.array([h.est for h in hosts])
        span = np.array([_reach(h) for h in hosts]) - self.margin
        within = np.zeros(len(live), dtype=bool)
        for s0 in range(0, len(live), 4096):
            part = live[s0:s0 + 4096]
            d = np.linalg.norm(self.cand[part][:, None, :] - est[None, :, :], axis=2)
            within[s0:s0 + 4096] = (d <= span[None, :]).any(axis=1)
        live = live[within]
        host = self._hosts_for(live, hosts, clear)
        live, host = live[host >= 0], host[host >= 0]
        return (live, host, score) if len(live) else None

    def pick(self, live: np.ndarray, host: np.ndarray, score: np.ndarray, pts: np.ndarray, avail: np.ndarray,
             weight: np.ndarray, r_new: float, hosts: list, clear):
        """Of the candidates ``live`` (first reaching hosts ``host``, scores ``score``), the one
        serving the most weight robustly: :meth:`serve`'s answer."""
        order = np.lexsort((live, -score[live]))[:PLAN_TRIES]
        best, best_n = None, 0.0
        # Best score first, until a candidate scores no more than the best served so far. The
        # candidates are asked in blocks (growing: the first few often decide), each block's
        # sight lines at once; a block's answers are taken in order, as one at a time.
        start, block = 0, ROBUST_BLOCK
        while start < len(order):
            chunk = order[start:start + block]
            chunk = chunk[score[live[chunk]] > best_n]   # scores fall: the rest cannot win
            if not len(chunk):
                break
            offs = self.cand[live[chunk]] - np.array([hosts[int(k)].est for k in host[chunk]])
            landings = np.array([hosts[int(k)].pos for k in host[chunk]]) + offs
            for j, off, served in zip(chunk, offs, self._robust(landings, pts, avail, r_new, clear)):
                i, k = live[j], int(host[j])
                if score[i] <= best_n:
                    return best
                got = float(weight[served].sum())
                if got > best_n:
                    best, best_n = (k, off, pts[served[0]], got, int(i)), got
                if not len(served):
                    self.dead[i] = True   # what it sees, it sees only from one spot: not a target
            start += block
            block = min(2 * block, 16 * ROBUST_BLOCK)
        return best

    def best_hub_score(self, pts: np.ndarray, avail: np.ndarray, r_new: float) -> float:
        """The best score of a hub (a relay's goal) for the available points."""
        score = self._scores(self._sample_avail(pts, avail), r_new - self.margin)[:self.hubs]
        return float(score.max()) if len(score) else 0.0

    def _sample_avail(self, pts: np.ndarray, avail: np.ndarray) -> np.ndarray:
        """Which scoring points are still pending and available (matched by value: the queue
        drops served points from its list)."""
        keys = {p.tobytes(): k for k, p in enumerate(pts)}
        out = np.zeros(len(self.sample_points), dtype=bool)
        for j, p in enumerate(self.sample_points):
            k = keys.get(p.tobytes())
            out[j] = k is not None and bool(avail[k])
        return out

    def relay(self, pts: np.ndarray, avail: np.ndarray, weight: np.ndarray, r_new: float, hosts: list, clear):
        """A relay, through the water toward the water points (the hubs) that would serve
        points but no host reaches (the goals: the :data:`RELAY_GOALS` best by score). Ways through the water run along the water's
        links between the hubs. For each goal, the target is the hub a host reaches (range
        and a clear line) that lies nearest the goal along the links, if it is nearer than the
        network already is by more than the margin (so relays make progress and end), else
        the farthest point a host reaches on the water's own way past it (:meth:`_onward`); the
        goal worth most per hop to it wins. ``(host index, offset, the point nearest the target,
        the goal's worth per robot it takes (weight / (1 + hops)), the hub)`` or ``None``."""
        if not self._ready:
            self._build(pts, weight, r_new, hosts, clear)
        if not self.hubs:
            return None
        score = self._scores(self._sample_avail(pts, avail), r_new - self.margin)[:self.hubs]
        hubs = np.flatnonzero(score > 0)
        if not len(hubs):
            return None
        hubs = hubs[np.lexsort((hubs, -score[hubs]))][:RELAY_GOALS]
        worth = score[hubs]
        dist, route = repair.water_distances(self.graph, hubs, routes=True)   # (g, hubs) each
        live = np.flatnonzero(np.isfinite(dist).any(axis=0))
        stops = live[~self.unfit[live]]
        reach = [(k, h, stops[self._reaches(h, stops, clear)]) for k, h in enumerate(hosts)]
        fleet = (np.array([h.est for h in hosts]), np.array([h.pos for h in hosts]),
                 np.array([_reach(h) for h in hosts]) - self.margin)
        best, best_value = None, 0.0
        gain = max(self.margin, 1.0)
        for w, row, way in zip(worth, dist, route):
            here, pick = np.inf, None
            for k, h, idx in reach:
                idx = idx[np.isfinite(row[idx])]
                if not len(idx):
                    continue
                here = min(here, float(np.min(row[idx] + np.linalg.norm(self.cand[idx] - h.est, axis=1))))
                j = idx[int(np.lexsort((idx, row[idx]))[0])]
                if pick is None or row[j] < row[pick[0]]:
                    pick = (j, k)
            if pick is None or row[pick[0]] == 0:
                continue   # the goal is in reach already (serving is serve's)
            if row[pick[0]] < here - gain:
                target, left = (pick[0], self.cand[pick[0]]), row[pick[0]]
            else:
                # The network stands at the last hub it reaches: the next ones round a bend
                # no straight segment between hubs follows. Go on along the water itself.
                onward = self._onward(pick[0], row, way, fleet, clear)
                if onward is None or not onward[2] < here - gain:
                    continue
                pick, target, left = (pick[0], onward[0]), (-1, onward[1]), onward[2]
            value = w / (1.0 + np.ceil(left / max(self.hop, 1.0)))
            if value > best_value:
                best, best_value = (target, pick[1]), value
        if best is None:
            return None
        (i, point), k = best
        off = point - hosts[k].est
        near = np.flatnonzero(avail)[int(np.argmin(np.linalg.norm(pts[avail] - point, axis=1)))]
        return k, off, pts[near], float(best_value), int(i)

    def _way(self, a: int, b: int) -> np.ndarray:
        """The water's way from hub ``a`` to hub ``b`` (``Water.trace``), traced once a round:
        the goals of one relay share most of their ways."""
        if (a, b) not in self._traces:
            self._traces[(a, b)] = self.trace(self.cand[a], self.cand[b])
        return self._traces[(a, b)]

    def _onward(self, j: int, row: np.ndarray, way: np.ndarray, fleet, clear):
        """Past hub ``j``, the farthest point along the water's way toward a goal (``row``:
        each hub's distance to it [m], ``way``: each hub's next hub on the way there) that a
        host reaches (range and a clear line, as :meth:`_reaches`): the way between the
        next :data:`ONWARD_HUBS` hubs traced through the water (``Water.trace``). ``fleet``:
        the hosts' ``(est, pos, span)`` arrays. Returns ``(host index, point (3,), its
        distance to the goal [m])`` or ``None``."""
        if self.trace is None:
            return None
        chain = [j]
        while len(chain) <= ONWARD_HUBS and way[chain[-1]] >= 0:
            chain.append(int(way[chain[-1]]))
        steps = [self._way(a, b) for a, b in zip(chain, chain[1:])]
        steps = [p for p in steps if len(p)]
        if len(steps) < len(chain) - 1 or not steps:
            return None
        points = np.vstack(steps)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        left = row[chain[-1]] + (arc[-1] - arc)      # to the goal, past the last hub traced
        est, pos, span = fleet
        # Only past the farthest point a robot already stands at (within a metre): a robot
        # sent to where one is would be progress for no one.
        from scipy.spatial import cKDTree

        d, _ = cKDTree(est).query(points)
        stood = np.flatnonzero(d < 1.0)
        beyond = arc > (arc[stood.max()] + 1.0 if len(stood) else -1.0)
        fits = self.fits(points) if self.fits is not None else np.ones(len(points), dtype=bool)
        if self.banned:
            d, _ = cKDTree(np.array(self.banned)).query(points)
            fits &= d >= 1.0
        for n in np.flatnonzero(beyond & fits)[np.argsort(left[beyond & fits], kind="stable")]:
            near = np.flatnonzero(np.linalg.norm(points[n] - est, axis=1) <= span)
            if len(near):
                ok = clear(pos[near], pos[near] + (points[n] - est[near]))
                if ok.any():
                    return int(near[np.flatnonzero(ok)[0]]), points[n], float(left[n])
        return None


def _reach(host) -> float:
    """How far ``host`` sends a robot [m]: the engine's robots carry ``reach``, min(r_d, r_c);
    a host given with ``r_dc`` alone (the paper's one range) reaches r_dc."""
    return float(getattr(host, "reach", host.r_dc))


def _spread(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of up to ``n`` of ``points (k, 3)``, farthest-point order from the first."""
    k = len(points)
    if k <= n:
        return np.arange(k)
    picked = [0]
    far = np.linalg.norm(points - points[0], axis=1)
    while len(picked) < n:
        j = int(np.argmax(far))
        picked.append(j)
        far = np.minimum(far, np.linalg.norm(points - points[j], axis=1))
    return np.array(picked)
