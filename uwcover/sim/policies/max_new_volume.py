"""``max_new_volume``: the host's open target whose new robot's sphere adds the most volume
the placed robots (by localized position) and the walls do not already hold
(:func:`~uwcover.algorithm.frontier.new_volume_score`)."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.frontier import new_volume_score
from uwcover.sim.policies.base import HostFrontier
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.state import Robot, Ship


class MaxNewVolume(HostFrontier):
    def pick(self, view: NetworkView, ship: Ship, r_new: float, m: Robot, targets: np.ndarray) -> int:
        near = [r for r in view.placed_near(m.est, m.r_d + r_new, estimate=True) if
                np.linalg.norm(r.est - m.est) < m.r_d + r_new + r.r_d]
        scores = new_volume_score(targets, r_new, np.array([r.est for r in near]).reshape(-1, 3),
                                  np.array([r.r_d for r in near]), view.lo, view.hi, view.samples)
        return int(np.argmax(scores))
