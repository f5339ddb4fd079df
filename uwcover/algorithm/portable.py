"""Floating-point kernels that give the same bits on every x86-64 or ARM CPU, BLAS kernel and
thread count, and an L-BFGS minimiser built on them.

Why: numpy's float64 ``exp`` and ``log`` take an AVX-512 path on CPUs that have it and libm's
elsewhere (they differ in the last bit); ``np.dot`` and ``@`` call BLAS, whose kernel
(``OPENBLAS_CORETYPE``) and thread count change the order of a sum; scipy's L-BFGS-B calls
BLAS inside. A planner that iterates a few hundred times turns such last bits into sites
centimetres apart and, now and then, into another plan. What is here uses only IEEE-exact
elementwise operations (+, -, *, /, sqrt, rint, frexp, ldexp, each its own ufunc call, so no
fused multiply-add) and numpy's pairwise sum, whose order does not depend on the CPU.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

_LN2_HI = 6.93147180369123816490e-01   # ln 2 in its upper 32 bits: k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e+00
_SQRT_HALF = 0.70710678118654752440
# 1 / k! for k = 13 .. 0: exp(r) on |r| <= ln(2) / 2 to below half an ulp of truncation.
_EXP_TAYLOR = [1.0 / float(np.prod(np.arange(1, k + 1))) for k in range(13, -1, -1)]
# 2 / (2k + 1) for k = 11 .. 0: log(m) = f * sum(c_k s^k), f = (m - 1) / (m + 1), s = f^2.
_LOG_SERIES = [2.0 / (2 * k + 1) for k in range(11, -1, -1)]


def exp(x: np.ndarray) -> np.ndarray:
    """e^x elementwise, ``(...) float``: within 1 ulp of libm's, 0 below -746, e^709 above 709."""
    x = np.clip(np.asarray(x, dtype=float), -746.0, 709.0)
    k = np.rint(x * _INV_LN2)
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = np.full_like(r, _EXP_TAYLOR[0])
    for c in _EXP_TAYLOR[1:]:
        p = p * r + c
    return np.ldexp(p, k.astype(np.int64))


def log(x: np.ndarray) -> np.ndarray:
    """The natural logarithm elementwise of ``x > 0``, ``(...) float``; within 3 ulp."""
    m, e = np.frexp(np.asarray(x, dtype=float))
    low = m < _SQRT_HALF            # m in [sqrt(1/2), sqrt(2)): the series converges fast
    m = np.where(low, m * 2.0, m)
    e = (e - low).astype(float)
    f = (m - 1.0) / (m + 1.0)
    s = f * f
    p = np.full_like(s, _LOG_SERIES[0])
    for c in _LOG_SERIES[1:]:
        p = p * s + c
    return e * _LN2_HI + (e * _LN2_LO + f * p)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """sum(a * b) of two ``(n,)`` arrays by numpy's pairwise sum, not BLAS."""
    return float(np.add.reduce(a * b))


#: Stopping rule of scipy's L-BFGS-B at its defaults: a relative decrease below FTOL or a
#: gradient entry no larger than GTOL ends the run; MEMORY correction pairs are kept.
FTOL = 2.220446049250313e-09
GTOL = 1e-05
MEMORY = 10
MAX_LINE_STEPS = 20
ARMIJO, CURVATURE = 1e-4, 0.9   # the weak Wolfe conditions of the line search


def lbfgs(fun: Callable[[np.ndarray], tuple[float, np.ndarray]], x0: np.ndarray, *,
          max_iterations: int) -> tuple[np.ndarray, float]:
    """Minimise ``fun(x) -> (value, gradient)`` from ``x0: (n,)`` by limited-memory BFGS
    (the two-loop recursion) with a weak-Wolfe bisection line search. -> ``(x, value)``.

    Every product is :func:`dot`, so given the same ``fun`` bits the path is the same on
    every machine."""
    x = np.array(x0, dtype=float)
    f, g = fun(x)
    pairs: list[tuple[np.ndarray, np.ndarray, float]] = []
    for _ in range(max_iterations):
        if not np.any(np.abs(g) > GTOL):
            break
        q = g.copy()
        alphas = []
        for s, y, rho in reversed(pairs):
            a = rho * dot(s, q)
            q = q - a * y
            alphas.append(a)
        if pairs:
            s, y, _ = pairs[-1]
            q = q * (dot(s, y) / dot(y, y))
            first_step = 1.0
        else:  # no curvature known yet: a first step of unit length
            first_step = 1.0 / float(np.sqrt(dot(g, g)))
        for (s, y, rho), a in zip(pairs, reversed(alphas)):
            q = q + s * (a - rho * dot(y, q))
        d = -q
        slope = dot(g, d)
        if not slope < 0.0:  # the memory lost positive definiteness: restart downhill
            pairs, d, slope = [], -g, -dot(g, g)
            first_step = 1.0 / float(np.sqrt(-slope))
        x_new, f_new, g_new, ok = _line_search(fun, x, f, d, slope, first_step)
        if not ok and not f_new < f:  # no step decreases the value: as good as it gets here
            break
        s, y = x_new - x, g_new - g
        sy = dot(s, y)
        if sy > 1e-10 * dot(y, y):  # keep the pair only where it carries curvature
            pairs = (pairs + [(s, y, 1.0 / sy)])[-MEMORY:]
        decrease = (f - f_new) / max(abs(f), abs(f_new), 1.0)
        x, f, g = x_new, f_new, g_new
        if decrease <= FTOL:
            break
    return x, f


def _line_search(fun: Callable[[np.ndarray], tuple[float, np.ndarray]], x: np.ndarray, f: float,
                 d: np.ndarray, slope: float, t: float) -> tuple[np.ndarray, float, np.ndarray, bool]:
    """A step ``t`` along ``d`` meeting the weak Wolfe conditions, by doubling and bisection:
    ``(x + t d, its value, its gradient, met)``; the last step tried when none met them."""
    lo, hi = 0.0, np.inf
    for tries in range(1, MAX_LINE_STEPS + 1):
        x_new = x + t * d
        f_new, g_new = fun(x_new)
        if f_new > f + ARMIJO * t * slope:
            hi = t
        elif dot(g_new, d) < CURVATURE * slope:
            lo = t
        else:
            return x_new, f_new, g_new, True
        if tries == MAX_LINE_STEPS:
            break
        t = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * lo
    return x_new, f_new, g_new, False
