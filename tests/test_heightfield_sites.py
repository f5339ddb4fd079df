"""Raster seabeds in scenes: the heightfield keys of the format (values, variable, crop,
resample, projection, crs), their refusals, the shipped real site scenes/georgia.toml, and the
scene written for a site by ``uwcover site`` (more of it: tests/test_site.py)."""
from __future__ import annotations

import tomllib

import numpy as np
import pytest

from tests.conftest import SCENES
from tests.scene_files import expect_error, with_obstacle, write
from uwcover.errors import InputError
from uwcover.scene import Heightfield, load_scene, parse_scene
from uwcover.scene.model import GridCrop

rasterio = pytest.importorskip("rasterio")
xr = pytest.importorskip("xarray")
pytest.importorskip("pyproj")

from rasterio.transform import Affine  # noqa: E402

from uwcover.cli import main  # noqa: E402
from uwcover.geometry.heightfield import load_depth_grid, seabed_grid, surface_depth  # noqa: E402
from uwcover.sites.writer import site_scene  # noqa: E402
from uwcover.geometry.shapes import obstacle_meshes  # noqa: E402

# A metric seabed under tests/scene_files.py's 200 m workspace: nodes every 20 m from (0, 0)
# (x) and every 25 m (y) in UTM zone 10N, depth 150 m + 0.1 x + 0.2 y.
XS = 20.0 * np.arange(11)
YS = 25.0 * np.arange(9)
E0, N0 = 500000.0, 5400000.0


def seabed_depth() -> np.ndarray:
    gx, gy = np.meshgrid(XS, YS, indexing="ij")
    return 150.0 + 0.1 * gx + 0.2 * gy


def write_seabed_tif(path, depth=None, values="depth"):
    depth = seabed_depth() if depth is None else depth
    band = (depth if values == "depth" else -depth).T[::-1]  # north row first
    with rasterio.open(path, "w", driver="GTiff", width=band.shape[1], height=band.shape[0],
                       count=1, dtype="float64", crs="EPSG:32610",
                       transform=Affine(20.0, 0.0, E0 - 10.0, 0.0, -25.0, N0 + YS[-1] + 12.5)) as dst:
        dst.write(band, 1)
    return path


def tif_obstacle(**keys) -> dict:
    return {"type": "heightfield", "file": "seabed.tif", "values": "depth", **keys}


# --------------------------------------------------------------------------- the format


def test_raster_keys_are_recorded(tmp_path):
    write_seabed_tif(tmp_path / "seabed.tif")
    doc = with_obstacle(tif_obstacle(crop={"min": [-123.5, 48.0], "max": [-122.5, 49.5]},
                                     resample=[10.0, 12.5], projection="local"))
    (o,) = load_scene(write(tmp_path, doc)).obstacles
    assert isinstance(o, Heightfield) and o.is_raster
    assert (o.values, o.variable, o.projection, o.crs) == ("depth", None, "local", None)
    assert o.crop == GridCrop(min=(-123.5, 48.0), max=(-122.5, 49.5), crs="lonlat")
    assert o.resample == (10.0, 12.5)
    assert (o.given_cell, o.given_origin) == (None, None)
    one = load_scene(write(tmp_path, with_obstacle(tif_obstacle(resample=30)))).obstacles[0]
    assert one.resample == (30.0, 30.0) and one.projection == "utm" and one.crop is None


def test_npy_heightfields_are_read_as_before(tmp_path):
    np.save(tmp_path / "g.npy", seabed_depth())
    doc = with_obstacle({"type": "heightfield", "file": "g.npy", "cell": [20.0, 25.0]})
    (o,) = load_scene(write(tmp_path, doc)).obstacles
    assert not o.is_raster and (o.cell, o.origin, o.key) == ((20.0, 25.0), (0.0, 0.0), None)
    assert o == Heightfield(tmp_path / "g.npy", (20.0, 25.0), (0.0, 0.0))
    assert np.array_equal(load_depth_grid(o, "s.toml", "obstacles[0]"), seabed_depth())


