"""Crop boxes: a :class:`~uwcover.scene.model.GridCrop` in a file's own coordinates, and the
box a site needs (:func:`site_crop`), so that a reader reads only that window.

A crop is a box ``min``/``max`` in lon/lat (``crs = "lonlat"``) or in the file's own
coordinates (``crs = "file"``), applied before reading, so a global GEBCO file reads only the
site. Nodes on the box's edge are kept.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from uwcover.scene.model import GridCrop
from uwcover.sites.grid import Extent, Where, pyproj, transformer
from uwcover.sites.project import reprojection_reason, target_crs

#: Around a site's box, a crop keeps this many of the file's cells on every side (bilinear
#: interpolation needs the nodes beyond the box; the footprint of a reprojected grid is
#: slightly turned and curved) ...
SITE_CROP_CELLS = 2
#: ... and this share of the box's side more.
SITE_CROP_SLACK = 0.05
_EDGE_POINTS = 21  # points along each side of a box transformed between CRSs


def box_in_file(crs: Any, crop: GridCrop, geographic: bool) -> tuple[float, float, float, float]:
    """The crop box (x0, y0, x1, y1) in the file's coordinates."""
    (x0, y0), (x1, y1) = crop.min, crop.max
    if crop.crs == "file" or crs is None:
        return x0, y0, x1, y1
    if geographic:
        if x0 > 180.0:  # a box given in 0-360 longitudes, as the grid's were read in -180-180
            x0, x1 = x0 - 360.0, x1 - 360.0
        return x0, y0, x1, y1
    # The box's edges, densified, in the file's CRS: their bounding box holds the whole box.
    tr = transformer(pyproj().CRS.from_epsg(4326), crs)
    return tuple(tr.transform_bounds(x0, y0, x1, y1, densify_pts=41))


def index_range(w: Where, coords: np.ndarray, lo: float, hi: float, axis: str) -> slice:
    """The contiguous index range of ``coords`` (monotonic, file order) inside [lo, hi]."""
    eps = 1e-9 * max(1.0, float(np.abs(coords).max()))
    inside = np.flatnonzero((coords >= lo - eps) & (coords <= hi + eps))
    if len(inside) < 2:
        raise w.fail("crop", f"keeps {len(inside)} node(s) along {axis} of {w.path.name} "
                     f"(its {axis} runs {coords.min():g} to {coords.max():g}); a grid needs 2")
    return slice(int(inside[0]), int(inside[-1]) + 1)


def crop_slices(w: Where, x: np.ndarray, y: np.ndarray, crs: Any, geographic: bool,
                crop: GridCrop | None) -> tuple[slice, slice]:
    """The index ranges of nodes ``x``, ``y`` (file order) that ``crop`` keeps."""
    if crop is None:
        return slice(None), slice(None)
    if crop.crs == "lonlat" and crs is None:
        raise w.fail("crop.crs", f"{w.path.name} names no CRS, so a lon/lat box cannot be "
                     "placed on it; give the box in the file's coordinates (crs = \"file\")")
    x0, y0, x1, y1 = box_in_file(crs, crop, geographic)
    return index_range(w, x, x0, x1, "x"), index_range(w, y, y0, y1, "y")


def site_crop(w: Where, ext: Extent, site: tuple[float, float] | None, size: float,
              projection: str = "utm") -> GridCrop:
    """The crop that keeps a square of side ``size`` [m] in the metric frame, centred on
    ``site`` (lon, lat [degrees]; default: the centre of the file's extent), and
    :data:`SITE_CROP_CELLS` cells and :data:`SITE_CROP_SLACK` of the side around it.

    In lon/lat for a lon/lat file, else in the file's coordinates; rounded outward. Raises
    :class:`InputError` (key ``site``) when the square leaves the file's grid."""
    crs, geographic = ext.crs, ext.geographic
    (x_lo, x_hi), (y_lo, y_hi) = ext.x, ext.y
    if site is not None and crs is None:
        raise w.fail("site", f"{w.path.name} names no CRS: a lon/lat site cannot be placed on it")
    if site is None:
        cx, cy = (x_lo + x_hi) / 2, (y_lo + y_hi) / 2
    elif geographic:
        cx, cy = float(site[0]), float(site[1])
        if cx < x_lo and cx + 360.0 <= x_hi:  # a file stored in 0-360 longitudes
            cx += 360.0
    else:
        cx, cy = transformer(pyproj().CRS.from_epsg(4326), crs).transform(*site)
    half = size / 2
    if crs is None:
        box = (cx - half, cy - half, cx + half, cy + half)
    else:
        # The square in the metric frame a read will choose, its edges back in the file's CRS.
        why, _ = reprojection_reason(crs, np.array([cx, cx]), np.array([cy, cy]), projection)
        if why:
            lon, lat = ((cx, cy) if geographic
                        else transformer(crs, crs.geodetic_crs).transform(cx, cy))
            dst = target_crs(crs, projection, float(lon), float(lat))
            mx, my = transformer(crs, dst).transform(cx, cy)
            t = np.linspace(-half, half, _EDGE_POINTS)
            ex = np.concatenate([mx + t, mx + t, np.full_like(t, mx - half), np.full_like(t, mx + half)])
            ey = np.concatenate([np.full_like(t, my - half), np.full_like(t, my + half), my + t, my + t])
            fx, fy = transformer(dst, crs).transform(ex, ey)
            if geographic and cx > 180.0:
                fx = np.where(fx < cx - 180.0, fx + 360.0, fx)
            box = (float(np.min(fx)), float(np.min(fy)), float(np.max(fx)), float(np.max(fy)))
        else:
            box = (cx - half, cy - half, cx + half, cy + half)
    if not (box[0] >= x_lo and box[1] >= y_lo and box[2] <= x_hi and box[3] <= y_hi):
        unit = "degrees" if geographic else "in the file's units"
        where = f"lon/lat ({site[0]:g}, {site[1]:g})" if site is not None else "the grid's centre"
        raise w.fail("site", f"a {size:g} m box at {where} leaves the grid of {w.path.name} "
                     f"(x {x_lo:g} to {x_hi:g}, y {y_lo:g} to {y_hi:g}, {unit}): move the site "
                     "or make --size smaller")
    mx_, my_ = (SITE_CROP_CELLS * ext.step[0] + SITE_CROP_SLACK * (box[2] - box[0]),
                SITE_CROP_CELLS * ext.step[1] + SITE_CROP_SLACK * (box[3] - box[1]))
    box = (max(box[0] - mx_, x_lo), max(box[1] - my_, y_lo),
           min(box[2] + mx_, x_hi), min(box[3] + my_, y_hi))
    digits = 6 if geographic else 1  # about 0.1 m either way, outward
    lo = (_round(box[0], digits, math.floor), _round(box[1], digits, math.floor))
    hi = (_round(box[2], digits, math.ceil), _round(box[3], digits, math.ceil))
    # Longitudes above 180 are the file's own (a 0-360 grid): a lon/lat box would be wrapped.
    return GridCrop(min=lo, max=hi, crs="lonlat" if geographic and hi[0] <= 180.0 else "file")


def _round(value: float, digits: int, how) -> float:
    return how(value * 10 ** digits) / 10 ** digits
