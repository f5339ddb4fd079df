"""Currents (uwcover.algorithm.current): holding a track, leg times, the three fields."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uwcover.algorithm import current as C
from uwcover.errors import InputError
from uwcover.scene.model import Current


def test_following_and_opposing_current():
    # 2 m/s robot, 0.5 m/s along the track: 2.5 m/s over the ground; against it: 1.5 m/s.
    a, b = np.zeros(3), np.array([300.0, 0.0, 0.0])
    assert C.leg(a, b, 2.0, C.Uniform((0.5, 0.0, 0.0))).time_s == pytest.approx(300.0 / 2.5, rel=1e-12)
    assert C.leg(a, b, 2.0, C.Uniform((-0.5, 0.0, 0.0))).time_s == pytest.approx(300.0 / 1.5, rel=1e-12)


def test_cross_current_heading_solved():
    """0.5 m/s across a 2 m/s robot's track: it crabs into the current, sqrt(4 - 0.25) m/s
    along the track, and its heading (through the water) plus the current lies on the track."""
    e = np.array([[0.0, 1.0, 0.0]])
    c = np.array([[0.5, 0.0, 0.0]])
    ground, heading = C.hold_track(e, 2.0, c)
    assert ground[0] == pytest.approx(math.sqrt(3.75), rel=1e-12)
    assert np.linalg.norm(heading[0]) == pytest.approx(1.0, rel=1e-12)
    over_ground = 2.0 * heading[0] + c[0]
    assert np.allclose(over_ground, ground[0] * e[0], atol=1e-12)
    leg = C.leg(np.zeros(3), np.array([0.0, 100.0, 0.0]), 2.0, C.Uniform((0.5, 0.0, 0.0)))
    assert leg.time_s == pytest.approx(100.0 / math.sqrt(3.75), rel=1e-12)
    assert leg.water_m == pytest.approx(2.0 * leg.time_s, rel=1e-12)


def test_oblique_current_analytic():
    # Track along (3, 4, 0)/5; current (1, 0, 0): along 0.6, across 0.8; U = 1.2:
    # s = sqrt(1.44 - 0.64) = sqrt(0.8), g = sqrt(0.8) + 0.6.
    a, b = np.array([10.0, 20.0, 5.0]), np.array([40.0, 60.0, 5.0])
    leg = C.leg(a, b, 1.2, C.Uniform((1.0, 0.0, 0.0)))
    assert leg.reason is None
    assert leg.time_s == pytest.approx(50.0 / (math.sqrt(0.8) + 0.6), rel=1e-12)


def test_cross_current_above_speed_is_unreachable():
    leg = C.leg(np.zeros(3), np.array([0.0, 100.0, 0.0]), 1.0, C.Uniform((1.5, 0.0, 0.0)))
    assert leg.time_s == math.inf
    assert "across the track" in leg.reason


def test_head_current_above_speed_is_unreachable():
    leg = C.leg(np.zeros(3), np.array([100.0, 0.0, 0.0]), 1.0, C.Uniform((-1.0, 0.0, 0.0)))
    assert leg.time_s == math.inf and "no headway" in leg.reason


def test_profile_interpolation():
    f = C.field_of(Current(profile=((0.0, 1.0, 0.0, 0.0), (10.0, 0.0, 2.0, 0.0), (30.0, 0.0, 0.0, 0.4))))
    got = f.velocity(np.array([[0, 0, -5.0], [0, 0, 5.0], [0, 0, 20.0], [0, 0, 99.0]]))
    want = np.array([[1.0, 0, 0], [0.5, 1.0, 0], [0, 1.0, 0.2], [0, 0, 0.4]])
    assert np.allclose(got, want, atol=1e-12)


def test_profile_leg_time_is_the_integral():
    """A vertical leg 0 -> 20 m through a current along z growing linearly from 0 to 1 m/s
    at 1 m/s swimming speed: g(z) = 1 + z / 20, time = 20 ln 2. The leg is cut into 1 m
    pieces crossed at their midpoint's speed: the midpoint sum exactly, and within the
    midpoint rule's bound L h^2 / 24 max|(1/g)''| = 20 / 24 * 2 / 400 = 0.0042 s of the
    integral."""
    f = C.Profile(np.array([0.0, 20.0]), np.array([[0, 0, 0.0], [0, 0, 1.0]]))
    leg = C.leg(np.zeros(3), np.array([0.0, 0.0, 20.0]), 1.0, f)
    midpoint = sum(1.0 / (1.0 + (k + 0.5) / 20.0) for k in range(20))
    assert leg.time_s == pytest.approx(midpoint, rel=1e-12)
    assert abs(leg.time_s - 20.0 * math.log(2.0)) < 0.0042


def test_path_time_sums_legs():
    f = C.Uniform((0.5, 0.0, 0.0))
    path = np.array([[0, 0, 0], [100.0, 0, 0], [100.0, 100.0, 0]])
    total = C.path_time(path, 2.0, f)
    assert total.time_s == pytest.approx(100 / 2.5 + 100 / math.sqrt(3.75), rel=1e-12)
    assert C.path_time(path, 2.0, None).time_s == pytest.approx(100.0, rel=1e-12)


def write_grid(path, w=True, reverse_y=False):
    import xarray as xr

    x = np.array([0.0, 10.0])
    y = np.array([0.0, 20.0])
    z = np.array([0.0, 5.0, 10.0])
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    data = {"u": (("x", "y", "z"), 0.1 * X + 0.01 * Y), "v": (("x", "y", "z"), 0.2 * Z)}
    if w:
        data["w"] = (("x", "y", "z"), np.full(X.shape, -0.05))
    ds = xr.Dataset(data, coords={"x": x, "y": y, "z": z})
    if reverse_y:
        ds = ds.isel(y=slice(None, None, -1))
    # z first on disk: the reader transposes to x, y, z
    ds.transpose("z", "y", "x").to_netcdf(path)


@pytest.mark.parametrize("reverse_y", [False, True])
def test_netcdf_trilinear(tmp_path, reverse_y):
    """u = 0.1 x + 0.01 y and v = 0.2 z are linear, so trilinear interpolation gives them
    exactly inside the grid; outside, the nearest face's value."""
    path = tmp_path / "current.nc"
    write_grid(path, reverse_y=reverse_y)
    f = C.field_of(Current(file=path))
    p = np.array([[2.5, 7.0, 3.0], [10.0, 20.0, 10.0], [50.0, -5.0, 4.0]])
    want = np.array([[0.25 + 0.07, 0.6, -0.05], [1.0 + 0.2, 2.0, -0.05], [1.0, 0.8, -0.05]])
    assert np.allclose(f.velocity(p), want, atol=1e-12)


def test_netcdf_without_w_and_bad_files(tmp_path):
    path = tmp_path / "c.nc"
    write_grid(path, w=False)
    assert np.allclose(C.read_netcdf(path).velocity(np.array([[5.0, 0, 5.0]]))[0, 2], 0.0)
    import xarray as xr

    bad = tmp_path / "bad.nc"
    xr.Dataset({"u": (("x", "y", "z"), np.zeros((2, 2, 2)))},
               coords={"x": [0.0, 1], "y": [0.0, 1], "z": [0.0, 1]}).to_netcdf(bad)
    with pytest.raises(InputError) as info:
        C.read_netcdf(bad, "scene.toml")
    assert info.value.key == "current.file" and "'v'" in info.value.problem
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"not netcdf")
    with pytest.raises(InputError) as info:
        C.read_netcdf(junk, "scene.toml")
    assert "cannot read" in info.value.problem