def test_a_geotiff_seabed_is_the_same_solid_as_its_npy(tmp_path):
    write_seabed_tif(tmp_path / "seabed.tif", values="elevation")
    np.save(tmp_path / "g.npy", seabed_depth())
    tif = load_scene(write(tmp_path, with_obstacle(tif_obstacle(values="elevation")), "a.toml"))
    npy = load_scene(write(tmp_path, with_obstacle({"type": "heightfield", "file": "g.npy",
                                                    "cell": [20.0, 25.0]}), "b.toml"))
    assert tif.obstacles[0].cell == (20.0, 25.0) and tif.obstacles[0].origin == (0.0, 0.0)
    a, b = obstacle_meshes(tif)[0], obstacle_meshes(npy)[0]
    assert np.array_equal(a.faces, b.faces)
    assert np.abs(a.vertices - b.vertices).max() == 0.0
    assert a.volume == pytest.approx(b.volume, rel=1e-12)
    assert seabed_grid(tif.obstacles[0], "a.toml", "obstacles[0]").frame.offset == (E0, N0)


BAD = [
    (dict(cell=[1.0, 1.0]), "obstacles[0].cell", "does not apply to seabed.tif"),
    (dict(origin=[1.0, 1.0]), "obstacles[0].origin", "does not apply"),
    (dict(key="depth"), "obstacles[0].key", "only a .npz file"),
    (dict(variable="z"), "obstacles[0].variable", "only a netcdf (.nc) file"),
    (dict(crs="EPSG:4326"), "obstacles[0].crs", "names its own crs"),
    (dict(values=None), "obstacles[0].values", "missing: say whether seabed.tif"),
    (dict(values="height"), "obstacles[0].values", "must be one of depth, elevation"),
    (dict(values=5), "obstacles[0].values", "must be a string"),
    (dict(projection="mercator"), "obstacles[0].projection", "must be one of utm, local"),
    (dict(crop=[0, 1]), "obstacles[0].crop", "must be a table"),
    (dict(crop={"min": [0, 0], "max": [1, 1], "size": 3}), "obstacles[0].crop.size", "unknown key"),
    (dict(crop={"min": [0, 0]}), "obstacles[0].crop.max", "missing"),
    (dict(crop={"min": [0, 0], "max": [1, 1, 1]}), "obstacles[0].crop.max", "list of 2"),
    (dict(crop={"min": [0, 2], "max": [1, 1]}), "obstacles[0].crop.max", "y must exceed crop.min"),
    (dict(crop={"min": [0, 0], "max": [1, 95]}), "obstacles[0].crop.max[1]", "latitude"),
    (dict(crop={"min": [-200, 0], "max": [1, 1]}), "obstacles[0].crop.min[0]", "longitude"),
    (dict(crop={"min": [0, 0], "max": [1, 1], "crs": "utm"}), "obstacles[0].crop.crs",
     "must be one of lonlat, file"),
    (dict(resample=0), "obstacles[0].resample", "> 0"),
    (dict(resample=[10.0, -1.0]), "obstacles[0].resample", "> 0"),
    (dict(resample=[1.0, 2.0, 3.0]), "obstacles[0].resample", "list of 2"),
    (dict(resample="fine"), "obstacles[0].resample", "must be a number"),
    (dict(file="nothere.tif"), "obstacles[0].file", "file not found: nothere.tif"),
]


@pytest.mark.parametrize("keys,key,word", BAD, ids=[b[1].split(".", 1)[1] + ":" + b[2][:20] for b in BAD])
def test_bad_raster_keys(tmp_path, keys, key, word):
    write_seabed_tif(tmp_path / "seabed.tif")
    o = tif_obstacle(**keys)
    o = {k: v for k, v in o.items() if v is not None}
    expect_error(write(tmp_path, with_obstacle(o)), key, word)


@pytest.mark.parametrize("name,keys,key,word", [
    ("g.npy", dict(cell=[10.0, 10.0], values="depth"), "obstacles[0].values",
     "applies to raster grid files"),
    ("g.npy", dict(cell=[10.0, 10.0], crop={"min": [0, 0], "max": [1, 1]}), "obstacles[0].crop",
     "not to the array g.npy"),
    ("g.npy", dict(), "obstacles[0].cell", "missing"),
])
def test_raster_keys_on_an_array(tmp_path, name, keys, key, word):
    np.save(tmp_path / name, np.full((3, 3), 150.0))
    expect_error(write(tmp_path, with_obstacle({"type": "heightfield", "file": name, **keys})), key, word)


