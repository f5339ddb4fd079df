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
    _, first = np.unique(keys, axis=0, return_index=True)
    return v[np.sort(first)]


def directions(sensing: Sensing) -> np.ndarray:
    """The direction set a scene's ``[sensing]`` table asks for, ``(q, 3) float``."""
    if sensing.scheme == "rotation":
        return rotation_directions(sensing.steps)
    return fibonacci_directions(sensing.q)
