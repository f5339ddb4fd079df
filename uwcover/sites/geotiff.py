"""GeoTIFF and Cloud-Optimized GeoTIFF seabeds (rasterio): one band, north-up, nodes at pixel
centres; only the crop's window is read."""
from __future__ import annotations

import warnings
from contextlib import contextmanager
from typing import Any, Iterator

import numpy as np

from uwcover.errors import InputError
from uwcover.scene.model import GridCrop
from uwcover.sites.crop import crop_slices
from uwcover.sites.grid import Extent, Source, Where, check_size, need, pyproj


@contextmanager
def _opened(w: Where) -> Iterator[tuple[Any, np.ndarray, np.ndarray, Any]]:
    """The open dataset, checked, with its node coordinates ``xs`` (columns), ``ys`` (rows) in
    file order and its CRS (pyproj, or None). Read errors become :class:`InputError`."""
    rasterio = need("rasterio", w, "a GeoTIFF")
    need("pyproj", w, "a GeoTIFF")
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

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
            crs = pyproj().CRS.from_user_input(ds.crs.to_wkt()) if ds.crs else None
            # Pixel centres (GDAL reports pixel-is-point files shifted to this convention too).
            xs = t.c + t.a * (np.arange(ds.width) + 0.5)
            ys = t.f + t.e * (np.arange(ds.height) + 0.5)
            if crs is not None and crs.is_geographic and xs.min() > 180.0:
                xs = xs - 360.0
            yield ds, xs, ys, crs
    except InputError:
        raise
    except RasterioError as err:
        raise w.fail("file", f"cannot read {name} as a GeoTIFF: {err}") from None


def extent(w: Where) -> Extent:
    """The grid's extent from the file's header (no pixel is read)."""
    with _opened(w) as (ds, xs, ys, crs):
        t = ds.transform
        return Extent(x=(float(xs.min()), float(xs.max())), y=(float(ys.min()), float(ys.max())),
                      step=(abs(t.a), abs(t.e)), shape=(ds.width, ds.height), crs=crs)


def read(w: Where, crop: GridCrop | None) -> Source:
    """The pixels inside ``crop`` (all without one), oriented, NaN where nodata or masked."""
    from rasterio.windows import Window

    with _opened(w) as (ds, xs, ys, crs):
        geographic = bool(crs is not None and crs.is_geographic)
        cols, rows = crop_slices(w, xs, ys, crs, geographic, crop)
        c0, c1, _ = cols.indices(ds.width)
        r0, r1, _ = rows.indices(ds.height)
        check_size(w, c1 - c0, r1 - r0)
        band = ds.read(1, window=Window(c0, r0, c1 - c0, r1 - r0), masked=True)
        band = np.ma.filled(band.astype(np.float64), np.nan)
        scale, offset = ds.scales[0], ds.offsets[0]
    values = band * scale + offset
    xs, ys = xs[cols], ys[rows]
    values = values.T  # (rows, cols) -> (x, y)
    if xs[0] > xs[-1]:
        xs, values = xs[::-1], values[::-1, :]
    if ys[0] > ys[-1]:  # north-up: row 0 is the northern edge
        ys, values = ys[::-1], values[:, ::-1]
    return Source(x=xs, y=ys, values=values, crs=crs)
