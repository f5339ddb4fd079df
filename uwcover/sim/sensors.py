"""What a robot measures: sonar freePoints (Section 2.4), acoustic line of sight, USBL bearing,
range and depth with noise (eqs. 5-7). The engine learns about the world only through here."""
from __future__ import annotations

import numpy as np

from uwcover.algorithm.localize import relative_position
from uwcover.scene import Noise
from uwcover.geometry.world import World
from uwcover.tol import TOL


class Sensors:
    """Sensor models over a :class:`World`, drawing noise from the run's one generator."""

    def __init__(self, world: World, noise: Noise, rng: np.random.Generator):
        self.world = world
        self.noise = noise
        self.rng = rng

    def sonar(self, position: np.ndarray, directions: np.ndarray, r_d: float) -> np.ndarray:
        """freePoints: which sonar rays from ``position`` reach their boundary point at the
        sensing range ``r_d`` [m] (r_dc in the paper's mode) unobstructed.
        ``directions: (q, 3)`` unit -> ``(q,) bool``."""
        a = np.broadcast_to(position, directions.shape)
        return self.world.segments_clear(a, position + r_d * directions)

    def sonar_ranges(self, position: np.ndarray, directions: np.ndarray, r_d: float) -> np.ndarray:
        """How far each sonar ray from ``position`` runs before its echo: the range to the
        first obstacle it meets, ``r_d`` [m] for a ray that comes back clear to its sensing
        range. A sonar measures this range anyway; the paper keeps only whether the ray is
        clear (:meth:`sonar`). ``directions: (q, 3)`` unit -> ``(q,) float`` [m] in [0, r_d]."""
        a = np.broadcast_to(position, directions.shape)
        return np.asarray(r_d * self.world.segment_free_fraction(a, position + r_d * directions), dtype=float)

    def line_of_sight(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether the acoustic path a -> b is clear (an edge of I^s needs it).
        ``a, b: (n, 3)`` -> ``(n,) bool``."""
        return self.world.segments_clear(a, b)

    def usbl(self, n: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, float]:
        """m measures n: the relative position of n w.r.t. m (eqs. 5-9) and the measured
        slant range (eq. 6), ``((3,) float, float)`` [m]. Inputs are true positions."""
        rel, slant, _ = self.usbl_fix(n, m)
        return rel, slant

    def usbl_fix(self, n: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, float, float]:
        """:meth:`usbl` and the elevation angle [rad] of n seen from m, atan2(dz, horizontal
        distance), with ``noise.elevation_sigma_deg``; NaN for the paper's USBL, which has no
        elevation reading (and then draws exactly what it always drew)."""
        nm = np.asarray(n, dtype=float) - np.asarray(m, dtype=float)
        nz = self.noise
        # The draws in one call, in the order of the readings (bearing, range, m's depth, n's
        # depth, elevation): a Generator's normal with an array of scales draws what as many
        # scalar calls would, one after another (tests/test_sensors_draws.py).
        if nz.elevation_sigma_deg is None:
            scales = [np.radians(nz.bearing_sigma_deg), nz.range_sigma, nz.depth_sigma, nz.depth_sigma]
        else:
            scales = [np.radians(nz.bearing_sigma_deg), nz.range_sigma, nz.depth_sigma, nz.depth_sigma,
                      np.radians(nz.elevation_sigma_deg)]
        noise = self.rng.normal(0.0, scales).tolist()
        bearing = np.arctan2(nm[1], nm[0]) + noise[0]
        slant = float(np.linalg.norm(nm)) + noise[1]
        depth_m = m[2] + noise[2]
        depth_n = n[2] + noise[3]
        elevation = np.nan
        if nz.elevation_sigma_deg is not None:
            elevation = float(np.arctan2(nm[2], np.hypot(nm[0], nm[1])) + noise[4])
        return relative_position(bearing, abs(slant), depth_n, depth_m), abs(slant), elevation

    def geofence(self, start: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Where a robot steering from ``start`` to ``target`` stops: at the workspace
        boundary if the target (known only through localization) lies outside it."""
        return self.world.clip_into_workspace(start, target)

    def settle(self, target: np.ndarray, clearance: float) -> np.ndarray:
        """Where a robot aiming at ``target`` comes to rest: Section 4's Gaussian placement
        error per axis, stopped ``clearance`` [m] short of an obstacle and kept in the box."""
        end = np.clip(target + self.rng.normal(0.0, self.noise.placement_sigma, size=3),
                      self.world.lo + TOL.wall_inset, self.world.hi - TOL.wall_inset)
        drift = end - target
        frac = self.world.segment_free_fraction(target[None], end[None])[0]
        if frac < 1.0:
            length = float(np.linalg.norm(drift))
            frac = max(0.0, frac - clearance / length) if length > 0 else 0.0
            end = target + frac * drift
        return end
