"""Heightfield seabeds: reading a depth grid from a file, its triangulated surface and the
closed solid under it.

A heightfield seabed *is* the closed solid under its grid: two triangles per cell split along
the diagonal from (i, j) to (i+1, j+1), four walls and a flat floor. ``depth[i, j]`` [m] is the
z of the sea floor at x = origin[0] + i*cell[0], y = origin[1] + j*cell[1]: i runs along x
(east), j along y (north), whatever a file's row order.

Grid files (:func:`seabed_grid` for a scene's obstacle, :func:`read_grid` for any file) come as

- a NumPy ``.npy`` array or a ``.npz`` archive's array: used as it is, ``cell`` and ``origin``
  from the scene, every value finite; negative depths are land above the sea, kept as given
  (any suffix that is not a raster's is read this way);
- a GeoTIFF/COG (rasterio), a netCDF file (xarray: GEBCO's layout, CF conventions in general)
  or an XYZ point file (gridded with SciPy): the file gives the grid, in metres in a local
  frame whose (0, 0) is the grid's first node. ``Grid.frame`` says which real frame that is
  (its CRS and the float64 offset of (0, 0) in it), so results can be reported in real
  coordinates.

Rules for the raster files:

- **sign**: ``values = "elevation"`` (negative down, as GEBCO) or ``"depth"`` (positive down).
  netCDF metadata decides when ``values`` is not given (a CF ``positive`` attribute, a
  ``standard_name``, a variable named ``elevation`` or ``depth``); otherwise it is required.
- **nodata and land**: a node that is nodata, or above the sea surface (land), becomes depth 0:
  solid up to the surface, so robots never enter it. Crop such cells away to keep them out.
- **frame**: a grid in lon/lat degrees is projected with pyproj to metres: the UTM zone of the
  site's centre (``projection = "utm"``, the default) or an azimuthal equidistant plane
  tangent at the centre (``"local"``). A projected grid in metres keeps its CRS, unless its
  scale at the site is more than 1 % from true (Web Mercator is 1.5 at 48 degrees N): then it
  is reprojected like a geographic one. A file without a CRS is taken as metres.
- **reprojection** resamples: the metric grid is the largest axis-aligned box inside the
  projected footprint, its nodes interpolated (bilinear in the file's coordinates) from the
  file's grid; any node next to a nodata cell becomes nodata.
- **crop**: a box ``min``/``max`` in lon/lat (``crs = "lonlat"``) or in the file's own
  coordinates (``crs = "file"``), applied before reading, so a global GEBCO file reads only
  the site. Nodes on the box's edge are kept.
- **resample**: a new cell [m] (bilinear). For an XYZ file in metres it is the cell the
  points are gridded onto.

The raster readers import rasterio, xarray, pyproj and a netCDF backend lazily: they are the
``site`` extra (``pip install 'uwcover[site]'``); a missing one is an :class:`InputError`
naming it.

``python -m uwcover.geometry.heightfield FILE --site LON LAT --out SCENE.toml`` reads a grid
file as a scene would and writes a scene for a site on it (:func:`site_scene`).
"""
from __future__ import annotations

import math
import os
import re
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from uwcover.errors import InputError
from uwcover.scene import model as _model

if TYPE_CHECKING:
    import trimesh
from uwcover.scene.model import (
    CROP_FRAMES,
    GRID_PROJECTIONS,
    GRID_VALUES,
    RASTER_SUFFIXES,
    GridCrop,
    Heightfield,
    Scene,
)

SEABED_FLOOR_MARGIN = 10.0  # [m] below the deepest of workspace and grid
VALUES, PROJECTIONS = GRID_VALUES, GRID_PROJECTIONS
Crop = GridCrop
FORMATS = {".tif": "geotiff", ".tiff": "geotiff", ".nc": "netcdf", ".xyz": "xyz", ".txt": "xyz",
           ".csv": "xyz"}
assert set(FORMATS) == set(RASTER_SUFFIXES)
LAND_DEPTH = 0.0  # [m] nodata and land cells: solid up to the sea surface
MAX_SCALE_ERROR = 0.01  # a projected CRS farther than this from true scale is reprojected
# Coordinates stored as float32 (common in netCDF) are off their lattice by up to half a
# float32 step (0.25 m at a UTM northing of 5e6); a grid is regular if every node is within
# this fraction of a cell of its lattice position.
LATTICE_TOLERANCE = 0.01
LATTICE_FILL = 0.5  # XYZ points on a lattice fill at least this share of it to be a grid
MAX_CELLS = 50_000_000  # 400 MB of float64: crop or resample a bigger grid
EXTRA_HINT = "pip install 'uwcover[site]'"
GRID_CACHE = 8  # grids kept read (validation, meshes and the figure each ask)

_DEG_EAST = {"degrees_east", "degree_east", "degrees_e", "degree_e", "degreee", "degreese"}
_DEG_NORTH = {"degrees_north", "degree_north", "degrees_n", "degree_n", "degreen", "degreesn"}
_METRES = {"m", "metre", "metres", "meter", "meters"}
_ELEVATION_NAMES = {"altitude", "height", "surface_altitude", "height_above_mean_sea_level",
                    "height_above_geoid", "height_above_reference_ellipsoid"}
