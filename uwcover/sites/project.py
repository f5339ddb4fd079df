"""From a file's numbers to the engine's grid: the sign of the values, projection to metres,
resampling, and nodata and land made solid up to the surface.

- **sign**: ``values = "elevation"`` (negative down, as GEBCO) or ``"depth"`` (positive down);
  a file's metadata decides when ``values`` is not given, otherwise it is required.
- **frame**: a grid in lon/lat degrees is projected with pyproj to metres: the UTM zone of the
  site's centre (``projection = "utm"``, the default) or an azimuthal equidistant plane
  tangent at the centre (``"local"``). A projected grid in metres keeps its CRS, unless its
  scale at the site is more than :data:`MAX_SCALE_ERROR` from true (Web Mercator is 1.5 at 48
  degrees N): then it is reprojected like a geographic one. A file without a CRS is metres.
- **reprojection** resamples: the metric grid is the largest axis-aligned box inside the
  projected footprint, its nodes interpolated (bilinear in the file's coordinates) from the
  file's grid; any node next to a nodata cell becomes nodata.
- **resample**: a new cell [m] (bilinear).
- **nodata and land**: a node that is nodata, or above the sea surface (land), becomes
  :data:`~.grid.LAND_DEPTH`: solid up to the surface, so robots never enter it.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from uwcover.sites.grid import (
    LAND_DEPTH,
    Frame,
    Grid,
    Source,
    Where,
    check_size,
    crs_label,
    pyproj,
    transformer,
)

MAX_SCALE_ERROR = 0.01  # a projected CRS farther than this from true scale is reprojected
# Coordinates stored as float32 (common in netCDF) are off their lattice by up to half a
# float32 step (0.25 m at a UTM northing of 5e6); a grid is regular if every node is within
# this fraction of a cell of its lattice position.
LATTICE_TOLERANCE = 0.01


def to_grid(w: Where, src: Source, values: str | None, projection: str,
            cell: tuple[float, float] | None) -> Grid:
    """The engine's :class:`Grid` of ``src``: signed as ``values`` (or the file's metadata)
    says, in metres (reprojected when needed, resampled onto ``cell`` [m] when given), nodata
    and land set to :data:`LAND_DEPTH`."""
    kind = values or src.sign
    sign = f"{values}, as given" if values else f"{src.sign}, from {src.sign_reason}"
    if kind is None:
        raise w.fail("values", f"missing: say whether {w.path.name} holds \"elevation\" "
                     "(negative below the sea surface, as GEBCO) or \"depth\" (positive down)")
    if np.isnan(src.values).all():
        raise w.fail("file", f"{w.path.name} holds no depths: every cell is nodata")
    depth = -src.values if kind == "elevation" else src.values
    src = Source(x=src.x, y=src.y, values=depth, crs=src.crs)
    why, note = reprojection_reason(src.crs, src.x, src.y, projection)
    if why:
        depth, out_cell, dst, offset = reproject(w, src, projection, cell)
        frame = Frame(crs=crs_label(dst), source_crs=crs_label(src.crs), projection=projection,
                      offset=offset, note=note)
    else:
        if cell is not None:
            depth, xs, ys = resample(w, src, cell)
            out_cell = cell
        else:
            steps = (regular(src.x), regular(src.y))
            if steps[0] is None or steps[1] is None:
                raise w.fail("resample", f"missing: the nodes of {w.path.name} are not evenly "
                             "spaced; give resample (a cell in metres) to grid them")
            out_cell = (steps[0], steps[1])
        label = crs_label(src.crs)
        frame = Frame(crs=label, source_crs=label, projection="file" if src.crs else "none",
                      offset=(float(src.x[0]), float(src.y[0])))
    nodata = np.isnan(depth)
    land = ~nodata & (depth < LAND_DEPTH)
    depth = np.where(nodata | land, LAND_DEPTH, depth)
    return Grid(depth=depth, cell=out_cell, origin=(0.0, 0.0), frame=frame, sign=sign,
                land_cells=int(land.sum()), nodata_cells=int(nodata.sum()))


def reprojection_reason(crs: Any, x: np.ndarray, y: np.ndarray, projection: str) -> tuple[str, str]:
    """(why a grid on ``crs`` with nodes ``x``, ``y`` is reprojected, or ""; the note a frame
    keeps when the reprojection was not asked for, or "")."""
    why = needs_projection(crs)
    if not why and crs is not None:
        err = scale_error(crs, x, y)
        if err > MAX_SCALE_ERROR:
            why = (f"{crs_label(crs)} is {err:.1%} off true scale at the site; reprojected to "
                   f"{projection}")
            return why, why
    return why, ""


def regular(c: np.ndarray) -> float | None:
    """The step of ``c: (n,)`` (increasing) when it is a regular lattice, else None."""
    step = (c[-1] - c[0]) / (len(c) - 1)
    lattice = c[0] + step * np.arange(len(c))
    return float(step) if np.abs(c - lattice).max() <= LATTICE_TOLERANCE * step else None


def needs_projection(crs: Any) -> str:
    """Why a CRS must be reprojected for the engine, or "" when it is metric and true-scale."""
    if crs is None:
        return ""
    if crs.is_geographic:
        return "geographic"
    if not crs.is_projected:
        return f"{crs.name} is neither geographic nor projected"
    unit = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
    if abs(unit - 1.0) > 1e-12:
        return f"its unit is {crs.axis_info[0].unit_name}, not metres"
    return ""


def scale_error(crs: Any, x: np.ndarray, y: np.ndarray) -> float:
    """The point scale factor's distance from 1 at the grid's centre (0 when unknown)."""
    try:
        lon, lat = transformer(crs, crs.geodetic_crs).transform(
            (x[0] + x[-1]) / 2, (y[0] + y[-1]) / 2)
        f = pyproj().Proj(crs).get_factors(lon, lat)
        return max(abs(f.meridional_scale - 1.0), abs(f.parallel_scale - 1.0))
    except Exception:  # a CRS PROJ cannot invert: keep the file's frame
        return 0.0


def wrap_lon(lon: float) -> float:
    return lon - 360.0 if lon > 180.0 else lon


def target_crs(src_crs: Any, projection: str, lon0: float, lat0: float) -> Any:
    """UTM zone of (lon0, lat0), or the azimuthal equidistant plane tangent there, on the
    file's datum."""
    pp = pyproj()
    from pyproj.crs import ProjectedCRS
    from pyproj.crs.coordinate_operation import AzimuthalEquidistantConversion, UTMConversion

    geodetic = src_crs.geodetic_crs
    # A file's WKT (GeoTIFF keys, netCDF attributes) seldom matches the EPSG entry exactly;
    # the EPSG datum gives the zone its EPSG code (EPSG:32610) and a readable label.
    code = geodetic.to_authority(min_confidence=70)
    if code:
        geodetic = pp.CRS.from_authority(*code)
    if projection == "local":
        if geodetic.to_epsg() == 4326:
            return pp.CRS.from_proj4(f"+proj=aeqd +lat_0={lat0:.8f} +lon_0={lon0:.8f} "
                                     "+x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs")
        return ProjectedCRS(conversion=AzimuthalEquidistantConversion(lat0, lon0),
                            geodetic_crs=geodetic)
    zone = int(math.floor((wrap_lon(lon0) + 180.0) / 6.0)) % 60 + 1
    out = ProjectedCRS(conversion=UTMConversion(str(zone), "N" if lat0 >= 0 else "S"),
                       geodetic_crs=geodetic)
    auth = out.to_authority(min_confidence=70)  # PROJ rates a built zone 70 against EPSG's
    if auth:
        known = pp.CRS.from_authority(*auth)
        if known.equals(out):
            return known
    return out


