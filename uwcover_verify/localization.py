"""Localization error: how far each robot's estimates lie from its true ``position``.

A record holds the robot's ``estimate`` (the one its engine navigated with) and may hold
``estimates`` by method: ``literal`` (Algorithm 1 line 15: the frontierPoint's coordinates),
``chain`` (Theorem 2: the host's estimate plus a USBL fix), ``cooperative`` (least squares over
every fix). Chained estimates may grow worse with the number of hops from the ship, so every
method's figures are given per hop count too. Hops are the verifier's own: directed links
from a root, found from the true positions (:mod:`verify.links`), not the record's ``hops``.

The threshold is enforced on ``estimate`` alone: it is what the robots acted on (their
frontierPoints, targets and repairs are placed through it), so a wrong ``estimate`` is a wrong
network; the other methods are post-hoc figures for comparison.
"""
from __future__ import annotations

import numpy as np

from uwcover.deployment import ESTIMATE_METHODS
from uwcover_verify.verdict import CheckResult


def error_figures(ids: np.ndarray, errors: np.ndarray, hops: np.ndarray) -> dict:
    """Summary of ``errors (n,)`` [m] of robots ``ids (n,)`` at BFS ``hops (n,)`` (-1: not
    reached): count, mean, RMS, max, the worst robot, and per hop count the count, mean, RMS,
    median and max."""
    errors = np.asarray(errors, dtype=float)
    hops = np.asarray(hops)
    if len(errors) == 0:
        return {"robots": 0}
    worst = int(np.argmax(errors))
    by_hops = {}
    for h in sorted(set(int(v) for v in hops)):
        e = errors[hops == h]
        by_hops[str(h)] = {"robots": int(len(e)), "mean_m": float(e.mean()),
                           "rms_m": float(np.sqrt(np.mean(e ** 2))), "median_m": float(np.median(e)),
                           "max_m": float(e.max())}
    return {"robots": int(len(errors)), "mean_m": float(errors.mean()),
            "rms_m": float(np.sqrt(np.mean(errors ** 2))), "max_m": float(errors[worst]),
            "worst_robot": int(ids[worst]), "by_hops": by_hops}


def _errors(placed: list, vectors: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices into ``placed`` that have a vector, those vectors ``(k, 3)`` and their errors
    ``(k,)`` [m] against the true positions."""
    have = np.array([k for k, v in enumerate(vectors) if v is not None], dtype=np.int64)
    est = np.array([vectors[k] for k in have], dtype=float).reshape(-1, 3)
    pos = np.array([placed[k].position for k in have], dtype=float).reshape(-1, 3)
    return have, est, np.linalg.norm(est - pos, axis=1)


def localization_check(placed: list, ids: np.ndarray, down_hops: np.ndarray, max_err: float) -> CheckResult:
    """The ``localization`` check over placed robot records ``placed`` with ids ``ids (n,)``
    and directed hops from a root ``down_hops (n,)`` (-1: none): fails when some ``estimate``
    lies more than ``max_err`` [m] from its position. ``figures``: the ``estimate`` figures
    (:func:`error_figures`), ``threshold_m``, and ``methods``: the same figures per method in
    ``estimates`` that any placed robot holds."""
    have, est, err = _errors(placed, [r.estimate for r in placed])
    methods = {}
    for m in ESTIMATE_METHODS:
        k, _, e = _errors(placed, [(r.estimates or {}).get(m) for r in placed])
        if len(k):
            methods[m] = error_figures(ids[k], e, down_hops[k])
    if not len(have):
        if not methods:
            return CheckResult("localization", "not_applicable", note="the deployment holds no estimates")
        figures = {"robots": 0, "threshold_m": float(max_err), "methods": methods}
        return CheckResult("localization", "not_applicable", figures,
                           note="no robot holds an estimate to enforce the threshold on; "
                           + _by_method(methods), lines=_method_lines(methods))
    hops = down_hops[have]
    figures = error_figures(ids[have], err, hops)
    figures["threshold_m"] = float(max_err)
    if methods:
        figures["methods"] = methods
    bad = [j for j in np.argsort(-err, kind="stable") if err[j] > max_err]
    where = [{"robot": int(ids[have[j]]), "error_m": float(err[j]), "hops": int(hops[j]),
              "position": [float(v) for v in placed[have[j]].position], "estimate": est[j].tolist()}
             for j in bad]
    note = (f"{len(have)} estimates: mean {figures['mean_m']:.3f} m, RMS {figures['rms_m']:.3f} m, "
            f"max {figures['max_m']:.3f} m (robot {figures['worst_robot']}); threshold {max_err:g} m")
    if methods:
        note += "; " + _by_method(methods)
    return CheckResult("localization", "fail" if bad else "pass", figures, where, note=note,
                       lines=_method_lines(methods))


def _by_method(methods: dict) -> str:
    return "max by method: " + ", ".join(f"{m} {f['max_m']:.3f} m" for m, f in methods.items())


def _method_lines(methods: dict) -> list[str]:
    """One readable line per method: robots, max (worst robot), RMS, then median / max per hop."""
    if not methods:
        return []
    width = max(len(m) for m in methods)
    lines = []
    for m, f in methods.items():
        hops = ", ".join(f"{h}: {b['median_m']:.2f} / {b['max_m']:.2f}" for h, b in f["by_hops"].items())
        lines.append(f"{m:<{width}}  {f['robots']} robots, max {f['max_m']:.3f} m (robot {f['worst_robot']}), "
                     f"RMS {f['rms_m']:.3f} m; by hops, median / max [m]: {hops}")
    return lines


def fixes_beyond_range(placed: list, positions: np.ndarray, link_radii: np.ndarray,
                       tol: float = 0.0) -> dict:
    """USBL fixes that could not have been taken: placed robots whose ``host`` (the robot whose
    fix localized it, Theorem 2) is placed and lies farther than the host's link range
    ``link_radii`` (r_c, or r_dc for a record of one range) [m] plus ``tol`` [m]. Over
    ``placed`` records with true ``positions (n, 3)`` [m] and ``link_radii (n,)`` [m].
    Figures: ``checked`` (robots with a placed host), ``beyond`` (how many are too far) and
    ``where`` (robot, host, distance_m, host_range_m), farthest past its range first."""
    at = {r.id: k for k, r in enumerate(placed)}
    rows = []
    checked = 0
    for k, r in enumerate(placed):
        h = at.get(r.host) if r.host is not None else None
        if h is None or h == k:
            continue
        checked += 1
        d = float(np.linalg.norm(positions[k] - positions[h]))
        if d > float(link_radii[h]) + tol:
            rows.append({"robot": int(r.id), "host": int(r.host), "distance_m": d,
                         "host_range_m": float(link_radii[h])})
    rows.sort(key=lambda w: w["host_range_m"] - w["distance_m"])
    return {"checked": checked, "beyond": len(rows), "where": rows}
