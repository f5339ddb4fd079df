"""Relative positions from USBL and depth readings (eqs. 8-9), and the localization chain of
Theorem 2: a robot's position is its predecessor's plus the measured relative position."""
from __future__ import annotations

import numpy as np


def relative_position(bearing: float, slant_range: float, depth_n: float, depth_m: float) -> np.ndarray:
    """Position of n relative to m from m's bearing [rad], the shared range [m] and both depths [m].

    eq. 8: rng_p = sqrt(|rng^2 - (d(m) - d(n))^2|); eq. 9: [rng_p cos brg, rng_p sin brg, d(n) - d(m)].
    Returns ``(3,) float`` [m].
    """
    dz = depth_n - depth_m
    horizontal = np.sqrt(abs(slant_range * slant_range - dz * dz))
    return np.array([horizontal * np.cos(bearing), horizontal * np.sin(bearing), dz])


def chain(estimate_m: np.ndarray, relative_n_wrt_m: np.ndarray) -> np.ndarray:
    """Theorem 2: n's coordinates are m's coordinates plus n's position relative to m."""
    return np.asarray(estimate_m, dtype=float) + relative_n_wrt_m
