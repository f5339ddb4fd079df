"""A seabed grid in the engine's convention, where its metric frame sits in the world, and the
triangulated surface between its nodes.

``depth[i, j]`` [m, positive down] is the z of the sea floor at x = origin[0] + i*cell[0],
y = origin[1] + j*cell[1]: i runs along x (east), j along y (north), whatever a file's row
order. Between nodes the seabed is two triangles per cell, split along the diagonal from
(i, j) to (i+1, j+1) (:func:`surface_depth`; :func:`uwcover.geometry.heightfield.heightfield_solid`
closes that surface into a solid).

The readers of the ``site`` extra (rasterio, xarray, pyproj, a netCDF backend) are imported
lazily (:func:`need`): a missing one is an :class:`InputError` naming the extra.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uwcover.errors import InputError

LAND_DEPTH = 0.0  # [m] nodata and land cells: solid up to the sea surface
MAX_CELLS = 50_000_000  # 400 MB of float64: crop or resample a bigger grid
EXTRA_HINT = "pip install 'uwcover[site]'"


@dataclass(frozen=True)
class Frame:
    """Where a grid's metric engine frame sits in the real world.

    ``crs``: the metric CRS the engine's x, y are offsets in: an authority code such as
    ``"EPSG:32610"``, else the PROJ string of the local plane, else WKT; ``None`` when the file
    named none (metres in an unnamed frame).
    ``source_crs``: the file's CRS, the same way. ``projection``: ``"none"`` (no CRS),
    ``"file"`` (the file's own metric CRS), ``"utm"`` or ``"local"`` (reprojected).
    ``offset``: the real (easting, northing) [m, float64] of engine (0, 0): real = engine +
    offset. ``note``: why a reprojection was done, when it was not asked for.
    """

    crs: str | None
    source_crs: str | None
    projection: str
    offset: tuple[float, float]
    note: str = ""

    def to_real(self, xy: np.ndarray) -> np.ndarray:
        """Engine ``xy: (n, 2)`` [m] -> ``(n, 2)`` float64 coordinates in ``crs`` [m]."""
        return np.asarray(xy, dtype=np.float64).reshape(-1, 2) + np.asarray(self.offset)

    def to_lonlat(self, xy: np.ndarray) -> np.ndarray:
        """Engine ``xy: (n, 2)`` [m] -> ``(n, 2)`` longitude, latitude [degrees]."""
        real = self.to_real(xy)
        tr = transformer(self._crs(), pyproj().CRS.from_epsg(4326))
        lon, lat = tr.transform(real[:, 0], real[:, 1])
        return np.column_stack([lon, lat])

    def from_lonlat(self, lonlat: np.ndarray) -> np.ndarray:
        """Longitude, latitude ``(n, 2)`` [degrees] -> engine ``(n, 2)`` [m]."""
        lonlat = np.asarray(lonlat, dtype=np.float64).reshape(-1, 2)
        tr = transformer(pyproj().CRS.from_epsg(4326), self._crs())
        e, n = tr.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([e, n]) - np.asarray(self.offset)

    def _crs(self) -> Any:
        if self.crs is None:
            raise ValueError("this grid's file named no CRS: its frame has no lon/lat")
        return pyproj().CRS.from_user_input(self.crs)


@dataclass(frozen=True, eq=False)
class Grid:
    """A seabed grid in the engine's convention.

    ``depth: (nx, ny) float64`` [m, positive down]: z of the sea floor at x = origin[0] +
    i * cell[0], y = origin[1] + j * cell[1]. ``cell`` = (dx, dy) [m]; ``origin`` [m];
    ``frame``: the real frame; ``sign``: how the file's numbers were read (``"elevation, as
    given"``, ``"depth, from z: positive = 'down'"``); ``land_cells``, ``nodata_cells``: how
    many nodes were set to :data:`LAND_DEPTH` for being land or nodata.
    """

    depth: np.ndarray
    cell: tuple[float, float]
    origin: tuple[float, float]
    frame: Frame
    sign: str = ""
    land_cells: int = 0
    nodata_cells: int = 0

    @property
    def x(self) -> np.ndarray:
        """Node x coordinates ``(nx,)`` [m]."""
        return self.origin[0] + self.cell[0] * np.arange(self.depth.shape[0])

    @property
    def y(self) -> np.ndarray:
        """Node y coordinates ``(ny,)`` [m]."""
        return self.origin[1] + self.cell[1] * np.arange(self.depth.shape[1])


@dataclass
class Source:
    """A grid as a file gives it, oriented: ``values: (nx, ny)`` (NaN = nodata) at nodes
    ``x: (nx,)``, ``y: (ny,)``, both strictly increasing, in ``crs`` units."""

    x: np.ndarray
    y: np.ndarray
    values: np.ndarray
    crs: Any  # pyproj.CRS or None
    sign: str | None = None  # "depth" / "elevation" when the file's metadata says
    sign_reason: str = ""


@dataclass(frozen=True)
class Extent:
    """What a file's header says of its grid, before any value is read: nodes from ``x[0]``
    to ``x[1]`` and ``y[0]`` to ``y[1]`` (increasing, in the file's coordinates, longitudes
    in -180..180 when they were stored above 180), about ``step`` (dx, dy) apart, ``shape``
    (nodes along x, y), in ``crs`` (pyproj.CRS or None)."""

    x: tuple[float, float]
    y: tuple[float, float]
    step: tuple[float, float]
    shape: tuple[int, int]
    crs: Any

    @property
    def geographic(self) -> bool:
        return bool(self.crs is not None and self.crs.is_geographic)


class Where:
    """Error context: the file to name in messages and the key prefix of every option."""

    def __init__(self, where: str | Path, prefix: str, path: Path):
        self.where, self.prefix, self.path = str(where), prefix, path

    def fail(self, option: str, problem: str) -> InputError:
        return InputError(self.where, f"{self.prefix}.{option}" if self.prefix else option, problem)


def check_size(w: Where, nx: int, ny: int) -> None:
    """Refuse a grid of more than :data:`MAX_CELLS` nodes."""
    if nx * ny > MAX_CELLS:
        raise w.fail("file", f"{w.path.name}: {nx} x {ny} nodes is more than {MAX_CELLS:,}; crop "
                     "it to the site")


def describe(grid: Grid) -> str:
    """One line on where a grid came from, for logs and run reports."""
    f = grid.frame
    nx, ny = grid.depth.shape
    where = {"none": "metres, no CRS", "file": f"the file's {f.crs}"}.get(
        f.projection, f"{f.source_crs} projected to {f.projection} {f.crs}")
    return (f"{grid.sign}; {nx} x {ny} nodes, cell {grid.cell[0]:.6g} x {grid.cell[1]:.6g} m, depth "
            f"{grid.depth.min():.6g} to {grid.depth.max():.6g} m; frame: {where}, engine (0, 0) "
            f"at ({f.offset[0]:.3f}, {f.offset[1]:.3f}); {grid.land_cells} land and "
            f"{grid.nodata_cells} nodata nodes set to the surface")


def surface_depth(depth: np.ndarray, cell: tuple[float, float], origin: tuple[float, float],
                  xy: np.ndarray) -> np.ndarray:
    """Depth z [m] of the triangulated seabed surface at ``xy: (n, 2) float`` [m] -> ``(n,)``.

    Exactly the surface of :func:`uwcover.geometry.heightfield.heightfield_solid` (cells split
    along the diagonal from (i, j) to (i+1, j+1)); NaN outside the grid.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    nx, ny = depth.shape
    u = (xy[:, 0] - origin[0]) / cell[0]
    v = (xy[:, 1] - origin[1]) / cell[1]
    out = np.full(len(xy), np.nan)
    ok = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
    u, v = u[ok], v[ok]
    i = np.minimum(np.floor(u).astype(int), nx - 2)
    j = np.minimum(np.floor(v).astype(int), ny - 2)
    fu, fv = u - i, v - j
    za, zb = depth[i, j], depth[i + 1, j]
    zc, zd = depth[i + 1, j + 1], depth[i, j + 1]
    lower = fu >= fv  # triangle (a, b, c) below the diagonal, else (a, c, d)
    out[ok] = np.where(lower, za + fu * (zb - za) + fv * (zc - zb),
                       za + fv * (zd - za) + fu * (zc - zd))
    return out


# --------------------------------------------------------------------------- lazy imports

def need(module: str, w: Where, what: str) -> Any:
    """Import ``module`` (a package of the ``site`` extra) or fail naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise w.fail("file", f"reading {what} needs the Python package {module.split('.')[0]}, "
                     f"part of uwcover's 'site' extra: {EXTRA_HINT}") from None


def pyproj() -> Any:
    import pyproj

    return pyproj


def transformer(src: Any, dst: Any) -> Any:
    return pyproj().Transformer.from_crs(src, dst, always_xy=True)


def crs_label(crs: Any) -> str | None:
    """``"EPSG:32610"`` when the CRS has an authority code, else the PROJ string it was made
    from (the local plane), else its WKT."""
    if crs is None:
        return None
    auth = crs.to_authority(min_confidence=90)
    if auth:
        return f"{auth[0]}:{auth[1]}"
    return crs.srs if crs.srs.startswith("+proj") else crs.to_wkt()