_DEPTH_NAMES = {"depth", "sea_floor_depth", "sea_floor_depth_below_geoid",
                "sea_floor_depth_below_sea_surface", "sea_floor_depth_below_mean_sea_level",
                "sea_floor_depth_below_reference_ellipsoid"}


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
        tr = _transformer(self._crs(), _pyproj().CRS.from_epsg(4326))
        lon, lat = tr.transform(real[:, 0], real[:, 1])
        return np.column_stack([lon, lat])

    def from_lonlat(self, lonlat: np.ndarray) -> np.ndarray:
        """Longitude, latitude ``(n, 2)`` [degrees] -> engine ``(n, 2)`` [m]."""
        lonlat = np.asarray(lonlat, dtype=np.float64).reshape(-1, 2)
        tr = _transformer(_pyproj().CRS.from_epsg(4326), self._crs())
        e, n = tr.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([e, n]) - np.asarray(self.offset)

    def _crs(self) -> Any:
        if self.crs is None:
            raise ValueError("this grid's file named no CRS: its frame has no lon/lat")
        return _pyproj().CRS.from_user_input(self.crs)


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
class _Source:
    """A grid as a file gives it, oriented: ``values: (nx, ny)`` (NaN = nodata) at nodes
    ``x: (nx,)``, ``y: (ny,)``, both strictly increasing, in ``crs`` units."""

    x: np.ndarray
    y: np.ndarray
    values: np.ndarray
    crs: Any  # pyproj.CRS or None
    sign: str | None = None  # "depth" / "elevation" when the file's metadata says
    sign_reason: str = ""


class _Where:
    """Error context: the file to name in messages and the key prefix of every option."""

    def __init__(self, where: str | Path, prefix: str, path: Path):
        self.where, self.prefix, self.path = str(where), prefix, path

    def fail(self, option: str, problem: str) -> InputError:
        return InputError(self.where, f"{self.prefix}.{option}" if self.prefix else option, problem)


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
    w = _Where(path if where is None else where, prefix, path)
    fmt = grid_format(path)
    if fmt != "numpy" and not path.is_file():  # NumPy's own words for it, as before
        raise w.fail("file", f"file not found: {path.name}")
    _check_options(w, fmt, values=values, variable=variable, crop=crop, resample=resample,
                   projection=projection, crs=crs, key=key, cell=cell, origin=origin)
    if fmt == "numpy":
        assert cell is not None  # _check_options requires it
        depth = read_array(path, key, w)
        x0, y0 = origin if origin is not None else (0.0, 0.0)
        return Grid(depth=depth, cell=(float(cell[0]), float(cell[1])),
                    origin=(float(x0), float(y0)), sign="depth, as the array holds",
                    frame=Frame(crs=None, source_crs=None, projection="none", offset=(0.0, 0.0)))
    new_cell = _cell_pair(resample)
    if fmt == "geotiff":
        src = _read_geotiff(w, crop)
    elif fmt == "netcdf":
        src = _read_netcdf(w, variable, crop)
    else:
        src = _read_xyz(w, crs, crop, new_cell)
    return _to_grid(w, src, values, projection, new_cell)


def _check_options(w: _Where, fmt: str, **given: Any) -> None:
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
        for a, c in enumerate(_cell_pair(res) or ()):
            if not (math.isfinite(c) and c > 0):
                raise w.fail("resample", f"cell size must be a finite number > 0, got {c:g}")


def _cell_pair(resample: float | tuple[float, float] | None) -> tuple[float, float] | None:
    if resample is None:
        return None
    if isinstance(resample, (int, float)):
        return (float(resample), float(resample))
    dx, dy = resample
    return (float(dx), float(dy))


# --------------------------------------------------------------------------- a scene's seabed

_grids: OrderedDict[tuple, Grid] = OrderedDict()


def seabed_grid(obstacle: Heightfield, where: str | Path, key: str) -> Grid:
    """The :class:`Grid` of a heightfield obstacle (read once per file version, then cached;
    its ``depth`` is read-only). Errors name ``where`` (the scene file) and ``key``
    (``obstacles[0]``)."""
    try:
        st = os.stat(obstacle.path)
        stamp: tuple = (st.st_mtime_ns, st.st_size, st.st_ino)
    except OSError:
        stamp = ()  # the reader says what is wrong, with the key
    ck = (obstacle, stamp)
    if ck in _grids:
        _grids.move_to_end(ck)
        return _grids[ck]
    grid = read_grid(obstacle.path, values=obstacle.values, variable=obstacle.variable,
                     crop=obstacle.crop, resample=obstacle.resample,
                     projection=obstacle.projection, crs=obstacle.crs, key=obstacle.key,
                     cell=obstacle.given_cell, origin=obstacle.given_origin,
                     where=where, prefix=key)
    grid.depth.flags.writeable = False  # shared by every caller
    _grids[ck] = grid
    while len(_grids) > GRID_CACHE:
        _grids.popitem(last=False)
    return grid


def load_depth_grid(obstacle: Heightfield, where: str, key: str) -> np.ndarray:
    """The seabed depth grid ``(nx, ny) float`` [m] of a heightfield obstacle (a copy)."""
    return np.array(seabed_grid(obstacle, where, key).depth)


def _raster_frame(obstacle: Heightfield) -> tuple[tuple[float, float], tuple[float, float]]:
    grid = seabed_grid(obstacle, obstacle.path, "")
    return grid.cell, grid.origin


# --------------------------------------------------------------------------- .npy / .npz

