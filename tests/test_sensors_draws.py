"""The USBL fix's noise drawn in one call (Sensors.usbl_fix) against one scalar draw per
reading, as it was: the same readings, bit for bit, and the generator left in the same state."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.algorithm.localize import relative_position
from uwcover.scene.model import Noise
from uwcover.sim.sensors import Sensors


def scalar_fix(rng: np.random.Generator, nz: Noise, n: np.ndarray, m: np.ndarray):
    """usbl_fix with the draws one at a time (the engine before the batched draw)."""
    nm = np.asarray(n, dtype=float) - np.asarray(m, dtype=float)
    bearing = np.arctan2(nm[1], nm[0]) + rng.normal(0.0, np.radians(nz.bearing_sigma_deg))
    slant = float(np.linalg.norm(nm)) + rng.normal(0.0, nz.range_sigma)
    depth_m = m[2] + rng.normal(0.0, nz.depth_sigma)
    depth_n = n[2] + rng.normal(0.0, nz.depth_sigma)
    elevation = np.nan
    if nz.elevation_sigma_deg is not None:
        elevation = float(np.arctan2(nm[2], np.hypot(nm[0], nm[1]))
                          + rng.normal(0.0, np.radians(nz.elevation_sigma_deg)))
    return relative_position(bearing, abs(slant), depth_n, depth_m), abs(slant), elevation


@pytest.mark.parametrize("noise", [Noise(), Noise(elevation_sigma_deg=0.1),
                                   Noise(bearing_sigma_deg=0.0, range_sigma=0.0, depth_sigma=0.0),
                                   Noise(bearing_sigma_deg=2.0, range_sigma=1.5, depth_sigma=0.3,
                                         elevation_sigma_deg=1.0)])
def test_batched_draws_give_the_scalar_draws_readings(noise):
    rng_ref, rng = np.random.default_rng(11), np.random.default_rng(11)
    sensors = Sensors(None, noise, rng)
    pts = np.random.default_rng(3).uniform(-100.0, 100.0, (300, 2, 3))
    pts[:7, 0] = pts[:7, 1] + [0.0, 0.0, 5.0]  # straight above: eq. 8's near-cancelling case
    for n, m in pts:
        rel_a, slant_a, el_a = scalar_fix(rng_ref, noise, n, m)
        rel_b, slant_b, el_b = sensors.usbl_fix(n, m)
        assert rel_a.tobytes() == rel_b.tobytes()
        assert slant_a == slant_b and type(slant_a) is type(slant_b)
        assert (np.isnan(el_a) and np.isnan(el_b)) or el_a == el_b
    assert rng_ref.random() == rng.random()
