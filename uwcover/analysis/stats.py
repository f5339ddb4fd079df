"""Section 4's figures for a scene as it is (obstacles and supply kept), over several seeds:
robots that moved and mission time, with how each run ended."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from uwcover.analysis.progress import Progress
from uwcover.scene import Scene
from uwcover.sim.engine import run


@dataclass(frozen=True)
class SeedStats:
    """One scene run over several seeds, as the paper reports Section 4: robots that moved and
    mission time [s], with how the runs ended."""

    policy: str
    seeds: tuple[int, ...]
    dropped: tuple[int, ...]
    moved: tuple[int, ...]
    mission_times: tuple[float, ...]
    statuses: tuple[str, ...]

    def row(self) -> str:
        def mmm(v) -> str:
            v = np.asarray(v, dtype=float)
            return f"{np.median(v):>7.1f} {v.min():>6.0f} {v.max():>6.0f}"

        ended = ", ".join(f"{s} {self.statuses.count(s)}" for s in sorted(set(self.statuses)))
        return f"{self.policy:<15} {len(self.seeds):>5} {mmm(self.moved)}   {mmm(self.mission_times)}   {ended}"


STATS_HEADER = (f"{'policy':<15} {'seeds':>5} {'moved: median':>14} {'min':>6} {'max':>6}   "
                f"{'mission_s: median':>17} {'min':>6} {'max':>6}   runs ended")


def seed_stats(scene: Scene, seeds: int = 20, policy: str | None = None,
               progress: Progress | None = None) -> SeedStats:
    """Run ``scene`` as it is (obstacles and supply kept) over ``seeds`` seeds."""
    if policy is not None:
        scene = dataclasses.replace(scene, policy=dataclasses.replace(scene.policy, frontier=policy))
    used, dropped, moved, times, statuses = [], [], [], [], []
    for k in range(seeds):
        dep = run(dataclasses.replace(scene, seed=scene.seed + k))
        used.append(scene.seed + k)
        dropped.append(sum(s.dropped for s in dep.ships))
        moved.append(sum(1 for r in dep.robots if r.host is not None))
        times.append(float(dep.mission_time_s or 0.0))
        statuses.append(dep.status)
        if progress:
            progress(k + 1, seeds)
    return SeedStats(scene.policy.frontier, tuple(used), tuple(dropped), tuple(moved), tuple(times),
                     tuple(statuses))
