"""``shadow_greedy``, beyond the paper: ``volume_greedy`` scored by the water a candidate would
newly *see*, not the water its sphere would newly hold: sight lines are marched through the
rock the network's sonar echoes have met so far (:mod:`~uwcover.sim.policies.sight`), so the
shadows behind known rock get robots while the fleet deploys, not from the repair
afterwards (docs/shadows.md)."""
from __future__ import annotations

from typing import Callable, ClassVar

import numpy as np

from uwcover.algorithm.frontier import frontier_held, interior_targets
from uwcover.scene import Scene
from uwcover.sim.policies.base import Choice
from uwcover.sim.policies.sight import SensedWater
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.policies.volume_greedy import GAIN_CORE, TAIL_SHARE, VolumeGreedy, answer
from uwcover.sim.state import Robot, Ship
from uwcover.tol import TOL, score_key

#: A score of candidates: ``score(targets (k, 3) [m], sight) -> (k,) float``.
Score = Callable[[np.ndarray, bool], np.ndarray]
#: Candidates whose sight lines are marched at once: the rest wait until their bound (the
#: unseen water in reach, sight ignored) could still beat the best marched so far.
BATCH = 24
#: A sight line may cross this much water nobody has seen [m] before the cell it counts:
#: farther on, rock the sonar has not met may stand in the way (or the cell is inside it).
BAND = 6.0
#: A target that holds no open frontierPoint must newly see this share of its ball.
SHADOW_SHARE = 0.05


