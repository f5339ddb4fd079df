"""The simulation clock: a priority queue of what happens next, in simulated time [s].

Events at equal times run in a fixed order of kinds (steps, then arrivals, then breaks, then
ships deciding), so that a ship ready at the instant a robot arrives sees the new frontier;
within a kind, in the order they were scheduled. Same pushes, same order: runs are
deterministic.
"""
from __future__ import annotations

import heapq
import itertools

STEP, ARRIVE, BREAK, READY = 0, 1, 2, 3


class Schedule:
    """A min-heap of ``(t, kind, who)``; ``who`` is an int the engine interprets."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, int, int]] = []
        self._seq = itertools.count()

    def push(self, t: float, kind: int, who: int) -> None:
        heapq.heappush(self._heap, (t, kind, next(self._seq), who))

    def reserve(self) -> int:
        """The place in line the next push would get, taken now (see :meth:`push_at`)."""
        return next(self._seq)

    def push_at(self, t: float, kind: int, place: int, who: int) -> None:
        """Push with a place in line taken earlier by :meth:`reserve`."""
        heapq.heappush(self._heap, (t, kind, place, who))

    def pop(self) -> tuple[float, int, int]:
        t, kind, _, who = heapq.heappop(self._heap)
        return t, kind, who

    def next_time(self) -> float | None:
        """When the next event happens [s], or ``None`` when nothing is scheduled."""
        return self._heap[0][0] if self._heap else None

    def clear(self) -> None:
        self._heap.clear()

    def __len__(self) -> int:
        return len(self._heap)
