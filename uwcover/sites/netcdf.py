"""netCDF seabeds (xarray): GEBCO's layout and CF conventions in general. The grid variable and
its axes are found by their attributes; only the crop's slice is read."""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from uwcover.scene.model import GridCrop
from uwcover.sites.crop import crop_slices
from uwcover.sites.grid import EXTRA_HINT, Extent, Source, Where, check_size, need, pyproj

_DEG_EAST = {"degrees_east", "degree_east", "degrees_e", "degree_e", "degreee", "degreese"}
_DEG_NORTH = {"degrees_north", "degree_north", "degrees_n", "degree_n", "degreen", "degreesn"}
_METRES = {"m", "metre", "metres", "meter", "meters"}
_ELEVATION_NAMES = {"altitude", "height", "surface_altitude", "height_above_mean_sea_level",
                    "height_above_geoid", "height_above_reference_ellipsoid"}
_DEPTH_NAMES = {"depth", "sea_floor_depth", "sea_floor_depth_below_geoid",
                "sea_floor_depth_below_sea_surface", "sea_floor_depth_below_mean_sea_level",
                "sea_floor_depth_below_reference_ellipsoid"}


def _axis_kind(name: str, var: Any) -> str | None:
    """``lon``, ``lat``, ``x``, ``y`` or None for a netCDF coordinate variable."""
    a = var.attrs
    std = str(a.get("standard_name", "")).lower()
    units = str(a.get("units", "")).lower().replace(" ", "_")
    axis = str(a.get("axis", "")).upper()
    low = name.lower()
    if std == "longitude" or units in _DEG_EAST:
        return "lon"
    if std == "latitude" or units in _DEG_NORTH:
        return "lat"
    if std == "projection_x_coordinate":
        return "x"
    if std == "projection_y_coordinate":
        return "y"
    if low in ("lon", "long", "longitude"):
        return "lon"
    if low in ("lat", "latitude"):
        return "lat"
    if axis == "X" or low in ("x", "easting"):
        return "x"
    if axis == "Y" or low in ("y", "northing"):
        return "y"
    return None


def _grid_dims(ds: Any, var: Any) -> dict[str, str] | None:
    """``{"x": dim, "y": dim}`` when ``var`` has one horizontal dimension of each kind (plus
    any of length 1), else None."""
    found: dict[str, str] = {}
    for dim in var.dims:
        if dim in ds.coords or dim in ds.variables:
            kind = _axis_kind(dim, ds[dim])
            if kind is not None:
                axis = "x" if kind in ("lon", "x") else "y"
                if axis in found:
                    return None
                found[axis] = dim
                continue
        if var.sizes[dim] != 1:
            return None
    return found if len(found) == 2 else None


def _sign_from_attrs(name: str, var: Any) -> tuple[str | None, str]:
    positive = str(var.attrs.get("positive", "")).lower()
    if positive in ("up", "down"):
        return ("elevation" if positive == "up" else "depth"), f"positive = {positive!r}"
    std = str(var.attrs.get("standard_name", "")).lower()
    if std in _DEPTH_NAMES:
        return "depth", f"standard_name = {std!r}"
    if std in _ELEVATION_NAMES:
        return "elevation", f"standard_name = {std!r}"
    low = name.lower()
    if low in ("elevation", "elev", "altitude", "height", "topo"):
        return "elevation", f"variable name {name!r}"
    if low == "depth":
        return "depth", f"variable name {name!r}"
    return None, ""


def _netcdf_crs(w: Where, ds: Any, var: Any, geographic: bool) -> Any:
    pp = pyproj()
    gm = var.attrs.get("grid_mapping") or var.encoding.get("grid_mapping")
    if gm:
        gm = str(gm).split(":")[0].strip()
        if gm not in ds.variables:
            raise w.fail("file", f"{w.path.name}: grid_mapping {gm!r} names no variable")
        attrs = ds[gm].attrs
        try:
            for k in ("crs_wkt", "spatial_ref"):
                if k in attrs:
                    return pp.CRS.from_wkt(str(attrs[k]))
            return pp.CRS.from_cf(dict(attrs))
        except pp.exceptions.CRSError as err:
            raise w.fail("file", f"{w.path.name}: grid_mapping {gm!r} is no CRS: {err}") from None
    # CF: lon/lat coordinates without a grid mapping are WGS 84 (as GEBCO's are).
    return pp.CRS.from_epsg(4326) if geographic else None


def _engine(w: Where) -> str:
    """xarray's backend for this file: netCDF4 reads both netCDF-4 and classic files; without
    it, h5netcdf reads netCDF-4 and SciPy the classic format."""
    import importlib.util

    if importlib.util.find_spec("netCDF4") is not None:
        return "netcdf4"
    with open(w.path, "rb") as fh:
        classic = fh.read(3) == b"CDF"
    if classic:
        return "scipy"
    if importlib.util.find_spec("h5netcdf") is not None:
        return "h5netcdf"
    raise w.fail("file", f"reading netCDF-4 needs the Python package netCDF4, part of "
                 f"uwcover's 'site' extra: {EXTRA_HINT}")


@dataclass
class _Chosen:
    """The grid variable of an open dataset: its name, the variable, its x/y dimensions,
    their coordinates (file order, longitudes in -180..180 when stored above), its CRS."""

    name: str
    var: Any
    dims: dict[str, str]
    xs: np.ndarray
    ys: np.ndarray
    crs: Any
    geographic: bool


