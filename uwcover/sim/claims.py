"""Claims: the spheres of robots on their way, which reserve the frontierPoints inside them.

A target claimed by a moving robot is not handed out again: frontierPoints inside the claimed
sphere ``(target_est, r_dc)`` stay reserved until the robot arrives, when its own sphere
deletes them for good.

The engine keeps them in a :class:`ClaimIndex` (one claim per moving robot, about one per
ship): every host a search looks at asks which claims are near it, and scanning every claim
for every host made each decision cost a number of ships, a run robots times ships. The index
keeps the claims' centres in a hash grid (:mod:`uwcover.algorithm.spatial`) and answers from
the cells around the host; the exact test is the one the scan applied, on fewer claims.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator

import numpy as np

from uwcover.algorithm.spatial import GRID_CELLS_PER_RANGE, HashGrid

#: A claim: the centre ``(3,)`` [m] (its target as the network knows it) and its radius [m].
Claim = tuple[np.ndarray, float]


def _near_mask(centres: np.ndarray, radii: np.ndarray, center: np.ndarray, r_dc: float) -> np.ndarray:
    """Which claims ``centres: (c, 3)`` [m], ``radii: (c,)`` [m] may hold a point of the
    Boundary^dc of radius ``r_dc`` [m] around ``center: (3,)``: ``(c,) bool``. Row by row the
    same arithmetic whatever ``c``, so a subset gets the bits the whole set gets."""
    d = centres - center
    return np.sqrt(np.einsum("ij,ij->i", d, d)) < radii + r_dc + 1e-6 * (1.0 + r_dc)


class ClaimIndex:
    """The claims ``(target_est, r)`` of moving robots by key, in the order they were made.

    Keys are robot ids (``>= 0``) for robots on their way, in a :class:`HashGrid` of cell
    ``cell`` [m] (the largest radius is a good choice) over ``capacity`` ids; negative keys are
    targets held for a refusal (:meth:`holding`, :mod:`uwcover.sim.trips`), a few at a time,
    kept aside and always looked at. Dict-like for the engine; :meth:`view` is what the
    policies read."""

    def __init__(self, cell: float, capacity: int = 0):
        self._claims: dict[int, Claim] = {}
        self._order: dict[int, int] = {}   # key -> when it was claimed, for "in order"
        self._made = 0
        self._grid = HashGrid(GRID_CELLS_PER_RANGE * cell, capacity)
        self._held: set[int] = set()       # the negative keys
        self._arrays: tuple[list, np.ndarray, np.ndarray] | None = None  # cache, None: stale

    def __setitem__(self, key: int, claim: Claim) -> None:
        if key in self._claims:
            del self[key]
        centre, r = claim
        self._claims[key] = claim
        self._order[key] = self._made
        self._made += 1
        if key >= 0:
            self._grid.insert(key, np.asarray(centre, dtype=float), float(r))
        else:
            self._held.add(key)
        self._arrays = None

    def __delitem__(self, key: int) -> None:
        del self._claims[key]
        del self._order[key]
        if key >= 0:
            self._grid.remove(key)
        else:
            self._held.discard(key)
        self._arrays = None

    def pop(self, key: int) -> Claim:
        claim = self._claims[key]
        del self[key]
        return claim

    def __contains__(self, key: int) -> bool:
        return key in self._claims

    def __len__(self) -> int:
        return len(self._claims)

    def __iter__(self) -> Iterator[int]:
        return iter(self._claims)

    def values(self) -> list[Claim]:
        """Every claim, in order."""
        return list(self._claims.values())

    def holds_refusal(self) -> bool:
        """Whether a target is held for a refusal (a negative key)."""
        return bool(self._held)

    @contextmanager
    def holding(self) -> Iterator[Callable[[Claim], None]]:
        """For one decision: ``hold(claim)`` holds a refused target as claimed, as if a robot
        were on its way there (a negative key), until the block is left."""
        held: list[int] = []

        def hold(claim: Claim) -> None:
            key = -1 - len(held)
            self[key] = claim
            held.append(key)
        try:
            yield hold
        finally:
            for key in held:
                del self[key]

    def arrays(self) -> tuple[list, np.ndarray, np.ndarray]:
        """The claims in order with their centres ``(c, 3)`` [m] and radii ``(c,)`` [m]
        (built on first use after a change: only the volume policies read them)."""
        if self._arrays is None:
            values = self.values()
            self._arrays = (values, np.array([t for t, _ in values], dtype=float).reshape(-1, 3),
                            np.array([r for _, r in values], dtype=float))
        return self._arrays

    def near(self, center: np.ndarray, r_dc: float) -> list[Claim]:
        """The claims, in order, whose sphere may hold a point of the Boundary^dc of radius
        ``r_dc`` [m] around ``center: (3,)``: :func:`_near_mask` over every claim, asked of
        the claims the grid finds within reach (a superset: its slack of 1e-6 m on top of the
        test's) and the held ones."""
        reach = r_dc + 1e-6 * (1.0 + r_dc)
        keys = self._grid.near(center, reach)
        if self._held:
            keys = keys + sorted(self._held)
        if not keys:
            return []
        claims = [self._claims[k] for k in keys]
        centres = np.array([c for c, _ in claims], dtype=float).reshape(-1, 3)
        radii = np.array([r for _, r in claims], dtype=float)
        hit = np.flatnonzero(_near_mask(centres, radii, np.asarray(center, dtype=float), r_dc))
        hit = sorted(hit.tolist(), key=lambda j: self._order[keys[j]])
        return [claims[j] for j in hit]

    def view(self) -> Claims:
        """What a policy reads of the claims now (:class:`Claims`)."""
        return Claims(self)


class Claims:
    """The claims of moving robots as a policy reads them: unpacks (and indexes) as
    ``(claims in order, centres (c, 3) [m], radii (c,) [m])``; :func:`claims_near` asks the
    index behind it."""

    def __init__(self, index: ClaimIndex):
        self.index = index

    def __iter__(self) -> Iterator:
        return iter(self.index.arrays())

    def __getitem__(self, i: int):
        return self.index.arrays()[i]

    def __len__(self) -> int:
        return 3


def claim_arrays(claims: dict[int, Claim]) -> Claims:
    """The claims ``(target_est, r)`` of moving robots, by key in order, as a policy reads
    them (:class:`Claims`; tests build their views with it)."""
    radii = [r for _, r in claims.values()]
    index = ClaimIndex(max(radii + [1.0]), max([k + 1 for k in claims if k >= 0] + [0]))
    for key, claim in claims.items():
        index[key] = claim
    return index.view()


def claims_near(claims: Claims, center: np.ndarray, r_dc: float) -> list:
    """The claims whose sphere may hold a point of the Boundary^dc of radius ``r_dc`` [m]
    around ``center``; the others keep every such point (the caller's test, skipped)."""
    return claims.index.near(center, r_dc)


def unclaimed(points: np.ndarray, near: list) -> np.ndarray:
    """Which of ``points: (k, 3)`` [m] lie in none of the claimed spheres ``near`` (from
    :func:`claims_near`): ``(k,) bool``."""
    keep = np.ones(len(points), dtype=bool)
    for target_est, r in near:
        keep &= np.einsum("ij,ij->i", points - target_est, points - target_est) >= r * r
    return keep
