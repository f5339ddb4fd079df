"""uwcover/sinks/figure.py: the deployment figure's size and bytes, its panels, and the coverage curve."""
# Coverage cases have analytic answers: one sphere inside the box, two overlapping spheres (the
# lens formula), a box obstacle filling half the workspace. The lattice's error bracket (cells
# within half a cell diagonal of a sphere boundary) is the stated tolerance.
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.scene import parse_scene
from uwcover.sinks.figure import (DPI, FIGSIZE, SEABED_GRID, SHIP_COLORS, coverage_curve, decimate, figure,
                                  lattice, plot_deployment, seabed_grid, ship_rgb, step_points)


def ball(r: float) -> float:
    return 4 / 3 * math.pi * max(r, 0.0) ** 3


def cube_scene(obstacles=(), side=100.0):
    return parse_scene({
        "name": "cube", "seed": 1,
        "workspace": {"min": [0, 0, 0], "max": [side, side, side]},
        "ships": [{"name": "p1", "position": [20, 20, 0], "robots": 3},
                  {"name": "p2", "position": [80, 80, 0], "robots": 3}],
        "obstacles": list(obstacles),
    })


def robot(rid, pos, r, *, t=None, ship=0, status="placed", path=None, speed=2.0, t_drop=None, replaces=None):
    return RobotRecord(id=rid, r_dc=r, position=list(pos), ship=ship, status=status,
                       estimate=list(np.add(pos, 0.5)), path=path or [], speed=speed,
                       t_arrive=t, t_drop=t_drop, host=0 if path else None, replaces=replaces)


def small_deployment():
    ships = [ShipRecord("p1", [20.0, 20.0, 0.0], 3, 2), ShipRecord("p2", [80.0, 80.0, 0.0], 3, 2)]
    robots = [robot(0, [20, 20, 0], 30, t=0, ship=0),
              robot(1, [20, 50, 30], 35, t=20, ship=0, path=[[20, 20, 0], [20, 20, 0], [20, 50, 30]]),
              robot(3, [80, 80, 0], 30, t=0, ship=1),
              robot(4, [60, 70, 40], 35, t=15, ship=1, path=[[80, 80, 0], [80, 80, 0], [60, 70, 40]], speed=3.0),
              RobotRecord(id=2, r_dc=30, position=None, ship=0, status="in_ship")]
    return Deployment(robots=robots, ships=ships, seed=1, status="out_of_robots", mission_time_s=20.0,
                      pings={"total": 42}, frontier_left=7)


# -- coverage ------------------------------------------------------------------------------

@pytest.mark.parametrize("r", [10.0, 23.0, 37.3])
def test_one_sphere_inside_the_box(r):
    scene = cube_scene()
    curve = coverage_curve(Deployment(robots=[robot(0, [50.3, 49.1, 50.7], r, t=0)]), scene)
    h = curve.half_diagonal
    assert curve.free_points == 64 ** 3 and curve.cell_volume == pytest.approx((100 / 64) ** 3)
    covered = curve.fraction[0] * curve.free_points * curve.cell_volume
    assert ball(r - h) <= covered <= ball(r + h)
    # Counting errors on a sphere at least six cells across average out well inside the bracket.
    assert covered == pytest.approx(ball(r), rel=0.01)


def test_two_overlapping_spheres_count_their_union_once():
    scene = cube_scene()
    r, d = 25.0, 20.0
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    dep = Deployment(robots=[robot(0, [40, 50, 50], r, t=0), robot(1, [60, 50, 50], r, t=5)])
    curve = coverage_curve(dep, scene)
    union = 2 * ball(r) - lens
    h = curve.half_diagonal
    got = curve.fraction * curve.free_points * curve.cell_volume
    assert got[0] == pytest.approx(ball(r), rel=0.01)
    assert got[1] == pytest.approx(union, rel=0.01)
    # The bracket: the union of the grown spheres contains every counted cell.
    grown = 2 * ball(r + h) - math.pi * (4 * (r + h) + d) * (2 * (r + h) - d) ** 2 / 12
    shrunk = 2 * ball(r - h) - math.pi * (4 * (r - h) + d) * (2 * (r - h) - d) ** 2 / 12
    assert shrunk <= got[1] <= grown