def read_array(path: Path, key: str | None, w: _Where) -> np.ndarray:
    """A ``.npy`` array or a ``.npz`` archive's array ``key`` as ``(nx, ny) float64`` [m].

    The array is used as it is: ``depth[i, j]`` with i along x; it must be real, finite and at
    least 2 x 2 (negative depths are land above the sea, kept as given).
    """
    fname = path.name
    try:
        with open(path, "rb") as fh:
            loaded = np.load(fh, allow_pickle=False)
            if isinstance(loaded, np.lib.npyio.NpzFile):
                with loaded:
                    names = list(loaded.files)
                    if not names:
                        raise w.fail("file", f"{fname} holds no arrays")
                    if key is not None:
                        if key not in names:
                            raise w.fail("key", f"{fname} holds no array named {key!r}; it "
                                         f"holds {', '.join(names)}")
                        name = key
                    elif len(names) == 1:
                        name = names[0]
                    else:
                        raise w.fail("key", f"missing: {fname} holds {', '.join(names)}; name "
                                     "the depth grid with key")
                    grid = loaded[name]
            else:
                if key is not None:
                    raise w.fail("key", f"{fname} is a single .npy array, not a .npz archive "
                                 "with named arrays")
                grid = loaded
    except InputError:
        raise
    except ValueError as err:
        if "pickle" in str(err):  # NumPy's words for "no valid .npy header" and object arrays
            problem = "is not a NumPy .npy/.npz array of numbers"
        else:
            problem = f"cannot be read as .npy/.npz: {err}"
        raise w.fail("file", f"{fname} {problem}{_suffix_hint(path)}") from None
    except Exception as err:  # zip and format errors come in many types
        raise w.fail("file", f"cannot read {fname} as .npy/.npz: {err}{_suffix_hint(path)}") from None
    if not isinstance(grid, np.ndarray):
        raise w.fail("file", f"{fname} holds no array")
    if grid.dtype.kind not in "iuf":  # complex, bool, strings, records are no depths
        raise w.fail("file", f"depth grid must hold real numbers, got dtype {grid.dtype}")
    if grid.ndim != 2 or min(grid.shape) < 2:
        raise w.fail("file", f"depth grid must be 2-D and at least 2 x 2, got shape {grid.shape}")
    grid = np.asarray(grid, dtype=float)
    bad = np.argwhere(~np.isfinite(grid))
    if len(bad):
        i, j = bad[0]
        raise w.fail("file", f"depth grid must hold finite numbers; [{i}, {j}] is {grid[i, j]} "
                     f"({len(bad)} such cells)")
    return grid


def _suffix_hint(path: Path) -> str:
    if path.suffix.lower() in _model.ARRAY_SUFFIXES:
        return ""
    return (f" (a grid file is {', '.join(_model.ARRAY_SUFFIXES + RASTER_SUFFIXES)}; "
            f"{path.suffix or 'no suffix'} is read as NumPy)")


# --------------------------------------------------------------------------- lazy imports

