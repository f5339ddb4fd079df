"""One A/B loop for the benches that hold a faster kernel to the one it replaced: each variant
put in place of ``owner.attr`` in turn, ``repeats`` rounds, the CPU seconds
(``time.process_time``) of the whole run and of the calls inside the variant, and the run's
outputs. Imported by ``bench/penalty.py``, ``bench/contains.py`` and ``bench/robust.py``."""
from __future__ import annotations

import statistics
import time
from typing import Any, Callable


def alternate(owner: Any, attr: str, variants: dict[str, Callable], run: Callable[[], Any],
              repeats: int) -> dict[str, dict[str, list]]:
    """``{label: {"run": [s], "inside": [s], "out": [output]}}``, a round each repeat, the
    variants in turn within a round; ``owner.attr`` is put back after every run."""
    kept = getattr(owner, attr)
    got: dict[str, dict[str, list]] = {label: {"run": [], "inside": [], "out": []} for label in variants}
    for _ in range(repeats):
        for label, fn in variants.items():
            spent = [0.0]

            def timed(*args, fn=fn, spent=spent, **kw):
                t0 = time.process_time()
                try:
                    return fn(*args, **kw)
                finally:
                    spent[0] += time.process_time() - t0
            setattr(owner, attr, timed)
            try:
                t0 = time.process_time()
                out = run()
                total = time.process_time() - t0
            finally:
                setattr(owner, attr, kept)
            got[label]["run"].append(total)
            got[label]["inside"].append(spent[0])
            got[label]["out"].append(out)
    return got


def medians(got: dict[str, dict[str, list]], key: str) -> list[float]:
    """The median of ``key`` ("run" or "inside") of each variant, in order."""
    return [statistics.median(g[key]) for g in got.values()]
