"""Which robots break (Section 3.2): explicit ids from the scene, or a count drawn from the
run's generator among placed robots. First robots are drawn only when nothing else is left,
since losing n_1^s cuts its ship off until the ship drops a new first robot."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from uwcover.scene import Faults, InputError


def choose_broken(placed: list[int], roots: set[int | None], faults: Faults,
                  rng: np.random.Generator, where: str | Path) -> list[int]:
    """Robot ids to break, sorted. Raises :class:`InputError` for ids that were never placed
    or a count larger than the placed robots."""
    if faults.break_ids:
        missing = sorted(set(faults.break_ids) - set(placed))
        if missing:
            raise InputError(where, "faults.ids", f"robot {missing[0]} was not placed in this run "
                             f"(placed: {len(placed)} robots, ids {placed[0]}..{placed[-1]})")
        return sorted(set(faults.break_ids))
    if faults.break_count > len(placed):
        raise InputError(where, "faults.break", f"{faults.break_count} robots asked to break, only "
                         f"{len(placed)} placed")
    ordinary = [i for i in placed if i not in roots]
    pool = ordinary if faults.break_count <= len(ordinary) else placed
    return sorted(int(i) for i in rng.choice(pool, size=faults.break_count, replace=False))