def _need(module: str, w: _Where, what: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise w.fail("file", f"reading {what} needs the Python package {module.split('.')[0]}, "
                     f"part of uwcover's 'site' extra: {EXTRA_HINT}") from None


def _pyproj() -> Any:
    import pyproj

    return pyproj


def _transformer(src: Any, dst: Any) -> Any:
    return _pyproj().Transformer.from_crs(src, dst, always_xy=True)


def _crs_label(crs: Any) -> str | None:
    """``"EPSG:32610"`` when the CRS has an authority code, else the PROJ string it was made
    from (the local plane), else its WKT."""
    if crs is None:
        return None
    auth = crs.to_authority(min_confidence=90)
    if auth:
        return f"{auth[0]}:{auth[1]}"
    return crs.srs if crs.srs.startswith("+proj") else crs.to_wkt()


# --------------------------------------------------------------------------- crop helpers

def _lonlat_box_in(crs: Any, crop: Crop, geographic: bool) -> tuple[float, float, float, float]:
    """The crop box (x0, y0, x1, y1) in the file's coordinates."""
    (x0, y0), (x1, y1) = crop.min, crop.max
    if crop.crs == "file" or crs is None:
        return x0, y0, x1, y1
    if geographic:
        if x0 > 180.0:  # a box given in 0-360 longitudes, as the grid's were read in -180-180
            x0, x1 = x0 - 360.0, x1 - 360.0
        return x0, y0, x1, y1
    # The box's edges, densified, in the file's CRS: their bounding box holds the whole box.
    tr = _transformer(_pyproj().CRS.from_epsg(4326), crs)
    return tuple(tr.transform_bounds(x0, y0, x1, y1, densify_pts=41))


def _wrap_lon(lon: float) -> float:
    return lon - 360.0 if lon > 180.0 else lon


def _index_range(w: _Where, coords: np.ndarray, lo: float, hi: float, axis: str) -> slice:
    """The contiguous index range of ``coords`` (monotonic, file order) inside [lo, hi]."""
    eps = 1e-9 * max(1.0, float(np.abs(coords).max()))
    inside = np.flatnonzero((coords >= lo - eps) & (coords <= hi + eps))
    if len(inside) < 2:
        raise w.fail("crop", f"keeps {len(inside)} node(s) along {axis} of {w.path.name} "
                     f"(its {axis} runs {coords.min():g} to {coords.max():g}); a grid needs 2")
    return slice(int(inside[0]), int(inside[-1]) + 1)


def _crop_slices(w: _Where, x: np.ndarray, y: np.ndarray, crs: Any, geographic: bool,
                 crop: Crop | None) -> tuple[slice, slice]:
    if crop is None:
        return slice(None), slice(None)
    if crop.crs == "lonlat" and crs is None:
        raise w.fail("crop.crs", f"{w.path.name} names no CRS, so a lon/lat box cannot be "
                     "placed on it; give the box in the file's coordinates (crs = \"file\")")
    x0, y0, x1, y1 = _lonlat_box_in(crs, crop, geographic)
    return _index_range(w, x, x0, x1, "x"), _index_range(w, y, y0, y1, "y")


def _check_size(w: _Where, nx: int, ny: int) -> None:
    if nx * ny > MAX_CELLS:
        raise w.fail("file", f"{w.path.name}: {nx} x {ny} nodes is more than {MAX_CELLS:,}; crop "
                     "it to the site")


# --------------------------------------------------------------------------- GeoTIFF

def _read_geotiff(w: _Where, crop: Crop | None) -> _Source:
    rasterio = _need("rasterio", w, "a GeoTIFF")
    _need("pyproj", w, "a GeoTIFF")
    from rasterio.errors import NotGeoreferencedWarning, RasterioError
    from rasterio.windows import Window

    name = w.path.name
    try:
        with warnings.catch_warnings():
            # GDAL opens a plain TIFF with an identity transform: that is no seabed position.
            warnings.simplefilter("error", NotGeoreferencedWarning)
            try:
                ds = rasterio.open(w.path)
            except NotGeoreferencedWarning:
                raise w.fail("file", f"{name} is not georeferenced (no transform or CRS): "
                             "save the seabed as .npy with cell and origin instead") from None
        with ds:
            if ds.count != 1:
                raise w.fail("file", f"{name} has {ds.count} bands; a seabed grid has one "
                             "(is it a picture of a chart?)")
            if ds.dtypes[0].startswith("complex"):
                raise w.fail("file", f"{name} holds {ds.dtypes[0]} numbers, not depths")
            t = ds.transform
            if t.b != 0 or t.d != 0:
                raise w.fail("file", f"{name} is rotated (transform {tuple(t)[:6]}): warp it "
                             "north-up first (gdalwarp)")
            if ds.width < 2 or ds.height < 2:
                raise w.fail("file", f"{name} is {ds.width} x {ds.height} pixels; a grid needs "
                             "at least 2 x 2")
            crs = _pyproj().CRS.from_user_input(ds.crs.to_wkt()) if ds.crs else None
            geographic = bool(crs is not None and crs.is_geographic)
            # Pixel centres (GDAL reports pixel-is-point files shifted to this convention too).
            xs = t.c + t.a * (np.arange(ds.width) + 0.5)
            ys = t.f + t.e * (np.arange(ds.height) + 0.5)
            if geographic and xs.min() > 180.0:
                xs = xs - 360.0
            cols, rows = _crop_slices(w, xs, ys, crs, geographic, crop)
            c0, c1, _ = cols.indices(ds.width)
            r0, r1, _ = rows.indices(ds.height)
            _check_size(w, c1 - c0, r1 - r0)
            band = ds.read(1, window=Window(c0, r0, c1 - c0, r1 - r0), masked=True)
            band = np.ma.filled(band.astype(np.float64), np.nan)
            scale, offset = ds.scales[0], ds.offsets[0]
    except InputError:
        raise
    except RasterioError as err:
        raise w.fail("file", f"cannot read {name} as a GeoTIFF: {err}") from None
    values = band * scale + offset
    xs, ys = xs[cols], ys[rows]
    values = values.T  # (rows, cols) -> (x, y)
    if xs[0] > xs[-1]:
        xs, values = xs[::-1], values[::-1, :]
    if ys[0] > ys[-1]:  # north-up: row 0 is the northern edge
        ys, values = ys[::-1], values[:, ::-1]
    return _Source(x=xs, y=ys, values=values, crs=crs)


# --------------------------------------------------------------------------- netCDF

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


def _netcdf_crs(w: _Where, ds: Any, var: Any, geographic: bool) -> Any:
    pyproj = _pyproj()
    gm = var.attrs.get("grid_mapping") or var.encoding.get("grid_mapping")
    if gm:
        gm = str(gm).split(":")[0].strip()
        if gm not in ds.variables:
            raise w.fail("file", f"{w.path.name}: grid_mapping {gm!r} names no variable")
        attrs = ds[gm].attrs
        try:
            for k in ("crs_wkt", "spatial_ref"):
                if k in attrs:
                    return pyproj.CRS.from_wkt(str(attrs[k]))
            return pyproj.CRS.from_cf(dict(attrs))
        except pyproj.exceptions.CRSError as err:
            raise w.fail("file", f"{w.path.name}: grid_mapping {gm!r} is no CRS: {err}") from None
    # CF: lon/lat coordinates without a grid mapping are WGS 84 (as GEBCO's are).
    return pyproj.CRS.from_epsg(4326) if geographic else None


def _netcdf_engine(w: _Where) -> str:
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


def _read_netcdf(w: _Where, variable: str | None, crop: Crop | None) -> _Source:
    xr = _need("xarray", w, "netCDF")
    _need("pyproj", w, "netCDF")
    name = w.path.name
    engine = _netcdf_engine(w)
    try:
        # Times are not needed and decoding them warns on some files.
        ds = xr.open_dataset(w.path, engine=engine, decode_times=False, decode_timedelta=False)
    except Exception as err:  # netCDF4 and HDF5 raise OSError, RuntimeError, ValueError, ...
        raise w.fail("file", f"cannot read {name} as netCDF: {err}") from None
    with ds:
        candidates = {n: _grid_dims(ds, v) for n, v in ds.data_vars.items()}
        usable = [n for n, d in candidates.items() if d is not None
                  and ds[n].dtype.kind in "iuf"]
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
                    raise w.fail("file", f"{name}: coordinate {dims[axis]} is in {u!r}, not "
                                 "metres")
        crs = _netcdf_crs(w, ds, var, geographic)
        xs = np.asarray(ds[dims["x"]].values, dtype=np.float64)
        ys = np.asarray(ds[dims["y"]].values, dtype=np.float64)
        for axis, c in (("x", xs), ("y", ys)):
            d = np.diff(c)
            if len(c) < 2 or not (np.all(d > 0) or np.all(d < 0)):
                raise w.fail("file", f"{name}: coordinate {dims[axis]} must be strictly "
                             "monotonic with at least 2 values")
        if geographic and xs.min() > 180.0:
            xs = xs - 360.0
        sx, sy = _crop_slices(w, xs, ys, crs, geographic, crop)
        _check_size(w, len(xs[sx]), len(ys[sy]))
        extra = {d: 0 for d in var.dims if d not in dims.values()}
        sub = var.isel({dims["x"]: sx, dims["y"]: sy, **extra})
        try:
            values = np.asarray(sub.transpose(dims["x"], dims["y"]).values, dtype=np.float64)
        except Exception as err:  # a truncated file fails only here, in the backend
            raise w.fail("file", f"cannot read {chosen} from {name}: {err}") from None
        sign, reason = _sign_from_attrs(chosen, var)
    xs, ys = xs[sx], ys[sy]
    if xs[0] > xs[-1]:
        xs, values = xs[::-1], values[::-1, :]
    if ys[0] > ys[-1]:
        ys, values = ys[::-1], values[:, ::-1]
    return _Source(x=xs, y=ys, values=values, crs=crs, sign=sign,
                   sign_reason=f"{chosen}: {reason}")


# --------------------------------------------------------------------------- XYZ points

_SPLIT = re.compile(r"[,;\s]+")


def _parse_xyz(w: _Where) -> np.ndarray:
    """The points ``(n, 3)`` of a text file: x y z per line, separated by whitespace, commas
    or semicolons; ``#`` starts a comment; one header line (``x,y,z``) may come first."""
    try:
        text = w.path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise w.fail("file", f"{w.path.name} is not a UTF-8 text file of x y z points") from None
    rows: list[tuple[float, float, float]] = []
    header_seen = False
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f for f in _SPLIT.split(line) if f]
        try:
            numbers = [float(f) for f in fields]
        except ValueError:
            if not rows and not header_seen:
                header_seen = True
                continue
            raise w.fail("file", f"{w.path.name} line {lineno}: not three numbers: "
                         f"{line[:60]!r}") from None
        if len(numbers) != 3:
            raise w.fail("file", f"{w.path.name} line {lineno}: {len(numbers)} values; want "
                         "x y z")
        if not all(math.isfinite(v) for v in numbers):
            raise w.fail("file", f"{w.path.name} line {lineno}: not finite: {line[:60]!r}")
        rows.append((numbers[0], numbers[1], numbers[2]))
    if len(rows) < 4:
        raise w.fail("file", f"{w.path.name} holds {len(rows)} x y z points; a grid needs at "
                     "least 4")
    return np.array(rows, dtype=np.float64)


