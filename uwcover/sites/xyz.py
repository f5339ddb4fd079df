"""XYZ point files: ``x y z`` per line. Points on a regular lattice that they mostly fill (a
grid exported as points) are placed as they are; scattered points are triangulated and
interpolated linearly (SciPy ``griddata``). Text has no windows: the whole file is parsed,
and the crop chooses the points that are gridded."""
from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from uwcover.scene.model import GridCrop
from uwcover.sites.crop import box_in_file
from uwcover.sites.grid import Extent, Source, Where, check_size, need

LATTICE_FILL = 0.5  # XYZ points on a lattice fill at least this share of it to be a grid

_SPLIT = re.compile(r"[,;\s]+")


def _parse(w: Where) -> np.ndarray:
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


def _points(w: Where, crs: str | None) -> tuple[np.ndarray, Any]:
    """The file's points (longitudes in -180..180 when stored above) and its CRS (pyproj)."""
    pcrs = None
    if crs is not None:
        pyproj = need("pyproj", w, "an XYZ file with a CRS")
        try:
            pcrs = pyproj.CRS.from_user_input(crs)
        except pyproj.exceptions.CRSError as err:
            raise w.fail("crs", f"not a CRS pyproj knows: {crs!r} ({err})") from None
    pts = _parse(w)
    if pcrs is not None and pcrs.is_geographic and pts[:, 0].min() > 180.0:
        pts[:, 0] -= 360.0
    return pts, pcrs


def _spacing(pts: np.ndarray) -> tuple[float, float]:
    """The points' lattice steps, else the side of a square of the mean area per point."""
    lx, ly = _lattice(pts[:, 0]), _lattice(pts[:, 1])
    if lx is not None and ly is not None and len(pts) >= LATTICE_FILL * lx[2] * ly[2]:
        return lx[1], ly[1]
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    side = math.sqrt(float(np.prod(hi - lo)) / len(pts))
    return side, side


def extent(w: Where, crs: str | None) -> Extent:
    """The points' bounding box (the whole file is parsed)."""
    pts, pcrs = _points(w, crs)
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    step = _spacing(pts)
    shape = tuple(int(np.floor((hi[a] - lo[a]) / step[a] + 1e-9)) + 1 for a in range(2))
    return Extent(x=(float(lo[0]), float(hi[0])), y=(float(lo[1]), float(hi[1])), step=step,
                  shape=shape, crs=pcrs)


def read(w: Where, crs: str | None, crop: GridCrop | None,
         cell: tuple[float, float] | None) -> Source:
    """The points inside ``crop`` on a grid: their own lattice, else ``cell`` (metric files)
    or their mean spacing."""
    pts, pcrs = _points(w, crs)
    geographic = bool(pcrs is not None and pcrs.is_geographic)
    if crop is not None:
        if crop.crs == "lonlat" and pcrs is None:
            raise w.fail("crop.crs", f"{w.path.name} has no CRS (give crs), so a lon/lat box "
                         "cannot be placed on it; or give the box in the file's coordinates "
                         "(crs = \"file\")")
        x0, y0, x1, y1 = box_in_file(pcrs, crop, geographic)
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
        check_size(w, nx, ny)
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
        return Source(x=xs, y=ys, values=values, crs=pcrs)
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
    check_size(w, int(n[0]), int(n[1]))
    xs = lo[0] + grid_cell[0] * np.arange(n[0])
    ys = lo[1] + grid_cell[1] * np.arange(n[1])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    try:
        values = griddata(pts[:, :2], pts[:, 2], (gx, gy), method="linear")
    except QhullError as err:
        raise w.fail("file", f"{w.path.name}: the points span no area (all on one line?): "
                     f"{str(err).splitlines()[0]}") from None
    return Source(x=xs, y=ys, values=values, crs=pcrs)