def test_grid_errors_name_the_scene_and_the_key(tmp_path):
    """Errors only the reader can find (here: a netCDF without a sign) name the scene file."""
    ds = xr.Dataset({"z": (("y", "x"), np.full((9, 11), 150.0))},
                    coords={"x": ("x", XS, {"units": "m"}), "y": ("y", YS, {"units": "m"})})
    ds.to_netcdf(tmp_path / "seabed.nc")
    path = write(tmp_path, with_obstacle({"type": "heightfield", "file": "seabed.nc"}))
    expect_error(path, "obstacles[0].values", "missing: say whether seabed.nc")
    (tmp_path / "seabed.tif").write_text("not a tiff")
    expect_error(write(tmp_path, with_obstacle(tif_obstacle())), "obstacles[0].file",
                 "cannot read seabed.tif as a GeoTIFF")


def test_ship_on_land_of_a_raster_is_refused(tmp_path):
    depth = seabed_depth()
    depth[2:4, 1:3] = -20.0  # an island 20 m high around (50, 50): land, solid to the surface
    write_seabed_tif(tmp_path / "seabed.tif", depth)
    expect_error(write(tmp_path, with_obstacle(tif_obstacle())), "ships[0].position",
                 "on or under the seabed obstacles[0] (seabed z = 0 m there")


def test_grids_are_read_once_per_file_version(tmp_path):
    write_seabed_tif(tmp_path / "seabed.tif")
    (o,) = load_scene(write(tmp_path, with_obstacle(tif_obstacle()))).obstacles
    first = seabed_grid(o, "s.toml", "obstacles[0]")
    assert seabed_grid(o, "s.toml", "obstacles[0]") is first
    assert not first.depth.flags.writeable  # shared: load_depth_grid hands out copies
    copy = load_depth_grid(o, "s.toml", "obstacles[0]")
    copy[0, 0] = -1.0
    assert first.depth[0, 0] == 150.0
    write_seabed_tif(tmp_path / "seabed.tif", seabed_depth() + 5.0)
    assert seabed_grid(o, "s.toml", "obstacles[0]").depth[0, 0] == 155.0


def test_a_raster_cell_needs_the_geometry_layer(tmp_path, monkeypatch):
    import uwcover.scene.model as model

    monkeypatch.setattr(model, "_raster_frame", None)
    with pytest.raises(RuntimeError, match="read by uwcover.geometry.heightfield"):
        Heightfield(tmp_path / "seabed.tif", values="depth").cell
    assert Heightfield(tmp_path / "g.npy", (2.0, 3.0)).cell == (2.0, 3.0)  # arrays need no reader


# --------------------------------------------------------------------------- the shipped site


def test_georgia_scene_reads_its_geotiff_in_metres():
    scene = load_scene(SCENES / "georgia.toml")
    (o,) = scene.obstacles
    grid = seabed_grid(o, scene.path, "obstacles[0]")
    assert o.path.name == "georgia.tif" and o.projection == "local"
    assert (o.cell, grid.depth.shape) == ((50.0, 50.0), (146, 146))
    assert grid.frame.source_crs == "EPSG:4326" and grid.frame.crs.startswith("+proj=aeqd")
    assert grid.frame.offset == pytest.approx((-3642.53, -3646.23), abs=0.01)  # as the file says
    # The workspace's south-west corner is where the file's comment puts it.
    (lon, lat), = grid.frame.to_lonlat([scene.workspace.min[:2]])
    assert (lon, lat) == pytest.approx((-123.77137, 49.18391), abs=1e-5)
    # The seabed in the workspace, and under the ships, as the comments say (to 0.1 m).
    lo, hi = np.array(scene.workspace.min[:2]), np.array(scene.workspace.max[:2])
    t = np.linspace(0.0, 1.0, 81)
    gx, gy = np.meshgrid(lo[0] + (hi[0] - lo[0]) * t, lo[1] + (hi[1] - lo[1]) * t, indexing="ij")
    z = surface_depth(grid.depth, o.cell, o.origin, np.column_stack([gx.ravel(), gy.ravel()]))
    assert (z.min(), z.max()) == pytest.approx((39.6, 61.2), abs=0.1)
    ships = surface_depth(grid.depth, o.cell, o.origin, [s.position[:2] for s in scene.ships])
    assert ships == pytest.approx([42.1, 58.3], abs=0.1)
    assert z.max() < scene.workspace.max[2]


