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
from uwcover.sinks.figure import (DPI, FIGSIZE, MAX_HOLES, MAX_IDS, SEABED_ALPHA, SEABED_GRID, SHIP_COLORS,
                                  WIRE_MANY, check_lines, coverage_curve, decimate, figure, lattice, listed,
                                  localization_errors, plot_deployment, seabed_grid, ship_rgb, silhouette,
                                  sphere_wires, step_points)

A, B, C, D, E, F, G = range(7)  # the panels' axes, in order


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
        assert img.size == (round(FIGSIZE[0] * DPI), round(FIGSIZE[1] * DPI)) == (1800, 1550)
    assert a.read_bytes() == b.read_bytes()


def test_panels_and_ship_colours():
    scene, dep = cube_scene(), small_deployment()
    fig = figure(dep, scene)
    titles = [ax.get_title() or ax.get_title(loc="left") for ax in fig.axes]
    assert [t[:3] for t in titles] == ["(a)", "(b)", "(c)", "(d)", "(e)", "(f)", "(g)"]
    assert "4 robots" in titles[0]
    ax_a = fig.axes[0]
    diamonds = {c.get_label(): c for c in ax_a.collections if c.get_label().startswith("robots of")}
    assert set(diamonds) == {"robots of p1 (2)", "robots of p2 (2)"}
    yellow = diamonds["robots of p1 (2)"].get_facecolor()[0][:3]
    np.testing.assert_allclose(yellow, np.array(SHIP_COLORS[0]) / 255, atol=1e-6)
    np.testing.assert_allclose(diamonds["robots of p2 (2)"].get_facecolor()[0][:3],
                               np.array(SHIP_COLORS[1]) / 255, atol=1e-6)
    # Panel (d): asterisks every dt step along each route (three ships' worth: robots 1 and 4).
    stars = {c.get_label(): len(c.get_offsets()) for c in fig.axes[D].collections
             if c.get_label().startswith("paths")}
    want_1 = len(step_points(dep.robots[1].path, 2.0, scene.dt))
    want_4 = len(step_points(dep.robots[3].path, 3.0, scene.dt))
    assert stars == {"paths from p1 (1 robots)": want_1, "paths from p2 (1 robots)": want_4}
    # Panel (e): one point per arrival, in percent.
    (line,) = [ln for ln in fig.axes[E].get_lines() if ln.get_label() == "coverage estimate (lattice)"]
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
    (line,) = [ln for ln in fig.axes[E].get_lines() if ln.get_label() == "coverage estimate (lattice)"]
    curve = coverage_curve(dep, scene)
    assert curve.broken_at == 4
    y = line.get_ydata()
    assert len(y) == len(curve.fraction) + 2  # the drop drawn at the break
    assert y[curve.broken_at + 1] == pytest.approx(100 * curve.restart)
    assert curve.restart < curve.fraction[curve.broken_at - 1]


def _summary_text(fig) -> str:
    return "\n".join(t.get_text() for t in fig.axes[G].texts)


def _unwrapped(text: str) -> str:
    return " ".join(line.strip() for line in text.splitlines())


def test_verdict_lines_in_the_summary_are_wrapped_never_cut(tmp_path):
    scene, dep = cube_scene(), small_deployment()
    long_note = "max 1.2 m " + " ".join(f"word{k}" for k in range(80))
    verdict = {"checks": {"coverage": {"status": "fail", "note": "2 holes, 31.0 m^3"},
                          "localization": {"status": "pass", "note": long_note}}}
    fig = figure(dep, scene, verdict=verdict)
    text = _summary_text(fig)
    assert "verify coverage     FAIL 2 holes, 31.0 m^3" in text
    assert long_note in _unwrapped(text) and "..." not in text
    assert fig.axes[G].get_title(loc="left").endswith("and verification")
    _assert_text_inside(fig)


