"""The simulation clock: a priority queue of what happens next, in simulated time [s].

Events at equal times run in a fixed order of kinds (steps, then arrivals, then breaks, then
ships deciding), so that a ship ready at the instant a robot arrives sees the new frontier;
within a kind, in the order they were scheduled. Same pushes, same order: runs are
deterministic.

Robots' steps are many (one a second of travel for every robot under way) and alike, so they
go into batches (:meth:`Schedule.push_batched`): all the events of one kind due at one instant
are one entry of the heap, a list in the order they were pushed. Events of one time and kind
run one after another in the order they were scheduled anyway, and a step only schedules
what comes later, so a batch runs as they would have, at one heap operation per instant
instead of one per step.
"""
from __future__ import annotations

import heapq
import itertools

STEP, ARRIVE, BREAK, READY = 0, 1, 2, 3
#: The ``who`` of a batch's heap entry (:meth:`Schedule.push_batched`); never a real one.
BATCH = -1


class Schedule:
    """A min-heap of ``(t, kind, who)``; ``who`` is an int the engine interprets."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, int, int]] = []
        self._seq = itertools.count()
        self._batches: dict[tuple[float, int], list] = {}  # (t, kind) -> whos, in push order

    def push(self, t: float, kind: int, who: int) -> None:
        heapq.heappush(self._heap, (t, kind, next(self._seq), who))

    def reserve(self) -> int:
        """The place in line the next push would get, taken now (see :meth:`push_at`)."""
        return next(self._seq)

    def push_at(self, t: float, kind: int, place: int, who: int) -> None:
        """Push with a place in line taken earlier by :meth:`reserve`."""
        heapq.heappush(self._heap, (t, kind, place, who))

    def push_batched(self, t: float, kind: int, who) -> None:
        """Add ``who`` to the batch of ``kind`` events at ``t`` [s], which :meth:`pop` hands
        out as one event whose ``who`` is the list of them, in push order. The batch takes its
        place in line from its first push: a kind pushed only through here keeps the order
        :meth:`push` would give."""
        self.batch(t, kind).append(who)

    def batch(self, t: float, kind: int) -> list:
        """The batch of ``kind`` events at ``t`` [s], to append to (:meth:`push_batched`);
        made, and given its place in line, on first use. Append at once: an empty batch is
        an event where there is none."""
        batch = self._batches.get((t, kind))
        if batch is None:
            batch = self._batches[(t, kind)] = []
            heapq.heappush(self._heap, (t, kind, next(self._seq), BATCH))
        return batch

    def pop(self) -> tuple[float, int, int | list]:
        t, kind, _, who = heapq.heappop(self._heap)
        if who == BATCH:
            return t, kind, self._batches.pop((t, kind))
        return t, kind, who

    def next_time(self) -> float | None:
        """When the next event happens [s], or ``None`` when nothing is scheduled."""
        return self._heap[0][0] if self._heap else None

    def clear(self) -> None:
        self._heap.clear()
        self._batches.clear()

    def __len__(self) -> int:
        return len(self._heap)
