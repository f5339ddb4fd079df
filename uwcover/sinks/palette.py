"""One palette for every sink: the Rerun recording and the figures draw the same colours.

RGB, 0-255. Ship 0 yellow and ship 1 blue as in the paper's figures, then a fixed palette;
ships beyond it cycle.
"""
from __future__ import annotations

SHIP_COLORS: tuple[tuple[int, int, int], ...] = (
    (230, 190, 0), (30, 90, 230), (40, 160, 60), (210, 50, 50), (140, 70, 190),
    (240, 120, 20), (20, 170, 190), (200, 60, 150),
)
BROKEN_COLOR = (128, 128, 128)
OBSTACLE_COLOR = (160, 96, 63)
SEABED_COLOR = (112, 84, 60)       # darker than rock: contour lines of a seabed read over it
HOLE_COLOR = (214, 39, 40)
LOS_HOLE_COLOR = (255, 140, 0)
FRONTIER_COLOR = (60, 220, 120)
ESTIMATE_COLOR = (255, 60, 60)
WORKSPACE_COLOR = (200, 200, 200)


def ship_color(ship: int | None) -> tuple[int, int, int]:
    """RGB of ``ship`` (``None``: grey, for robots of no ship or broken ones)."""
    if ship is None:
        return BROKEN_COLOR
    return SHIP_COLORS[ship % len(SHIP_COLORS)]


def unit(rgb: tuple[int, int, int]) -> tuple[float, float, float]:
    """The colour as matplotlib wants it: 0-1 floats."""
    return tuple(c / 255 for c in rgb)
