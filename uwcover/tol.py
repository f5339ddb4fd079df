"""The engine's one tolerance object: every geometric slack in one place, with its reason."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    #: [m] where a choice hangs on a length (the nearest host, the shortest path), lengths in
    #: the same bin of this width are equal and the lower index or id wins. Localized
    #: positions differ between CPUs and BLAS kernels by up to about 1e-10 m (least squares),
    #: so without bins a mathematical tie (a symmetric scene) goes to whichever rounding won.
    tie: float = 1e-6
    #: weighted counts (a candidate's gain) are rounded to this many decimals before they are
    #: compared, for the same reason: equal gains summed in another order differ in the last bit.
    score_decimals: int = 6


TOL = Tolerance()


def length_bins(lengths: np.ndarray) -> np.ndarray:
    """The :attr:`Tolerance.tie` bin of each length [m], ``(...) int``: the key to compare or
    sort lengths by where a choice hangs on them."""
    return np.rint(np.asarray(lengths, dtype=float) / TOL.tie).astype(np.int64)


def length_bin(length: float) -> int:
    """:func:`length_bins` of one length (Python's ``round`` rounds half to even, as
    ``np.rint`` does)."""
    return round(length / TOL.tie)


def nearest(lengths: np.ndarray) -> int:
    """Index of the smallest of ``lengths: (k,)`` [m], the first of those in its tie bin."""
    return int(np.argmin(length_bins(lengths)))


def score_key(scores: np.ndarray) -> np.ndarray:
    """``scores: (k,)`` rounded to :attr:`Tolerance.score_decimals`, to compare and sort by."""
    return np.round(np.asarray(scores, dtype=float), TOL.score_decimals)
