"""Section 4.1: estimate how many robots a workspace needs when its obstacles are unknown.

Run Algorithm 1 on the scene with every obstacle removed and a supply no ship can exhaust
(:func:`open_scene`), over several seeds; the count is the robots dropped until no
frontierPoint is left. The runs are a sweep (:func:`uwcover.sweep.studies.estimate`); this
module turns their rows into the figures.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from uwcover.scene import RobotSpec, Scene

SUPPLY_PER_SHIP = 400  # far above any count seen on the paper's workspace (27 to 40)

#: The paper's own figure, by the name of the scene it belongs to: Section 4.1 estimates 32
#: robots for its obstacle-free [0, 200]^3 workspace with two ships (Figure 4), which is the
#: bundled ``paper-open`` scene. No other scene gets a paper figure.
PAPER_ROBOTS = {"paper-open": 32}


@dataclass(frozen=True)
class Estimate:
    """Robots dropped per seed, with the seeds used and the policy."""

    policy: str
    seeds: tuple[int, ...]
    counts: tuple[int, ...]
    mission_times: tuple[float, ...]   # [s]
    exhausted: int                     # runs that ran out of supply (counts are lower bounds)
    thickness: tuple[float, ...] = ()  # covering thickness of each run (uwcover.analysis.thickness)

    @property
    def median(self) -> float:
        return float(np.median(self.counts))

    @property
    def median_thickness(self) -> float | None:
        """Median covering thickness of the runs; ``None`` when the rows lack it."""
        return float(np.median(self.thickness)) if self.thickness else None

    def row(self) -> str:
        c = np.array(self.counts)
        t = self.median_thickness
        return (f"{self.policy:<15} {len(c):>5} {self.median:>7.1f} {c.min():>4} {c.max():>4} "
                f"{float(np.median(self.mission_times)):>10.0f} "
                f"{'-' if t is None else f'{t:.2f}':>9}")


def manifest_period(robots: tuple[RobotSpec, ...]) -> int:
    """Shortest p with robots[i] == robots[i % p] for all i (3 for the paper's rule)."""
    for p in range(1, len(robots) + 1):
        if all(robots[i] == robots[i % p] for i in range(len(robots))):
            return p
    return len(robots)


def open_scene(scene: Scene, supply: int = SUPPLY_PER_SHIP) -> Scene:
    """``scene`` without obstacles, each ship carrying ``supply`` robots that continue its
    manifest's cycle."""
    ships = []
    for ship in scene.ships:
        p = manifest_period(ship.robots)
        ships.append(dataclasses.replace(ship, robots=tuple(ship.robots[i % p] for i in range(supply))))
    return dataclasses.replace(scene, obstacles=(), ships=tuple(ships), faults=dataclasses.replace(
        scene.faults, break_count=0, break_ids=()))


def estimate_from_rows(rows: list[dict], policy: str) -> Estimate:
    """The estimate from sweep rows (:mod:`uwcover.sweep`) of one policy, in seed order:
    ``robots_dropped``, ``mission_time_s``, ``exhausted`` and ``covering_thickness`` of each
    (rows of results files written before it have none: then no thickness)."""
    rows = sorted(rows, key=lambda r: r["seed"])
    thick = tuple(r.get("covering_thickness") for r in rows)
    return Estimate(policy, tuple(r["seed"] for r in rows), tuple(r["robots_dropped"] for r in rows),
                    tuple(float(r["mission_time_s"] or 0.0) for r in rows),
                    sum(bool(r["exhausted"]) for r in rows),
                    tuple(float(t) for t in thick) if all(t is not None for t in thick) else ())


HEADER = (f"{'policy':<15} {'seeds':>5} {'median':>7} {'min':>4} {'max':>4} {'mission_s':>10} "
          f"{'thickness':>9}")
