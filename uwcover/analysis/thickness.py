"""How thickly a deployment covers its workspace: the volume of each sensing ball inside the
workspace box, and the covering thickness (their sum over the box volume).

``covering_thickness`` is the one definition used everywhere (the sweep row, ``uwcover
estimate``): sum over robots of vol(ball ∩ box) / vol(box). A thickness of 1 would be a
perfect tiling; the thinnest lattice covering of space by congruent balls (body-centred
cubic) has 1.4635 (:data:`uwcover.analysis.bounds.BCC_THICKNESS`).

vol(ball ∩ box) is computed, not sampled: the area of a disc cut by a rectangle is exact
(:func:`disc_rectangle_area`), and its integral over z is taken by Gauss-Legendre on pieces
between the heights where that area stops being smooth (where the slice's circle passes a
side line or a corner of the rectangle). On each piece a square-root substitution removes the
sqrt(z - a) behaviour at the ends, so 24 nodes reach rounding error (tests: 1e-12 against
the full, half, quarter, eighth ball and spherical caps).
"""
from __future__ import annotations

import numpy as np

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(24)
# Nodes on t in [0, pi/2] for z = a + (b - a) sin^2 t, dz = (b - a) sin 2t dt: smooth at both
# ends for integrands with sqrt(z - a) or sqrt(b - z) terms (circle meets a side or a pole).
_T = (_NODES + 1.0) * (np.pi / 4.0)
_TW = _WEIGHTS * (np.pi / 4.0) * np.sin(2.0 * _T)
_S2 = np.sin(_T) ** 2


def _segment_primitive(x: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """int_0^x sqrt(rho^2 - X^2) dX for 0 <= x <= rho [m^2]."""
    safe = np.where(rho > 0, rho, 1.0)
    u = np.clip(x / safe, 0.0, 1.0)
    return 0.5 * (x * np.sqrt(np.maximum(rho * rho - x * x, 0.0)) + rho * rho * np.arcsin(u)) * (rho > 0)


def _quadrant_area(x: np.ndarray, y: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Signed area of the disc of radius ``rho`` at the origin inside [0, x] x [0, y] [m^2]
    (odd in x and in y, so four of them make any rectangle). Arrays broadcast."""
    ax = np.minimum(np.abs(x), rho)
    ay = np.minimum(np.abs(y), rho)
    inside = ax * ax + ay * ay <= rho * rho   # the corner (ax, ay) is in the disc
    cross = np.sqrt(np.maximum(rho * rho - ay * ay, 0.0))  # where the circle meets Y = ay
    cut = ay * cross + _segment_primitive(ax, rho) - _segment_primitive(np.minimum(cross, ax), rho)
    return np.sign(x) * np.sign(y) * np.where(inside, ax * ay, cut)


def disc_rectangle_area(cx: float, cy: float, rho: np.ndarray, lo: np.ndarray, hi: np.ndarray
                        ) -> np.ndarray:
    """Area [m^2] of the disc centred (cx, cy) with radii ``rho: (k,)`` [m] inside the
    rectangle ``lo: (2,)`` .. ``hi: (2,)`` [m]; exact (closed form)."""
    x0, x1 = lo[0] - cx, hi[0] - cx
    y0, y1 = lo[1] - cy, hi[1] - cy
    return (_quadrant_area(x1, y1, rho) - _quadrant_area(x0, y1, rho)
            - _quadrant_area(x1, y0, rho) + _quadrant_area(x0, y0, rho))


def ball_box_volume(centres: np.ndarray, radii: np.ndarray, lo, hi) -> np.ndarray:
    """Volume [m^3] of each ball inside the axis-aligned box ``lo``..``hi`` [m].

    ``centres: (n, 3) float`` [m], ``radii: (n,) float`` [m] -> ``(n,) float`` [m^3]; a
    zero radius gives 0. Accurate to rounding (see the module docstring)."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    lo = np.asarray(lo, dtype=float).reshape(3)
    hi = np.asarray(hi, dtype=float).reshape(3)
    out = np.zeros(len(centres))
    for k, (c, r) in enumerate(zip(centres, radii)):
        za, zb = max(lo[2], c[2] - r), min(hi[2], c[2] + r)
        if not (r > 0 and zb > za):
            continue
        # Slice radii where the slice's area is not smooth: the circle through a side line
        # (distance d to the centre) or a corner of the rectangle.
        dx = np.abs(np.array([lo[0], hi[0]]) - c[0])
        dy = np.abs(np.array([lo[1], hi[1]]) - c[1])
        d = np.concatenate([dx, dy, np.hypot(dx[:, None], dy[None, :]).ravel()])
        d = d[d < r]
        h = np.sqrt(r * r - d * d)
        cuts = np.concatenate([[za, zb], c[2] - h, c[2] + h])
        cuts = np.unique(cuts[(cuts >= za) & (cuts <= zb)])
        total = 0.0
        for a, b in zip(cuts[:-1], cuts[1:]):
            z = a + (b - a) * _S2
            rho = np.sqrt(np.maximum(r * r - (z - c[2]) ** 2, 0.0))
            total += (b - a) * float(_TW @ disc_rectangle_area(c[0], c[1], rho, lo[:2], hi[:2]))
        out[k] = total
    return out


def covering_thickness(positions: np.ndarray, radii: np.ndarray, lo, hi) -> float:
    """Sum over robots of vol(ball ∩ box) / vol(box): how many times over the sensing balls
    fill the workspace box ``lo``..``hi`` [m]. ``positions: (n, 3) float`` [m] (placed
    robots), ``radii: (n,) float`` [m] (their r_dc). 0 for no robots."""
    lo = np.asarray(lo, dtype=float).reshape(3)
    hi = np.asarray(hi, dtype=float).reshape(3)
    box = float(np.prod(hi - lo))
    if not box > 0:
        raise ValueError(f"the workspace box has no volume ({lo.tolist()} .. {hi.tolist()})")
    return float(ball_box_volume(positions, radii, lo, hi).sum() / box)
