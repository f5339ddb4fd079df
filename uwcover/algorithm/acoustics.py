"""The acoustic link budget: absorption, ambient noise, transmission loss and the margin.

A link i -> j closes when its margin ``SL - TL(d, f) - NL(f) - DT`` is at least 0 dB
(the passive sonar equation with the noise as a spectrum level: ``DT`` is referred to a 1 Hz
band, so it holds the receiver's bandwidth, 10 log10 B, and its processing gain). Every level
is in dB re 1 uPa (at 1 m for the source); ``f`` in kHz, distances in metres.

Sources (docs/physics.md gives each formula):

- Thorp's absorption: W. H. Thorp, "Analytic description of the low-frequency attenuation
  coefficient", JASA 42(1), 270 (1967), in the form of Stojanovic (2007) and of Urick,
  *Principles of Underwater Sound*.
- Francois and Garrison's absorption: R. E. Francois and G. R. Garrison, "Sound absorption
  based on ocean measurements. Part II", JASA 72(6), 1879-1890 (1982).
- The ambient noise (turbulence, shipping, wind, thermal), fitted to Wenz's curves:
  M. Stojanovic, "On the relationship between capacity and distance in an underwater
  acoustic communication channel", ACM SIGMOBILE MC2R 11(4), 34-43 (2007), eqs. 6-7.

The verifier has its own implementation of the same formulas (``uwcover_verify.acoustics``);
the tests hold the two to each other and to hand values.
"""
from __future__ import annotations

import math

import numpy as np

from uwcover.scene.model import Acoustics

#: Francois-Garrison's A3 (pure water) changes polynomial at this temperature [deg C].
FG_WARM_C = 20.0
#: The closing range is solved to this relative width [1] (bisection on a monotone margin).
RANGE_RTOL = 1e-12


def thorp_db_per_km(f_khz: np.ndarray | float) -> np.ndarray:
    """Thorp's absorption coefficient [dB/km] at ``f_khz`` [kHz] (any shape, > 0):
    ``0.11 f^2/(1+f^2) + 44 f^2/(4100+f^2) + 2.75e-4 f^2 + 0.003``. About 1.19 dB/km at
    10 kHz; meant for cold deep water (about 4 deg C, 1 km)."""
    f2 = np.square(np.asarray(f_khz, dtype=float))
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003  # type: ignore[no-any-return]


def fg_sound_speed(temperature_c: float, salinity_ppt: float, depth_m: np.ndarray | float) -> np.ndarray:
    """The sound speed Francois and Garrison's formula uses [m/s]:
    ``1412 + 3.21 T + 1.19 S + 0.0167 D`` (T [deg C], S [ppt], D [m])."""
    return 1412.0 + 3.21 * temperature_c + 1.19 * salinity_ppt + 0.0167 * np.asarray(depth_m, dtype=float)  # type: ignore[no-any-return]


def francois_garrison_db_per_km(f_khz: np.ndarray | float, temperature_c: float = 10.0,
                                salinity_ppt: float = 35.0, depth_m: np.ndarray | float = 0.0,
                                ph: float = 8.0) -> np.ndarray:
    """Francois and Garrison's absorption coefficient [dB/km] at ``f_khz`` [kHz] and depth
    ``depth_m`` [m] (broadcast together), temperature [deg C], salinity [ppt] and pH: boric
    acid, magnesium sulphate and pure water relaxations summed."""
    f2 = np.square(np.asarray(f_khz, dtype=float))
    d = np.asarray(depth_m, dtype=float)
    t, s = float(temperature_c), float(salinity_ppt)
    c = fg_sound_speed(t, s, d)
    kelvin = t + 273.0
    a1 = 8.86 / c * 10.0 ** (0.78 * ph - 5.0)
    f1 = 2.8 * math.sqrt(s / 35.0) * 10.0 ** (4.0 - 1245.0 / kelvin)
    a2 = 21.44 * s / c * (1.0 + 0.025 * t)
    p2 = 1.0 - 1.37e-4 * d + 6.2e-9 * d * d
    f2_relax = 8.17 * 10.0 ** (8.0 - 1990.0 / kelvin) / (1.0 + 0.0018 * (s - 35.0))
    p3 = 1.0 - 3.83e-5 * d + 4.9e-10 * d * d
    if t <= FG_WARM_C:
        a3 = 4.937e-4 - 2.59e-5 * t + 9.11e-7 * t ** 2 - 1.50e-8 * t ** 3
    else:
        a3 = 3.964e-4 - 1.146e-5 * t + 1.45e-7 * t ** 2 - 6.5e-10 * t ** 3
    boric = a1 * f1 * f2 / (f1 * f1 + f2)
    mgso4 = a2 * p2 * f2_relax * f2 / (f2_relax * f2_relax + f2)
    return boric + mgso4 + a3 * p3 * f2  # type: ignore[no-any-return]


