"""The scene for a site: a square workspace on a seabed grid file, one ship at its centre, and
the heightfield obstacle, cropped to the site (``uwcover site``).

:func:`locate` reads the grid the way the scene will (only the crop's window) and places the
workspace; :func:`scene_text` writes the TOML with a fleet size the caller chose (``uwcover
site`` sizes it with :mod:`uwcover.analysis.fleet`); :func:`write_scene` writes it, never over
an existing file unless asked.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uwcover.files import OutputError, STDOUT, refuse_inputs, write_text
from uwcover.scene.model import GridCrop
from uwcover.sites.crop import site_crop
from uwcover.sites.grid import Extent, Grid, Where, describe, surface_depth
from uwcover.sites.read import grid_extent, grid_format, read_grid

SITE_DEPTH_MARGIN = 5.0  # [m] the workspace reaches this far below the deepest seabed in it
SITE_SIZE = 400.0        # [m] the workspace's side unless asked
_SAMPLES = 101           # seabed samples along each side of the workspace (its depth range)


@dataclass(frozen=True, eq=False)
class Site:
    """A workspace placed on a grid file.

    ``grid``: what was read (the crop's window); ``extent``: the file's whole grid (``None``
    for a NumPy array); ``keys``: the heightfield keys the scene records (``values``,
    ``variable``, ``crs``, ``projection``, ``resample``, ``crop``: those set).
    ``centre``, ``lo``, ``hi``: the ship and the workspace's corners, engine x, y [m];
    ``zmax``: the workspace's floor [m]; ``seabed``: the seabed's (shallowest, deepest) z in
    the workspace [m]; ``under_ship``: its z under the ship [m].
    """

    path: Path
    size: float
    grid: Grid
    extent: Extent | None
    keys: dict[str, Any]
    centre: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    zmax: float
    seabed: tuple[float, float]
    under_ship: float
    lonlat: tuple[tuple[float, float], tuple[float, float]] | None = field(default=None)

    @property
    def crop(self) -> GridCrop | None:
        return self.keys.get("crop")

    def window(self) -> str:
        """What was read of the file, in words: ``"a window of the file's 1521 x 1194 nodes"``."""
        if self.extent is None:
            return "the whole array"
        ex, ey = self.extent.shape
        return f"{'a window' if self.crop is not None else 'the whole'} of the file's {ex} x {ey} nodes"


def locate(path: str | Path, *, site: tuple[float, float] | None = None, size: float = SITE_SIZE,
           values: str | None = None, variable: str | None = None, crop: GridCrop | None = None,
           whole: bool = False, resample: float | tuple[float, float] | None = None,
           projection: str = "utm", crs: str | None = None) -> Site:
    """Place a square workspace of side ``size`` [m] on the grid file ``path``, centred on
    ``site`` (lon, lat [degrees]; default: the grid's centre).

    The file is read through ``crop`` when one is given, else through the site's own crop
    (:func:`uwcover.sites.crop.site_crop`) unless ``whole``: only that window is read, and the
    scene records that crop. The other keys are the heightfield's
    (:func:`uwcover.sites.read.read_grid`). Raises :class:`InputError` (key ``site``) when the
    box leaves the grid or the site is not over water."""
    path = Path(path)
    w = Where(path, "", path)
    if not (math.isfinite(size) and size > 0):
        raise w.fail("size", f"must be a number of metres > 0, got {size:g}")
    extent = grid_extent(path, variable=variable, crs=crs) if grid_format(path) != "numpy" else None
    if crop is None and not whole and extent is not None:
        crop = site_crop(w, extent, site, size, projection)
    grid = read_grid(path, values=values, variable=variable, crop=crop, resample=resample,
                     projection=projection, crs=crs)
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
    ticks = np.linspace(0.0, 1.0, _SAMPLES)
    gx, gy = np.meshgrid(lo[0] + size * ticks, lo[1] + size * ticks, indexing="ij")
    seabed = surface_depth(grid.depth, grid.cell, grid.origin,
                           np.column_stack([gx.ravel(), gy.ravel()]))
    under_ship = float(surface_depth(grid.depth, grid.cell, grid.origin, centre[None, :])[0])
    if not under_ship > 0:
        raise w.fail("site", f"the site ({centre[0]:.1f}, {centre[1]:.1f}) is on land or nodata "
                     f"(seabed z = {under_ship:g} m): a ship needs water under it")
    zmax = 10.0 * math.ceil((float(seabed.max()) + SITE_DEPTH_MARGIN) / 10.0)
    keys = {"values": values, "variable": variable, "crs": crs, "projection": projection,
            "resample": resample, "crop": crop}
    keys = {k: v for k, v in keys.items() if v is not None and not (k == "projection" and v == "utm")}
    corners = None
    if f.crs is not None:
        (lon0, lat0), (lon1, lat1) = f.to_lonlat([lo, hi])
        corners = ((float(lon0), float(lat0)), (float(lon1), float(lat1)))
    return Site(path=path, size=float(size), grid=grid, extent=extent, keys=keys, centre=centre,
                lo=lo, hi=hi, zmax=zmax, seabed=(float(seabed.min()), float(seabed.max())),
                under_ship=under_ship, lonlat=corners)


def scene_text(site: Site, *, name: str, robots: int, fleet: str = "",
               scene_dir: str | Path = ".") -> str:
    """The scene TOML of ``site``: named ``name``, one ship with ``robots`` robots (the paper's
    manifest), ``fleet`` (how that number was chosen) as a comment. ``scene_dir``: where the
    scene will be saved (the grid file's path is written relative to it)."""
    rel = Path(os.path.relpath(site.path.resolve(), Path(scene_dir).resolve())).as_posix()
    lo, hi, centre = site.lo, site.hi, site.centre
    corners = ""
    if site.lonlat is not None:
        (lon0, lat0), (lon1, lat1) = site.lonlat
        corners = (f"\n# Workspace corners: {lon0:.5f} E {lat0:.5f} N to {lon1:.5f} E {lat1:.5f} N "
                   "(degrees, east and north positive).")
    lines = [
        f"# A site on {site.path.name}: {describe(site.grid)}.",
        f"# The scene's x, y are metres east and north of that engine (0, 0), the grid's first "
        f"node.{corners}",
        f"# Seabed in the workspace: {site.seabed[0]:.1f} to {site.seabed[1]:.1f} m deep; "
        f"{site.under_ship:.1f} m under the ship.",
        f"# {fleet}" if fleet else f"# fleet: {robots} robots, as asked.",
        "",
        f"name = {_toml(name)}",
        "seed = 1",
        "",
        "[workspace]",
        f"min = [{lo[0]:.1f}, {lo[1]:.1f}, 0.0]",
        f"max = [{hi[0]:.1f}, {hi[1]:.1f}, {site.zmax:.1f}]",
        "",
        "[[ships]]",
        'name = "p1"',
        f"position = [{centre[0]:.1f}, {centre[1]:.1f}, 0.0]",
        f"robots = {int(robots)}",
        'manifest = "paper"',
        "",
        "[[obstacles]]",
        'type = "heightfield"',
        f"file = {_toml(rel)}",
    ]
    for key in ("values", "variable", "crs", "projection", "resample"):
        if key in site.keys:
            lines.append(f"{key} = {_toml(site.keys[key])}")
    crop = site.crop
    if crop is not None:
        lines.append(f"crop = {{ min = {_toml(list(crop.min))}, max = {_toml(list(crop.max))}, "
                     f"crs = {_toml(crop.crs)} }}")
    return "\n".join(lines) + "\n"


def site_scene(path: str | Path, *, name: str, robots: int = 40, scene_dir: str | Path = ".",
               **where: Any) -> str:
    """:func:`scene_text` of :func:`locate` (``where``: its keywords) with ``robots`` robots."""
    return scene_text(locate(path, **where), name=name, robots=robots, scene_dir=scene_dir)


def write_scene(out: str | Path, text: str, *, force: bool = False,
                inputs: tuple[Path, ...] = ()) -> None:
    """Write the scene ``text`` to ``out`` (``-``: stdout) atomically. Raises
    :class:`~uwcover.files.OutputError` when ``out`` exists and not ``force``, or is one of
    ``inputs``."""
    if str(out) == STDOUT:
        write_text(out, text)
        return
    refuse_inputs(out, inputs, "--out")
    if Path(out).exists() and not force:
        raise OutputError(f"--out {out}", "", "exists; pass --force to replace it")
    write_text(out, text)


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value))