def _lattice(c: np.ndarray) -> tuple[float, float, int] | None:
    """(start, step, count) when the values ``c`` all lie on one regular lattice."""
    u = np.unique(c)
    if len(u) < 2:
        return None
    step = float(np.min(np.diff(u)))
    k = (u - u[0]) / step
    if np.abs(k - np.rint(k)).max() > 1e-6:
        return None
    return float(u[0]), step, int(np.rint(k[-1])) + 1


def _read_xyz(w: _Where, crs: str | None, crop: Crop | None,
              cell: tuple[float, float] | None) -> _Source:
    pcrs = None
    if crs is not None:
        pyproj = _need("pyproj", w, "an XYZ file with a CRS")
        try:
            pcrs = pyproj.CRS.from_user_input(crs)
        except pyproj.exceptions.CRSError as err:
            raise w.fail("crs", f"not a CRS pyproj knows: {crs!r} ({err})") from None
    pts = _parse_xyz(w)
    geographic = bool(pcrs is not None and pcrs.is_geographic)
    if geographic and pts[:, 0].min() > 180.0:
        pts[:, 0] -= 360.0
    if crop is not None:
        if crop.crs == "lonlat" and pcrs is None:
            raise w.fail("crop.crs", f"{w.path.name} has no CRS (give crs), so a lon/lat box "
                         "cannot be placed on it; or give the box in the file's coordinates "
                         "(crs = \"file\")")
        x0, y0, x1, y1 = _lonlat_box_in(pcrs, crop, geographic)
        keep = (pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] >= y0) & (pts[:, 1] <= y1)
        pts = pts[keep]
        if len(pts) < 4:
            raise w.fail("crop", f"keeps {len(pts)} of the points of {w.path.name}; a grid "
                         "needs at least 4")
    # A metric file is gridded straight onto the asked cell; a geographic one on its own
    # lattice (degrees), then projected and resampled in metres.
    grid_cell = cell if (cell is not None and not geographic) else None
    lx, ly = _lattice(pts[:, 0]), _lattice(pts[:, 1])
    # A lattice mostly filled is a grid exported as points: placed as is, exactly. A sparse
    # one (a survey line) is scattered points.
    if (grid_cell is None and lx is not None and ly is not None
            and len(pts) >= LATTICE_FILL * lx[2] * ly[2]):
        nx, ny = lx[2], ly[2]
        _check_size(w, nx, ny)
        i = np.rint((pts[:, 0] - lx[0]) / lx[1]).astype(np.int64)
        j = np.rint((pts[:, 1] - ly[0]) / ly[1]).astype(np.int64)
        flat = i * ny + j
        uniq, counts = np.unique(flat, return_counts=True)
        if (counts > 1).any():
            k = int(np.flatnonzero(flat == uniq[counts > 1][0])[0])
            raise w.fail("file", f"{w.path.name}: two points at x = {pts[k, 0]:g}, "
                         f"y = {pts[k, 1]:g}")
        values = np.full((nx, ny), np.nan)
        values[i, j] = pts[:, 2]
        xs = lx[0] + lx[1] * np.arange(nx)
        ys = ly[0] + ly[1] * np.arange(ny)
        return _Source(x=xs, y=ys, values=values, crs=pcrs)
    from scipy.interpolate import griddata
    from scipy.spatial import QhullError

    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    if grid_cell is None:
        # Scattered points: a cell of the mean point spacing keeps about one point per cell.
        side = math.sqrt(float(np.prod(hi - lo)) / len(pts))
        grid_cell = (side, side)
    n = np.floor((hi - lo) / np.asarray(grid_cell) + 1e-9).astype(int) + 1
    if n.min() < 2:
        raise w.fail("resample", f"cell {grid_cell[0]:g} x {grid_cell[1]:g} is larger than the "
                     f"points' extent ({hi[0] - lo[0]:g} x {hi[1] - lo[1]:g})")
    _check_size(w, int(n[0]), int(n[1]))
    xs = lo[0] + grid_cell[0] * np.arange(n[0])
    ys = lo[1] + grid_cell[1] * np.arange(n[1])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    try:
        values = griddata(pts[:, :2], pts[:, 2], (gx, gy), method="linear")
    except QhullError as err:
        raise w.fail("file", f"{w.path.name}: the points span no area (all on one line?): "
                     f"{str(err).splitlines()[0]}") from None
    return _Source(x=xs, y=ys, values=values, crs=pcrs)


# --------------------------------------------------------------------------- to the engine

def _regular(c: np.ndarray) -> float | None:
    """The step of ``c: (n,)`` (increasing) when it is a regular lattice, else None."""
    step = (c[-1] - c[0]) / (len(c) - 1)
    lattice = c[0] + step * np.arange(len(c))
    return float(step) if np.abs(c - lattice).max() <= LATTICE_TOLERANCE * step else None


