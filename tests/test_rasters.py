"""Bathymetry readers (read_grid in uwcover/sites/read.py): GeoTIFF, netCDF and XYZ
files of one grid give one seabed; orientation, projection to metres, nodata and land, crop,
resample; every bad file is one InputError naming the option at fault."""
from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest

from tests.conftest import SCENES
from uwcover.errors import InputError

rasterio = pytest.importorskip("rasterio")
xr = pytest.importorskip("xarray")
pyproj = pytest.importorskip("pyproj")

from rasterio.transform import Affine  # noqa: E402

from uwcover.sites.grid import LAND_DEPTH, describe  # noqa: E402
from uwcover.sites.read import Crop, read_grid  # noqa: E402

GEOD = pyproj.Geod(ellps="WGS84")

# A metric grid in UTM zone 10N: node (i, j) at E = 500025 + 50 i, N = 5400020 + 40 j (cell
# centres of the pixels whose west/south edges are 500000 and 5400000).
M_NX, M_NY, M_DX, M_DY = 6, 5, 50.0, 40.0
M_E0, M_N0 = 500025.0, 5400020.0


def metric_depth() -> np.ndarray:
    """Depth (6, 5) [m], asymmetric in i and j: 100 + 3 i + 7 j + i j."""
    i, j = np.meshgrid(np.arange(M_NX), np.arange(M_NY), indexing="ij")
    return 100.0 + 3.0 * i + 7.0 * j + i * j


# A lon/lat grid: 21 x 21 nodes, 0.05 degrees apart, from (-124.5, 48.5).
G_LON = -124.5 + 0.05 * np.arange(21)
G_LAT = 48.5 + 0.05 * np.arange(21)


def lonlat_elevation(lon, lat):
    """Elevation [m] linear in lon and lat, so bilinear interpolation reproduces it."""
    return -(200.0 + 100.0 * (np.asarray(lon) + 124.5) + 50.0 * (np.asarray(lat) - 48.5))


# --------------------------------------------------------------------------- file writers

def write_tif(path, values_xy, x, y, crs, nodata=None, north_up=True, east_to_west=False):
    """``values_xy: (nx, ny)`` at node centres ``x``, ``y`` (increasing) as a one-band GeoTIFF."""
    dx, dy = x[1] - x[0], y[1] - y[0]
    band = values_xy.T  # (rows = y, cols = x)
    west, south = x[0] - dx / 2, y[0] - dy / 2
    a, c = dx, west
    if east_to_west:
        band, a, c = band[:, ::-1], -dx, x[-1] + dx / 2
    if north_up:
        band, e, f = band[::-1], -dy, y[-1] + dy / 2
    else:
        e, f = dy, south
    profile = {"driver": "GTiff", "width": band.shape[1], "height": band.shape[0], "count": 1,
               "dtype": "float64", "crs": crs, "transform": Affine(a, 0.0, c, 0.0, e, f),
               "nodata": nodata}
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(band, 1)
    return path


def write_gebco_nc(path, elevation_xy, lon, lat, fmt="NETCDF4"):
    """GEBCO's layout: ``elevation(lat, lon)`` [m], ``lat``, ``lon`` in degrees."""
    ds = xr.Dataset(
        {"elevation": (("lat", "lon"), elevation_xy.T,
                       {"units": "m", "standard_name": "height_above_reference_ellipsoid"})},
        coords={"lat": ("lat", lat, {"units": "degrees_north", "axis": "Y"}),
                "lon": ("lon", lon, {"units": "degrees_east", "axis": "X"})})
    ds.to_netcdf(path, format=fmt)
    return path


def write_projected_nc(path, elevation_xy, x, y, epsg):
    """CF projected grid: ``z(y, x)`` with a grid mapping variable holding the CRS."""
    crs = pyproj.CRS.from_epsg(epsg)
    ds = xr.Dataset(
        {"z": (("y", "x"), elevation_xy.T, {"units": "m", "grid_mapping": "crs"}),
         "crs": ((), 0, {"crs_wkt": crs.to_wkt()})},
        coords={"x": ("x", x, {"standard_name": "projection_x_coordinate", "units": "m"}),
                "y": ("y", y, {"standard_name": "projection_y_coordinate", "units": "m"})})
    ds.to_netcdf(path)
    return path