def _choose(w: Where, ds: Any, variable: str | None) -> _Chosen:
    name = w.path.name
    candidates = {n: _grid_dims(ds, v) for n, v in ds.data_vars.items()}
    usable = [n for n, d in candidates.items() if d is not None and ds[n].dtype.kind in "iuf"]
    if variable is not None:
        if variable not in ds.data_vars:
            raise w.fail("variable", f"{name} holds no data variable {variable!r}; it holds "
                         f"{', '.join(ds.data_vars) or 'none'}")
        if variable not in usable:
            raise w.fail("variable", f"{variable!r} in {name} is not a 2-D numeric grid on "
                         f"x/y or lon/lat coordinates (dimensions {ds[variable].dims})")
        chosen = variable
    elif len(usable) == 1:
        chosen = usable[0]
    elif not usable:
        raise w.fail("file", f"{name} holds no 2-D grid on lon/lat or x/y coordinates "
                     f"(variables: {', '.join(ds.data_vars) or 'none'})")
    else:
        named = [n for n in usable if _sign_from_attrs(n, ds[n])[0] is not None]
        if len(named) != 1:
            raise w.fail("variable", f"missing: {name} holds several grids "
                         f"({', '.join(usable)}); name one with variable")
        chosen = named[0]
    var = ds[chosen]
    dims = candidates[chosen]
    assert dims is not None
    kinds = {axis: _axis_kind(dims[axis], ds[dims[axis]]) for axis in ("x", "y")}
    geographic = kinds["x"] == "lon" and kinds["y"] == "lat"
    if not geographic and ({"lon", "lat"} & set(kinds.values())):
        raise w.fail("file", f"{name}: {chosen} mixes degrees and metres on its axes")
    units = str(var.attrs.get("units", "m")).lower().strip()
    if units not in _METRES:
        raise w.fail("file", f"{name}: {chosen} is in {units!r}, not metres")
    if not geographic:
        for axis in ("x", "y"):
            u = str(ds[dims[axis]].attrs.get("units", "m")).lower().strip()
            if u not in _METRES:
                raise w.fail("file", f"{name}: coordinate {dims[axis]} is in {u!r}, not metres")
    crs = _netcdf_crs(w, ds, var, geographic)
    xs = np.asarray(ds[dims["x"]].values, dtype=np.float64)
    ys = np.asarray(ds[dims["y"]].values, dtype=np.float64)
    for axis, c in (("x", xs), ("y", ys)):
        d = np.diff(c)
        if len(c) < 2 or not (np.all(d > 0) or np.all(d < 0)):
            raise w.fail("file", f"{name}: coordinate {dims[axis]} must be strictly monotonic "
                         "with at least 2 values")
    if geographic and xs.min() > 180.0:
        xs = xs - 360.0
    return _Chosen(chosen, var, dims, xs, ys, crs, geographic)


@contextmanager
def _opened(w: Where) -> Iterator[Any]:
    xr = need("xarray", w, "netCDF")
    need("pyproj", w, "netCDF")
    engine = _engine(w)
    try:
        # Times are not needed and decoding them warns on some files.
        ds = xr.open_dataset(w.path, engine=engine, decode_times=False, decode_timedelta=False)
    except Exception as err:  # netCDF4 and HDF5 raise OSError, RuntimeError, ValueError, ...
        raise w.fail("file", f"cannot read {w.path.name} as netCDF: {err}") from None
    with ds:
        yield ds


def extent(w: Where, variable: str | None) -> Extent:
    """The grid's extent from its coordinate variables (no grid value is read)."""
    with _opened(w) as ds:
        c = _choose(w, ds, variable)
    step = (float(np.abs(np.diff(c.xs)).mean()), float(np.abs(np.diff(c.ys)).mean()))
    return Extent(x=(float(c.xs.min()), float(c.xs.max())), y=(float(c.ys.min()), float(c.ys.max())),
                  step=step, shape=(len(c.xs), len(c.ys)), crs=c.crs)


def read(w: Where, variable: str | None, crop: GridCrop | None) -> Source:
    """The grid variable's values inside ``crop`` (all without one), oriented; the sign the
    metadata gives, if any."""
    with _opened(w) as ds:
        c = _choose(w, ds, variable)
        sx, sy = crop_slices(w, c.xs, c.ys, c.crs, c.geographic, crop)
        check_size(w, len(c.xs[sx]), len(c.ys[sy]))
        extra = {d: 0 for d in c.var.dims if d not in c.dims.values()}
        sub = c.var.isel({c.dims["x"]: sx, c.dims["y"]: sy, **extra})
        try:
            values = np.asarray(sub.transpose(c.dims["x"], c.dims["y"]).values, dtype=np.float64)
        except Exception as err:  # a truncated file fails only here, in the backend
            raise w.fail("file", f"cannot read {c.name} from {w.path.name}: {err}") from None
        sign, reason = _sign_from_attrs(c.name, c.var)
    xs, ys = c.xs[sx], c.ys[sy]
    if xs[0] > xs[-1]:
        xs, values = xs[::-1], values[::-1, :]
    if ys[0] > ys[-1]:
        ys, values = ys[::-1], values[:, ::-1]
    return Source(x=xs, y=ys, values=values, crs=c.crs, sign=sign,
                  sign_reason=f"{c.name}: {reason}")