class ShadowGreedy(VolumeGreedy):
    """``volume_greedy``'s candidates (targets along reachable hosts' clear sonar rays, and
    the paper's own, each holding an open frontierPoint) and its rule, with one change: a
    candidate gains the lattice cells within ``GAIN_CORE`` of the new robot's range that no
    placed robot sees, that are not known rock, and that the candidate sees along a line
    clear of the rock sensed so far (hardness-weighted as in ``volume_greedy``); its tail
    share counts the same over the whole ball. In open water it chooses as ``volume_greedy``
    does (seen is then covered). In the tail, before the last frontierPoints close, a target
    along any reachable robot's clear rays that newly sees :data:`SHADOW_SHARE` of its ball
    goes first, frontierPoint held or not (:meth:`shadow`); the run still ends only when no
    frontierPoint is left. Knowledge stays sensed: the rock is what the echoes met, and
    robots see what their own echoes say they see."""

    planned: ClassVar[bool] = False
    #: The engine keeps every placed robot's sonar ranges for this policy (``view.echoes``).
    echoes: ClassVar[bool] = True

    def __init__(self, scene: Scene):
        super().__init__(scene)
        self.sensed: SensedWater | None = None

    def take_in(self, view: NetworkView) -> SensedWater:
        """The sensed grids, with every placed robot's echoes in (all again when a robot that
        was in broke or left)."""
        if self.sensed is None:
            self.sensed = SensedWater(view.coverage.axes, view.coverage.spacing)
        sensed = self.sensed
        placed = {rid for rid in view.echoes if view.robots[rid].status == "placed"}
        if not sensed.members <= placed:
            sensed.clear()
        for rid in sorted(placed - sensed.members):
            r = view.robots[rid]
            sensed.add(rid, r.est, r.dirs, view.echoes[rid], r.r_d)
        return sensed

    def unseen(self, view: NetworkView, targets: np.ndarray, radius: float, *, sight: bool,
               weights: np.ndarray | None = None) -> np.ndarray:
        """For a ball of ``radius`` [m] at each of ``targets: (k, 3)`` [m]: its sample points
        (``view.samples``) on cells in the box that no placed robot sees, that are not known
        rock and that no robot on its way will hold (its claimed sphere); with ``sight``,
        only those seen from the target along a line clear of the sensed rock. Weighted by
        ``weights`` (per cell), else counted. -> ``(k,) float``."""
        sensed = self.sensed
        assert sensed is not None
        pts = targets[:, None, :] + radius * view.samples[None, :, :]  # (k, m, 3)
        idx, ok = sensed.cells(pts)
        ix, iy, iz = idx[..., 0], idx[..., 1], idx[..., 2]
        ok &= ~sensed.seen[ix, iy, iz] & ~sensed.solid[ix, iy, iz]
        _, centres, radii = view.claims
        for c, r in zip(centres, radii):
            d = pts - c
            ok &= np.einsum("kmi,kmi->km", d, d) > r * r
        if sight and ok.any():
            k, j = np.nonzero(ok)
            ok[k, j] = sensed.visible(targets[k], pts[k, j], band=BAND)
        w = ok if weights is None else ok * weights[ix, iy, iz]
        return np.asarray(w.sum(axis=1), dtype=float)

    def best_seen(self, targets: np.ndarray, score: Score) -> np.ndarray:
        """``score(targets, sight)`` (a sum of :meth:`unseen`) with ``sight`` for the
        candidates that may be the best, in batches of :data:`BATCH` from the highest bound
        (``sight`` off: sight lines ignored) down, until no bound left beats the best found (a
        bound equal to it is marched too: ties are decided on the real figures).
        -> ``(k,) float``, NaN where not marched (it cannot win)."""
        bound = score_key(score(targets, False))
        exact = np.full(len(targets), np.nan)
        order = np.argsort(-bound, kind="stable")
        for start in range(0, len(order), BATCH):
            if start and np.nanmax(exact) > bound[order[start]]:
                break
            batch = order[start:start + BATCH]
            exact[batch] = score_key(score(targets[batch], True))
        return exact

    def gain(self, view: NetworkView, r_new: float) -> Score:
        """The main rule's score of candidates: the unseen water they would see within
        ``GAIN_CORE`` of the range, hardness-weighted as in ``volume_greedy``."""
        weights = self.hardness(view)
        return lambda targets, sight: self.unseen(view, targets, r_new * GAIN_CORE, sight=sight, weights=weights)

    def choose(self, view: NetworkView, ship: Ship, r_new: float) -> Choice | None:
        self.take_in(view)
        hosts = self.hosts(view, ship)
        if not hosts:
            return None
        points = np.vstack([view.open_frontier(m)[1] for m, _, _ in hosts])
        rows, held, owner = [], [], []
        for j, (m, _, ks) in enumerate(hosts):
            targets = self.targets(view, m, ks)
            h = frontier_held(targets, r_new - view.margin, points)
            rows.append(targets[h > 0])
            held.append(h[h > 0])
            owner.append(np.full(int((h > 0).sum()), j))
        targets, held_n, host_of = np.vstack(rows), np.concatenate(held), np.concatenate(owner)
        if not len(targets):
            return None
        # The tail: no candidate would newly see TAIL_SHARE of its ball.
        share = self.best_seen(targets, lambda t, sight: self.unseen(view, t, r_new, sight=sight))
        if np.nanmax(share) >= TAIL_SHARE * len(view.samples):
            gain = self.best_seen(targets, self.gain(view, r_new))
            g = np.where(np.isnan(gain), -np.inf, gain)
            k = int(np.lexsort((np.arange(len(targets)), -held_n, -g))[0])
            m, path, _ = hosts[int(host_of[k])]
            return answer(m, path, targets[k], points)
        shadow = self.shadow(view, ship, r_new, points)
        if shadow is not None:
            return shadow
        # Slivers the lattice does not see: the most open frontierPoints held, then the
        # most gain, then the nearest host in search order.
        gain = score_key(self.unseen(view, targets, r_new * GAIN_CORE, sight=True, weights=self.hardness(view)))
        k = int(np.lexsort((np.arange(len(targets)), -gain, -held_n))[0])
        m, path, _ = hosts[int(host_of[k])]
        return answer(m, path, targets[k], points)

    def shadow(self, view: NetworkView, ship: Ship, r_new: float, points: np.ndarray) -> Choice | None:
        """Before the last frontierPoints close: the target, along any reachable robot's clear
        rays, that newly sees the most water (over the whole ball, at least
        :data:`SHADOW_SHARE` of it), frontierPoint held or not; ``None`` when none does."""
        rows: list[np.ndarray] = []
        owner: list[np.ndarray] = []
        paths: list[tuple[Robot, list[int]]] = []
        for node, _, path in view.graph.iter_search(ship.root):
            m = view.robots[node]
            if m.status != "placed" or m.dirs is None:
                continue
            inset = TOL.wall_inset + view.margin
            inner = interior_targets(m.est, m.reach - view.margin, m.dirs, m.free)
            inner = inner[np.all((inner >= view.lo + inset) & (inner <= view.hi - inset), axis=1)]
            rows.append(inner)
            owner.append(np.full(len(inner), len(paths)))
            paths.append((m, path))
        if not rows:
            return None
        targets, host_of = np.vstack(rows), np.concatenate(owner)
        if not len(targets):
            return None
        see = self.best_seen(targets, lambda t, sight: self.unseen(view, t, r_new, sight=sight))
        s = np.where(np.isnan(see), -np.inf, see)
        k = int(np.lexsort((np.arange(len(targets)), -s))[0])
        if s[k] < SHADOW_SHARE * len(view.samples):
            return None
        m, path = paths[int(host_of[k])]
        return answer(m, path, targets[k], points)