def write_xyz(path, values_xy, x, y, header="x,y,z"):
    """Every node as a comma-separated line, after a header and a comment; rows shuffled."""
    gx, gy = np.meshgrid(x, y, indexing="ij")
    rows = np.column_stack([gx.ravel(), gy.ravel(), values_xy.ravel()])
    rows = rows[np.random.default_rng(0).permutation(len(rows))]
    lines = [header, "# exported for the test"] + [f"{float(a)!r}, {float(b)!r}, {float(c)!r}" for a, b, c in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def metric_files(tmp_path):
    x = M_E0 + M_DX * np.arange(M_NX)
    y = M_N0 + M_DY * np.arange(M_NY)
    elev = -metric_depth()
    return {
        "tif": write_tif(tmp_path / "m.tif", elev, x, y, "EPSG:32610"),
        "nc": write_projected_nc(tmp_path / "m.nc", elev, x, y, 32610),
        "xyz": write_xyz(tmp_path / "m.xyz", elev, x, y),
    }


def lonlat_files(tmp_path):
    gx, gy = np.meshgrid(G_LON, G_LAT, indexing="ij")
    elev = lonlat_elevation(gx, gy)
    return {
        "tif": write_tif(tmp_path / "g.tif", elev, G_LON, G_LAT, "EPSG:4326"),
        "nc": write_gebco_nc(tmp_path / "g.nc", elev, G_LON, G_LAT),
        "nc3": write_gebco_nc(tmp_path / "g3.nc", elev, G_LON, G_LAT, fmt="NETCDF3_CLASSIC"),
        "xyz": write_xyz(tmp_path / "g.xyz", elev, G_LON, G_LAT, header="lon lat elevation"),
    }


def read(path, **kw):
    kw.setdefault("values", "elevation")
    if path.suffix == ".xyz":
        kw.setdefault("crs", "EPSG:32610" if path.stem == "m" else "EPSG:4326")
    return read_grid(path, **kw)


# --------------------------------------------------------------------------- one seabed

def test_geotiff_netcdf_and_xyz_of_one_metric_grid_give_one_seabed(tmp_path):
    grids = {k: read(p) for k, p in metric_files(tmp_path).items()}
    for name, g in grids.items():
        # Float64 files of the same numbers: equal to the last bit, the frame to 1e-9 m.
        assert np.array_equal(g.depth, metric_depth()), name
        assert g.cell == (M_DX, M_DY) and g.origin == (0.0, 0.0), name
        assert g.frame.crs == "EPSG:32610" and g.frame.projection == "file", name
        assert g.frame.offset == pytest.approx((M_E0, M_N0), abs=1e-9), name
        assert (g.land_cells, g.nodata_cells) == (0, 0)


def test_geotiff_netcdf_and_xyz_of_one_lonlat_grid_give_one_seabed(tmp_path):
    grids = {k: read(p) for k, p in lonlat_files(tmp_path).items()}
    ref = grids["tif"]
    assert ref.frame.crs == "EPSG:32610" and ref.frame.source_crs == "EPSG:4326"
    for name, g in grids.items():
        assert g.depth.shape == ref.depth.shape, name
        # The same nodes in the same frame, up to the rounding of the files' coordinates.
        assert np.abs(g.depth - ref.depth).max() < 1e-6, name
        assert g.cell == pytest.approx(ref.cell, rel=1e-12), name
        assert g.frame.offset == pytest.approx(ref.frame.offset, abs=1e-6), name
        assert g.frame.crs == ref.frame.crs, name


def test_cf_netcdf_is_read_by_its_attributes(tmp_path):
    """No GEBCO names: the grid and its axes are found by units, the sign by ``positive``;
    axes in (x, y) order, latitude descending, a second grid without a sign ignored."""
    gx, gy = np.meshgrid(G_LON, G_LAT, indexing="ij")
    depth = -lonlat_elevation(gx, gy)
    ds = xr.Dataset(
        {"band_data": (("xc", "yc"), depth[:, ::-1], {"units": "metres", "positive": "down"}),
         "tid": (("yc", "xc"), np.zeros((21, 21), np.int8)),
         "history_len": ((), 3)},
        coords={"xc": ("xc", G_LON, {"units": "degrees_east"}),
                "yc": ("yc", G_LAT[::-1], {"units": "degree_north"})})
    ds.to_netcdf(tmp_path / "cf.nc")
    g = read_grid(tmp_path / "cf.nc")
    ref = read_grid(lonlat_files(tmp_path)["nc"])
    assert g.sign == "depth, from band_data: positive = 'down'"
    assert ref.sign == "elevation, from elevation: standard_name = 'height_above_reference_ellipsoid'"
    assert g.depth.shape == ref.depth.shape and np.abs(g.depth - ref.depth).max() < 1e-6
    t = read_grid(tmp_path / "cf.nc", variable="tid", values="depth")
    assert t.land_cells == 0 and np.all(t.depth == 0.0)


@pytest.mark.parametrize("north_up, east_to_west", [(True, False), (False, False), (True, True)])
def test_raster_orientation_follows_the_transform(tmp_path, north_up, east_to_west):
    x = 1000.0 + 10.0 * np.arange(4)
    y = 2000.0 + 10.0 * np.arange(3)
    # depth[i, j] = 10 j + i: the north-east corner (i = 3, j = 2) is the deepest, 23 m.
    depth = 10.0 * np.arange(3)[None, :] + np.arange(4)[:, None]
    path = write_tif(tmp_path / "o.tif", depth, x, y, "EPSG:32610", north_up=north_up,
                     east_to_west=east_to_west)
    with rasterio.open(path) as src:
        band = src.read(1)
    # What the file stores: row 0 is the northern edge of a north-up raster.
    assert band[0, -1 if not east_to_west else 0] == (23.0 if north_up else 3.0)
    g = read_grid(path, values="depth")
    assert np.array_equal(g.depth, depth)
    assert (g.depth[0, 0], g.depth[-1, -1]) == (0.0, 23.0)
    assert g.frame.offset == pytest.approx((1000.0, 2000.0), abs=1e-9)


# --------------------------------------------------------------------------- lon/lat to metres

@pytest.mark.parametrize("projection", ["utm", "local"])
def test_lonlat_grid_projects_to_metres(tmp_path, projection):
    g = read_grid(lonlat_files(tmp_path)["nc"], projection=projection)
    assert g.frame.projection == projection
    gx, gy = np.meshgrid(g.x, g.y, indexing="ij")
    lonlat = g.frame.to_lonlat(np.column_stack([gx.ravel(), gy.ravel()]))
    # The depth at every metric node is the file's (linear) field at that node's lon/lat.
    expected = -lonlat_elevation(lonlat[:, 0], lonlat[:, 1]).reshape(g.depth.shape)
    assert np.abs(g.depth - expected).max() < 1e-6
    # Every node lies on the file's grid: nothing was extrapolated.
    assert lonlat[:, 0].min() >= G_LON[0] - 1e-9 and lonlat[:, 0].max() <= G_LON[-1] + 1e-9
    assert lonlat[:, 1].min() >= G_LAT[0] - 1e-9 and lonlat[:, 1].max() <= G_LAT[-1] + 1e-9
    # Distances in the engine frame are geodesic distances within 0.1 %: across the grid,
    # along x and along y.
    k = {"sw": 0, "se": (g.depth.shape[0] - 1) * g.depth.shape[1],
         "nw": g.depth.shape[1] - 1, "ne": g.depth.size - 1}
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    for a, b in (("sw", "ne"), ("nw", "se"), ("sw", "se"), ("sw", "nw")):
        euclid = float(np.hypot(*(xy[k[a]] - xy[k[b]])))
        _, _, geodesic = GEOD.inv(*lonlat[k[a]], *lonlat[k[b]])
        assert euclid == pytest.approx(geodesic, rel=1e-3), (a, b)
    # The cell is the file's 0.05 degrees in metres at the centre.
    _, _, dx = GEOD.inv(-124.025, 49.0, -123.975, 49.0)
    _, _, dy = GEOD.inv(-124.0, 48.975, -124.0, 49.025)
    assert g.cell == pytest.approx((dx, dy), rel=1e-3)
    # The metric box is inside the projected footprint: it loses at most a cell per side.
    assert g.depth.shape[0] >= 19 and g.depth.shape[1] >= 19


def test_utm_zone_is_the_site_centres(tmp_path):
    lon = 5.5 + 0.1 * np.arange(6)  # centre 5.75 E, zone 31; in the south
    lat = -40.0 + 0.1 * np.arange(4)
    path = write_tif(tmp_path / "s.tif", np.full((6, 4), -50.0), lon, lat, "EPSG:4326")
    g = read_grid(path, values="elevation")
    assert g.frame.crs == "EPSG:32731"
    assert np.abs(g.depth - 50.0).max() < 1e-9


def test_web_mercator_is_reprojected(tmp_path):
    """EPSG:3857 is in metres but 1.52 x true scale at 49 N: kept, every length would be off."""
    merc = pyproj.Transformer.from_crs(4326, 3857, always_xy=True)
    e0, n0 = merc.transform(-124.0, 49.0)
    x = e0 + 1000.0 * np.arange(30)
    y = n0 + 1000.0 * np.arange(20)
    path = write_tif(tmp_path / "w.tif", np.full((30, 20), -80.0), x, y, "EPSG:3857")
    g = read_grid(path, values="elevation")
    assert g.frame.projection == "utm" and g.frame.crs == "EPSG:32610"
    assert "off true scale" in g.frame.note
    # 29 km of Web Mercator easting at 49 N are 29 km * cos(49 deg) = 19.03 km on the ground;
    # the metric box inside the footprint loses less than a cell (656 m) and the grid
    # convergence's tilt (13 km * tan 0.75 deg = 170 m).
    assert g.cell[0] == pytest.approx(1000.0 * math.cos(math.radians(49.0)), rel=2e-3)
    width = (g.depth.shape[0] - 1) * g.cell[0]
    ground = 29000.0 * math.cos(math.radians(49.0))
    assert ground - g.cell[0] - 200.0 < width <= ground


# --------------------------------------------------------------------------- nodata, land

@pytest.mark.parametrize("fmt", ["tif", "nc"])
def test_nodata_and_land_become_solid_to_the_surface(tmp_path, fmt):
    x = M_E0 + M_DX * np.arange(M_NX)
    y = M_N0 + M_DY * np.arange(M_NY)
    elev = -metric_depth()
    elev[1, 2] = 20.0  # land: 20 m above the sea
    if fmt == "tif":
        elev[4, 0] = -9999.0
        path = write_tif(tmp_path / "n.tif", elev, x, y, "EPSG:32610", nodata=-9999.0)
    else:
        elev[4, 0] = np.nan  # written as the _FillValue
        path = write_projected_nc(tmp_path / "n.nc", elev, x, y, 32610)
    g = read_grid(path, values="elevation")
    assert (g.land_cells, g.nodata_cells) == (1, 1)
    assert g.depth[1, 2] == LAND_DEPTH == 0.0 and g.depth[4, 0] == 0.0
    keep = np.ones_like(g.depth, dtype=bool)
    keep[1, 2] = keep[4, 0] = False
    assert np.array_equal(g.depth[keep], metric_depth()[keep])
    # Cropped away, they are gone.
    c = read_grid(path, values="elevation", crop=Crop((M_E0 + 100, M_N0 + 40), (1e7, 1e7), "file"))
    assert (c.land_cells, c.nodata_cells) == (0, 0)
    assert np.array_equal(c.depth, metric_depth()[2:, 1:])


def test_nodata_spreads_to_the_projected_nodes_next_to_it(tmp_path):
    gx, gy = np.meshgrid(G_LON, G_LAT, indexing="ij")
    elev = lonlat_elevation(gx, gy)
    elev[10, 10] = np.nan
    g = read_grid(write_gebco_nc(tmp_path / "h.nc", elev, G_LON, G_LAT))
    # A node interpolated from the hole's cell is nodata: the four cells around (-124, 49).
    assert 1 <= g.nodata_cells <= 4
    hole = g.frame.from_lonlat([[-124.0, 49.0]])[0] / np.array(g.cell)
    ii, jj = np.nonzero(g.depth == 0.0)
    assert np.all(np.abs(ii - hole[0]) < 1.0) and np.all(np.abs(jj - hole[1]) < 1.0)


# --------------------------------------------------------------------------- crop, resample

def test_crop_in_lonlat(tmp_path):
    files = lonlat_files(tmp_path)
    box = Crop((-124.3, 48.6), (-123.8, 49.2))
    g = read_grid(files["nc"], crop=box)
    gx, gy = np.meshgrid(g.x, g.y, indexing="ij")
    lonlat = g.frame.to_lonlat(np.column_stack([gx.ravel(), gy.ravel()]))
    assert lonlat[:, 0].min() >= -124.3 - 1e-9 and lonlat[:, 0].max() <= -123.8 + 1e-9
    assert lonlat[:, 1].min() >= 48.6 - 1e-9 and lonlat[:, 1].max() <= 49.2 + 1e-9
    expected = -lonlat_elevation(lonlat[:, 0], lonlat[:, 1]).reshape(g.depth.shape)
    assert np.abs(g.depth - expected).max() < 1e-6
    # 0.5 degrees of longitude at 48.9 N: about 36.6 km, less at most a cell.
    assert (g.depth.shape[0] - 1) * g.cell[0] == pytest.approx(36_600, abs=g.cell[0] + 200)
    # The same box in 0-360 longitudes, or in a GeoTIFF, crops the same.
    g360 = read_grid(files["nc"], crop=Crop((235.7, 48.6), (236.2, 49.2)))
    gtif = read_grid(files["tif"], values="elevation", crop=box)
    for other in (g360, gtif):
        assert other.depth.shape == g.depth.shape
        assert np.abs(other.depth - g.depth).max() < 1e-6


def test_crop_in_lonlat_on_a_projected_file(tmp_path):
    to_ll = pyproj.Transformer.from_crs(32610, 4326, always_xy=True)
    lon0, lat0 = to_ll.transform(M_E0 + 90, M_N0 + 50)
    lon1, lat1 = to_ll.transform(M_E0 + 210, M_N0 + 130)
    g = read_grid(metric_files(tmp_path)["tif"], values="elevation",
                  crop=Crop((lon0, lat0), (lon1, lat1)))
    # The box's corners are 90..210 m east and 50..130 m north of the first node; UTM's grid
    # convergence at 123 W turns the box less than 1 degree, so it still holds nodes 2..4 and
    # 2..3 and touches no others.
    assert g.frame.offset == pytest.approx((M_E0 + 100, M_N0 + 80), abs=1e-9)
    assert np.array_equal(g.depth, metric_depth()[2:5, 2:4])


def test_resample_a_projected_grid(tmp_path):
    x = M_E0 + M_DX * np.arange(M_NX)
    y = M_N0 + M_DY * np.arange(M_NY)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    depth = 100.0 + 0.1 * (gx - M_E0) + 0.2 * (gy - M_N0)  # linear: bilinear is exact
    g = read_grid(write_tif(tmp_path / "r.tif", depth, x, y, "EPSG:32610"), values="depth",
                  resample=20.0)
    assert g.cell == (20.0, 20.0) and g.depth.shape == (13, 9)  # 250 m / 20, 160 m / 20
    ex, ey = np.meshgrid(g.x, g.y, indexing="ij")
    assert np.abs(g.depth - (100.0 + 0.1 * ex + 0.2 * ey)).max() < 1e-9
    r2 = read_grid(tmp_path / "r.tif", values="depth", resample=(125.0, 80.0))
    assert r2.depth.shape == (3, 3) and r2.cell == (125.0, 80.0)


def test_resample_a_lonlat_grid_sets_the_metric_cell(tmp_path):
    g = read_grid(lonlat_files(tmp_path)["tif"], values="elevation", resample=1000.0)
    assert g.cell == (1000.0, 1000.0)
    gx, gy = np.meshgrid(g.x, g.y, indexing="ij")
    lonlat = g.frame.to_lonlat(np.column_stack([gx.ravel(), gy.ravel()]))
    expected = -lonlat_elevation(lonlat[:, 0], lonlat[:, 1]).reshape(g.depth.shape)
    assert np.abs(g.depth - expected).max() < 1e-6


# --------------------------------------------------------------------------- XYZ points

def test_scattered_xyz_points_are_gridded_and_outside_the_hull_is_nodata(tmp_path):
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(7)
    pts = rng.uniform(0.0, 1000.0, (400, 2))
    z = 50.0 + 0.02 * pts[:, 0] + 0.03 * pts[:, 1]
    path = tmp_path / "s.txt"
    path.write_text("".join(f"{float(a)!r} {float(b)!r} {float(c)!r}\n" for (a, b), c in zip(pts, z)))
    g = read_grid(path, values="depth", resample=50.0)
    assert g.cell == (50.0, 50.0)
    assert g.frame.offset == pytest.approx(tuple(pts.min(axis=0)), abs=1e-9)
    gx, gy = np.meshgrid(g.x, g.y, indexing="ij")
    real = g.frame.to_real(np.column_stack([gx.ravel(), gy.ravel()]))
    hull = ConvexHull(pts)
    outside = (real @ hull.equations[:, :2].T + hull.equations[:, 2]).max(axis=1)
    inside = outside < -1e-6
    nodata = (g.depth == 0.0).ravel()
    # Linear in x and y: exact inside the hull; nodata (solid) everywhere outside it.
    want = 50.0 + 0.02 * real[:, 0] + 0.03 * real[:, 1]
    assert np.abs(g.depth.ravel()[inside] - want[inside]).max() < 1e-9
    assert np.array_equal(nodata[np.abs(outside) > 1e-6], ~inside[np.abs(outside) > 1e-6])
    assert g.nodata_cells == int(nodata.sum()) > 0


def test_xyz_lattice_with_missing_points_leaves_holes(tmp_path):
    x = M_E0 + M_DX * np.arange(M_NX)
    y = M_N0 + M_DY * np.arange(M_NY)
    path = write_xyz(tmp_path / "m.xyz", -metric_depth(), x, y)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2] + lines[3:]) + "\n")  # drop one point
    g = read_grid(path, values="elevation", crs="EPSG:32610")
    assert g.nodata_cells == 1 and g.depth.shape == (M_NX, M_NY)


