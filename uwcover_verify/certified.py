"""Certified mode: the octree and power-diagram certificates of :mod:`verify.certify`, fed
with the verifier's own obstacle geometry, as one check of the verdict.

The octree certificate brackets the uncovered free volume whatever the resolution; it passes
when no cell is left but covered and solid ones. It knows nothing of reachability: a sealed
pocket fails it. It certifies geometric coverage (Sphere^dc) only: line of sight is not
certified, and stays the voxel check (refined near surfaces, :mod:`verify.refine`); the
check's figures and note say so. In an obstacle-free scene the power-diagram certificate is exact and is
added to the figures; the status follows it there.
"""
from __future__ import annotations

import numpy as np

from uwcover_verify.geometry import Obstacles
from uwcover_verify.verdict import MAX_WHERE, CheckResult


def certified_check(centers: np.ndarray, radii: np.ndarray, lo, hi, eps: float,
                    obstacles: Obstacles, *, has_obstacles: bool) -> CheckResult:
    """Run the certificates on spheres ``centers (n, 3)``, ``radii (n,)`` [m] in the box
    ``lo``..``hi`` [m] at finest edge ``eps`` [m]. Raises ``ValueError`` when the octree
    would be too large for ``eps``."""
    from uwcover_verify.certify import certify, power_certificate

    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    cert = certify(centers, radii, lo, hi, eps, obstacles.classify)
    data = cert.to_json(max_boxes=MAX_WHERE)
    holes, undecided = data.pop("holes"), data.pop("undecided")
    figures = dict(data, hole_cells=holes["count"], undecided_cells=undecided["count"],
                   line_of_sight="not certified")
    where = [{"kind": "hole", "lo": a, "hi": b} for a, b in zip(holes["lo"], holes["hi"])]
    where += [{"kind": "undecided", "lo": a, "hi": b} for a, b in zip(undecided["lo"], undecided["hi"])]
    passed = cert.passed
    note = (f"octree at eps {eps:g} m: uncovered free volume in [{cert.hole_volume_lower:,.3f}, "
            f"{cert.hole_volume_upper:,.3f}] m^3 (geometric coverage; line of sight not certified)")
    if not has_obstacles and len(centers):
        power = power_certificate(centers, radii, lo, hi)
        pj = power.to_json()
        figures["power"] = {k: pj[k] for k in ("covered", "tol", "n_cells", "n_empty", "worst_cell",
                                               "worst_excess", "witness", "witness_clearance",
                                               "volume_rel_error")}
        passed = power.covered
        note += "; power diagram: " + ("box covered" if power.covered else
                                       f"uncovered point at ({', '.join(f'{v:.2f}' for v in power.witness)})")
        if not power.covered:
            where.insert(0, {"kind": "witness", "point": power.witness.tolist(),
                             "clearance_m": pj["witness_clearance"]})
    return CheckResult("certified", "pass" if passed else "fail", figures, where, note=note)