def test_obstacles_are_not_free_space():
    # The box's face x = 50 lies on cell boundaries (64 cells of 1.5625 m): exactly half the
    # lattice is free.
    scene = parse_scene({"workspace": {"min": [0, 0, 0], "max": [100, 100, 100]},
                         "ships": [{"position": [20, 20, 0], "robots": 1}],
                         "obstacles": [{"type": "box", "min": [50, -1, -1], "max": [101, 101, 101]}]})
    curve = coverage_curve(Deployment(robots=[robot(0, [25, 50, 50], 20, t=0)]), scene)
    assert curve.free_points == 32 * 64 * 64
    assert curve.fraction[0] == pytest.approx(ball(20) / (100 ** 3 / 2), rel=0.01)
    # A sphere half inside the obstacle covers only its free half.
    half = coverage_curve(Deployment(robots=[robot(0, [50, 50, 50], 20, t=0)]), scene)
    assert half.fraction[0] == pytest.approx(ball(20) / 2 / (100 ** 3 / 2), rel=0.01)


def test_lattice_tiles_the_box():
    scene = parse_scene({"workspace": {"min": [0, -10, 5], "max": [200, 90, 55]},
                         "ships": [{"position": [1, 1, 5], "robots": 1}]})
    points, spacing = lattice(scene, 40)
    np.testing.assert_allclose(spacing, [5.0, 5.0, 5.0])
    assert len(points) == 40 * 20 * 10
    assert points.min(axis=0) == pytest.approx([2.5, -7.5, 7.5])
    assert points.max(axis=0) == pytest.approx([197.5, 87.5, 52.5])


def test_robots_count_in_arrival_order():
    scene = cube_scene()
    dep = Deployment(robots=[robot(5, [50, 50, 50], 10, t=30), robot(2, [20, 20, 20], 10, t=10),
                             robot(9, [80, 80, 80], 10, t=20),
                             RobotRecord(id=7, r_dc=10, position=None, status="in_ship")])
    curve = coverage_curve(dep, scene)
    assert list(curve.robots) == [2, 9, 5]
    # Three disjoint spheres: each adds one sphere.
    np.testing.assert_allclose(np.diff(np.concatenate([[0], curve.fraction])) * 100 ** 3,
                               [ball(10)] * 3, rtol=0.03)
    assert curve.broken_at is None and curve.restart is None
    assert curve.after_breaks == curve.fraction[-1]


def test_breaks_drop_the_curve_until_the_replacement():
    scene = cube_scene()
    dep = Deployment(robots=[robot(0, [30, 50, 50], 20, t=0), robot(1, [70, 50, 50], 20, t=10, status="broken"),
                             robot(2, [70, 50, 50], 20, t=50, t_drop=40, replaces=1)])
    curve = coverage_curve(dep, scene)
    one, two = ball(20) / 100 ** 3, 2 * ball(20) / 100 ** 3
    assert curve.broken_at == 2
    assert curve.fraction == pytest.approx([one, two, two], rel=0.02)
    assert curve.restart == pytest.approx(one, rel=0.02)
    assert curve.after_breaks == pytest.approx(two, rel=0.02)
    # Without the replacement the breaks come last and the working robots cover less.
    alone = coverage_curve(Deployment(robots=dep.robots[:2]), scene)
    assert alone.broken_at == 2 and alone.restart == alone.after_breaks == pytest.approx(one, rel=0.02)


def test_step_points_are_eq_11_steps():
    pts = step_points([[0, 0, 0], [6, 0, 0], [6, 4, 0]], speed=2.0, dt=1.0)
    np.testing.assert_allclose(pts, [[0, 0, 0], [2, 0, 0], [4, 0, 0], [6, 0, 0], [6, 2, 0], [6, 4, 0]])
    odd = step_points([[0, 0, 0], [0, 0, 5]], speed=2.0, dt=1.0)
    np.testing.assert_allclose(odd[:, 2], [0, 2, 4, 5])  # the last step is shorter (eq. 12)
    np.testing.assert_allclose(step_points([[1, 2, 3], [1, 2, 3]], 2.0, 1.0), [[1, 2, 3]])
    np.testing.assert_allclose(step_points([[0, 0, 0], [9, 9, 9]], None, 1.0), [[0, 0, 0], [9, 9, 9]])


def test_decimate_keeps_the_shape_and_fits_the_budget():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    v, f = decimate(mesh.vertices, mesh.faces, 800)
    assert 100 < len(f) <= 800
    assert np.linalg.norm(v, axis=1).max() <= 10.0 + 1e-9
    assert np.linalg.norm(v[np.unique(f)], axis=1).min() > 8.0  # still a sphere, not collapsed
    v2, f2 = decimate(mesh.vertices, mesh.faces, 800)
    np.testing.assert_array_equal(f, f2)
    small_v, small_f = decimate(mesh.vertices, mesh.faces, 10 ** 6)
    assert small_f is not None and len(small_f) == len(mesh.faces)


