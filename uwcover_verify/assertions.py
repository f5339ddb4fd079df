"""A plain assertion for other people's test suites: fail when a deployment leaves holes."""
from __future__ import annotations

MAX_LISTED = 50  # holes listed one a line; the rest are counted


def assert_no_holes(deployment, scene, resolution: float = 1.0, los: bool = False,
                    hole_tolerance: float = 0.0) -> None:
    """Raise ``AssertionError`` listing the holes (volume, centroid) when the deployment leaves
    a reachable hole larger than ``hole_tolerance`` [m^3] at ``resolution`` [m]; with ``los``,
    line-of-sight holes count too. Holes in pockets no ship can reach do not count."""
    from uwcover_verify.check import check

    verdict = check(deployment, scene, resolution=resolution, los=los, hole_tolerance=hole_tolerance)
    lines = []
    for name, hs in (("hole", verdict.holes), ("line-of-sight hole", verdict.los_holes)):
        if hs is None:
            continue
        for h in hs.holes:
            if h.reachable and h.volume_m3 > hole_tolerance:
                c = ", ".join(f"{v:.2f}" for v in h.centroid)
                lines.append(f"  {name}: {h.volume_m3:.3f} m^3 ({h.voxels} voxels) at ({c})")
    if lines:
        head = f"{len(lines)} holes at resolution {resolution:g} m:"
        more = len(lines) - MAX_LISTED
        tail = [f"  and {more} more ({len(lines)} in all, each kind largest first)"] if more > 0 else []
        raise AssertionError("\n".join([head] + lines[:MAX_LISTED] + tail))
