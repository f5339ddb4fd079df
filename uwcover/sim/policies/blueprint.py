"""``blueprint``, beyond the paper: each robot goes to its site in a plan made before the first
drop (:mod:`uwcover.algorithm.blueprint`); where the plan cannot serve, ``volume_greedy``
decides. Its targets lie anywhere within the host's reach, not on a frontierPoint: a
departure from Algorithm 1's line 10 (docs/fidelity.md)."""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from uwcover.algorithm.blueprint import Blueprint as Plan
from uwcover.algorithm.blueprint import blueprint
from uwcover.scene import Scene
from uwcover.sim.policies.base import Choice
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.policies.volume_greedy import VolumeGreedy
from uwcover.sim.state import Ship
from uwcover.tol import TOL, nearest


class Blueprint:
    """The ship's next robot goes to its site in the plan, hosted by the first robot the
    directed search from n_1^s reaches that has the site within its reach (min(r_d, r_c) - margin, in
    localized coordinates), sees it along a clear sonar ray, and the site still has water
    the network does not cover within the new robot's range. ``volume_greedy`` decides when
    the plan has no site for this robot or none of that holds: an obstacle the plan knew
    nothing of, or a site the network already covers."""

    planned: ClassVar[bool] = True

    def __init__(self, scene: Scene, plan: Plan | None):
        self.plan = plan
        self.fallback = VolumeGreedy(scene)

    def choose(self, view: NetworkView, ship: Ship, r_new: float) -> Choice | None:
        return self.site(view, ship, r_new) or self.fallback.choose(view, ship, r_new)

    def site(self, view: NetworkView, ship: Ship, r_new: float) -> Choice | None:
        """The plan's answer alone, or ``None``."""
        if self.plan is None:
            return None
        site = self.plan.site_of(ship.idx, ship.dropped)
        if site is None:
            return None
        inset = TOL.wall_inset + view.margin
        site = np.clip(site, view.lo + inset, view.hi - inset)
        _, centres, radii = view.claims
        if view.coverage.uncovered_in_balls(site[None], r_new - view.margin, view.samples,
                                            centres, radii)[0] == 0:
            return None
        for node, _, path in view.graph.iter_search(ship.root):
            m = view.robots[node]
            offset = site - m.est
            if np.linalg.norm(offset) > m.reach - view.margin:
                continue
            if not view.line_of_sight(m.pos[None], (m.pos + offset)[None])[0]:
                continue
            # The frontierPoint it answers (for Replaced): the nearest open one, in truth.
            hosts = [view.robots[n] for n in sorted(view.graph.marked)]
            points = [(h, view.open_frontier(h)[1]) for h in hosts]
            points = [(h, p) for h, p in points if len(p)]
            if not points:
                return None
            fps = np.vstack([p + (h.pos - h.est) for h, p in points])
            fp = fps[nearest(np.linalg.norm(fps - (m.pos + offset), axis=1))]
            return Choice(m.id, path, offset, fp)
        return None


_PLANS: dict[tuple, Plan | None] = {}


def blueprint_of(scene: Scene) -> Plan | None:
    """The ``blueprint`` policy's plan for ``scene``: a function of the box, the ships'
    positions, their robots' ranges in drop order and the margin alone (not of the seed or
    the obstacles), so it is made once per process for every seed of a study."""
    radii = [[spec.r_dc for spec in ship.robots] for ship in scene.ships]
    key = (tuple(scene.workspace.min), tuple(scene.workspace.max),
           tuple(tuple(ship.position) for ship in scene.ships), tuple(map(tuple, radii)),
           float(scene.policy.margin))
    if key not in _PLANS:
        _PLANS[key] = blueprint(scene.workspace.min, scene.workspace.max,
                                [ship.position for ship in scene.ships], radii, scene.policy.margin)
    return _PLANS[key]