def test_georgia_robots_settle_in_the_water():
    from uwcover.pipeline import deploy, load

    scene = load(SCENES / "georgia.toml")  # with the geometry checks of a run
    result = deploy(scene, verify=False, repair=False)
    dep = result.deployment
    assert dep.status == "complete"
    pos = dep.positions()
    (o,) = scene.obstacles
    floor = surface_depth(load_depth_grid(o, str(scene.path), "obstacles[0]"), o.cell, o.origin,
                          pos[:, :2])
    # Every robot in the workspace and above the seabed (placement noise is 1 m).
    assert len(pos) >= 20
    assert np.all(pos[:, 2] < floor) and np.all(pos[:, 2] >= -3.0)
    assert np.all(pos[:, :2] >= np.array(scene.workspace.min[:2]) - 3.0)
    assert np.all(pos[:, :2] <= np.array(scene.workspace.max[:2]) + 3.0)


# --------------------------------------------------------------------------- a scene for a site


def test_site_scene_reproduces_the_georgia_scene():
    text = site_scene(SCENES / "grids" / "georgia.tif", name="georgia", site=(-123.76862, 49.18571),
                      values="elevation", crop=GridCrop((-123.84, 49.15), (-123.70, 49.23)),
                      resample=50.0, projection="local", scene_dir=SCENES)
    made = parse_scene(tomllib.loads(text), path=SCENES / "made.toml")
    ref = load_scene(SCENES / "georgia.toml")
    assert made.obstacles == ref.obstacles  # the same heightfield keys
    assert made.workspace.min[:2] == pytest.approx(ref.workspace.min[:2], abs=0.5)
    assert made.workspace.max == pytest.approx(ref.workspace.max, abs=0.5)  # z: 61.2 + 5 -> 70
    assert "Seabed in the workspace: 39.6 to 61.2 m deep" in text


def test_site_command_writes_a_scene_that_loads(tmp_path, capsys):
    ds = xr.Dataset(
        {"elevation": (("lat", "lon"), -np.full((11, 11), 120.0), {"units": "m"})},
        coords={"lat": ("lat", 49.0 + 0.01 * np.arange(11), {"units": "degrees_north"}),
                "lon": ("lon", -124.0 + 0.01 * np.arange(11), {"units": "degrees_east"})})
    ds.to_netcdf(tmp_path / "gebco_site.nc")
    out = tmp_path / "scenes" / "mysite.toml"
    out.parent.mkdir()
    assert main(["site", str(tmp_path / "gebco_site.nc"), "--site", "-123.95", "49.05", "--size",
                 "300", "--robots", "30", "--out", str(out)]) == 0
    scene = load_scene(out)
    assert scene.name == "mysite" and scene.obstacles[0].path == tmp_path / "gebco_site.nc"
    assert scene.workspace.max[2] == 130.0  # 120 m + 5 m, up to a multiple of 10
    (w0, w1) = np.array(scene.workspace.max[:2]) - np.array(scene.workspace.min[:2])
    assert (w0, w1) == pytest.approx((300.0, 300.0), abs=0.11)
    # Errors: one line on stderr, status 2.
    assert main(["site", str(tmp_path / "gebco_site.nc"), "--site", "-124.5", "49.05"]) == 2
    assert "leaves the grid" in capsys.readouterr().err
    with pytest.raises(InputError, match="on land or nodata"):
        ds["elevation"][:] = 10.0
        ds.to_netcdf(tmp_path / "land.nc")
        site_scene(tmp_path / "land.nc", name="land", size=100.0)