def centre_lonlat(crs: Any, x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Longitude, latitude [degrees] of the centre of nodes ``x``, ``y`` on ``crs``."""
    cx, cy = (x[0] + x[-1]) / 2, (y[0] + y[-1]) / 2
    if crs.is_geographic:
        return float(cx), float(cy)
    lon, lat = transformer(crs, crs.geodetic_crs).transform(cx, cy)
    return float(lon), float(lat)


def reproject(w: Where, src: Source, projection: str,
              cell: tuple[float, float] | None) -> tuple[np.ndarray, tuple[float, float], Any,
                                                         tuple[float, float]]:
    """Resample ``src`` onto a regular metric grid in the target CRS.

    Returns ``(values (nx, ny), cell, target_crs, offset)``: node (i, j) is at
    offset + (i, j) * cell in the target CRS.
    """
    from scipy.interpolate import RegularGridInterpolator

    lon0, lat0 = centre_lonlat(src.crs, src.x, src.y)
    dst = target_crs(src.crs, projection, lon0, lat0)
    fwd = transformer(src.crs, dst)
    # The four edges at every node: their projections bound the footprint.
    west = np.array(fwd.transform(np.full(len(src.y), src.x[0]), src.y))
    east = np.array(fwd.transform(np.full(len(src.y), src.x[-1]), src.y))
    south = np.array(fwd.transform(src.x, np.full(len(src.x), src.y[0])))
    north = np.array(fwd.transform(src.x, np.full(len(src.x), src.y[-1])))
    x_lo, x_hi = west[0].max(), east[0].min()
    y_lo, y_hi = south[1].max(), north[1].min()
    if cell is None:
        # The file's own spacing, measured in metres across the middle of the grid.
        mx, my = len(src.x) // 2, len(src.y) // 2
        row = np.array(fwd.transform(src.x, np.full(len(src.x), src.y[my])))
        col = np.array(fwd.transform(np.full(len(src.y), src.x[mx]), src.y))
        cell = (float(np.hypot(*np.diff(row, axis=1)).mean()),
                float(np.hypot(*np.diff(col, axis=1)).mean()))
    nx = int(math.floor((x_hi - x_lo) / cell[0] + 1e-9)) + 1
    ny = int(math.floor((y_hi - y_lo) / cell[1] + 1e-9)) + 1
    if nx < 2 or ny < 2:
        raise w.fail("resample", f"the projected grid is {x_hi - x_lo:.6g} m x "
                     f"{y_hi - y_lo:.6g} m: too small for a cell of {cell[0]:g} x {cell[1]:g} m")
    check_size(w, nx, ny)
    gx, gy = np.meshgrid(x_lo + cell[0] * np.arange(nx), y_lo + cell[1] * np.arange(ny),
                         indexing="ij")
    sx, sy = transformer(dst, src.crs).transform(gx.ravel(), gy.ravel())
    if src.crs.is_geographic and src.x.max() <= 180.0:
        sx = np.where(sx > src.x.max() + 180.0, sx - 360.0, sx)
    # Nodes a rounding error outside the footprint's edge take the edge's value.
    pts = np.column_stack([np.clip(sx, src.x[0], src.x[-1]), np.clip(sy, src.y[0], src.y[-1])])
    interp = RegularGridInterpolator((src.x, src.y), src.values, method="linear",
                                     bounds_error=False, fill_value=np.nan)
    values = interp(pts).reshape(nx, ny)
    return values, (float(cell[0]), float(cell[1])), dst, (float(x_lo), float(y_lo))


def resample(w: Where, src: Source, cell: tuple[float, float]) -> tuple[np.ndarray, np.ndarray,
                                                                       np.ndarray]:
    """``src`` (metric) on a new regular grid of ``cell`` [m] from its first node (bilinear):
    ``(values (nx, ny), x (nx,), y (ny,))``."""
    from scipy.interpolate import RegularGridInterpolator

    nx = int(math.floor((src.x[-1] - src.x[0]) / cell[0] + 1e-9)) + 1
    ny = int(math.floor((src.y[-1] - src.y[0]) / cell[1] + 1e-9)) + 1
    if nx < 2 or ny < 2:
        raise w.fail("resample", f"cell {cell[0]:g} x {cell[1]:g} m is larger than the grid "
                     f"({src.x[-1] - src.x[0]:g} x {src.y[-1] - src.y[0]:g} m)")
    check_size(w, nx, ny)
    xs = src.x[0] + cell[0] * np.arange(nx)
    ys = src.y[0] + cell[1] * np.arange(ny)
    gx, gy = np.meshgrid(np.minimum(xs, src.x[-1]), np.minimum(ys, src.y[-1]), indexing="ij")
    interp = RegularGridInterpolator((src.x, src.y), src.values, method="linear")
    return interp(np.column_stack([gx.ravel(), gy.ravel()])).reshape(nx, ny), xs, ys
