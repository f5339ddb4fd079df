"""The Q unit vectors along which a robot's sonar probes its Boundary^dc.

``rotation`` is the paper's scheme (Section 2.2, eqs. 2-4): rotate [r, 0, 0] by theta about
the y-axis, then by psi about the z-axis, both over k*2pi/steps for k = 1..steps. The two
angles sweep the sphere twice, so duplicates (the poles, and theta/pi-theta pairs) are
removed: steps = 36 gives 614 distinct directions out of 36*36 = 1296 (17 theta pairs
times 36 psi, plus the two poles).
"""
from __future__ import annotations

import numpy as np

from uwcover.scene import Sensing
from uwcover.tol import TOL


def rotation_directions(steps: int) -> np.ndarray:
    """The paper's eqs. 2-4 with ``steps`` values of each angle. Returns ``(q, 3) float``
    unit vectors, duplicates removed, in the paper's (psi-major, theta-minor) order."""
    angles = 2.0 * np.pi * np.arange(1, steps + 1) / steps
    psi, theta = np.meshgrid(angles, angles, indexing="ij")
    psi, theta = psi.ravel(), theta.ravel()
    # R(psi) R(theta) [1, 0, 0]^T with R(theta) the y rotation of eq. 3.
    v = np.column_stack([np.cos(psi) * np.cos(theta), np.sin(psi) * np.cos(theta), -np.sin(theta)])
    return unique_directions(v)


def fibonacci_directions(q: int) -> np.ndarray:
    """``q`` near-uniform unit vectors on a Fibonacci (golden-angle) spiral, ``(q, 3) float``."""
    k = np.arange(q) + 0.5
    z = 1.0 - 2.0 * k / q
    rho = np.sqrt(1.0 - z * z)
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def unique_directions(v: np.ndarray) -> np.ndarray:
    """Drop repeated rows of unit vectors ``v: (n, 3)`` (equal to ``TOL.direction_decimals``
    decimals), keeping the first occurrence and the input order."""
    keys = np.round(v, TOL.direction_decimals) + 0.0  # + 0.0 folds -0.0 into 0.0
    if len(keys) < 2:
        return v.copy()
    # A stable sort by rows (np.unique(axis=0) sorts rows as opaque records, ten times slower
    # here): equal rows end up adjacent, the earliest first.
    order = np.lexsort(keys.T[::-1])
    k = keys[order]
    starts = np.concatenate([[True], np.any(k[1:] != k[:-1], axis=1)])
    return v[np.sort(order[starts])]


def directions(sensing: Sensing) -> np.ndarray:
    """The direction set a scene's ``[sensing]`` table asks for, ``(q, 3) float``."""
    if sensing.scheme == "rotation":
        return rotation_directions(sensing.steps)
    return fibonacci_directions(sensing.q)


def wall_directions(center: np.ndarray, radius: float, lo: np.ndarray, hi: np.ndarray,
                    spacing: float) -> np.ndarray:
    """Extra sonar directions toward where a robot's Boundary^dc meets the workspace walls.

    With finite Q, the boundary points nearest a wall can all fall outside the box, and the
    sliver between the sphere, its neighbours and the wall is then probed by no frontierPoint
    (the wall holes the verifier finds). These directions point at the circles where the
    sphere of ``radius`` [m] around ``center: (3,)`` [m] cuts each face of the box [lo, hi]
    (points about ``spacing`` [m] apart along each circle, kept where they lie on the face)
    and at the points where it cuts the box's edges. -> ``(k, 3) float`` unit vectors.
    """
    center = np.asarray(center, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    points = []
    slack = TOL.boundary * max(1.0, radius)
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        for wall in (lo[axis], hi[axis]):
            d = wall - center[axis]
            if abs(d) >= radius:
                continue
            rho = np.sqrt(radius * radius - d * d)
            n = max(8, int(np.ceil(2 * np.pi * rho / spacing)))
            phi = 2 * np.pi * np.arange(n) / n
            p = np.empty((n, 3))
            p[:, axis] = wall
            p[:, u] = center[u] + rho * np.cos(phi)
            p[:, v] = center[v] + rho * np.sin(phi)
            on_face = np.all((p[:, [u, v]] >= lo[[u, v]] - slack) & (p[:, [u, v]] <= hi[[u, v]] + slack), axis=1)
            points.append(p[on_face])
            # Where the circle meets the face's edges: the corner slivers.
            for side in (u, v):
                other = v if side == u else u
                for edge in (lo[side], hi[side]):
                    e = edge - center[side]
                    h2 = rho * rho - e * e
                    if h2 < 0:
                        continue
                    for sign in (-1.0, 1.0):
                        q = np.empty(3)
                        q[axis], q[side] = wall, edge
                        q[other] = center[other] + sign * np.sqrt(h2)
                        if lo[other] - slack <= q[other] <= hi[other] + slack:
                            points.append(q[None])
    if not points:
        return np.zeros((0, 3))
    p = np.concatenate(points)
    dirs = (p - center) / radius
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return unique_directions(dirs)
