"""How far an estimate is from the limit: the volume bounds of a workspace and fleet
(:mod:`.bounds`) and an offline planned placement (:mod:`.planned`) judged by the independent
verifier, for ``uwcover estimate`` to print next to its Monte Carlo table."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from uwcover.analysis.bounds import Bounds, volume_bounds
from uwcover.analysis.planned import PlannedPlacement, plan
from uwcover.analysis.thickness import covering_thickness
from uwcover.scene import Scene

#: The check grid's cells an axis at most, when no resolution is asked for: 2 m cells in the
#: paper's 200 m box (1e6 voxels, about a second of the verifier's time).
CELLS_PER_AXIS = 100
MIN_RESOLUTION = 2.0  # [m]


def default_resolution(scene: Scene) -> float:
    """The check grid's cell [m]: 2 m, or coarser so that the longest side has at most
    :data:`CELLS_PER_AXIS` cells."""
    ws = scene.workspace
    side = max(h - l for l, h in zip(ws.min, ws.max))
    return max(MIN_RESOLUTION, side / CELLS_PER_AXIS)


@dataclass(frozen=True)
class Planned:
    """A planned placement and the verifier's verdict on it."""

    placement: PlannedPlacement
    passed: bool
    failed_checks: tuple[str, ...]
    thickness: float             # covering thickness of the placement

    def to_json(self) -> dict:
        p = self.placement
        return {"robots": p.robots, "robots_per_ship": list(p.per_ship), "method": p.method,
                "verdict": "pass" if self.passed else "fail", "failed_checks": list(self.failed_checks),
                "resolution_m": p.resolution, "uncovered_check_points": p.uncovered,
                "covering_thickness": self.thickness}


@dataclass(frozen=True)
class Limits:
    """Bounds and (unless skipped) the planned placement of one workspace and fleet."""

    bounds: Bounds
    planned: Planned | None

    def to_json(self) -> dict:
        return {"bounds": self.bounds.to_json(),
                "planned": None if self.planned is None else self.planned.to_json()}


def limits(scene: Scene, *, resolution: float | None = None, planned: bool = True, fit: bool = True,
           progress: Callable[[str], None] | None = None) -> Limits:
    """The bounds of ``scene``'s workspace, obstacles and fleet, and its planned placement
    (with the continuous fit unless not ``fit``) checked by ``uwcover_verify.check`` at
    ``resolution`` [m] (default :func:`default_resolution`). Raises ``ValueError`` on a bad
    resolution."""
    bounds = volume_bounds(scene)
    if not planned:
        return Limits(bounds, None)
    h = default_resolution(scene) if resolution is None else float(resolution)
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    import uwcover_verify as verify

    placement = plan(scene, resolution=h, fit=fit, progress=progress)
    if progress:
        progress(f"verifying the planned placement at {h:g} m")
    verdict = verify.check(placement.deployment, scene, resolution=h)
    dep, ws = placement.deployment, scene.workspace
    return Limits(bounds, Planned(placement, verdict.passed, tuple(verdict.failed_checks),
                                  covering_thickness(dep.positions(), dep.radii(), ws.min, ws.max)))
