"""A plain assertion for other people's test suites: fail when a deployment leaves holes."""
from __future__ import annotations

MAX_LISTED = 50  # holes listed one a line; the rest are counted


def assert_no_holes(deployment, scene, resolution: float = 1.0, los: bool = True,
                    hole_tolerance: float = 0.0) -> None:
    """Raise ``AssertionError`` listing the holes (volume, centroid) when the deployment leaves
    a reachable hole larger than ``hole_tolerance`` [m^3] at ``resolution`` [m] voxels.

    The same hole rules as ``uwcover run`` and ``verify``: line-of-sight holes count too
    (``los=True``, the default; ``los=False`` judges the geometric cover alone), holes in
    pockets no ship can reach do not, and ``resolution`` coarser than a quarter of the
    smallest placed r_dc is refused with
    :class:`~uwcover_verify.resolution.CoarseResolution` (a ``ValueError``), as ``verify``
    refuses it: a hole smaller than a voxel would go unseen. The helper's own frame is hidden
    from pytest's report (``__tracebackhide__``), so a failure points at the test's call."""
    __tracebackhide__ = True
    from uwcover_verify.check import check
    from uwcover_verify.resolution import check_resolution, placed_radii

    check_resolution(scene, placed_radii(deployment), resolution, coarse=False, certify=False,
                     flag="resolution", escape=None)
    verdict = check(deployment, scene, resolution=resolution, los=los, hole_tolerance=hole_tolerance)
    lines = []
    seen = set()
    for name, hs in (("hole", verdict.holes), ("line-of-sight hole", verdict.los_holes)):
        if hs is None:
            continue
        for h in hs.holes:
            if h.reachable and h.volume_m3 > hole_tolerance:
                # Line-of-sight holes hold the geometric ones: a hole no obstacle shadows
                # is the same component in both sets, listed once.
                same = (h.voxels, tuple(round(v, 6) for v in h.centroid))
                if same in seen:
                    continue
                seen.add(same)
                c = ", ".join(f"{v:.2f}" for v in h.centroid)
                lines.append(f"  {name}: {h.volume_m3:.3f} m^3 ({h.voxels} voxels) at ({c})")
    if lines:
        head = f"{len(lines)} holes at resolution {resolution:g} m:"
        more = len(lines) - MAX_LISTED
        tail = [f"  and {more} more ({len(lines)} in all, each kind largest first)"] if more > 0 else []
        raise AssertionError("\n".join([head] + lines[:MAX_LISTED] + tail))