def absorption_db_per_km(model: Acoustics, depth_m: np.ndarray | float = 0.0) -> np.ndarray:
    """The scene's absorption coefficient [dB/km] at its frequency, at ``depth_m`` [m]
    (Francois-Garrison depends on it, Thorp does not)."""
    if model.absorption == "thorp":
        return np.broadcast_to(thorp_db_per_km(model.frequency_khz), np.shape(depth_m)).astype(float)
    return francois_garrison_db_per_km(model.frequency_khz, model.temperature_c, model.salinity_ppt,
                                       depth_m, model.ph)


def noise_db(f_khz: np.ndarray | float, shipping: float, wind_mps: float) -> np.ndarray:
    """Ambient noise spectrum level NL [dB re 1 uPa^2/Hz] at ``f_khz`` [kHz]: the power sum of
    turbulence ``17 - 30 log f``, shipping ``40 + 20 (s - 0.5) + 26 log f - 60 log(f + 0.03)``,
    wind ``50 + 7.5 sqrt(w) + 20 log f - 40 log(f + 0.4)`` and thermal ``-15 + 20 log f``
    (Stojanovic 2007, after Wenz; ``shipping`` s in 0..1, ``wind_mps`` w [m/s])."""
    f = np.asarray(f_khz, dtype=float)
    lf = np.log10(f)
    turbulence = 17.0 - 30.0 * lf
    ships = 40.0 + 20.0 * (shipping - 0.5) + 26.0 * lf - 60.0 * np.log10(f + 0.03)
    wind = 50.0 + 7.5 * math.sqrt(wind_mps) + 20.0 * lf - 40.0 * np.log10(f + 0.4)
    thermal = -15.0 + 20.0 * lf
    power = sum(10.0 ** (level / 10.0) for level in (turbulence, ships, wind, thermal))
    return 10.0 * np.log10(power)  # type: ignore[no-any-return]


def transmission_loss_db(d_m: np.ndarray | float, spreading: float,
                         absorption: np.ndarray | float) -> np.ndarray:
    """TL [dB] over ``d_m`` [m] (> 0): ``k 10 log10(d) + a d / 1000``, spreading ``k``
    (1 cylindrical, 2 spherical, 1.5 practical) and absorption ``a`` [dB/km], referred to
    1 m from the source."""
    d = np.asarray(d_m, dtype=float)
    return spreading * 10.0 * np.log10(d) + np.asarray(absorption, dtype=float) * d / 1000.0  # type: ignore[no-any-return]


def margin_db(model: Acoustics, d_m: np.ndarray | float, depth_m: np.ndarray | float = 0.0) -> np.ndarray:
    """Link margin [dB] ``SL - TL - NL - DT`` over ``d_m`` [m] (> 0) at mean depth
    ``depth_m`` [m] (for Francois-Garrison's absorption), broadcast together: the link
    closes where it is >= 0."""
    a = absorption_db_per_km(model, depth_m)
    nl = float(noise_db(model.frequency_khz, model.shipping, model.wind_mps))
    tl = transmission_loss_db(d_m, model.spreading, a)
    return model.source_level_db - tl - nl - model.detection_threshold_db  # type: ignore[no-any-return]


def closing_range_m(model: Acoustics, depth_m: float = 0.0, limit_m: float = 1.0e7) -> float:
    """The largest distance [m] at which the budget closes at depth ``depth_m`` [m], at most
    ``limit_m``: the margin falls strictly with distance (k >= 1 and a > 0), so the root is
    bracketed and bisected. 0 when the budget fails even at 1 mm."""
    def m(d: float) -> float:
        return float(margin_db(model, d, depth_m))

    lo, hi = 1e-3, 1.0
    if m(lo) < 0.0:
        return 0.0
    while m(hi) >= 0.0:
        if hi >= limit_m:
            return float(limit_m)
        lo, hi = hi, min(hi * 2.0, limit_m)
    while hi - lo > RANGE_RTOL * hi:
        mid = 0.5 * (lo + hi)
        if m(mid) >= 0.0:
            lo = mid
        else:
            hi = mid
    return lo


def capped_link_range(link_range_m: float, model: Acoustics | None, depth_m: float = 0.0) -> float:
    """A robot's link range [m] under the scene's budget: its r_c (or r_dc), at most the
    budget's :func:`closing_range_m` at ``depth_m`` [m]; r_c alone without ``[acoustics]``.
    Absorption falls with depth (Francois-Garrison), so the shallowest depth a link may
    reach gives a cap that holds for every link."""
    if model is None:
        return float(link_range_m)
    return min(float(link_range_m), closing_range_m(model, depth_m, limit_m=float(link_range_m)))
