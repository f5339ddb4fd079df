"""Write georgia.tif: a real seabed as a GeoTIFF in lon/lat (EPSG:4326), from public sample data.

    python scenes/grids/make_georgia_tif.py

Source: matplotlib's sample data ``topobathy.npz``: ``topo`` (91 x 120, float32, elevation in
metres, -1437 to 2205), ``longitude`` (120, degrees east in 0-360: 234.0167 to 237.9834, i.e.
126 to 122 W, steps of 1/30 degree) and ``latitude`` (91, degrees north, 48.0164 to 49.9842).
Vancouver Island, the Strait of Georgia and the Strait of Juan de Fuca.

The latitudes are not evenly spaced: they are even in Mercator y (steps of 0.02229 degrees in
the south, 0.02143 in the north; 0.0097 degrees, about 1.1 km, from an even spacing at
worst). A GeoTIFF's affine transform needs even steps, so each column is interpolated linearly
in latitude onto 91 even rows between the same first and last latitudes (steps of 0.021865
degrees). Longitudes are kept (their centres are -126 + 1/60 + k/30 degrees exactly).

The file holds elevation (negative below the sea surface, as GEBCO), float32, north-up (row 0
is the northern edge), pixel-is-area, with no nodata. DEFLATE with the floating-point
predictor keeps it small; GDAL writes no time stamp, so rerunning the script writes the same
bytes (with the same GDAL).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import cbook

HERE = Path(__file__).resolve().parent
LON_STEP = 1.0 / 30.0  # [degrees]
WEST_EDGE = -126.0  # [degrees east]: the first centre is -126 + 1/60
CREATION = {"compress": "deflate", "predictor": 3, "zlevel": 9, "tiled": False,
            "blockysize": 91}  # one strip: no block layout that depends on GDAL's defaults


def georgia_elevation() -> tuple[np.ndarray, float, float, float]:
    """Elevation ``(91, 120) float32`` [m], north row first; and the grid's north edge, its
    latitude step [degrees] and the south-most centre latitude."""
    with cbook.get_sample_data("topobathy.npz") as data:
        topo = np.asarray(data["topo"], dtype=np.float64)  # (lat, lon), south row first
        lat = np.asarray(data["latitude"], dtype=np.float64)
        lon = np.asarray(data["longitude"], dtype=np.float64)
    assert topo.shape == (91, 120) and lat.shape == (91,) and lon.shape == (120,)
    centres = WEST_EDGE + LON_STEP / 2 + LON_STEP * np.arange(len(lon))
    assert np.abs((lon - 360.0) - centres).max() < 1e-4  # float32 rounding of those centres
    even = np.linspace(lat[0], lat[-1], len(lat))
    elevation = np.column_stack([np.interp(even, lat, topo[:, k]) for k in range(topo.shape[1])])
    step = (lat[-1] - lat[0]) / (len(lat) - 1)
    north_edge = lat[-1] + step / 2
    return elevation[::-1].astype(np.float32), north_edge, step, lat[0]


def write(path: Path) -> None:
    """Write the GeoTIFF to ``path``."""
    import rasterio
    from rasterio.transform import Affine

    elevation, north_edge, step, _ = georgia_elevation()
    profile = {"driver": "GTiff", "width": elevation.shape[1], "height": elevation.shape[0],
               "count": 1, "dtype": "float32", "crs": "EPSG:4326",
               "transform": Affine(LON_STEP, 0.0, WEST_EDGE, 0.0, -step, north_edge), **CREATION}
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(elevation, 1)
        dst.update_tags(1, units="m")
        dst.set_band_description(1, "elevation [m], negative below the sea surface")


if __name__ == "__main__":
    write(HERE / "georgia.tif")