# -- the figure ----------------------------------------------------------------------------

def test_png_size_and_same_bytes_twice(tmp_path):
    scene, dep = cube_scene([{"type": "sphere", "center": [50, 50, 70], "radius": 10}]), small_deployment()
    a = plot_deployment(dep, scene, tmp_path / "a" / "fig.png")
    b = plot_deployment(dep, scene, tmp_path / "b.png")
    assert a == tmp_path / "a" / "fig.png"
    with Image.open(a) as img:
        assert img.size == (round(FIGSIZE[0] * DPI), round(FIGSIZE[1] * DPI)) == (1400, 1150)
    assert a.read_bytes() == b.read_bytes()


def test_panels_and_ship_colours():
    scene, dep = cube_scene(), small_deployment()
    fig = figure(dep, scene)
    titles = [ax.get_title() or ax.get_title(loc="left") for ax in fig.axes]
    assert [t[:3] for t in titles] == ["(a)", "(b)", "(c)", "(d)"]
    assert "4 robots" in titles[0]
    ax_a = fig.axes[0]
    diamonds = {c.get_label(): c for c in ax_a.collections if c.get_label().startswith("robots of")}
    assert set(diamonds) == {"robots of p1 (2)", "robots of p2 (2)"}
    yellow = diamonds["robots of p1 (2)"].get_facecolor()[0][:3]
    np.testing.assert_allclose(yellow, np.array(SHIP_COLORS[0]) / 255, atol=1e-6)
    np.testing.assert_allclose(diamonds["robots of p2 (2)"].get_facecolor()[0][:3],
                               np.array(SHIP_COLORS[1]) / 255, atol=1e-6)
    # Panel (b): asterisks every dt step along each route (three ships' worth: robots 1 and 4).
    stars = {c.get_label(): len(c.get_offsets()) for c in fig.axes[1].collections
             if c.get_label().startswith("paths")}
    want_1 = len(step_points(dep.robots[1].path, 2.0, scene.dt))
    want_4 = len(step_points(dep.robots[3].path, 3.0, scene.dt))
    assert stars == {"paths from p1 (1 robots)": want_1, "paths from p2 (1 robots)": want_4}
    # Panel (c): one point per arrival, in percent.
    (line,) = [ln for ln in fig.axes[2].get_lines() if ln.get_label() == "coverage estimate (lattice)"]
    curve = coverage_curve(dep, scene)
    np.testing.assert_allclose(line.get_ydata(), 100 * curve.fraction)
    np.testing.assert_allclose(line.get_xdata(), [1, 2, 3, 4])


def test_broken_robots_are_grey_crosses_and_the_curve_drops():
    scene = cube_scene()
    dep = small_deployment()
    dep.robots[3].status = "broken"
    dep.robots.append(robot(8, [60, 70, 40], 35, t=90, t_drop=60, replaces=4, ship=1,
                            path=[[80, 80, 0], [60, 70, 40]]))
    fig = figure(dep, scene)
    broken = [c for c in fig.axes[0].collections if c.get_label().startswith("broken")]
    assert len(broken) == 1 and len(broken[0].get_offsets()) == 1
    np.testing.assert_allclose(broken[0].get_facecolor()[0][:3], ship_rgb(None), atol=1e-6)
    (line,) = [ln for ln in fig.axes[2].get_lines() if ln.get_label() == "coverage estimate (lattice)"]
    curve = coverage_curve(dep, scene)
    assert curve.broken_at == 4
    y = line.get_ydata()
    assert len(y) == len(curve.fraction) + 2  # the drop drawn at the break
    assert y[curve.broken_at + 1] == pytest.approx(100 * curve.restart)
    assert curve.restart < curve.fraction[curve.broken_at - 1]


def test_verdict_lines_in_the_summary(tmp_path):
    scene, dep = cube_scene(), small_deployment()
    verdict = {"checks": {"coverage": {"status": "fail", "note": "2 holes, 31.0 m^3"},
                          "localization": {"status": "pass", "note": "max 1.2 m " + "x" * 200}}}
    fig = figure(dep, scene, verdict=verdict)
    text = fig.axes[3].texts[0].get_text()
    assert "verify coverage     FAIL 2 holes, 31.0 m^3" in text
    long = next(line for line in text.splitlines() if "localization" in line and "verify" in line)
    assert long.endswith("...") and len(long) == 78
    assert fig.axes[3].get_title(loc="left").endswith("and verification")


