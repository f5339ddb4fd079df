"""Section 4's figures for a scene as it is (obstacles and supply kept), over several seeds:
robots that moved and mission time, with how each run ended. The runs are a sweep
(:func:`uwcover.sweep.studies.seed_stats`); this module turns their rows into the figures."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def stats_from_rows(rows: list[dict], policy: str) -> SeedStats:
    """The figures from sweep rows (:mod:`uwcover.sweep`) of one policy, in seed order."""
    rows = sorted(rows, key=lambda r: r["seed"])
    return SeedStats(policy, tuple(r["seed"] for r in rows), tuple(r["robots_dropped"] for r in rows),
                     tuple(r["robots_moved"] for r in rows),
                     tuple(float(r["mission_time_s"] or 0.0) for r in rows),
                     tuple(r["status"] for r in rows))
