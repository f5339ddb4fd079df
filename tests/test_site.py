"""``uwcover site`` (uwcover/cli/site.py, uwcover/sites/writer.py, uwcover/analysis/fleet.py):
the window it reads around the site, the fleet it sizes and says how, ``--robots``, and its
refusals (exit 2, one line naming the file, the key and the problem)."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.cli import main
from uwcover.scene import load_scene

rasterio = pytest.importorskip("rasterio")
xr = pytest.importorskip("xarray")
pytest.importorskip("pyproj")

from rasterio.transform import Affine  # noqa: E402

from uwcover.analysis import fleet, planned  # noqa: E402
from uwcover.analysis.fleet import BOUND_MARGIN, PLANNED_MARGIN  # noqa: E402
from uwcover.geometry.heightfield import seabed_grid  # noqa: E402
from uwcover.sites.writer import locate  # noqa: E402

# A UTM 31N raster of 200 x 150 pixels of 10 m (2 km x 1.5 km); pixel (col, row) centre at
# E = E0 + 10 col + 5, N = N0 + 1500 - 10 row - 5. The seabed deepens east and north:
# 20 m + 0.02 x + 0.01 y, x and y [m] from the south-west pixel centre.
NX, NY, CELL = 200, 150, 10.0
E0, N0 = 600000.0, 5900000.0


def write_raster(path):
    gx, gy = np.meshgrid(CELL * np.arange(NX), CELL * np.arange(NY), indexing="ij")
    depth = 20.0 + 0.02 * gx + 0.01 * gy
    with rasterio.open(path, "w", driver="GTiff", width=NX, height=NY, count=1, dtype="float32",
                       crs="EPSG:32631", transform=Affine(CELL, 0, E0, 0, -CELL, N0 + NY * CELL)) as ds:
        ds.write((-depth).T[::-1].astype(np.float32), 1)
    return path


@pytest.fixture()
def raster(tmp_path):
    return write_raster(tmp_path / "survey.tif")


def site(*args, capsys=None) -> tuple[int, str, str]:
    code = main(["site", *map(str, args)])
    out, err = capsys.readouterr() if capsys else ("", "")
    return code, out, err


def test_the_site_is_read_through_its_own_window(raster, tmp_path, capsys, monkeypatch):
    windows = []
    read = rasterio.io.DatasetReader.read

    def spy(self, *a, **kw):
        windows.append(kw.get("window"))
        return read(self, *a, **kw)

    monkeypatch.setattr(rasterio.io.DatasetReader, "read", spy)
    out = tmp_path / "s.toml"
    code, _, err = site(raster, "--values", "elevation", "--size", "100", "--robots", "9",
                        "--out", out, capsys=capsys)
    assert code == 0, err
    # The box is the raster's centre +- 50 m; the crop keeps 2 cells and 5 % of the side more
    # on each side: +- 75 m, 16 nodes a side (pixel centres every 10 m), of 200 x 150. (The
    # site is read, then the scene's heightfield for its bounds: the same window each time.)
    assert windows and {(w.width, w.height) for w in windows} == {(16, 16)}
    scene = load_scene(out)
    (o,) = scene.obstacles
    assert o.crop.crs == "file"
    assert o.crop.min == pytest.approx((E0 + 925.0, N0 + 675.0), abs=0.1)
    assert o.crop.max == pytest.approx((E0 + 1075.0, N0 + 825.0), abs=0.1)
    grid = seabed_grid(o, out, "obstacles[0]")
    assert grid.depth.shape == (16, 16) and grid.cell == (10.0, 10.0)
    assert grid.frame.offset == (E0 + 925.0, N0 + 675.0)  # the first node read
    # The workspace is the 100 m box at the centre, inside the grid read.
    assert scene.workspace.min[:2] == pytest.approx((25.0, 25.0), abs=0.05)
    assert scene.workspace.max == pytest.approx((125.0, 125.0, 60.0), abs=0.05)
    assert grid.x[0] <= scene.workspace.min[0] and grid.x[-1] >= scene.workspace.max[0]
    assert grid.y[0] <= scene.workspace.min[1] and grid.y[-1] >= scene.workspace.max[1]
    # The seabed in the box: at its corners x = 945 .. 1045 m, y = 695 .. 795 m from the
    # south-west pixel centre, 20 + 0.02 x + 0.01 y m (float32 in the file: 1e-3 m).
    placed = locate(raster, values="elevation", size=100.0)
    assert placed.seabed == pytest.approx((45.85, 48.85), abs=1e-3)
    assert placed.under_ship == pytest.approx(47.35, abs=1e-3)
    assert "Seabed in the workspace: 45.9 to 48.9 m deep; 47.4 m under the ship" in out.read_text()
    assert "read a window of the file's 200 x 150 nodes: a grid of 16 x 16 nodes, cell 10 x 10 m" in err
    # --whole reads every pixel into the scene.
    windows.clear()
    whole = tmp_path / "whole.toml"
    assert site(raster, "--values", "elevation", "--size", "100", "--robots", "9", "--whole",
                "--out", whole, capsys=capsys)[0] == 0
    assert windows and {(w.width, w.height) for w in windows} == {(NX, NY)}
    assert load_scene(whole).obstacles[0].crop is None


def test_a_netcdf_site_is_sliced_to_its_window(tmp_path, capsys):
    # GEBCO's layout: elevation(lat, lon), 0.002 degrees (about 133 m x 222 m at 60 N).
    lon = 5.0 + 0.002 * np.arange(201)
    lat = 60.0 + 0.002 * np.arange(151)
    ds = xr.Dataset({"elevation": (("lat", "lon"), np.full((151, 201), -30.0), {"units": "m"})},
                    coords={"lat": ("lat", lat, {"units": "degrees_north"}),
                            "lon": ("lon", lon, {"units": "degrees_east"})})
    ds.to_netcdf(tmp_path / "gebco.nc")
    out = tmp_path / "n.toml"
    code, _, err = site(tmp_path / "gebco.nc", "--site", "5.2", "60.15", "--robots", "20",
                        "--out", out, capsys=capsys)
    assert code == 0, err
    (o,) = load_scene(out).obstacles
    # The 400 m square in UTM 31N is turned 1.91 degrees from north at 5.2 E 60.15 N (the
    # meridian convergence), so its lon/lat box is 400 (cos + sin 1.91 deg) = 413.1 m a side:
    # 0.00745 degrees of longitude (55,470 m a degree) and 0.00371 of latitude (111,410 m).
    # With 2 cells (0.004 degrees) and 5 % more each side: 0.0162 x 0.0121 degrees.
    assert o.crop.crs == "lonlat"
    (x0, y0), (x1, y1) = o.crop.min, o.crop.max
    assert (x1 - x0, y1 - y0) == pytest.approx((0.0162, 0.0121), abs=1e-4)
    assert (x0 + x1) / 2 == pytest.approx(5.2, abs=1e-4) and (y0 + y1) / 2 == pytest.approx(60.15, abs=1e-4)
    grid = seabed_grid(o, out, "obstacles[0]")
    assert grid.depth.shape[0] * grid.depth.shape[1] < 100  # of 201 x 151 nodes in the file
    assert "read a window" in err


def _fleet_line(err: str) -> str:
    (line,) = [ln for ln in err.splitlines() if ln.startswith("uwcover site: fleet:")]
    return line


def test_the_fleet_is_the_planned_placement_with_its_margin(raster, tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.toml"
    code, _, err = site(raster, "--values", "elevation", "--size", "100", "--out", out,
                        capsys=capsys)
    assert code == 0, err
    line = _fleet_line(err)
    # A 100 m x 100 m x 60 m box over 46-49 m of seabed: the planner places 6 robots at 2 m
    # (2 check points out of its sites' reach), the BCC covering bound is 2, so the ship
    # carries the larger of 2 x 6 and 2 x 2.
    assert line == ("uwcover site: fleet: 12 robots = 2 x planned placement 6 (at 2 m, 2 check "
                    "points out of its sites' reach), at least 2 x BCC covering bound 2 "
                    "(ball-volume bound 1)")
    assert (PLANNED_MARGIN, BOUND_MARGIN) == (2.0, 2.0)
    scene = load_scene(out)
    assert [len(s.robots) for s in scene.ships] == [12]
    assert "# fleet: 12 robots = 2 x planned placement 6" in out.read_text()  # the scene says how
    assert "planning 1/4" in err and "planning 4/4" in err  # one status line per stage
    # When the bound asks for more, the bound decides (here made to: 10 x 2 > 2 x 6) ...
    monkeypatch.setattr(fleet, "BOUND_MARGIN", 10.0)
    sized = fleet.size_fleet(scene)
    assert (sized.robots, sized.rule, sized.planned) == (20, "bound", 6)
    assert sized.line.startswith("fleet: 20 robots = 10 x BCC covering bound 2 (ball-volume "
                                 "bound 1), more than 2 x planned placement 6")
    # ... and when no plan can be made, the bound alone, and the line says it is coarse.
    monkeypatch.setattr(planned, "MAX_PAIRS", 1)
    # A limit changed under the running code is no input of the plan's cache entry: asked
    # again, the cache would hand back the plan made above.
    monkeypatch.setenv("UWCOVER_CACHE", "off")
    sized = fleet.size_fleet(scene)
    assert (sized.robots, sized.rule, sized.planned) == (40, "bound", None)
    assert sized.line.startswith("fleet: 40 robots = 20 x BCC covering bound 2 (ball-volume "
                                 "bound 1), coarse: no planned placement (the planned placement "
                                 "would need")


def test_robots_overrides_the_sizing(raster, tmp_path, capsys):
    out = tmp_path / "s.toml"
    code, _, err = site(raster, "--values", "elevation", "--size", "100", "--robots", "17",
                        "--out", out, capsys=capsys)
    assert code == 0, err
    assert _fleet_line(err) == ("uwcover site: fleet: 17 robots, as asked (--robots; BCC covering "
                                "bound 2 (ball-volume bound 1))")
    assert "planning" not in err  # nothing planned
    assert [len(s.robots) for s in load_scene(out).ships] == [17]


def test_a_scene_on_stdout_and_quiet(raster, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = site(raster, "--values", "elevation", "--size", "100", "--robots", "5", "-q",
                          capsys=capsys)
    assert (code, err) == (0, "")
    assert 'file = "survey.tif"' in out and "robots = 5" in out


def test_an_existing_scene_is_kept_unless_forced(raster, tmp_path, capsys):
    out = tmp_path / "s.toml"
    out.write_text("# mine\n")
    code, _, err = site(raster, "--values", "elevation", "--size", "100", "--robots", "5",
                        "--out", out, capsys=capsys)
    assert code == 2 and out.read_text() == "# mine\n"
    assert err == f"uwcover: --out {out}: exists; pass --force to replace it\n"
    assert site(raster, "--values", "elevation", "--size", "100", "--robots", "5", "--out", out,
                "--force", capsys=capsys)[0] == 0
    assert "robots = 5" in out.read_text()


@pytest.mark.parametrize("args, words", [
    (["--values", "elevation", "--site", "3.0", "53.0"], "survey.tif: site: a 400 m box at lon/lat "
     "(3, 53) leaves the grid of survey.tif"),
    (["--values", "elevation", "--size", "3000"], "survey.tif: site: a 3000 m box at the grid's "
     "centre leaves the grid"),
    (["--values", "elevation", "--size", "-5"], "survey.tif: size: must be a number of metres > 0"),
    (["--size", "100"], "survey.tif: values: missing: say whether survey.tif holds \"elevation\""),
    (["--values", "elevation", "--robots", "0"], "--robots: must be >= 1, got 0"),
    (["--values", "elevation", "--variable", "z"], "survey.tif: variable: does not apply to survey.tif"),
])
def test_bad_input_is_one_line_and_exit_2(raster, tmp_path, capsys, args, words):
    code, out, err = site(raster, *args, "--out", tmp_path / "s.toml", capsys=capsys)
    # Status lines ("uwcover site: ..."), then the one line of the error.
    (last,) = [line for line in err.splitlines() if not line.startswith("uwcover site: ")]
    assert code == 2 and out == ""
    assert last.startswith("uwcover: ") and words in last, err
    assert not (tmp_path / "s.toml").exists()
    assert site(raster, *args, "-q", "--out", tmp_path / "s.toml", capsys=capsys)[2] == last + "\n"


def test_a_missing_file_is_exit_2(tmp_path, capsys):
    code, _, err = site(tmp_path / "none.tif", "--out", tmp_path / "s.toml", capsys=capsys)
    assert code == 2
    assert err.splitlines()[-1] == f"uwcover: {tmp_path / 'none.tif'}: file: file not found: none.tif"
