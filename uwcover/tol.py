"""The engine's one tolerance object: every geometric slack in one place, with its reason."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerance:
    #: [m] a point this close to a sphere's boundary counts as on it (frontier deletion uses
    #: strict "inside", so a frontierPoint exactly on another Boundary^dc survives).
    boundary: float = 1e-9
    #: [m] where placement noise would push a robot into an obstacle, it stops this far short.
    clearance: float = 0.05
    #: [m] a robot correcting its position after arrival ends this far (beyond three sigma of
    #: its range noise) inside its host's range, so a noise-free run does not land on the
    #: boundary, where rounding decides the edge.
    link: float = 1e-6
    #: [m] targets and resting points stay this far inside the workspace walls: a seabed's side
    #: walls lie on them, and a ray in the plane of a face is a degenerate query that ray
    #: casting may answer either way (a robot on x = 0 once went straight through the seabed).
    wall_inset: float = 1e-3
    #: [m] a waypoint closer than this is reached (floating-point slack for eqs. 12-13).
    arrive: float = 1e-9
    #: unit vectors equal to this many decimals are one direction (eqs. 2-4 repeat some
    #: exactly, up to floating-point rounding).
    direction_decimals: int = 9


TOL = Tolerance()