def _assert_text_inside(fig) -> None:
    """Every line of panel (g) lies inside the figure (nothing drawn off the page)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    for t in fig.axes[G].texts:
        box = t.get_window_extent(renderer)
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, box


def test_every_failing_id_is_listed_or_counted():
    """The verifier's own note stops at ten ids with "..."; the figure lists MAX_IDS of every
    failing robot and counts the rest exactly."""
    scene, dep = cube_scene(), small_deployment()
    ids = list(range(100, 100 + MAX_IDS + 40))
    verdict = {"checks": {"downlink": {"status": "fail", "enforced": True,
                                       "note": "3 of 143 robots reached from a first robot; failing ids "
                                               + ", ".join(map(str, ids[:10])) + " ...",
                                       "where": [{"robot": i, "position": [1, 2, 3]} for i in ids]},
                          "uplink": {"status": "fail", "enforced": False, "note": "ok",
                                     "where": [{"robot": 7, "position": [0, 0, 0]}]}}}
    fig = figure(dep, scene, verdict=verdict)
    text = _unwrapped(_summary_text(fig))
    assert "..." not in text
    assert f"failing ids ({len(ids)}): " + ", ".join(map(str, ids[:MAX_IDS])) + " and 40 more" in text
    assert "verify downlink     FAIL 3 of 143 robots reached from a first robot" in text
    assert "verify uplink       fail (reported, not enforced) ok failing ids (1): 7" in text
    _assert_text_inside(fig)


def test_holes_are_counted_and_the_largest_listed():
    holes = [{"volume_m3": float(v), "centroid": [v, 0.0, 0.0], "reachable": v != 2, "fails": v != 2}
             for v in range(1, MAX_HOLES + 6)]
    ((first, details),) = check_lines({"checks": {"coverage": {"status": "fail", "note": "n", "where": holes}}})
    total = sum(h["volume_m3"] for h in holes if h["fails"])
    assert first == "verify coverage     FAIL n"
    assert details[0] == f"{len(holes) - 1} of {len(holes)} holes fail, {total:,.1f} m^3 in all; largest:"
    assert [d.split()[0] for d in details[1:-1]] == [f"{v:.1f}" for v in range(MAX_HOLES + 5, 5, -1)][:MAX_HOLES]
    assert details[-1] == f"  and {len(holes) - 1 - MAX_HOLES} more"


def test_listed_counts_the_rest_exactly():
    assert listed(["1", "2", "3"], 5) == "1, 2, 3"
    assert listed([str(k) for k in range(10)], 4) == "0, 1, 2, 3 and 6 more"


def test_a_crowded_summary_shrinks_its_font_and_stays_on_the_page():
    scene, dep = cube_scene(), small_deployment()
    checks = {f"check{k}": {"status": "fail", "note": "x " * 120,
                            "where": [{"robot": i} for i in range(200)]} for k in range(12)}
    fig = figure(dep, scene, verdict={"checks": checks})
    (left, right) = fig.axes[G].texts
    assert right.get_fontsize() < 8.5 and left.get_fontsize() == right.get_fontsize()
    assert _unwrapped(right.get_text()).count("and 140 more") == 12
    _assert_text_inside(fig)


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
    marks = {ln.get_label(): ln.get_ydata()[0] for ln in fig.axes[E].get_lines()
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


# -- the projections, localization and seabed panels -----------------------------------------

def _scatter(ax, label: str) -> np.ndarray:
    (c,) = [c for c in ax.collections if c.get_label() == label]
    return np.asarray(c.get_offsets())


def test_top_and_side_views_project_robots_spheres_obstacles_and_holes():
    from matplotlib.patches import Circle, Rectangle

    scene = cube_scene([{"type": "sphere", "center": [50, 40, 70], "radius": 10},
                        {"type": "box", "min": [60, 10, 50], "max": [90, 40, 90]}])
    dep = small_deployment()
    verdict = {"checks": {"coverage": {"status": "fail", "where": [
        {"centroid": [5.0, 6.0, 7.0], "bbox_min": [0.0, 1.0, 2.0], "bbox_max": [10.0, 11.0, 12.0], "reachable": True}]}}}
    fig = figure(dep, scene, verdict=verdict)
    for axis, dims, title in ((B, [0, 1], "(b) Top view (x-y)"), (C, [0, 2], "(c) Side view (x-depth)")):
        ax = fig.axes[axis]
        assert ax.get_title().startswith(title) and ax.name == "rectilinear"
        p1 = np.array([r.position for r in dep.robots if r.ship == 0 and r.position is not None])[:, dims]
        np.testing.assert_allclose(_scatter(ax, "robots of p1 (2)"), p1)
        (rings,) = [c for c in ax.collections if c.get_label() == "_spheres of p1"]
        np.testing.assert_allclose(rings.get_offsets(), p1)
        np.testing.assert_allclose(rings._widths * 2, [60, 70])  # EllipseCollection keeps half widths
        np.testing.assert_allclose(_scatter(ax, "holes (1)"), [[[5.0, 6.0, 7.0][d] for d in dims]])
        (box,) = [c for c in ax.collections if c.get_label() == "_holes boxes (1)"]
        np.testing.assert_allclose(box.get_paths()[0].vertices[:4],
                                   [[0, [1, 2][dims[1] - 1]], [10, [1, 2][dims[1] - 1]],
                                    [10, [11, 12][dims[1] - 1]], [0, [11, 12][dims[1] - 1]]])
        (sphere,) = [p for p in ax.patches if isinstance(p, Circle)]
        assert sphere.center == (50, [40, 70][dims[1] - 1]) and sphere.radius == 10
        boxes = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_label() == "_obstacle box"]
        assert [(b.get_x(), b.get_y(), b.get_width(), b.get_height()) for b in boxes] == \
            [(60, [10, 50][dims[1] - 1], 30, [30, 40][dims[1] - 1])]
    assert fig.axes[C].get_ylim() == (100, 0)  # depth grows downward
    assert fig.axes[B].get_ylim() == (0, 100)
    assert fig.axes[C].get_ylabel() == "depth z [m]"


def test_silhouette_is_the_union_of_triangles_whatever_their_orientation():
    pts = np.array([[0, 0], [2, 0], [0, 2], [2, 2]], dtype=float)
    path = silhouette(pts, np.array([[0, 1, 2], [3, 2, 1]]))       # the second one clockwise
    inside = path.contains_points([[0.5, 0.5], [1.5, 1.5], [1.0, 1.0]])
    assert inside.all() and not path.contains_points([[3, 3]]).any()


def test_sphere_wires_break_outside_the_workspace():
    scene = cube_scene()
    meridians, parallels = sphere_wires([[50, 50, 50], [0, 0, 0]], [10, 10], scene, 8, 5)
    assert meridians.shape == (2 * 9, 5, 3) and parallels.shape == (2 * 5, 9, 3)
    assert not np.isnan(meridians[:9]).any()                        # fully inside
    assert np.isnan(meridians[9:]).any() and not np.isnan(meridians[9:]).all()
    finite = meridians[np.isfinite(meridians).all(axis=-1)]
    assert finite.min() >= 0 and finite.max() <= 100


def test_localization_by_hops():
    scene = cube_scene()
    dep = small_deployment()
    dep.robots[0].hops, dep.robots[1].hops = 0, 1
    dep.robots[1].estimate = list(np.add(dep.robots[1].position, [3.0, 4.0, 0.0]))   # 5 m off
    loc = localization_errors(dep)
    # Robots 3 and 4 have no hops in the record: the host chain gives 0 and 1.
    assert loc.ids.tolist() == [0, 1, 3, 4] and loc.hops.tolist() == [0, 1, 0, 1]
    np.testing.assert_allclose(loc.errors, [math.sqrt(0.75), 5.0, math.sqrt(0.75), math.sqrt(0.75)])
    verdict = {"checks": {"localization": {"status": "pass", "figures": {
        "by_hops": {"0": {"robots": 2, "mean_m": 0.8, "max_m": 0.9}, "1": {"robots": 2, "mean_m": 2.9, "max_m": 5.0}}}}}}
    ax = figure(dep, scene, verdict=verdict).axes[F]
    assert ax.get_title().startswith("(f) Localization error by hops: 4 robots")
    assert "max 5.00 m (robot 1, 1 hops)" in ax.get_title()
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    np.testing.assert_allclose(lines["median"].get_xdata(), [0, 1])
    np.testing.assert_allclose(lines["median"].get_ydata(), [math.sqrt(0.75), (5.0 + math.sqrt(0.75)) / 2])
    np.testing.assert_allclose(lines["max"].get_ydata(), [math.sqrt(0.75), 5.0])
    np.testing.assert_allclose(lines["verifier: mean by graph hops"].get_ydata(), [0.8, 2.9])
    dots = np.concatenate([_scatter(ax, "robots of p1 (2)"), _scatter(ax, "robots of p2 (2)")])
    assert np.all(np.abs(dots[:, 0] - np.rint(dots[:, 0])) <= 0.25)    # spread, but by its hop count
    assert ax.get_xlabel() == "hops from the ship's first robot"


def test_the_other_estimates_are_drawn_beside_the_chain():
    scene = cube_scene()
    dep = small_deployment()
    dep.robots[0].hops, dep.robots[1].hops = 0, 1
    for r, off in zip(dep.robots, ([0, 0, 2.0], [0, 0, 4.0], [0, 6.0, 0], [0, 0, 0], None)):
        if r.position is not None and off is not None:
            r.estimates = {"literal": list(np.add(r.position, off)), "cooperative": list(r.position)}
    lit = localization_errors(dep, "literal")
    assert lit.ids.tolist() == [0, 1, 3, 4] and lit.hops.tolist() == [0, 1, 0, 1]
    np.testing.assert_allclose(lit.errors, [2.0, 4.0, 6.0, 0.0])
    ax = figure(dep, scene).axes[F]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    np.testing.assert_allclose(lines["literal estimate: median"].get_ydata(), [4.0, 2.0])   # hop 0: 2, 6; hop 1: 4, 0
    np.testing.assert_allclose(lines["cooperative estimate: median"].get_ydata(), [0.0, 0.0])
    assert "literal max 6.00 m, cooperative max 0.00 m" in ax.get_title()
    # Without estimates by method, neither line is drawn.
    for r in dep.robots:
        r.estimates = None
    labels = {ln.get_label() for ln in figure(dep, scene).axes[F].get_lines()}
    assert not {"literal estimate: median", "cooperative estimate: median"} & labels


def test_a_broken_host_chain_leaves_hops_unknown():
    dep = Deployment(robots=[robot(0, [1, 1, 1], 5), RobotRecord(id=1, r_dc=5, position=[2, 2, 2], estimate=[2, 2, 2],
                                                                 status="placed", host=99)])
    assert localization_errors(dep).hops.tolist() == [0, -1]
    loop = Deployment(robots=[RobotRecord(id=k, r_dc=5, position=[k, 0, 0], estimate=[k, 0, 0], status="placed",
                                          host=1 - k) for k in (0, 1)])
    assert localization_errors(loop).hops.tolist() == [-1, -1]


def test_the_seabed_is_faint_with_contours_so_a_rock_below_shows():
    from uwcover.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "seabed.toml")
    dep = Deployment(robots=[robot(0, [20, 20, 0], 50, t=0)], ships=[ShipRecord("fuca", [20.0, 20.0, 0.0], 1, 1)])
    fig = figure(dep, scene)
    by_label = {c.get_label(): c for c in fig.axes[A].collections}
    assert by_label["_seabed surface"].get_alpha() == SEABED_ALPHA <= 0.3
    assert len(by_label["_seabed contours"].levels) == 10
    top = {c.get_label() for c in fig.axes[B].collections}
    assert {"_seabed contours", "_seabed shading"} <= top
    side = {c.get_label(): c for c in fig.axes[C].collections}
    band = side["_seabed depths across y"].get_paths()[0].vertices
    x, y, z = seabed_grid(scene.obstacles[0], scene)
    assert band[:, 1].min() == pytest.approx(z.min()) and band[:, 1].max() == pytest.approx(z.max())


def test_hundreds_of_robots_draw_as_one_wireframe_per_ship():
    scene = cube_scene(side=200.0)
    g = np.stack(np.meshgrid(*[np.linspace(10, 190, 7)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    dep = Deployment(robots=[robot(k, p, 20.0, t=k, ship=k % 2) for k, p in enumerate(g)],
                     ships=[ShipRecord("p1", [20.0, 20.0, 0.0], 200, 172), ShipRecord("p2", [80.0, 80.0, 0.0], 200, 171)])
    assert len(g) > WIRE_MANY
    fig = figure(dep, scene)
    wires = [c for c in fig.axes[A].collections if c.get_label().startswith("_spheres of")]
    assert len(wires) == 4  # meridians and parallels, per ship
    assert sum(len(c._segments3d) for c in wires) == len(g) * (9 + 5)
    assert fig.axes[A].get_title() == f"(a) Final configuration: {len(g)} robots, Sphere$^{{dc}}$ wireframes"
    (line,) = [ln for ln in fig.axes[E].get_lines() if ln.get_label() == "coverage estimate (lattice)"]
    assert len(line.get_xdata()) == len(g) and line.get_marker() in ("None", "none")