def test_the_figure_shows_the_verdicts_holes_and_coverage():
    """Panel (a) marks reachable geometric and line-of-sight holes; panel (c) ends with the
    verifier's coverage figures next to the lattice estimate."""
    scene, dep = cube_scene(), small_deployment()
    verdict = {"checks": {
        "coverage": {"status": "fail", "figures": {"covered_fraction": 0.999994},
                     "where": [{"centroid": [5.0, 5.0, 5.0], "reachable": True}]},
        "los_coverage": {"status": "fail", "figures": {"covered_fraction": 0.9925},
                         "where": [{"centroid": [1.0, 2.0, 3.0], "reachable": True},
                                   {"centroid": [9.0, 9.0, 9.0], "reachable": True},
                                   {"centroid": [7.0, 7.0, 7.0], "reachable": False}]}}}
    fig = figure(dep, scene, verdict=verdict)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "holes (1)" in legend and "line-of-sight holes (2)" in legend
    marks = {ln.get_label(): ln.get_ydata()[0] for ln in fig.axes[2].get_lines()
             if ln.get_label().startswith("verified")}
    assert marks == {"verified coverage: 99.9994 % (voxels)": pytest.approx(99.9994),
                     "verified line of sight: 99.2500 % (voxels)": pytest.approx(99.25)}


def test_every_obstacle_kind_is_drawn(tmp_path):
    """Spheres, boxes, cylinders and a mesh file show up in the obstacle colour."""
    scenes_dir = Path(__file__).resolve().parents[1] / "scenes"
    rock = scenes_dir / "meshes" / "rock.stl"
    data = {
        "name": "kinds", "seed": 1,
        "workspace": {"min": [0, 0, 0], "max": [100, 100, 100]},
        "ships": [{"name": "p1", "position": [5, 5, 0], "robots": 1}],
        "obstacles": [{"type": "sphere", "center": [30, 30, 60], "radius": 12},
                      {"type": "box", "min": [60, 10, 50], "max": [90, 40, 90]},
                      {"type": "cylinder", "center": [30, 75, 60], "radius": 10, "height": 40},
                      {"type": "mesh", "file": str(rock), "scale": 1.0, "translate": [75, 75, 60]}],
    }
    scene = parse_scene(data, path=scenes_dir / "kinds.toml")
    empty = parse_scene({**data, "obstacles": []}, path=scenes_dir / "kinds.toml")
    dep = Deployment(robots=[robot(0, [5, 5, 0], 30, t=0)], ships=[ShipRecord("p1", [5.0, 5.0, 0.0], 1, 1)])

    def brown(path: Path) -> int:
        px = np.asarray(Image.open(path).convert("RGB"), dtype=int)
        return int((np.abs(px - [160, 96, 63]).max(axis=2) < 45).sum())

    with_obstacles = brown(plot_deployment(dep, scene, tmp_path / "kinds.png"))
    without = brown(plot_deployment(dep, empty, tmp_path / "empty.png"))
    assert without < 200 < with_obstacles


def test_a_seabed_is_drawn_as_its_floor(tmp_path):
    """A heightfield is drawn as its sea floor inside the workspace, depths clipped to it."""
    from uwcover.scene import load_scene
    from uwcover.geometry.heightfield import load_depth_grid

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "seabed.toml")
    seabed = scene.obstacles[0]
    depth = load_depth_grid(seabed, str(scene.path), "obstacles")
    x, y, z = seabed_grid(seabed, scene)
    assert x.shape == y.shape == z.shape and max(x.shape) <= SEABED_GRID
    i = np.rint((x - seabed.origin[0]) / seabed.cell[0]).astype(int)
    j = np.rint((y - seabed.origin[1]) / seabed.cell[1]).astype(int)
    np.testing.assert_array_equal(z, np.clip(depth[i, j], 0.0, scene.workspace.max[2]))
    assert x.min() == 0.0 and y.min() == 0.0 and x.max() <= 297.5 and y.max() <= 225.0
    assert z.max() > 250  # the deep channel is in the picture
    dep = Deployment(robots=[robot(0, [20, 20, 0], 50, t=0)], ships=[ShipRecord("fuca", [20.0, 20.0, 0.0], 1, 1)])
    assert plot_deployment(dep, scene, tmp_path / "seabed.png").stat().st_size > 50_000