# --------------------------------------------------------------------------- .npy / .npz

def test_npy_and_npz_keep_todays_semantics(tmp_path):
    from uwcover.geometry.heightfield import load_depth_grid
    from uwcover.scene.model import Heightfield

    seabed = Heightfield(SCENES / "grids" / "georgia.npz", (2.5, 2.5), key="depth")
    g = read_grid(seabed.path, key="depth", cell=(2.5, 2.5))
    assert np.array_equal(g.depth, load_depth_grid(seabed, "seabed.toml", "obstacles[0]"))
    assert g.depth.dtype == np.float64 and g.depth.min() == -5.0  # land kept as given
    assert (g.cell, g.origin, g.frame.projection) == ((2.5, 2.5), (0.0, 0.0), "none")
    # The words of before the rasters, exactly.
    np.save(tmp_path / "bad.npy", np.array([[1.0, np.nan], [2.0, 3.0]]))
    np.savez(tmp_path / "two.npz", a=np.zeros((2, 2)), b=np.zeros((2, 2)))
    for name, line in (
        ("bad.npy", "s.toml: obstacles[0].file: depth grid must hold finite numbers; [0, 1] is "
                    "nan (1 such cells)"),
        ("two.npz", "s.toml: obstacles[0].key: missing: two.npz holds a, b; name the depth "
                    "grid with key"),
    ):
        with pytest.raises(InputError) as err:
            load_depth_grid(Heightfield(tmp_path / name, (1.0, 1.0)), "s.toml", "obstacles[0]")
        assert str(err.value) == line