def _needs_projection(crs: Any) -> str:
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


def _scale_error(crs: Any, x: np.ndarray, y: np.ndarray) -> float:
    """The point scale factor's distance from 1 at the grid's centre (0 when unknown)."""
    pyproj = _pyproj()
    try:
        lon, lat = _transformer(crs, crs.geodetic_crs).transform(
            (x[0] + x[-1]) / 2, (y[0] + y[-1]) / 2)
        f = pyproj.Proj(crs).get_factors(lon, lat)
        return max(abs(f.meridional_scale - 1.0), abs(f.parallel_scale - 1.0))
    except Exception:  # a CRS PROJ cannot invert: keep the file's frame
        return 0.0


def _target_crs(src_crs: Any, projection: str, lon0: float, lat0: float) -> Any:
    """UTM zone of (lon0, lat0), or the azimuthal equidistant plane tangent there, on the
    file's datum."""
    pyproj = _pyproj()
    from pyproj.crs import ProjectedCRS
    from pyproj.crs.coordinate_operation import AzimuthalEquidistantConversion, UTMConversion

    geodetic = src_crs.geodetic_crs
    # A file's WKT (GeoTIFF keys, netCDF attributes) seldom matches the EPSG entry exactly;
    # the EPSG datum gives the zone its EPSG code (EPSG:32610) and a readable label.
    code = geodetic.to_authority(min_confidence=70)
    if code:
        geodetic = pyproj.CRS.from_authority(*code)
    if projection == "local":
        if geodetic.to_epsg() == 4326:
            return pyproj.CRS.from_proj4(f"+proj=aeqd +lat_0={lat0:.8f} +lon_0={lon0:.8f} "
                                         "+x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs")
        return ProjectedCRS(conversion=AzimuthalEquidistantConversion(lat0, lon0),
                            geodetic_crs=geodetic)
    zone = int(math.floor((_wrap_lon(lon0) + 180.0) / 6.0)) % 60 + 1
    out = ProjectedCRS(conversion=UTMConversion(str(zone), "N" if lat0 >= 0 else "S"),
                       geodetic_crs=geodetic)
    auth = out.to_authority(min_confidence=70)  # PROJ rates a built zone 70 against EPSG's
    if auth:
        known = pyproj.CRS.from_authority(*auth)
        if known.equals(out):
            return known
    return out


def _reproject(w: _Where, src: _Source, projection: str,
               cell: tuple[float, float] | None) -> tuple[np.ndarray, tuple[float, float], Any,
                                                          tuple[float, float]]:
    """Resample ``src`` onto a regular metric grid in the target CRS.

    Returns ``(values (nx, ny), cell, target_crs, offset)``: node (i, j) is at
    offset + (i, j) * cell in the target CRS.
    """
    from scipy.interpolate import RegularGridInterpolator

    if src.crs.is_geographic:
        lon0, lat0 = (src.x[0] + src.x[-1]) / 2, (src.y[0] + src.y[-1]) / 2
    else:
        lon0, lat0 = _transformer(src.crs, src.crs.geodetic_crs).transform(
            (src.x[0] + src.x[-1]) / 2, (src.y[0] + src.y[-1]) / 2)
    dst = _target_crs(src.crs, projection, float(lon0), float(lat0))
    fwd = _transformer(src.crs, dst)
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
    _check_size(w, nx, ny)
    gx, gy = np.meshgrid(x_lo + cell[0] * np.arange(nx), y_lo + cell[1] * np.arange(ny),
                         indexing="ij")
    sx, sy = _transformer(dst, src.crs).transform(gx.ravel(), gy.ravel())
    if src.crs.is_geographic and src.x.max() <= 180.0:
        sx = np.where(sx > src.x.max() + 180.0, sx - 360.0, sx)
    # Nodes a rounding error outside the footprint's edge take the edge's value.
    pts = np.column_stack([np.clip(sx, src.x[0], src.x[-1]), np.clip(sy, src.y[0], src.y[-1])])
    interp = RegularGridInterpolator((src.x, src.y), src.values, method="linear",
                                     bounds_error=False, fill_value=np.nan)
    values = interp(pts).reshape(nx, ny)
    return values, (float(cell[0]), float(cell[1])), dst, (float(x_lo), float(y_lo))


def _resample(w: _Where, src: _Source, cell: tuple[float, float]) -> tuple[np.ndarray, np.ndarray,
                                                                         np.ndarray]:
    from scipy.interpolate import RegularGridInterpolator

    nx = int(math.floor((src.x[-1] - src.x[0]) / cell[0] + 1e-9)) + 1
    ny = int(math.floor((src.y[-1] - src.y[0]) / cell[1] + 1e-9)) + 1
    if nx < 2 or ny < 2:
        raise w.fail("resample", f"cell {cell[0]:g} x {cell[1]:g} m is larger than the grid "
                     f"({src.x[-1] - src.x[0]:g} x {src.y[-1] - src.y[0]:g} m)")
    _check_size(w, nx, ny)
    xs = src.x[0] + cell[0] * np.arange(nx)
    ys = src.y[0] + cell[1] * np.arange(ny)
    gx, gy = np.meshgrid(np.minimum(xs, src.x[-1]), np.minimum(ys, src.y[-1]), indexing="ij")
    interp = RegularGridInterpolator((src.x, src.y), src.values, method="linear")
    return interp(np.column_stack([gx.ravel(), gy.ravel()])).reshape(nx, ny), xs, ys


