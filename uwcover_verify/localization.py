"""Localization error: how far each robot's ``estimate`` lies from its true ``position``.

Estimates are chained from the ship's GPS through USBL fixes (Theorem 2), so the error may
grow with the number of hops from the ship; the figures give it per hop count.
"""
from __future__ import annotations

import numpy as np


def error_figures(ids: np.ndarray, errors: np.ndarray, hops: np.ndarray) -> dict:
    """Summary of ``errors (n,)`` [m] of robots ``ids (n,)`` at BFS ``hops (n,)`` (-1: not
    reached): count, mean, RMS, max, the worst robot, and the same per hop count."""
    errors = np.asarray(errors, dtype=float)
    if len(errors) == 0:
        return {"robots": 0}
    worst = int(np.argmax(errors))
    by_hops = {}
    for h in sorted(set(int(v) for v in hops)):
        e = errors[hops == h]
        by_hops[str(h)] = {"robots": int(len(e)), "mean_m": float(e.mean()), "max_m": float(e.max())}
    return {"robots": int(len(errors)), "mean_m": float(errors.mean()),
            "rms_m": float(np.sqrt(np.mean(errors ** 2))), "max_m": float(errors[worst]),
            "worst_robot": int(ids[worst]), "by_hops": by_hops}
