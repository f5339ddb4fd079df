"""The verifier's own acoustic link budget, written from the published formulas.

A second implementation, independent of the engine's: a link i -> j closes when
``SL - TL - NL - DT >= 0`` [dB], with

- ``TL = k * 10 log10(d) + alpha * d / 1000`` (d [m], alpha [dB/km], k the spreading);
- alpha by Thorp (1967): ``0.11 f^2/(1 + f^2) + 44 f^2/(4100 + f^2) + 2.75e-4 f^2 + 0.003``,
  or by Francois and Garrison (1982), JASA 72(6) 1879-1890, at the link's mean depth;
- NL the power sum of Stojanovic's (2007) fits to Wenz's curves [dB re 1 uPa^2/Hz]:
  turbulence ``17 - 30 log f``, shipping ``40 + 20 (s - 0.5) + 26 log f - 60 log(f + .03)``,
  wind ``50 + 7.5 w^0.5 + 20 log f - 40 log(f + 0.4)``, thermal ``-15 + 20 log f``
  (f [kHz], s the shipping activity 0..1, w the wind [m/s]).

The scene's ``[acoustics]`` table (``uwcover.scene.Acoustics``) gives the numbers.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

LN10 = math.log(10.0)


def thorp(f_khz: float) -> float:
    """Thorp's absorption [dB/km] at ``f_khz`` [kHz]."""
    q = f_khz * f_khz
    return 0.003 + 2.75e-4 * q + 44.0 * q / (4100.0 + q) + 0.11 * q / (1.0 + q)


def francois_garrison(f_khz: float, t_c: float, s_ppt: float, depth_m: np.ndarray, ph: float) -> np.ndarray:
    """Francois and Garrison's absorption [dB/km] at ``f_khz`` [kHz], temperature ``t_c``
    [deg C], salinity ``s_ppt`` [ppt], depths ``depth_m (n,)`` [m] and ``ph``."""
    z = np.asarray(depth_m, dtype=float)
    q = f_khz * f_khz
    speed = 1412.0 + 3.21 * t_c + 1.19 * s_ppt + 0.0167 * z  # [m/s]
    theta = 273.0 + t_c
    # Boric acid: relaxation frequency f1 [kHz], no pressure term (P1 = 1).
    f1 = 2.8 * math.sqrt(s_ppt / 35.0) * math.pow(10.0, 4.0 - 1245.0 / theta)
    boric = (8.86 / speed) * math.pow(10.0, 0.78 * ph - 5.0) * f1 * q / (q + f1 * f1)
    # Magnesium sulphate: f2 [kHz], pressure correction P2 of the depth.
    f2 = 8.17 * math.pow(10.0, 8.0 - 1990.0 / theta) / (1.0 + 0.0018 * (s_ppt - 35.0))
    p2 = 1.0 + z * (-1.37e-4 + 6.2e-9 * z)
    mg = (21.44 * s_ppt / speed) * (1.0 + 0.025 * t_c) * p2 * f2 * q / (q + f2 * f2)
    # Pure water: A3 by one of two cubics in T (Francois-Garrison's split at 20 deg C).
    if t_c <= 20.0:
        a3 = 4.937e-4 + t_c * (-2.59e-5 + t_c * (9.11e-7 - 1.50e-8 * t_c))
    else:
        a3 = 3.964e-4 + t_c * (-1.146e-5 + t_c * (1.45e-7 - 6.5e-10 * t_c))
    p3 = 1.0 + z * (-3.83e-5 + 4.9e-10 * z)
    return boric + mg + a3 * p3 * q  # type: ignore[no-any-return]


def wenz_noise(f_khz: float, shipping: float, wind_mps: float) -> float:
    """The ambient noise spectrum level [dB re 1 uPa^2/Hz] at ``f_khz`` [kHz]."""
    lg = math.log10
    levels = (17.0 - 30.0 * lg(f_khz),
              40.0 + 20.0 * (shipping - 0.5) + 26.0 * lg(f_khz) - 60.0 * lg(f_khz + 0.03),
              50.0 + 7.5 * math.sqrt(wind_mps) + 20.0 * lg(f_khz) - 40.0 * lg(f_khz + 0.4),
              -15.0 + 20.0 * lg(f_khz))
    # Power sum, scaled by the loudest term so that no level overflows the exponent.
    top = max(levels)
    return top + 10.0 * lg(sum(math.exp((x - top) * LN10 / 10.0) for x in levels))


def alpha(model: Any, depth_m: np.ndarray) -> np.ndarray:
    """The scene's absorption [dB/km] at depths ``depth_m (n,)`` [m]."""
    z = np.asarray(depth_m, dtype=float)
    if model.absorption == "thorp":
        return np.full(z.shape, thorp(model.frequency_khz))
    return francois_garrison(model.frequency_khz, model.temperature_c, model.salinity_ppt, z, model.ph)


def link_margins(model: Any, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Margins [dB] of the links from ``a (n, 3)`` to ``b (n, 3)`` [m] in the budget
    ``model`` (a scene's ``Acoustics``), absorption at each link's mean depth (z); a link of
    zero length has an infinite margin."""
    a = np.asarray(a, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1, 3)
    d = np.sqrt(np.sum((b - a) ** 2, axis=1))
    depth = 0.5 * (a[:, 2] + b[:, 2])
    budget = model.source_level_db - model.detection_threshold_db - wenz_noise(
        model.frequency_khz, model.shipping, model.wind_mps)
    with np.errstate(divide="ignore"):
        spreading = model.spreading * 10.0 * np.log(d) / LN10
    return budget - spreading - alpha(model, depth) * d / 1000.0  # type: ignore[no-any-return]
