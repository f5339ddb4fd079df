"""Reading a seabed grid file, whatever its format, into the engine's :class:`~.grid.Grid`.

Grid files come as

- a NumPy ``.npy`` array or a ``.npz`` archive's array (:mod:`.arrays`): used as it is,
  ``cell`` and ``origin`` from the scene, every value finite; negative depths are land above
  the sea, kept as given (any suffix that is not a raster's is read this way);
- a GeoTIFF/COG (:mod:`.geotiff`), a netCDF file (:mod:`.netcdf`: GEBCO's layout, CF
  conventions in general) or an XYZ point file (:mod:`.xyz`): the file gives the grid, in
  metres in a local frame whose (0, 0) is the grid's first node. ``Grid.frame`` says which
  real frame that is (its CRS and the float64 offset of (0, 0) in it), so results can be
  reported in real coordinates.

For the raster files, ``crop`` (:mod:`.crop`) is applied before reading, so a GeoTIFF or
netCDF file reads only its window; the sign, projection, resampling and nodata rules are
:mod:`.project`'s. The raster readers import rasterio, xarray, pyproj and a netCDF backend
lazily: they are the ``site`` extra (``pip install 'uwcover[site]'``); a missing one is an
:class:`InputError` naming it.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from uwcover.scene.model import (
    CROP_FRAMES,
    GRID_PROJECTIONS,
    GRID_VALUES,
    RASTER_SUFFIXES,
    GridCrop,
)
from uwcover.sites import geotiff, netcdf, xyz
from uwcover.sites.arrays import read_array
from uwcover.sites.grid import Extent, Frame, Grid, Where
from uwcover.sites.project import to_grid

VALUES, PROJECTIONS = GRID_VALUES, GRID_PROJECTIONS
Crop = GridCrop
FORMATS = {".tif": "geotiff", ".tiff": "geotiff", ".nc": "netcdf", ".xyz": "xyz", ".txt": "xyz",
           ".csv": "xyz"}
assert set(FORMATS) == set(RASTER_SUFFIXES)


def grid_format(path: str | Path) -> str:
    """The reader a file name selects: ``geotiff``, ``netcdf``, ``xyz``, or ``numpy`` for every
    other suffix (as before rasters were read, so existing scenes load the same)."""
    return FORMATS.get(Path(path).suffix.lower(), "numpy")


def read_grid(path: str | Path, *, values: str | None = None, variable: str | None = None,
              crop: Crop | None = None, resample: float | tuple[float, float] | None = None,
              projection: str = "utm", crs: str | None = None, key: str | None = None,
              cell: tuple[float, float] | None = None, origin: tuple[float, float] | None = None,
              where: str | Path | None = None, prefix: str = "") -> Grid:
    """Read the seabed grid at ``path`` into a :class:`Grid` (see the module docstring).

    ``values``: ``"depth"`` or ``"elevation"``. ``variable``: the netCDF data variable.
    ``crop``: a :class:`Crop`. ``resample``: the new cell [m], one number or (dx, dy).
    ``projection``: ``"utm"`` or ``"local"``, for grids that need projecting. ``crs``: the CRS
    of an XYZ file's x, y (``"EPSG:4326"`` for lon/lat; default metres without a CRS).
    ``key``, ``cell``, ``origin``: the ``.npy``/``.npz`` options (array name, spacing [m],
    position of ``depth[0, 0]`` [m], default (0, 0)); the other formats give their own.

    Errors raise :class:`InputError` naming ``where`` (default: ``path``) and the option
    (``file``, ``values``, ...), each prefixed with ``prefix`` (``obstacles[0]``).
    """
    path = Path(path)
    w = Where(path if where is None else where, prefix, path)
    fmt = grid_format(path)
    if fmt != "numpy" and not path.is_file():  # NumPy's own words for it, as before
        raise w.fail("file", f"file not found: {path.name}")
    check_options(w, fmt, values=values, variable=variable, crop=crop, resample=resample,
                  projection=projection, crs=crs, key=key, cell=cell, origin=origin)
    if fmt == "numpy":
        assert cell is not None  # check_options requires it
        depth = read_array(path, key, w)
        x0, y0 = origin if origin is not None else (0.0, 0.0)
        return Grid(depth=depth, cell=(float(cell[0]), float(cell[1])),
                    origin=(float(x0), float(y0)), sign="depth, as the array holds",
                    frame=Frame(crs=None, source_crs=None, projection="none", offset=(0.0, 0.0)))
    new_cell = cell_pair(resample)
    if fmt == "geotiff":
        src = geotiff.read(w, crop)
    elif fmt == "netcdf":
        src = netcdf.read(w, variable, crop)
    else:
        src = xyz.read(w, crs, crop, new_cell)
    return to_grid(w, src, values, projection, new_cell)


def grid_extent(path: str | Path, *, variable: str | None = None, crs: str | None = None,
                where: str | Path | None = None, prefix: str = "") -> Extent | None:
    """What a raster file's header says of its grid (:class:`Extent`), without reading its
    values (an XYZ file is parsed whole); ``None`` for a NumPy array, which has no frame."""
    path = Path(path)
    w = Where(path if where is None else where, prefix, path)
    fmt = grid_format(path)
    if fmt == "numpy":
        return None
    if not path.is_file():
        raise w.fail("file", f"file not found: {path.name}")
    if fmt == "geotiff":
        return geotiff.extent(w)
    if fmt == "netcdf":
        return netcdf.extent(w, variable)
    return xyz.extent(w, crs)


def check_options(w: Where, fmt: str, **given: Any) -> None:
    """Reject options that do not apply to the file's format, or are malformed."""
    applies = {
        "numpy": {"key", "cell", "origin"},
        "geotiff": {"values", "crop", "resample", "projection"},
        "netcdf": {"values", "variable", "crop", "resample", "projection"},
        "xyz": {"values", "crop", "resample", "projection", "crs"},
    }[fmt]
    for option, value in given.items():
        unset = value is None or (option == "projection" and value == "utm")
        if not unset and option not in applies:
            raise w.fail(option, f"does not apply to {w.path.name} ({fmt} file)")
    if fmt == "numpy" and given["cell"] is None:
        raise w.fail("cell", f"missing: a {w.path.suffix} array does not say its grid spacing")
    if given["values"] is not None and given["values"] not in VALUES:
        raise w.fail("values", f"must be one of {', '.join(VALUES)}; got {given['values']!r}")
    if given["projection"] not in PROJECTIONS:
        raise w.fail("projection", f"must be one of {', '.join(PROJECTIONS)}; "
                     f"got {given['projection']!r}")
    crop = given["crop"]
    if crop is not None:
        if crop.crs not in CROP_FRAMES:
            raise w.fail("crop.crs", f"must be one of {', '.join(CROP_FRAMES)}; got {crop.crs!r}")
        for a in range(2):
            if not crop.max[a] > crop.min[a]:
                raise w.fail("crop.max", f"must exceed crop.min on both axes "
                             f"({crop.max[a]:g} <= {crop.min[a]:g})")
    res = given["resample"]
    if res is not None:
        for c in cell_pair(res) or ():
            if not (math.isfinite(c) and c > 0):
                raise w.fail("resample", f"cell size must be a finite number > 0, got {c:g}")


def cell_pair(resample: float | tuple[float, float] | None) -> tuple[float, float] | None:
    if resample is None:
        return None
    if isinstance(resample, (int, float)):
        return (float(resample), float(resample))
    dx, dy = resample
    return (float(dx), float(dy))
