"""Typed records of what happens in a run, in simulated time ``t`` [s].

The engine emits them in order to one callback; the recorder, the plots and the tests consume
them. Arrays are ``float`` numpy arrays owned by the event (never mutated after emission).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np


@dataclass(frozen=True)
class Planned:
    """The ``blueprint`` policy's plan, before the first drop: robot ``index[k]`` of ship
    ``ship[k]`` (0 its first) is meant for ``sites[k]``."""

    t: float
    sites: np.ndarray           # (n, 3) [m]
    ship: np.ndarray            # (n,) int
    index: np.ndarray           # (n,) int


@dataclass(frozen=True)
class Dropped:
    """A ship dropped robot ``robot`` (global id) at ``position`` (the ship, z = 0)."""

    t: float
    robot: int
    ship: int
    index: int                  # 1-based drop order within the ship
    r_dc: float                 # [m]
    speed: float                # [m/s]
    position: np.ndarray        # (3,) [m]


@dataclass(frozen=True)
class TargetChosen:
    """``robot`` takes frontierPoint ``target`` of ``host``; it will travel ``waypoints``
    (drop point, the BFS robots' positions, then the target)."""

    t: float
    robot: int
    host: int
    target: np.ndarray          # (3,) [m]
    waypoints: np.ndarray       # (k, 3) [m]


@dataclass(frozen=True)
class Step:
    """``robot`` is at ``position`` after one dt step of eqs. 10-13."""

    t: float
    robot: int
    position: np.ndarray        # (3,) [m]


@dataclass(frozen=True)
class Arrived:
    """``robot`` reached its target (true ``position`` after placement noise) and was
    localized at ``estimate``. Figures are the network's totals after this arrival."""

    t: float
    robot: int
    position: np.ndarray        # (3,) true [m]
    estimate: np.ndarray        # (3,) localized [m]
    hops: int                   # directed hops from its ship's first robot
    pings: int                  # pings so far, all purposes
    placed: int                 # robots placed so far
    # The lattice coverage estimate (uwcover.algorithm.coverage) of the workspace box around
    # the localized positions; obstacles are unknown to the robots, so not subtracted.
    coverage_estimate: float


@dataclass(frozen=True)
class FrontierChanged:
    """The open frontierPoints of ``robot`` are now ``points`` (possibly none)."""

    t: float
    robot: int
    points: np.ndarray          # (k, 3) [m]


@dataclass(frozen=True)
class EdgeAdded:
    """Directed traversable edge ``src -> dst`` of weight ``weight`` [m] (USBL range)."""

    t: float
    src: int
    dst: int
    weight: float


@dataclass(frozen=True)
class GraphsMerged:
    """The traversable graphs of ``ships`` became one."""

    t: float
    ships: tuple[int, ...]


@dataclass(frozen=True)
class Broken:
    """``robot`` stopped working; its edges are gone."""

    t: float
    robot: int


@dataclass(frozen=True)
class Replaced:
    """``robot`` arrived to close the hole left by broken robot ``broken``."""

    t: float
    broken: int
    robot: int


@dataclass(frozen=True)
class Finished:
    """The run ended with ``status`` (``complete``, ``out_of_robots``, ``stalled``,
    ``time_limit``) and ``frontier_left`` open frontierPoints."""

    t: float
    status: str
    frontier_left: int
    extra: dict = field(default_factory=dict)


Event = Union[Planned, Dropped, TargetChosen, Step, Arrived, FrontierChanged, EdgeAdded, GraphsMerged,
              Broken, Replaced, Finished]