def _to_grid(w: _Where, src: _Source, values: str | None, projection: str,
             cell: tuple[float, float] | None) -> Grid:
    kind = values or src.sign
    sign = f"{values}, as given" if values else f"{src.sign}, from {src.sign_reason}"
    if kind is None:
        raise w.fail("values", f"missing: say whether {w.path.name} holds \"elevation\" "
                     "(negative below the sea surface, as GEBCO) or \"depth\" (positive down)")
    if np.isnan(src.values).all():
        raise w.fail("file", f"{w.path.name} holds no depths: every cell is nodata")
    depth = -src.values if kind == "elevation" else src.values
    src = _Source(x=src.x, y=src.y, values=depth, crs=src.crs)
    why = _needs_projection(src.crs)
    note = ""
    if not why and src.crs is not None:
        err = _scale_error(src.crs, src.x, src.y)
        if err > MAX_SCALE_ERROR:
            why = note = (f"{_crs_label(src.crs)} is {err:.1%} off true scale at the site; "
                          f"reprojected to {projection}")
    if why:
        depth, out_cell, dst, offset = _reproject(w, src, projection, cell)
        frame = Frame(crs=_crs_label(dst), source_crs=_crs_label(src.crs), projection=projection,
                      offset=offset, note=note)
    else:
        if cell is not None:
            depth, xs, ys = _resample(w, src, cell)
            out_cell = cell
        else:
            steps = (_regular(src.x), _regular(src.y))
            if steps[0] is None or steps[1] is None:
                raise w.fail("resample", f"missing: the nodes of {w.path.name} are not evenly "
                             "spaced; give resample (a cell in metres) to grid them")
            out_cell = (steps[0], steps[1])
        label = _crs_label(src.crs)
        frame = Frame(crs=label, source_crs=label, projection="file" if src.crs else "none",
                      offset=(float(src.x[0]), float(src.y[0])))
    nodata = np.isnan(depth)
    land = ~nodata & (depth < LAND_DEPTH)
    depth = np.where(nodata | land, LAND_DEPTH, depth)
    return Grid(depth=depth, cell=out_cell, origin=(0.0, 0.0), frame=frame, sign=sign,
                land_cells=int(land.sum()), nodata_cells=int(nodata.sum()))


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


# --------------------------------------------------------------------------- surface and solid