# --------------------------------------------------------------------------- the shipped site

def _georgia_script():
    spec = importlib.util.spec_from_file_location("make_georgia_tif",
                                                  SCENES / "grids" / "make_georgia_tif.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_georgia_tif_is_its_script_output_and_deterministic(tmp_path):
    script = _georgia_script()
    script.write(tmp_path / "a.tif")
    script.write(tmp_path / "b.tif")
    assert (tmp_path / "a.tif").read_bytes() == (tmp_path / "b.tif").read_bytes()
    shipped = SCENES / "grids" / "georgia.tif"
    assert shipped.stat().st_size < 50_000
    with rasterio.open(shipped) as src:
        band = src.read(1)
        assert src.crs.to_epsg() == 4326 and src.transform.e < 0  # north-up
        assert src.bounds.left == -126.0 and src.bounds.right == pytest.approx(-122.0, abs=1e-12)
    assert np.array_equal(band, script.georgia_elevation()[0])
    # The data's extremes survive the re-spacing of the latitudes.
    assert band.min() == pytest.approx(-1437.0, abs=60.0) and band.max() == pytest.approx(2205, abs=60)


def test_georgia_tif_reads_as_a_utm_seabed():
    g = read_grid(SCENES / "grids" / "georgia.tif", values="elevation")
    assert g.frame.crs == "EPSG:32610" and g.frame.source_crs == "EPSG:4326"
    assert g.depth.shape == (117, 89)
    assert g.cell == pytest.approx((2438.4, 2430.7), abs=0.1)  # 1/30 deg x 0.0219 deg at 49 N
    # Vancouver Island and the mainland are land: a third of the nodes.
    assert g.land_cells / g.depth.size == pytest.approx(0.63, abs=0.01)
    assert g.depth.max() == pytest.approx(1160.7, abs=0.1)
    assert "EPSG:32610" in describe(g)


# --------------------------------------------------------------------------- bad files

def _error(path, **kw):
    kw.setdefault("where", "s.toml")
    kw.setdefault("prefix", "obstacles[0]")
    with pytest.raises(InputError) as err:
        read_grid(path, **kw)
    return err.value


def test_bad_rasters_name_the_option_and_the_problem(tmp_path):
    x = M_E0 + M_DX * np.arange(M_NX)
    y = M_N0 + M_DY * np.arange(M_NY)
    good = write_tif(tmp_path / "good.tif", -metric_depth(), x, y, "EPSG:32610")
    (tmp_path / "text.tif").write_text("not a tiff\n")
    (tmp_path / "seabed.grd").write_text("a GMT grid, say\n")
    with pytest.warns(rasterio.errors.NotGeoreferencedWarning):  # writing one warns too
        with rasterio.open(tmp_path / "plain.tif", "w", driver="GTiff", width=4, height=3,
                           count=1, dtype="float32") as dst:
            dst.write(np.zeros((3, 4), np.float32), 1)
    with rasterio.open(tmp_path / "rgb.tif", "w", driver="GTiff", width=4, height=3, count=3,
                       dtype="uint8", crs="EPSG:32610", transform=Affine(10, 0, 0, 0, -10, 30)) as dst:
        dst.write(np.zeros((3, 3, 4), np.uint8))
    with rasterio.open(tmp_path / "rot.tif", "w", driver="GTiff", width=4, height=3, count=1,
                       dtype="float32", crs="EPSG:32610",
                       transform=Affine(10, 2, 0, 2, -10, 30)) as dst:
        dst.write(np.zeros((3, 4), np.float32), 1)
    cases = [
        (dict(path=tmp_path / "text.tif", values="depth"), "obstacles[0].file", "cannot read text.tif"),
        (dict(path=tmp_path / "plain.tif", values="depth"), "obstacles[0].file", "not georeferenced"),
        (dict(path=tmp_path / "rgb.tif", values="depth"), "obstacles[0].file", "3 bands"),
        (dict(path=tmp_path / "rot.tif", values="depth"), "obstacles[0].file", "rotated"),
        (dict(path=good), "obstacles[0].values", "missing: say whether good.tif"),
        (dict(path=good, values="height"), "obstacles[0].values", "must be one of depth"),
        (dict(path=good, values="depth", cell=(1.0, 1.0)), "obstacles[0].cell", "does not apply"),
        (dict(path=good, values="depth", origin=(0.0, 0.0)), "obstacles[0].origin",
         "does not apply"),
        (dict(path=good, values="depth", variable="z"), "obstacles[0].variable", "does not apply"),
        (dict(path=good, values="depth", projection="mercator"), "obstacles[0].projection",
         "must be one of utm"),
        (dict(path=good, values="depth", resample=-5.0), "obstacles[0].resample", "> 0"),
        (dict(path=good, values="depth", resample=1000.0), "obstacles[0].resample", "larger"),
        (dict(path=good, values="depth", crop=Crop((0, 0), (1, 1), "file")), "obstacles[0].crop",
         "keeps 0 node(s) along x"),
        (dict(path=good, values="depth", crop=Crop((0, 0), (1, 1), "map"), ), "obstacles[0].crop.crs",
         "must be one of"),
        (dict(path=good, values="depth", crop=Crop((5, 0), (1, 1))), "obstacles[0].crop.max",
         "must exceed"),
        (dict(path=tmp_path / "missing.tif"), "obstacles[0].file", "file not found"),
        (dict(path=tmp_path / "seabed.grd", cell=(1.0, 1.0)), "obstacles[0].file",
         ".grd is read as NumPy"),
        (dict(path=SCENES / "grids" / "georgia.npz", key="depth"), "obstacles[0].cell", "missing"),
    ]
    for kw, key, words in cases:
        err = _error(**kw)
        assert (err.path, err.key) == ("s.toml", key), (kw, str(err))
        assert words in err.problem, (kw, str(err))
        assert str(err).startswith(f"s.toml: {key}: ")


def test_bad_netcdf_and_xyz_files(tmp_path):
    gx, gy = np.meshgrid(G_LON, G_LAT, indexing="ij")
    elev = lonlat_elevation(gx, gy)
    two = xr.Dataset({"a": (("lat", "lon"), elev.T), "b": (("lat", "lon"), elev.T)},
                     coords={"lat": ("lat", G_LAT, {"units": "degrees_north"}),
                             "lon": ("lon", G_LON, {"units": "degrees_east"})})
    two.to_netcdf(tmp_path / "two.nc")
    xr.Dataset({"t": (("time",), np.arange(3.0))}).to_netcdf(tmp_path / "series.nc")
    (tmp_path / "junk.nc").write_bytes(b"PK\x03\x04 a zip, not netCDF")
    (tmp_path / "bad.xyz").write_text("1 2 3\n4 5 6\n7 eight 9\n")
    (tmp_path / "line.xyz").write_text("".join(f"{k} {2 * k} 5\n" for k in range(6)))
    (tmp_path / "four.xyz").write_text("0 0 1 2\n")
    cases = [
        (dict(path=tmp_path / "two.nc"), "obstacles[0].variable", "several grids (a, b)"),
        (dict(path=tmp_path / "two.nc", variable="c"), "obstacles[0].variable",
         "no data variable 'c'; it holds a, b"),
        (dict(path=tmp_path / "two.nc", variable="a"), "obstacles[0].values", "missing"),
        (dict(path=tmp_path / "series.nc"), "obstacles[0].file", "no 2-D grid"),
        (dict(path=tmp_path / "junk.nc"), "obstacles[0].file", "cannot read junk.nc"),
        (dict(path=tmp_path / "bad.xyz", values="depth"), "obstacles[0].file", "line 3"),
        (dict(path=tmp_path / "line.xyz", values="depth"), "obstacles[0].file", "span no area"),
        (dict(path=tmp_path / "four.xyz", values="depth"), "obstacles[0].file", "4 values"),
        (dict(path=tmp_path / "bad.xyz", values="depth", crs="EPSG:nope"), "obstacles[0].crs",
         "not a CRS"),
        (dict(path=tmp_path / "line.xyz", values="depth", crop=Crop((0, 0), (1, 1))),
         "obstacles[0].crop.crs", "has no CRS"),
    ]
    for kw, key, words in cases:
        err = _error(**kw)
        assert (err.key, words in err.problem) == (key, True), (kw, str(err))
    # With variable, the chosen grid reads; the other is ignored.
    g = read_grid(tmp_path / "two.nc", variable="b", values="elevation")
    assert g.depth.max() == pytest.approx(-lonlat_elevation(G_LON[-2], G_LAT[-2]), abs=60.0)


def test_a_missing_package_names_the_extra(tmp_path, monkeypatch):
    path = metric_files(tmp_path)["tif"]
    monkeypatch.setitem(sys.modules, "rasterio", None)  # import rasterio now raises ImportError
    err = _error(path, values="depth")
    assert err.key == "obstacles[0].file"
    assert "rasterio" in err.problem and "uwcover[site]" in err.problem
