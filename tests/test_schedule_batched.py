"""Batched events (Schedule.push_batched) against one heap entry each: the same order."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.sim.schedule import ARRIVE, READY, STEP, Schedule


@pytest.mark.parametrize("seed", range(8))
def test_batched_steps_run_in_the_order_single_pushes_give(seed):
    rng = np.random.default_rng(seed)
    single, batched = Schedule(), Schedule()
    t = 0.0
    got_single, got_batched = [], []
    for s in (single, batched):
        s.push(0.0, READY, 0)
    who = 0
    # Process events; each one schedules a few more at later times or the same one, as the
    # engine does (steps one dt on, arrivals now, ships later).
    for _ in range(3000):
        if not len(single):
            break
        ts, ks, ws = single.pop()
        tb, kb, wb = batched.pop()
        assert (ts, ks) == (tb, kb)
        batch = wb if kb == STEP else [wb]
        assert ws == batch[0]
        rest = [single.pop() for _ in range(len(batch) - 1)]
        assert all((r[0], r[1]) == (ts, STEP) for r in rest)
        assert [ws] + [r[2] for r in rest] == batch
        t = ts
        for w in batch:
            for _ in range(int(rng.integers(0, 3))):
                who += 1
                kind = int(rng.choice([STEP, ARRIVE, READY]))
                dt = float(rng.choice([0.0, 1.0, 1.0, 2.5])) if kind != STEP else float(rng.choice([1.0, 2.0]))
                single.push(t + dt, kind, who)
                if kind == STEP:
                    batched.push_batched(t + dt, kind, who)
                else:
                    batched.push(t + dt, kind, who)
                if len(single) > 400:
                    break
    assert len(single) == 0 or len(batched) > 0


def test_clear_drops_batches():
    s = Schedule()
    s.push_batched(1.0, STEP, 7)
    s.clear()
    assert len(s) == 0
    s.push_batched(1.0, STEP, 8)
    assert s.pop() == (1.0, STEP, [8])