def surface_depth(depth: np.ndarray, cell: tuple[float, float], origin: tuple[float, float],
                  xy: np.ndarray) -> np.ndarray:
    """Depth z [m] of the triangulated seabed surface at ``xy: (n, 2) float`` [m] -> ``(n,)``.

    Exactly the surface of :func:`heightfield_solid` (cells split along the diagonal from
    (i, j) to (i+1, j+1)); NaN outside the grid.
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


def heightfield_solid(depth: np.ndarray, cell: tuple[float, float], origin: tuple[float, float],
                      floor: float) -> trimesh.Trimesh:
    """Close a seabed grid into a solid: the surface, four walls and a flat floor at z = floor.

    ``depth: (nx, ny) float`` [m], z of the sea floor at (origin + (i, j) * cell). Faces are
    oriented outward (the surface faces -z, toward the sea).
    """
    nx, ny = depth.shape
    xs = origin[0] + cell[0] * np.arange(nx)
    ys = origin[1] + cell[1] * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    top = np.column_stack([gx.ravel(), gy.ravel(), depth.ravel()])
    bottom = np.column_stack([gx.ravel(), gy.ravel(), np.full(nx * ny, floor)])
    n = nx * ny
    idx = np.arange(n).reshape(nx, ny)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    top_faces = np.concatenate([np.column_stack([a, c, b]), np.column_stack([a, d, c])])
    bottom_faces = top_faces[:, ::-1] + n
    # Boundary edges of the surface appear in one face only; each gets a wall quad.
    edges = np.concatenate([top_faces[:, [0, 1]], top_faces[:, [1, 2]], top_faces[:, [2, 0]]])
    code = edges[:, 0] * n + edges[:, 1]
    rev = edges[:, 1] * n + edges[:, 0]
    u, v = edges[~np.isin(code, rev)].T
    walls = np.concatenate([np.column_stack([v, u, u + n]), np.column_stack([v, u + n, v + n])])
    import trimesh

    return trimesh.Trimesh(vertices=np.vstack([top, bottom]),
                           faces=np.vstack([top_faces, bottom_faces, walls]), process=False)


def seabed_solid(obstacle: Heightfield, scene: Scene, key: str) -> trimesh.Trimesh:
    """The closed solid of a heightfield obstacle of ``scene``, its floor
    ``SEABED_FLOOR_MARGIN`` below the deeper of the grid and the workspace."""
    depth = load_depth_grid(obstacle, str(scene.path or "<scene>"), key)
    floor = max(float(depth.max()), scene.workspace.max[2]) + SEABED_FLOOR_MARGIN
    return heightfield_solid(depth, obstacle.cell, obstacle.origin, floor)


# --------------------------------------------------------------------------- a scene for a site

SITE_DEPTH_MARGIN = 5.0  # [m] the workspace reaches this far below the deepest seabed in it


def site_scene(path: str | Path, *, name: str, site: tuple[float, float] | None = None,
               size: float = 400.0, robots: int = 40, values: str | None = None,
               variable: str | None = None, crop: GridCrop | None = None,
               resample: float | tuple[float, float] | None = None, projection: str = "utm",
               crs: str | None = None, scene_dir: str | Path = ".") -> str:
    """A scene TOML for a square workspace of side ``size`` [m] over a grid file, centred on
    ``site`` (lon, lat; default: the grid's centre), one ship there with ``robots`` robots.

    The workspace reaches from the sea surface to :data:`SITE_DEPTH_MARGIN` below the deepest
    seabed in it, rounded up to 10 m. ``scene_dir``: where the scene will be saved (the grid
    file's path is written relative to it). Raises :class:`InputError` when the box leaves the
    grid or the site is not over water.
    """
    path = Path(path)
    grid = read_grid(path, values=values, variable=variable, crop=crop, resample=resample,
                     projection=projection, crs=crs)
    w = _Where(path, "", path)
    f = grid.frame
    if site is not None:
        if f.crs is None:
            raise w.fail("site", f"{path.name} names no CRS: a lon/lat site cannot be placed on it")
        centre = f.from_lonlat([site])[0]
    else:
        centre = np.array([(grid.x[0] + grid.x[-1]) / 2, (grid.y[0] + grid.y[-1]) / 2])
    lo, hi = centre - size / 2, centre + size / 2
    if lo[0] < grid.x[0] or lo[1] < grid.y[0] or hi[0] > grid.x[-1] or hi[1] > grid.y[-1]:
        raise w.fail("site", f"a {size:g} m box at ({centre[0]:.1f}, {centre[1]:.1f}) leaves the grid "
                     f"(x {grid.x[0]:g} to {grid.x[-1]:g}, y {grid.y[0]:g} to {grid.y[-1]:g} m): "
                     "move the site or crop wider")
    ticks = np.linspace(0.0, 1.0, 101)
    gx, gy = np.meshgrid(lo[0] + size * ticks, lo[1] + size * ticks, indexing="ij")
    seabed = surface_depth(grid.depth, grid.cell, grid.origin,
                           np.column_stack([gx.ravel(), gy.ravel()]))
    under_ship = float(surface_depth(grid.depth, grid.cell, grid.origin, centre[None, :])[0])
    if not under_ship > 0:
        raise w.fail("site", f"the site ({centre[0]:.1f}, {centre[1]:.1f}) is on land or nodata "
                     f"(seabed z = {under_ship:g} m): a ship needs water under it")
    zmax = 10.0 * math.ceil((float(seabed.max()) + SITE_DEPTH_MARGIN) / 10.0)
    rel = Path(os.path.relpath(path.resolve(), Path(scene_dir).resolve())).as_posix()
    corners = ""
    if f.crs is not None:
        (lon0, lat0), (lon1, lat1) = f.to_lonlat([lo, hi])
        corners = (f"\n# Workspace corners: {lon0:.5f} E {lat0:.5f} N to {lon1:.5f} E {lat1:.5f} N "
                   "(degrees, east and north positive).")
    lines = [
        f"# A site on {path.name}: {describe(grid)}.",
        f"# The scene's x, y are metres east and north of that engine (0, 0), the grid's first "
        f"node.{corners}",
        f"# Seabed in the workspace: {seabed.min():.1f} to {seabed.max():.1f} m deep; "
        f"{under_ship:.1f} m under the ship.",
        f"# robots is a first guess: `uwcover estimate` on this file says how many the box needs.",
        "",
        f"name = {_toml(name)}",
        "seed = 1",
        "",
        "[workspace]",
        f"min = [{lo[0]:.1f}, {lo[1]:.1f}, 0.0]",
        f"max = [{hi[0]:.1f}, {hi[1]:.1f}, {zmax:.1f}]",
        "",
        "[[ships]]",
        'name = "p1"',
        f"position = [{centre[0]:.1f}, {centre[1]:.1f}, 0.0]",
        f"robots = {robots}",
        'manifest = "paper"',
        "",
        "[[obstacles]]",
        'type = "heightfield"',
        f"file = {_toml(rel)}",
    ]
    options = {"values": values, "variable": variable, "crs": crs, "projection": projection,
               "resample": resample}
    for key, value in options.items():
        if value is not None and not (key == "projection" and value == "utm"):
            lines.append(f"{key} = {_toml(value)}")
    if crop is not None:
        lines.append(f"crop = {{ min = {_toml(list(crop.min))}, max = {_toml(list(crop.max))}, "
                     f"crs = {_toml(crop.crs)} }}")
    return "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value))


def main(argv: list[str] | None = None) -> int:
    """``python -m uwcover.geometry.heightfield FILE ...``: describe a grid file and write a
    scene for a site on it (see ``--help``). Exit status 2 on a bad file or option."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m uwcover.geometry.heightfield",
                                 description="Read a seabed grid file (GeoTIFF, netCDF, XYZ) as "
                                 "a scene would and write a scene TOML for a site on it.")
    ap.add_argument("file", type=Path)
    ap.add_argument("--values", choices=VALUES, help="the file holds elevation (negative down, "
                    "as GEBCO) or depth (positive down); netCDF metadata may say")
    ap.add_argument("--variable", help="netCDF: the data variable")
    ap.add_argument("--crop", nargs=4, type=float, metavar=("X0", "Y0", "X1", "Y1"),
                    help="keep this box (lon/lat degrees unless --crop-crs file)")
    ap.add_argument("--crop-crs", choices=CROP_FRAMES, default="lonlat")
    ap.add_argument("--projection", choices=PROJECTIONS, default="utm",
                    help="for lon/lat grids: UTM zone of the centre, or a local tangent plane")
    ap.add_argument("--resample", type=float, metavar="CELL", help="new cell [m]")
    ap.add_argument("--crs", help="XYZ files: the CRS of x, y (EPSG:4326 for lon/lat)")
    ap.add_argument("--site", nargs=2, type=float, metavar=("LON", "LAT"),
                    help="centre of the workspace (default: the grid's centre)")
    ap.add_argument("--size", type=float, default=400.0, help="workspace side [m] (400)")
    ap.add_argument("--robots", type=int, default=40, help="robots on the ship (40)")
    ap.add_argument("--out", type=Path, help="write the scene here (default: print it)")
    args = ap.parse_args(argv)
    crop = None
    if args.crop is not None:
        x0, y0, x1, y1 = args.crop
        crop = GridCrop(min=(x0, y0), max=(x1, y1), crs=args.crop_crs)
    name = (args.out.stem if args.out else args.file.stem) or "site"
    try:
        text = site_scene(args.file, name=name, site=tuple(args.site) if args.site else None,
                          size=args.size, robots=args.robots, values=args.values,
                          variable=args.variable, crop=crop, resample=args.resample,
                          projection=args.projection, crs=args.crs,
                          scene_dir=args.out.parent if args.out else ".")
    except InputError as err:
        print(err, file=sys.stderr)
        return 2
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


# A raster heightfield's cell and origin come from its file: the format layer asks here.
_model.register_raster_frame(_raster_frame)

if __name__ == "__main__":
    raise SystemExit(main())
