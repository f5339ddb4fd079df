"""Currents: the water's velocity field and a robot holding its track through it.

A robot moving from ``a`` to ``b`` at speed ``U`` through the water, in a current ``c``, heads
so that its ground velocity lies along the track ``e = (b - a) / |b - a|``. With ``c``
split into ``c_par = c . e`` along the track and ``c_perp = c - c_par e`` across it, the
heading is ``h = (s e - c_perp) / U`` with ``s = sqrt(U^2 - |c_perp|^2)``, and the ground
speed is ``g = s + c_par`` (docs/physics.md). The track cannot be held when
``|c_perp| > U`` (the current pushes it off sideways faster than it can swim) or when
``g <= 0`` (it cannot make headway): the target is unreachable.

Fields (:class:`Uniform`, :class:`Profile`, :class:`Gridded`) give ``velocity(points)``,
``(n, 3) float`` [m/s] at ``(n, 3)`` points [m]; :func:`field_of` builds one from a scene's
``[current]``. No Rerun here: the recording shows the field through the sinks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np

from uwcover.errors import InputError
from uwcover.scene.model import Current

#: Relative slack on the cross-track test |c_perp| <= U [1]: a current exactly across at the
#: robot's speed is the edge, decided the same way whatever the last bit of the sum.
CROSS_RTOL = 1e-12
#: Longest piece [m] of a leg over which a non-uniform field is taken as constant (midpoint).
LEG_STEP_M = 1.0
#: Most pieces a leg is cut into (a leg of 10 km at 1 m steps is 10,000).
MAX_LEG_PIECES = 100_000


class Field(Protocol):
    def velocity(self, points: np.ndarray) -> np.ndarray:
        """Water velocity ``(n, 3) float`` [m/s] at ``points (n, 3)`` [m]."""
        ...


@dataclass(frozen=True)
class Uniform:
    """The same current everywhere: ``uvw (3,)`` [m/s]."""

    uvw: tuple[float, float, float]

    def velocity(self, points: np.ndarray) -> np.ndarray:
        n = len(np.asarray(points).reshape(-1, 3))
        return np.broadcast_to(np.asarray(self.uvw, dtype=float), (n, 3)).copy()


@dataclass(frozen=True)
class Profile:
    """A current that depends on depth alone: rows at depths ``z (k,)`` [m], strictly
    increasing, of velocities ``uvw (k, 3)`` [m/s]; linear between rows, the end rows' values
    beyond them."""

    z: np.ndarray
    uvw: np.ndarray

    def velocity(self, points: np.ndarray) -> np.ndarray:
        pz = np.asarray(points, dtype=float).reshape(-1, 3)[:, 2]
        return np.stack([np.interp(pz, self.z, self.uvw[:, a]) for a in range(3)], axis=1)


@dataclass(frozen=True)
class Gridded:
    """A current on a grid: axes ``x (nx,)``, ``y (ny,)``, ``z (nz,)`` [m] (each strictly
    increasing), velocities ``uvw (nx, ny, nz, 3)`` [m/s]; trilinear between nodes, points
    outside the grid take the nearest face's values (clamped)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    uvw: np.ndarray

    def velocity(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        idx, frac = [], []
        for axis, nodes in enumerate((self.x, self.y, self.z)):
            q = np.clip(p[:, axis], nodes[0], nodes[-1])
            if len(nodes) == 1:
                idx.append(np.zeros(len(q), dtype=np.int64))
                frac.append(np.zeros(len(q)))
                continue
            i = np.clip(np.searchsorted(nodes, q, side="right") - 1, 0, len(nodes) - 2)
            idx.append(i)
            frac.append((q - nodes[i]) / (nodes[i + 1] - nodes[i]))
        out = np.zeros((len(p), 3))
        for corner in range(8):
            bits = [(corner >> a) & 1 for a in range(3)]
            weight = np.ones(len(p))
            at = []
            for a in range(3):
                step = bits[a] if self.uvw.shape[a] > 1 else 0
                weight = weight * (frac[a] if bits[a] else 1.0 - frac[a])
                at.append(idx[a] + step)
            out += weight[:, None] * self.uvw[at[0], at[1], at[2]]
        return out


class Leg(NamedTuple):
    """A leg through a current: ``time_s`` [s] (``inf`` when unreachable), the smallest
    along-track ground speed met ``ground_speed`` [m/s], the through-water distance
    ``water_m`` [m] (speed x time), and ``reason`` (``None`` when reachable)."""

    time_s: float
    ground_speed: float
    water_m: float
    reason: str | None


def hold_track(direction: np.ndarray, speed: np.ndarray | float,
               current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For unit track directions ``direction (n, 3)``, speeds through the water ``speed``
    [m/s] (scalar or ``(n,)``) and currents ``current (n, 3)`` [m/s]: the along-track ground
    speed ``(n,) float`` [m/s] (NaN where the cross-track current exceeds the speed) and the
    unit heading ``(n, 3)`` that holds the track (NaN there too)."""
    e = np.asarray(direction, dtype=float).reshape(-1, 3)
    c = np.asarray(current, dtype=float).reshape(-1, 3)
    u = np.broadcast_to(np.asarray(speed, dtype=float), (len(e),))
    c_par = np.einsum("ij,ij->i", c, e)
    c_perp = c - c_par[:, None] * e
    cross2 = np.einsum("ij,ij->i", c_perp, c_perp)
    slack = u * u * (1.0 + CROSS_RTOL) - cross2
    ok = slack >= 0
    s = np.sqrt(np.maximum(u * u - cross2, 0.0))
    ground = np.where(ok, s + c_par, np.nan)
    heading = np.where(ok[:, None], (s[:, None] * e - c_perp) / u[:, None], np.nan)
    return ground, heading


def leg(a: np.ndarray, b: np.ndarray, speed: float, field: Field | None,
        step_m: float = LEG_STEP_M) -> Leg:
    """The leg from ``a (3,)`` to ``b (3,)`` [m] at ``speed`` [m/s] through the water in
    ``field`` (``None``: still water). A uniform field is exact: ``|b - a| / g``. Any other is
    cut into pieces of at most ``step_m`` [m], each crossed at the ground speed of its
    midpoint. Unreachable (``time_s = inf``) when some piece cannot be held."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    length = float(np.linalg.norm(b - a))
    if length == 0.0:
        return Leg(0.0, float(speed), 0.0, None)
    if field is None:
        return Leg(length / speed, float(speed), length, None)
    e = (b - a) / length
    pieces = 1 if isinstance(field, Uniform) else min(MAX_LEG_PIECES, max(1, math.ceil(length / step_m)))
    mids = a + np.outer((np.arange(pieces) + 0.5) / pieces, b - a)
    ground, _ = hold_track(np.broadcast_to(e, (pieces, 3)), speed, field.velocity(mids))
    if np.isnan(ground).any():
        k = int(np.flatnonzero(np.isnan(ground))[0])
        c = field.velocity(mids[k:k + 1])[0]
        cross = float(np.linalg.norm(c - np.dot(c, e) * e))
        return Leg(math.inf, math.nan, math.inf,
                   f"the current across the track ({cross:.3g} m/s at "
                   f"({', '.join(f'{v:.1f}' for v in mids[k])})) exceeds the robot's speed "
                   f"({speed:g} m/s)")
    if (ground <= 0).any():
        k = int(np.flatnonzero(ground <= 0)[0])
        return Leg(math.inf, float(ground.min()), math.inf,
                   f"the current against the track leaves no headway ({ground[k]:.3g} m/s over "
                   f"the ground at ({', '.join(f'{v:.1f}' for v in mids[k])}), robot "
                   f"{speed:g} m/s through the water)")
    time_s = float(np.sum((length / pieces) / ground))
    return Leg(time_s, float(ground.min()), speed * time_s, None)


def path_time(path: np.ndarray, speed: float, field: Field | None) -> Leg:
    """The legs of ``path (k, 3)`` [m] in turn, summed (unreachable at the first leg that
    is)."""
    p = np.asarray(path, dtype=float).reshape(-1, 3)
    total, water, slowest = 0.0, 0.0, math.inf
    for a, b in zip(p[:-1], p[1:]):
        one = leg(a, b, speed, field)
        if one.reason is not None:
            return one
        total += one.time_s
        water += one.water_m
        slowest = min(slowest, one.ground_speed)
    return Leg(total, float(speed) if slowest == math.inf else slowest, water, None)


def field_of(current: Current | None, scene_path: Path | str = "<scene>") -> Field | None:
    """The field a scene's ``[current]`` describes (``None``: still water). A ``file`` is read
    with xarray (the ``site`` extra); problems raise :class:`InputError` naming
    ``current.file``."""
    if current is None:
        return None
    if current.velocity is not None:
        return Uniform(tuple(float(v) for v in current.velocity))  # type: ignore[arg-type]
    if current.profile is not None:
        rows = np.asarray(current.profile, dtype=float).reshape(-1, 4)
        return Profile(rows[:, 0].copy(), rows[:, 1:].copy())
    assert current.file is not None
    return read_netcdf(current.file, scene_path)


def read_netcdf(path: Path | str, scene_path: Path | str = "<scene>") -> Gridded:
    """A gridded current from a netCDF file: ``u``, ``v`` (and ``w``, else 0) [m/s] on the
    coordinates ``x``, ``y``, ``z`` [m] (any order of the three dimensions; each axis
    increasing, or decreasing and then reversed)."""
    path = Path(path)

    def fail(problem: str) -> InputError:
        return InputError(scene_path, "current.file", f"{path.name}: {problem}")

    try:
        import xarray as xr
    except ImportError:
        raise fail("reading a current file needs the Python package xarray, part of "
                   "uwcover's 'site' extra: pip install 'uwcover[site]'") from None
    try:
        ds = xr.open_dataset(path, decode_times=False, decode_timedelta=False)
    except Exception as err:  # netCDF4 and HDF5 raise OSError, RuntimeError, ValueError, ...
        raise fail(f"cannot read as netCDF: {str(err).splitlines()[0].split('. ')[0]}") from None
    with ds:
        for name in ("u", "v"):
            if name not in ds.data_vars:
                raise fail(f"no variable {name!r} (the current's {name} [m/s] on x, y, z); "
                           f"it holds {', '.join(map(str, ds.data_vars)) or 'no variables'}")
        axes = []
        for name in ("x", "y", "z"):
            if name not in ds.coords:
                raise fail(f"no coordinate {name!r} [m] (u and v must lie on x, y, z)")
            axes.append(np.asarray(ds[name].values, dtype=float).reshape(-1))
        comps: list[np.ndarray | None] = []
        for name in ("u", "v", "w"):
            if name not in ds.data_vars:
                comps.append(None)
                continue
            var = ds[name]
            if set(var.dims) != {"x", "y", "z"}:
                raise fail(f"variable {name!r} is on {', '.join(map(str, var.dims))}; it must "
                           "be on x, y, z")
            comps.append(np.asarray(var.transpose("x", "y", "z").values, dtype=float))
    shape = tuple(len(a) for a in axes)
    uvw = np.stack([c if c is not None else np.zeros(shape) for c in comps], axis=-1)
    if not np.isfinite(uvw).all():
        raise fail("u, v and w must be finite everywhere on the grid (fill land with 0)")
    for k, (name, nodes) in enumerate(zip("xyz", axes)):
        if not np.isfinite(nodes).all():
            raise fail(f"coordinate {name!r} is not finite")
        if len(nodes) > 1 and np.all(np.diff(nodes) < 0):
            axes[k] = nodes[::-1].copy()
            uvw = np.flip(uvw, axis=k)
        elif len(nodes) > 1 and not np.all(np.diff(nodes) > 0):
            raise fail(f"coordinate {name!r} must be strictly increasing or decreasing")
    return Gridded(axes[0], axes[1], axes[2], np.ascontiguousarray(uvw))


def trajectory(waypoints: np.ndarray, speed: float, dt: float, field: Field,
               step_m: float = LEG_STEP_M) -> tuple[np.ndarray, Leg]:
    """Ground positions after each ``dt`` [s] step of a robot holding its track along
    ``waypoints (k, 3)`` [m] at ``speed`` [m/s] through the water in ``field``: each leg is
    crossed at its ground speed (:func:`hold_track`; a non-uniform field piece by piece, as
    :func:`leg`), so the positions lie on the legs, spaced by ground speed x ``dt``. The
    time-parametrised sibling of :func:`uwcover.algorithm.motion.trajectory` (still water
    keeps that one). Returns ``((m, 3) float, Leg)``: m = ceil(T / dt) rows with T the
    path's time (:func:`path_time`), the last exactly ``waypoints[-1]``; no rows when the path
    has zero length or is unreachable (then the Leg's ``reason`` says why)."""
    p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    whole = path_time(p, speed, field)
    if whole.reason is not None or whole.time_s <= 0.0:
        return np.zeros((0, 3)), whole
    nodes, times, clock = [p[0]], [0.0], 0.0
    for a, b in zip(p[:-1], p[1:]):
        length = float(np.linalg.norm(b - a))
        if length == 0.0:
            continue
        one = leg(a, b, speed, field, step_m)
        pieces = 1 if isinstance(field, Uniform) else min(MAX_LEG_PIECES, max(1, math.ceil(length / step_m)))
        if pieces > 1:  # where the robot is inside the leg: the pieces' times, in order
            e = (b - a) / length
            mids = a + np.outer((np.arange(pieces) + 0.5) / pieces, b - a)
            ground, _ = hold_track(np.broadcast_to(e, (pieces, 3)), speed, field.velocity(mids))
            inner = clock + np.cumsum((length / pieces) / ground)[:-1]
            nodes.extend(a + np.outer(np.arange(1, pieces) / pieces, b - a))
            times.extend(inner.tolist())
        clock += one.time_s
        nodes.append(b)
        times.append(clock)
    at, nodes_a = np.array(times), np.array(nodes)
    total = at[-1]
    n = max(1, int(np.ceil(total / dt - 1e-12)))  # as motion.trajectory: exact multiples stay
    s = np.minimum(dt * np.arange(1, n + 1), total)
    out = np.column_stack([np.interp(s, at, nodes_a[:, k]) for k in range(3)])
    out[-1] = p[-1]
    return out, whole
