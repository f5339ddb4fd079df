"""How many robots a scene's ships should carry: the planned placement (the fleet placed with
the whole map known, :mod:`.planned`) times a margin for what the engine, which senses the
seabed only as it goes and repairs what the verifier finds, places beyond it; and never less
than a multiple of the BCC covering bound (:mod:`.bounds`). ``uwcover site`` writes the
number into the scene with the line that says how it was chosen.

The margins are measured on seven 400 m sites written by ``uwcover site``, each run by
``uwcover run --seed S`` (seeds 1 to 5) with 200 robots aboard: four on a public 1521 x 1194
UTM GeoTIFF of the Wadden Sea (seabed 4 to 40 m deep), one on the Strait of Georgia GeoTIFF
(40 to 61 m), two on a GEBCO 30 arc-second netCDF of the Hebrides (36 to 49 m). The default
run verified all 35 and placed 1.20 to 1.57 times the planned count (median 1.43):
:data:`PLANNED_MARGIN` = 2 leaves a quarter more than the largest for rougher sites. The
volume bounds know only volumes: in those boxes, 20 to 70 m deep under robots' ranges of 50 to
100 m, the engine placed 5.8 to 16.5 times the BCC bound, so the bound is a floor
(:data:`BOUND_MARGIN`) for a plan that missed water, and decides alone only when no plan can
be made (:data:`UNPLANNED_MARGIN`). The figures and commands are in the README's "Your own
site".
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

from uwcover.analysis.bounds import Bounds, volume_bounds
from uwcover.analysis.estimate import open_scene
from uwcover.scene import Scene

#: Robots carried per robot of the planned placement.
PLANNED_MARGIN = 2.0
#: At least this many robots per robot of the BCC covering bound.
BOUND_MARGIN = 2.0
#: Robots per robot of the BCC covering bound when the planner cannot run (its tables would
#: be too large): above the 16.5 measured on the shallowest site.
UNPLANNED_MARGIN = 20.0


@dataclass(frozen=True)
class FleetSize:
    """The robots to carry (``robots``, all ships together) and what they came from: ``rule``
    (``"planned"``, ``"bound"``, ``"asked"``), the planned placement's count (``None`` when
    not planned) and check grid [m], the volume bounds, and ``line``: one line that says how
    the number was chosen."""

    robots: int
    rule: str
    planned: int | None
    bounds: Bounds
    line: str
    plan_resolution: float | None = None


def _bounds_words(b: Bounds) -> str:
    def n(k):
        return "-" if k is None else str(k)

    return f"BCC covering bound {n(b.bcc)} (ball-volume bound {n(b.ball)})"


def size_fleet(scene: Scene, *, robots: int | None = None, resolution: float | None = None,
               progress: Callable[[str], None] | None = None) -> FleetSize:
    """The fleet for ``scene``'s workspace, obstacles and ships' manifests (their supply is
    ignored: the planner gets as many robots as it wants, each ship's manifest cycle going on).

    ``robots``: the count asked for (then nothing is planned). ``resolution``: the planner's
    check grid [m] (default :func:`uwcover.analysis.limits.default_resolution`: 4 m on a
    400 m site, where planning takes 5 to 25 s). Raises ``ValueError`` when the free water
    is empty."""
    case = dataclasses.replace(open_scene(scene), obstacles=scene.obstacles)
    bounds = volume_bounds(case)
    words = _bounds_words(bounds)
    if robots is not None:
        return FleetSize(int(robots), "asked", None, bounds,
                         f"fleet: {robots} robots, as asked (--robots; {words})")
    if bounds.bcc is None:
        raise ValueError("the fleet's balls never fill the free water: no count holds")
    from uwcover.analysis.limits import default_resolution
    from uwcover.analysis.planned import PlanTooLarge, plan

    h = default_resolution(case) if resolution is None else float(resolution)
    try:
        placement = plan(case, resolution=h, fit=False, progress=progress)
    except PlanTooLarge as err:
        n = math.ceil(UNPLANNED_MARGIN * bounds.bcc)
        return FleetSize(n, "bound", None, bounds,
                         f"fleet: {n} robots = {UNPLANNED_MARGIN:g} x {words}, coarse: no "
                         f"planned placement ({err}); --robots N to choose")
    planned = placement.robots
    by_plan = math.ceil(PLANNED_MARGIN * planned)
    floor = math.ceil(BOUND_MARGIN * bounds.bcc)
    left = (f", {placement.uncovered:,} check points out of its sites' reach"
            if placement.uncovered else "")
    how = f"planned placement {planned} (at {h:g} m{left})"
    if by_plan >= floor:
        return FleetSize(by_plan, "planned", planned, bounds,
                         f"fleet: {by_plan} robots = {PLANNED_MARGIN:g} x {how}, at least "
                         f"{BOUND_MARGIN:g} x {words}", h)
    return FleetSize(floor, "bound", planned, bounds,
                     f"fleet: {floor} robots = {BOUND_MARGIN:g} x {words}, more than "
                     f"{PLANNED_MARGIN:g} x {how}", h)
