"""Figures of a deployment (matplotlib, headless Agg), in the style of the paper's Figures 2-3.

One PNG of seven panels, read left to right, top to bottom:

(a) the final configuration in 3D: every Sphere^dc as a translucent wireframe, robots as
    diamonds coloured by ship (ship 0 yellow, ship 1 blue), ships as circles, obstacles
    shaded, a seabed as contour lines over a faint surface (a rock below it stays visible),
    and, when a verdict is given, its reachable holes and line-of-sight holes (Figure 2);
(b) the top view (x-y) and (c) the side view (x-depth, looking along y) of the same: each
    Sphere^dc as its outline, obstacles as their silhouettes, a seabed as depth contours (b)
    and as the band of its depths across y (c), holes as their bounding boxes. They read
    better than the 3D view once hundreds of robots overlap. Where the scene sets them, the
    top view also draws the record's links coloured by their acoustic margin (``[acoustics]``)
    and the current at mid-depth as arrows (``[current]``); spheres are each robot's sensing
    range r_d (r_dc in the paper's mode);
(d) the paths by ship: an asterisk at every dt step along each robot's route (Figure 3);
(e) the coverage estimate of the free space against robots placed, in arrival order, and the
    verifier's figures at the end when given (the estimate may say 100 % where voxels find
    a hole: the verified figure is the one that counts);
(f) localization error (estimate against true position) by hop count, every robot a dot, the
    median and the maximum per hop count, the median of the literal and cooperative estimates
    where the record keeps them, and the verifier's mean per graph hop count;
(g) the run's figures (with the ranges, the link budget, the current and the energy where
    the scene sets them) and, when given, every check of the verdict. Nothing that failed is
    cut: notes wrap, failing robot ids and holes are listed up to a count and the rest
    counted ("and 12 more"), and the font shrinks when the lines would not fit.

The coverage estimate is :mod:`uwcover.algorithm.coverage` computed from the deployment record
alone: its lattice over the workspace box, points inside obstacles dropped, and after each
arrival the share of the remaining points inside some Sphere^dc. Same inputs, same PNG bytes.
``python bench/figure.py`` times the figure of 1,000 robots.
"""
from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uwcover.deployment import Deployment, RobotRecord
from uwcover.algorithm.coverage import COVERAGE_LATTICE, LatticeCoverage
from uwcover.algorithm.coverage import lattice as coverage_lattice
from uwcover.algorithm.motion import trajectory
from uwcover.geometry.heightfield import load_depth_grid
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.geometry.world import solids_contain
from uwcover.scene.model import Box, Cylinder, Heightfield, Scene, Sphere
from uwcover.sinks.palette import (HOLE_COLOR, LOS_HOLE_COLOR, OBSTACLE_COLOR, SEABED_COLOR,  # noqa: F401
                                   SHIP_COLORS, ship_color, unit)

MAX_OBSTACLE_FACES = 3000    # per mesh obstacle drawn; more are merged away
SEABED_GRID = 60             # samples a side of a seabed drawn
SEABED_ALPHA = 0.18          # the seabed surface in (a): faint, so what lies below shows
SEABED_LEVELS = 10           # contour lines of a seabed
PROJECTED_OBSTACLE_ALPHA = 0.35  # obstacles in (b) and (c): where two overlap, it reads darker
FIGSIZE = (18.0, 15.5)       # [in]
DPI = 100                    # -> 1800 x 1550 pixels
SPHERE_WIRE = (16, 9)        # meridians, parallels of a Sphere^dc wireframe
SPHERE_WIRE_MANY = (8, 5)    # the same beyond WIRE_MANY robots
WIRE_MANY = 150
MAX_PATH_MARKERS = 20_000    # asterisks in panel (d); beyond, every k-th step is drawn
MAX_IDS = 60                 # failing robot ids listed per check in panel (g); the rest counted
MAX_HOLES = 6                # holes listed per check in panel (g); the rest counted
SUMMARY_FONT = (8.5, 4.5)    # [pt] panel (g)'s font size, and the least it shrinks to
CHAR_WIDTH = 0.6             # monospace advance per point of font size
LINE_HEIGHT = 1.3            # line pitch per point of font size


def ship_rgb(ship: int | None) -> tuple[float, float, float]:
    """Matplotlib colour (0-1 floats) of ``ship``; ``None`` is grey."""
    return unit(ship_color(ship))


# -- coverage ------------------------------------------------------------------------------

@dataclass(frozen=True)
class CoverageCurve:
    """Covered share of the free space after each arrival.

    ``robots``: ``(k,)`` ids in arrival order (t_arrive, then record order); ``fraction``:
    ``(k,)`` covered share of the free lattice points after that robot arrived (robots that
    broke still count until the first replacement was dropped); ``broken_at``: how many
    arrivals came before the breaks, ``restart`` the share the working robots covered just
    after them (both ``None`` when nothing broke); ``after_breaks``: the share the working
    robots cover at the end (equal to ``fraction[-1]`` when nothing broke);
    ``spacing``: ``(3,)`` lattice spacing [m]; ``free_points``: lattice points outside every
    obstacle; ``cell_volume`` [m^3]: the volume a lattice point stands for.

    Lattice error: a point counts as covered when it lies in a sphere, so the covered cells
    lie within ``half_diagonal`` of the true covered set and contain it shrunk by as much:
    the covered volume ``fraction * free_points * cell_volume`` is bracketed by the volumes
    of the covered set grown and shrunk by ``half_diagonal``.
    """

    robots: np.ndarray
    fraction: np.ndarray
    after_breaks: float
    broken_at: int | None          # arrivals before the breaks (None: nothing broke)
    restart: float | None          # share the working robots covered right after the breaks
    spacing: np.ndarray
    free_points: int
    cell_volume: float

    @property
    def half_diagonal(self) -> float:
        """[m] how far a lattice point is at most from any point of its cell."""
        return float(np.linalg.norm(self.spacing) / 2)


def lattice(scene: Scene, points_on_longest: int = COVERAGE_LATTICE) -> tuple[np.ndarray, np.ndarray]:
    """The coverage estimate's lattice over ``scene``'s workspace box (points, spacing)."""
    return coverage_lattice(scene.workspace.min, scene.workspace.max, points_on_longest)


def arrival_order(deployment: Deployment) -> list[RobotRecord]:
    """Robots that reached the water (placed or broken), by arrival time then record order."""
    robots = [r for r in deployment.robots if r.status in ("placed", "broken") and r.position is not None]
    return sorted(robots, key=lambda r: math.inf if r.t_arrive is None else r.t_arrive)


def coverage_curve(deployment: Deployment, scene: Scene,
                   points_on_longest: int = COVERAGE_LATTICE) -> CoverageCurve:
    """The coverage curve of ``deployment`` on ``scene``'s free space (see :class:`CoverageCurve`).

    Each arrival marks only the lattice points in its sphere's bounding box
    (:class:`~uwcover.algorithm.coverage.LatticeCoverage`), so 1,000 robots cost little more
    than 10."""
    points, spacing = lattice(scene, points_on_longest)
    free = ~solids_contain(scene, points) if scene.obstacles else np.ones(len(points), dtype=bool)
    lo, hi = scene.workspace.min, scene.workspace.max

    def covering(robots: list[RobotRecord]) -> LatticeCoverage:
        cov = LatticeCoverage(lo, hi, points_on_longest, free=free)
        for q in robots:
            cov.add(np.asarray(q.position, dtype=float), float(q.sensing_range))
        return cov

    order = arrival_order(deployment)
    # Robots break once the network is built (Section 3.2); replacements are dropped after.
    drops = [r.t_drop for r in order if r.replaces is not None and r.t_drop is not None]
    t_break = min(drops) if drops else math.inf
    broken = {r.id for r in order if r.status == "broken"}
    cov = covering([])
    fraction = np.zeros(len(order))
    broken_at = restart = None
    for k, r in enumerate(order):
        if broken and broken_at is None and r.t_arrive is not None and r.t_arrive > t_break:
            broken_at = k
            cov = covering([q for q in order[:k] if q.id not in broken])
            restart = cov.fraction()
        cov.add(np.asarray(r.position, dtype=float), float(r.sensing_range))
        fraction[k] = cov.fraction()
    after = covering([q for q in order if q.id not in broken]).fraction() if broken else (
        float(fraction[-1]) if len(order) else 0.0)
    if broken and broken_at is None:
        broken_at, restart = len(order), after
    return CoverageCurve(robots=np.array([r.id for r in order], dtype=int), fraction=fraction,
                         after_breaks=after, broken_at=broken_at, restart=restart, spacing=spacing,
                         free_points=int(free.sum()), cell_volume=float(np.prod(spacing)))


# -- drawing -------------------------------------------------------------------------------

def figure(deployment: Deployment, scene: Scene, *, verdict=None,
           curve: CoverageCurve | None = None):
    """The seven-panel figure as a matplotlib ``Figure`` (not attached to pyplot).

    ``verdict``: the verifier's result, either its object (``checks``, ``holes``) or its JSON
    (a ``dict`` with ``checks``); reachable holes are marked in panels (a) to (c) and every
    check is listed in panel (g). ``fig.axes`` are the panels in order (a) to (g).
    """
    curve = coverage_curve(deployment, scene) if curve is None else curve
    fig = _figure_class()(figsize=FIGSIZE, dpi=DPI)
    grid = fig.add_gridspec(3, 3, height_ratios=(1.35, 1.0, 0.78), width_ratios=(1.25, 1.0, 1.0),
                            hspace=0.22, wspace=0.16, left=0.035, right=0.985, top=0.945, bottom=0.015)
    ax_a = fig.add_subplot(grid[0, 0], projection="3d")
    ax_b = fig.add_subplot(grid[0, 1])
    ax_c = fig.add_subplot(grid[0, 2])
    ax_d = fig.add_subplot(grid[1, 0], projection="3d")
    ax_e = fig.add_subplot(grid[1, 1])
    ax_f = fig.add_subplot(grid[1, 2])
    ax_g = fig.add_subplot(grid[2, :])
    _configuration(ax_a, deployment, scene, verdict)
    _projection(ax_b, deployment, scene, verdict, "top")
    _projection(ax_c, deployment, scene, verdict, "side")
    _paths(ax_d, deployment, scene)
    _coverage(ax_e, curve, verified_coverage(verdict))
    _localization(ax_f, deployment, verdict)
    _summary(ax_g, deployment, scene, curve, verdict)
    fig.suptitle(f"uwcover: scene {scene.name}, seed {deployment.seed if deployment.seed is not None else scene.seed}, "
                 f"status {deployment.status}", fontsize=13, y=0.99)
    return fig


#: Pixels per inch of the PNG a notebook shows (the file's are :data:`DPI`): 1080 x 930.
NOTEBOOK_DPI = 60


def _figure_class():
    """A matplotlib ``Figure`` that a notebook shows as a PNG.

    The figure is made without pyplot (no global state, no backend window, nothing to close),
    and IPython shows a bare ``Figure`` as an image only once pyplot's inline backend has
    registered its formatter: in a fresh kernel ``uwcover.figure(result)`` printed
    ``<Figure size 1800x1550 with 7 Axes>``. ``_repr_png_`` draws it with Agg whatever the
    backend; pyplot's formatter, when registered, takes precedence and draws the same."""
    global _FIGURE
    if _FIGURE is not None:
        return _FIGURE
    from matplotlib.figure import Figure

    class UwcoverFigure(Figure):
        def _repr_png_(self) -> bytes:
            import io

            from matplotlib.backends.backend_agg import FigureCanvasAgg

            if not isinstance(self.canvas, FigureCanvasAgg):
                FigureCanvasAgg(self)
            buf = io.BytesIO()
            self.savefig(buf, format="png", dpi=NOTEBOOK_DPI, metadata={"Software": None})
            return buf.getvalue()

    _FIGURE = UwcoverFigure
    return _FIGURE


_FIGURE = None  # the class, made on first use (matplotlib is imported then)


def plot_deployment(deployment: Deployment, scene: Scene, out: Path, *, verdict=None) -> Path:
    """Draw ``deployment`` on ``scene`` to the PNG ``out`` (folders made as needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = figure(deployment, scene, verdict=verdict)
    FigureCanvasAgg(fig)
    # No metadata: the matplotlib version would make equal figures differ between installs.
    fig.savefig(out, format="png", dpi=DPI, metadata={"Software": None})
    return out


def _frame(ax, scene: Scene) -> None:
    lo = np.array(scene.workspace.min, dtype=float)
    hi = np.array(scene.workspace.max, dtype=float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) == 1:
                ax.plot(*corners[[i, j]].T, color="0.6", linewidth=0.6)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(hi[2], lo[2])  # depth grows downward: the sea surface on top
    ax.set_box_aspect(hi - lo)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("depth z [m]")
    ax.view_init(elev=22, azim=-58)
    ax.tick_params(labelsize=7)


def _obstacles(ax, scene: Scene, alpha: float) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for obstacle, mesh in zip(scene.obstacles, obstacle_meshes(scene)):
        if isinstance(obstacle, Sphere):
            x, y, z = _sphere_grid(obstacle.center, obstacle.radius, 24, 13)
            ax.plot_surface(x, y, z, color=unit(OBSTACLE_COLOR), alpha=alpha, linewidth=0, shade=True)
        elif isinstance(obstacle, Box):
            lo, hi = np.array(obstacle.min), np.array(obstacle.max)
            c = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                          [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
            quads = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
            ax.add_collection3d(Poly3DCollection([c[q] for q in quads], facecolor=unit(OBSTACLE_COLOR),
                                                 edgecolor="0.3", linewidth=0.3, alpha=alpha))
        elif isinstance(obstacle, Heightfield):
            _seabed(ax, obstacle, scene)
        else:  # cylinders and mesh files: their mesh, coarsened for the plot
            vertices, faces = _drawn_mesh(obstacle, mesh)
            ax.add_collection3d(Poly3DCollection(vertices[faces], facecolors=unit(OBSTACLE_COLOR),
                                                 edgecolor="none", alpha=alpha, shade=True))


def _drawn_mesh(obstacle, mesh) -> tuple[np.ndarray, np.ndarray]:
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if not isinstance(obstacle, Cylinder):
        vertices, faces = decimate(vertices, faces, MAX_OBSTACLE_FACES)
    return vertices, faces


def seabed_grid(obstacle: Heightfield, scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The sea floor of a heightfield inside the workspace, every k-th sample so that at most
    ``SEABED_GRID`` remain a side: ``(x, y, z)`` arrays of one 2-D shape [m], depths clipped
    to the workspace (land is a plateau at the surface). ``None`` if under two samples a side
    fall inside."""
    depth = load_depth_grid(obstacle, str(scene.path or "<scene>"), "obstacles")
    xs = obstacle.origin[0] + obstacle.cell[0] * np.arange(depth.shape[0])
    ys = obstacle.origin[1] + obstacle.cell[1] * np.arange(depth.shape[1])
    lo, hi = scene.workspace.min, scene.workspace.max
    ix = np.flatnonzero((xs >= lo[0]) & (xs <= hi[0]))
    iy = np.flatnonzero((ys >= lo[1]) & (ys <= hi[1]))
    if len(ix) < 2 or len(iy) < 2:
        return None
    ix = ix[::max(1, math.ceil(len(ix) / SEABED_GRID))]
    iy = iy[::max(1, math.ceil(len(iy) / SEABED_GRID))]
    gx, gy = np.meshgrid(xs[ix], ys[iy], indexing="ij")
    return gx, gy, np.clip(depth[np.ix_(ix, iy)], lo[2], hi[2])


def seabed_levels(z: np.ndarray) -> np.ndarray:
    """Depths [m] of a seabed's contour lines: ``SEABED_LEVELS`` even steps strictly inside
    its range (none for a flat seabed)."""
    zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
    if not zmax > zmin:
        return np.array([])
    return np.linspace(zmin, zmax, SEABED_LEVELS + 2)[1:-1]


def _seabed(ax, obstacle: Heightfield, scene: Scene) -> None:
    # The floor only (the walls and bottom that close it into a solid would hide the rest),
    # faint, with contour lines: a rock under the seabed's surface still reads as rock.
    grid = seabed_grid(obstacle, scene)
    if grid is None:
        return
    surface = ax.plot_surface(*grid, color=unit(SEABED_COLOR), alpha=SEABED_ALPHA, linewidth=0, shade=False)
    surface.set_label("_seabed surface")
    levels = seabed_levels(grid[2])
    if len(levels):
        lines = ax.contour(*grid, levels=levels, colors=[unit(SEABED_COLOR)], linewidths=0.7)
        lines.set_label("_seabed contours")


def _sphere_grid(center, radius: float, meridians: int, parallels: int):
    u = np.linspace(0, 2 * np.pi, meridians + 1)
    v = np.linspace(0, np.pi, parallels)
    return (center[0] + radius * np.outer(np.cos(u), np.sin(v)),
            center[1] + radius * np.outer(np.sin(u), np.sin(v)),
            center[2] + radius * np.outer(np.ones_like(u), np.cos(v)))


def sphere_wires(centers: np.ndarray, radii: np.ndarray, scene: Scene, meridians: int, parallels: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Wireframes of the spheres ``centers: (n, 3)``, ``radii: (n,)`` [m] as polylines:
    meridians ``(n * (meridians + 1), parallels, 3)`` and parallels ``(n * parallels,
    meridians + 1, 3)``; points outside the workspace are NaN (mplot3d draws past the axes'
    limits, and a NaN breaks the line there)."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    u = np.linspace(0, 2 * np.pi, meridians + 1)
    v = np.linspace(0, np.pi, parallels)
    unit_sphere = np.stack([np.outer(np.cos(u), np.sin(v)), np.outer(np.sin(u), np.sin(v)),
                            np.outer(np.ones_like(u), np.cos(v))], axis=-1)     # (m + 1, p, 3)
    pts = centers[:, None, None, :] + radii[:, None, None, None] * unit_sphere[None]
    lo, hi = np.array(scene.workspace.min), np.array(scene.workspace.max)
    pts[((pts < lo) | (pts > hi)).any(axis=-1)] = np.nan
    return (pts.reshape(-1, parallels, 3),
            pts.transpose(0, 2, 1, 3).reshape(-1, meridians + 1, 3))


def _ships(ax, deployment: Deployment, scene: Scene, dims: tuple[int, ...] = (0, 1, 2)) -> None:
    ships = [(s.name, s.position) for s in deployment.ships] or [(s.name, s.position) for s in scene.ships]
    three_d = len(dims) == 3
    for k, (name, pos) in enumerate(ships):
        p = np.asarray(pos, dtype=float)[list(dims)]
        extra = {"depthshade": False} if three_d else {}
        ax.scatter(*p.reshape(-1, 1), marker="o", s=140 if three_d else 90, color=ship_rgb(k), edgecolor="k",
                   linewidth=1.0, zorder=8, label=f"ship {name}", **extra)
        if three_d:
            ax.text(p[0], p[1], p[2] - 0.04 * _span(scene), name, fontsize=9, ha="center")
        else:
            below = dims[1] == 2  # the side view: the surface is the panel's top edge
            ax.annotate(name, p, textcoords="offset points", xytext=(9, -11) if below else (0, 7), fontsize=8,
                        ha="left" if below else "center", zorder=9)


def _span(scene: Scene) -> float:
    return float(np.max(np.array(scene.workspace.max) - np.array(scene.workspace.min)))


def _in_water(deployment: Deployment) -> list[RobotRecord]:
    return [r for r in deployment.robots if r.position is not None and r.status != "in_ship"]


def _by_ship(robots: list[RobotRecord]) -> list[int | None]:
    return sorted({r.ship for r in robots}, key=lambda s: -1 if s is None else s)


def _wire_alpha(n: int) -> float:
    return 0.3 if n <= 60 else max(0.06, 0.3 * math.sqrt(60 / n))


def _configuration(ax, deployment: Deployment, scene: Scene, verdict) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    _frame(ax, scene)
    _obstacles(ax, scene, alpha=0.55)
    robots = _in_water(deployment)
    placed = [r for r in robots if r.status == "placed"]
    wire = SPHERE_WIRE if len(placed) <= WIRE_MANY else SPHERE_WIRE_MANY
    alpha = _wire_alpha(len(placed))
    for ship in _by_ship(placed):
        mine = [r for r in placed if r.ship == ship]
        for lines in sphere_wires([r.position for r in mine], [r.sensing_range for r in mine], scene, *wire):
            wires = Line3DCollection(list(lines), colors=[ship_rgb(ship)], linewidths=0.3, alpha=alpha)
            wires.set_label(f"_spheres of {_ship_name(deployment, ship)}")
            ax.add_collection3d(wires)
    for ship in _by_ship(placed):
        mine = np.array([r.position for r in placed if r.ship == ship], dtype=float).reshape(-1, 3)
        ax.scatter(*mine.T, marker="D", s=34 if len(placed) <= WIRE_MANY else 12, color=ship_rgb(ship),
                   edgecolor="k", linewidth=0.6 if len(placed) <= WIRE_MANY else 0.2, depthshade=False, zorder=6,
                   label=f"robots of {_ship_name(deployment, ship)} ({len(mine)})")
    broken = np.array([r.position for r in robots if r.status == "broken"]).reshape(-1, 3)
    if len(broken):
        ax.scatter(*broken.T, marker="X", s=50, color=ship_rgb(None), edgecolor="k", linewidth=0.5,
                   depthshade=False, zorder=6, label=f"broken ({len(broken)})")
    holes = _hole_centroids(verdict, "holes")
    if len(holes):
        ax.scatter(*holes.T, marker="x", s=40, color=unit(HOLE_COLOR), depthshade=False, zorder=7,
                   label=f"holes ({len(holes)})")
    shadows = _hole_centroids(verdict, "los_holes")
    if len(shadows):
        ax.scatter(*shadows.T, marker="+", s=40, color=unit(LOS_HOLE_COLOR), depthshade=False, zorder=7,
                   label=f"line-of-sight holes ({len(shadows)})")
    _ships(ax, deployment, scene)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ax.set_title(f"(a) Final configuration: {len(placed)} robots, Sphere$^{{dc}}$ wireframes", fontsize=11)


#: Which coordinates each projection shows, and what it is called.
VIEWS = {"top": ((0, 1), "(b) Top view (x-y)", "y [m]"),
         "side": ((0, 2), "(c) Side view (x-depth)", "depth z [m]")}


def _projection(ax, deployment: Deployment, scene: Scene, verdict, view: str) -> None:
    """Panel (b) or (c): the configuration projected onto x-y (``top``) or x-z (``side``)."""
    from matplotlib.collections import EllipseCollection, PolyCollection
    from matplotlib.patches import Circle, PathPatch, Rectangle

    dims, title, ylabel = VIEWS[view]
    lo, hi = np.array(scene.workspace.min, dtype=float), np.array(scene.workspace.max, dtype=float)
    i, j = dims
    ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], fill=False, edgecolor="0.6",
                           linewidth=0.8, zorder=0))
    for obstacle, mesh in zip(scene.obstacles, obstacle_meshes(scene)):
        if isinstance(obstacle, Heightfield):
            _seabed_projection(ax, obstacle, scene, view)
            continue
        style = {"facecolor": unit(OBSTACLE_COLOR), "edgecolor": _darker(OBSTACLE_COLOR), "linewidth": 0.6,
                 "alpha": PROJECTED_OBSTACLE_ALPHA, "zorder": 2}
        if isinstance(obstacle, Sphere):
            c = np.asarray(obstacle.center, dtype=float)[list(dims)]
            patch = Circle(tuple(c), obstacle.radius, **style)
        elif isinstance(obstacle, Box):
            a, b = np.asarray(obstacle.min, dtype=float)[list(dims)], np.asarray(obstacle.max, dtype=float)[list(dims)]
            patch = Rectangle(tuple(a), *(b - a), **style)
        else:
            vertices, faces = _drawn_mesh(obstacle, mesh)
            patch = PathPatch(silhouette(vertices[:, list(dims)], faces), **{**style, "edgecolor": "none"})
        patch.set_label(f"_obstacle {type(obstacle).__name__.lower()}")
        ax.add_patch(patch)
    robots = _in_water(deployment)
    placed = [r for r in robots if r.status == "placed"]
    alpha = min(0.6, 2 * _wire_alpha(len(placed)))
    for ship in _by_ship(placed):
        mine = [r for r in placed if r.ship == ship]
        pos = np.array([r.position for r in mine], dtype=float)[:, list(dims)]
        d = 2 * np.array([r.sensing_range for r in mine], dtype=float)
        rings = EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=pos, offset_transform=ax.transData,
                                  facecolors="none", edgecolors=[ship_rgb(ship)], linewidths=0.5, alpha=alpha,
                                  zorder=3)
        rings.set_label(f"_spheres of {_ship_name(deployment, ship)}")
        ax.add_collection(rings)
        ax.scatter(*pos.T, marker="D", s=18 if len(placed) <= WIRE_MANY else 6, color=ship_rgb(ship),
                   edgecolor="k", linewidth=0.4 if len(placed) <= WIRE_MANY else 0.1, zorder=6,
                   label=f"robots of {_ship_name(deployment, ship)} ({len(mine)})")
    broken = np.array([r.position for r in robots if r.status == "broken"], dtype=float).reshape(-1, 3)
    if len(broken):
        ax.scatter(*broken[:, list(dims)].T, marker="X", s=40, color=ship_rgb(None), edgecolor="k",
                   linewidth=0.5, zorder=6, label=f"broken ({len(broken)})")
    for kind, marker, color, name in (("holes", "x", HOLE_COLOR, "holes"),
                                      ("los_holes", "+", LOS_HOLE_COLOR, "line-of-sight holes")):
        found = _holes(verdict, kind)
        if not found:
            continue
        boxes = [h for h in found if h.get("bbox_min") is not None and h.get("bbox_max") is not None]
        if boxes:
            rects = [[[b["bbox_min"][i], b["bbox_min"][j]], [b["bbox_max"][i], b["bbox_min"][j]],
                      [b["bbox_max"][i], b["bbox_max"][j]], [b["bbox_min"][i], b["bbox_max"][j]]] for b in boxes]
            outline = PolyCollection(rects, facecolors="none", edgecolors=[unit(color)], linewidths=0.8, zorder=7)
            outline.set_label(f"_{name} boxes ({len(boxes)})")
            ax.add_collection(outline)
        centroids = np.array([h["centroid"] for h in found], dtype=float)[:, list(dims)]
        ax.scatter(*centroids.T, marker=marker, s=40, color=unit(color), zorder=7, label=f"{name} ({len(found)})")
    if view == "top":
        _link_margins(ax, deployment, scene)
        _current_arrows(ax, scene)
    _ships(ax, deployment, scene, dims)
    ax.set_xlim(lo[i], hi[i])
    if view == "side":
        ax.set_ylim(hi[j], lo[j])  # depth grows downward: the sea surface on top
    else:
        ax.set_ylim(lo[j], hi[j])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel(ylabel)
    ax.tick_params(labelsize=7)
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.set_title(f"{title}: {len(placed)} robots, Sphere$^{{dc}}$ outlines", fontsize=11)


#: Arrows a side of the current's field in the top view (b), at mid-depth.
CURRENT_ARROWS = (9, 6)
#: Link margins [dB] the colour scale of the top view's links spans (0 dB: the budget's edge).
MARGIN_SCALE_DB = 10.0


def link_margins(deployment: Deployment, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The record's links between placed robots as segments ``(e, 2, 3)`` [m] and their
    margins ``(e,)`` [dB] in the scene's budget (``[acoustics]``; empty without it)."""
    from uwcover.algorithm.acoustics import margin_db

    if scene.acoustics is None:
        return np.zeros((0, 2, 3)), np.zeros(0)
    pos = {r.id: np.asarray(r.position, dtype=float) for r in deployment.placed()}
    pairs = [(pos[int(a)], pos[int(b)]) for a, b, _ in deployment.edges if int(a) in pos and int(b) in pos]
    if not pairs:
        return np.zeros((0, 2, 3)), np.zeros(0)
    seg = np.array(pairs, dtype=float)
    d = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    depth = 0.5 * (seg[:, 0, 2] + seg[:, 1, 2])
    return seg, np.asarray(margin_db(scene.acoustics, np.maximum(d, 1e-3), depth), dtype=float)


def _link_margins(ax, deployment: Deployment, scene: Scene) -> None:
    """The links in the top view, coloured by their margin (red at 0 dB, green at
    :data:`MARGIN_SCALE_DB` and above), when the scene has a link budget."""
    from matplotlib.collections import LineCollection

    seg, margin = link_margins(deployment, scene)
    if not len(seg):
        return
    import matplotlib

    colors = matplotlib.colormaps["RdYlGn"](np.clip(margin / MARGIN_SCALE_DB, 0.0, 1.0))
    lines = LineCollection(seg[:, :, :2], colors=colors, linewidths=0.6, alpha=0.8, zorder=4,
                           label=f"links by margin (least {margin.min():.1f} dB)")
    ax.add_collection(lines)


def _current_arrows(ax, scene: Scene) -> None:
    """The current at mid-depth as arrows in the top view, when the scene has one."""
    from uwcover.algorithm.current import field_of

    if scene.current is None:
        return
    field = field_of(scene.current, scene.path or "<scene>")
    lo, hi = np.array(scene.workspace.min, dtype=float), np.array(scene.workspace.max, dtype=float)
    nx, ny = CURRENT_ARROWS
    x, y = np.meshgrid(lo[0] + (np.arange(nx) + 0.5) * (hi[0] - lo[0]) / nx,
                       lo[1] + (np.arange(ny) + 0.5) * (hi[1] - lo[1]) / ny)
    at = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 0.5 * (lo[2] + hi[2]))])
    uvw = field.velocity(at)
    top = float(np.max(np.linalg.norm(uvw, axis=1)))
    ax.quiver(at[:, 0], at[:, 1], uvw[:, 0], uvw[:, 1], color="0.25", width=0.003, zorder=5,
              label=f"current at mid-depth (up to {top:.2f} m/s)")


def physics_lines(deployment: Deployment, scene: Scene) -> list[str]:
    """Panel (g)'s lines for the physics beyond the paper the scene sets: the two ranges, the
    link budget, the current, the energy (none for the paper's scene)."""
    lines = []
    placed = deployment.placed()
    if any(r.r_d is not None for r in placed):
        lines.append(f"ranges            r_d {_span_of([r.sensing_range for r in placed])} m, "
                     f"r_c {_span_of([r.link_range for r in placed])} m (separate)")
    if scene.acoustics is not None:
        from uwcover.algorithm.acoustics import closing_range_m

        _, margin = link_margins(deployment, scene)
        a = scene.acoustics
        lines.append(f"link budget       {a.frequency_khz:g} kHz, closes within {closing_range_m(a, float(scene.workspace.min[2])):.1f} m"
                     + (f"; least margin {margin.min():.2f} dB" if len(margin) else ""))
    if scene.current is not None:
        c = scene.current
        what = (f"[{', '.join(f'{v:g}' for v in c.velocity)}] m/s" if c.velocity is not None
                else f"a profile of {len(c.profile)} rows" if c.profile is not None else f"file {c.file}")
        lines.append(f"current           {what}")
    energy = [r for r in deployment.robots if r.energy_left_j is not None]
    if energy:
        low = min(energy, key=lambda r: r.energy_left_j)
        aboard = sum(1 for r in energy if r.status == "in_ship")
        lines.append(f"energy            {sum(r.energy_used_j for r in energy):,.0f} J used; lowest left "
                     f"{low.energy_left_j:,.0f} J (robot {low.id}); {aboard} robots aboard")
    return lines


def _span_of(values: list[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"


def _darker(rgb: tuple[int, int, int], amount: float = 0.4) -> tuple[float, float, float]:
    return tuple(c * (1 - amount) for c in unit(rgb))


def silhouette(points: np.ndarray, faces: np.ndarray):
    """The 2-D shadow of a triangle mesh: its triangles ``points[faces]`` (``points: (n, 2)``)
    as one matplotlib ``Path`` whose filled area (nonzero rule) is their union, each triangle
    turned counter-clockwise so no two cancel. Filled once with an alpha, an obstacle reads
    as one flat shape and an obstacle behind another shows through it."""
    from matplotlib.path import Path as MplPath

    tri = np.asarray(points, dtype=float)[np.asarray(faces, dtype=np.int64)]        # (m, 3, 2)
    area = ((tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1])
            - (tri[:, 2, 0] - tri[:, 0, 0]) * (tri[:, 1, 1] - tri[:, 0, 1]))
    tri = tri[area != 0]
    flip = area[area != 0] < 0
    tri[flip] = tri[flip][:, ::-1]
    verts = np.concatenate([tri, tri[:, :1]], axis=1).reshape(-1, 2)
    codes = np.tile([MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY], len(tri))
    return MplPath(verts, codes.astype(MplPath.code_type))


def _seabed_projection(ax, obstacle: Heightfield, scene: Scene, view: str) -> None:
    """A seabed in the top view as depth contours; in the side view as the band its depths
    span across y at each x, solid below the deepest."""
    grid = seabed_grid(obstacle, scene)
    if grid is None:
        return
    gx, gy, gz = grid
    if view == "top":
        levels = seabed_levels(gz)
        if len(levels):
            from matplotlib.colors import ListedColormap

            # Shallow water darkest: more of the water column is rock there.
            shade = ListedColormap([(*unit(SEABED_COLOR), a) for a in np.linspace(0.5, 0.04, len(levels) + 1)])
            fill = ax.contourf(gx, gy, gz, levels=[gz.min(), *levels, gz.max()], cmap=shade, zorder=1)
            fill.set_label("_seabed shading")
            lines = ax.contour(gx, gy, gz, levels=levels, colors=[unit(SEABED_COLOR)], linewidths=0.7, zorder=1)
            lines.set_label("_seabed contours")
            ax.clabel(lines, levels[::2], fontsize=6, fmt="%.0f m")
        return
    x = gx[:, 0]
    shallow, deep = gz.min(axis=1), gz.max(axis=1)
    bottom = scene.workspace.max[2]
    band = ax.fill_between(x, shallow, deep, color=unit(SEABED_COLOR), alpha=0.3, linewidth=0, zorder=1)
    band.set_label("_seabed depths across y")
    solid = ax.fill_between(x, deep, bottom, color=unit(SEABED_COLOR), alpha=0.55, linewidth=0, zorder=1)
    solid.set_label("_seabed below its deepest")
    ax.plot(x, shallow, color=unit(SEABED_COLOR), linewidth=0.8, zorder=1, label="_seabed shallowest")


def _ship_name(deployment: Deployment, ship: int | None) -> str:
    if ship is None:
        return "no ship"
    if ship < len(deployment.ships):
        return deployment.ships[ship].name
    return f"ship {ship}"


def step_points(path: list, speed: float | None, dt: float) -> np.ndarray:
    """Positions every dt step along ``path`` (waypoints [m]) at ``speed`` [m/s], starting
    point included: the motion of eqs. 10-13 (:func:`uwcover.algorithm.motion.trajectory`).
    ``(k, 3) float``; the waypoints when the speed is unknown."""
    waypoints = np.asarray(path, dtype=float).reshape(-1, 3)
    if len(waypoints) < 2 or not speed:
        return waypoints
    return np.vstack([waypoints[:1], trajectory(waypoints, speed, dt)])


def _paths(ax, deployment: Deployment, scene: Scene) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    _frame(ax, scene)
    _obstacles(ax, scene, alpha=0.25)
    movers = [r for r in deployment.robots if len(r.path) >= 2 and r.status != "in_ship"]
    tracks = {r.id: step_points(r.path, r.speed, scene.dt) for r in movers}
    total = sum(len(t) for t in tracks.values())
    stride = max(1, math.ceil(total / MAX_PATH_MARKERS))
    for ship in _by_ship(movers):
        mine = [r for r in movers if r.ship == ship]
        lines = [np.asarray(r.path + ([r.position] if r.position is not None else []), dtype=float) for r in mine]
        routes = Line3DCollection(lines, colors=[ship_rgb(ship)], linewidths=0.5, alpha=0.6)
        routes.set_label(f"_routes from {_ship_name(deployment, ship)}")
        ax.add_collection3d(routes)
        pts = np.concatenate([tracks[r.id][::stride] for r in mine])
        ax.scatter(*pts.T, marker="*", s=16, color=ship_rgb(ship), linewidth=0, depthshade=False,
                   label=f"paths from {_ship_name(deployment, ship)} ({len(mine)} robots)")
    _ships(ax, deployment, scene)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    every = "every dt step" if stride == 1 else f"every {stride} dt steps"
    ax.set_title(f"(d) Paths by ship: asterisks {every} (dt = {scene.dt:g} s)", fontsize=11)


def verified_coverage(verdict) -> dict[str, float]:
    """The verifier's covered share of the free space per check (``coverage``,
    ``los_coverage``), from the verdict object or its JSON; empty without a verdict."""
    out = {}
    for name, c in (_check_map(verdict) or {}).items():
        figures = _field(c, "figures", {})
        if name in ("coverage", "los_coverage") and "covered_fraction" in (figures or {}):
            out[name] = float(figures["covered_fraction"])
    return out


def _check_map(verdict) -> dict:
    if verdict is None:
        return {}
    return verdict.get("checks", {}) if isinstance(verdict, dict) else getattr(verdict, "checks", {})


def _field(check, name: str, default=None):
    return check.get(name, default) if isinstance(check, dict) else getattr(check, name, default)


def _coverage(ax, curve: CoverageCurve, verified: dict[str, float] | None = None) -> None:
    k = np.arange(1, len(curve.fraction) + 1)
    x, y = list(k), list(100 * curve.fraction)
    if curve.broken_at is not None:  # the breaks: a drop at the last arrival before them
        n = curve.broken_at
        before = y[n - 1] if n else 0.0
        x = x[:n] + [n, n] + x[n:]
        y = y[:n] + [before, 100 * curve.restart] + y[n:]
        ax.axvline(n, color=ship_rgb(None), linewidth=0.8, linestyle=":")
        ax.annotate(f"robots broke: {100 * curve.restart:.2f} % left", (n, 100 * curve.restart),
                    textcoords="offset points", xytext=(-6, -28), ha="right", fontsize=8,
                    color="0.35", arrowprops={"arrowstyle": "-", "color": "0.5", "linewidth": 0.6})
    many = len(k) > 200
    ax.plot(x, y, color="k", linewidth=1.2, marker="none" if many else "o", markersize=3.5,
            label="coverage estimate (lattice)")
    for name, style in (("coverage", ("s", unit(HOLE_COLOR))), ("los_coverage", ("D", unit(LOS_HOLE_COLOR)))):
        if verified and name in verified and len(x):
            label = {"coverage": "verified coverage", "los_coverage": "verified line of sight"}[name]
            ax.plot([x[-1]], [100 * verified[name]], linestyle="none", marker=style[0], color=style[1],
                    markersize=7, label=f"{label}: {100 * verified[name]:.4f} % (voxels)")
    if verified:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
    ax.axhline(100, color="0.7", linewidth=0.8, linestyle="--")
    ax.set_xlabel("robots placed (in arrival order)")
    ax.set_ylabel("free space covered [%]")
    ax.set_ylim(0, 104)
    ax.set_xlim(0, max(1, len(k)) + 0.5)
    ax.grid(True, linewidth=0.4, alpha=0.6)
    if len(k):
        ax.annotate(f"{100 * curve.fraction[-1]:.2f} %", (k[-1], 100 * curve.fraction[-1]),
                    textcoords="offset points", xytext=(-8, -16), ha="right", fontsize=9)
    spacing = " x ".join(f"{s:.2g}" for s in curve.spacing)
    ax.set_title(f"(e) Coverage estimate of the free space\n(lattice {curve.free_points:,} points, "
                 f"cells {spacing} m)", fontsize=11)


#: Panel (f): the other estimates a record may keep (``RobotRecord.estimates``), drawn as a
#: median line each beside the dots of ``estimate`` (the chain the robots navigated with).
OTHER_ESTIMATES = (("literal", "tab:orange"), ("cooperative", "tab:green"))


@dataclass(frozen=True)
class LocalizationErrors:
    """Per placed robot with an estimate: ``ids``, ``ships``, ``hops`` (``-1`` unknown) and
    ``errors`` = ||estimate - position|| [m], all ``(n,)``, in record order."""

    ids: np.ndarray
    ships: np.ndarray
    hops: np.ndarray
    errors: np.ndarray

    def by_hops(self) -> dict[int, np.ndarray]:
        """Errors [m] per known hop count, in increasing hop count."""
        return {int(h): self.errors[self.hops == h] for h in np.unique(self.hops) if h >= 0}


def localization_errors(deployment: Deployment, method: str | None = None) -> LocalizationErrors:
    """The localization error of every placed robot with an estimate (see
    :class:`LocalizationErrors`); hops are the deployment's (directed hops from the ship's
    first robot). ``method``: one of the robots' ``estimates`` (``literal``, ``chain``,
    ``cooperative``) instead of ``estimate``, the one the robots navigated with."""
    def estimate_of(r):
        return r.estimate if method is None else (r.estimates or {}).get(method)

    rows = [r for r in deployment.robots
            if r.status == "placed" and estimate_of(r) is not None and r.position is not None]
    err = np.array([np.linalg.norm(np.subtract(estimate_of(r), r.position)) for r in rows], dtype=float)
    hops = _host_hops(deployment)
    return LocalizationErrors(ids=np.array([r.id for r in rows], dtype=int),
                              ships=np.array([-1 if r.ship is None else r.ship for r in rows], dtype=int),
                              hops=np.array([hops.get(r.id, -1) for r in rows], dtype=int),
                              errors=err)


def _host_hops(deployment: Deployment) -> dict[int, int]:
    """Each robot's ``hops``; where the record has none, its depth in the chain of hosts (a
    robot with no host: 0), or -1 when that chain is broken (a host not in the record, a loop)."""
    robots = {r.id: r for r in deployment.robots}
    out: dict[int, int] = {}
    for r in deployment.robots:
        chain, rid = [], r.id
        while True:
            if rid in out:
                base = out[rid]
                break
            q = robots.get(rid)
            if q is None or rid in chain:
                base = -1
                break
            if q.hops is not None or q.host is None:
                base = out[rid] = int(q.hops) if q.hops is not None else 0
                break
            chain.append(rid)
            rid = q.host
        for k, cid in enumerate(reversed(chain), start=1):
            out[cid] = -1 if base < 0 else base + k
    return out


def _localization(ax, deployment: Deployment, verdict) -> None:
    loc = localization_errors(deployment)
    ax.set_xlabel("hops from the ship's first robot")
    ax.set_ylabel("localization error |estimate - position| [m]")
    ax.grid(True, linewidth=0.4, alpha=0.6)
    if not len(loc.errors):
        ax.text(0.5, 0.5, "no estimates in the deployment", ha="center", va="center", transform=ax.transAxes)
        ax.set_title("(f) Localization error by hops", fontsize=11)
        return
    # A fixed spread by robot id, so dots at one hop count do not sit on each other.
    spread = ((loc.ids * 0.6180339887) % 1.0 - 0.5) * 0.5
    known = loc.hops >= 0
    for ship in sorted(set(loc.ships.tolist())):
        mine = known & (loc.ships == ship)
        if mine.any():
            ax.scatter(loc.hops[mine] + spread[mine], loc.errors[mine], s=10, color=ship_rgb(None if ship < 0 else ship),
                       edgecolor="k", linewidth=0.2, zorder=3,
                       label=f"robots of {_ship_name(deployment, None if ship < 0 else ship)} ({int(mine.sum())})")
    groups = loc.by_hops()
    if groups:
        h = np.array(list(groups))
        ax.plot(h, [float(np.median(e)) for e in groups.values()], color="k", linewidth=1.2, marker="o",
                markersize=3.5, zorder=4, label="median")
        ax.plot(h, [float(np.max(e)) for e in groups.values()], color="k", linewidth=0.9, linestyle="--",
                zorder=4, label="max")
        ax.set_xticks(h if len(h) <= 20 else h[::math.ceil(len(h) / 20)])
    # The estimates the record keeps beside the one navigated with: median by hops of each.
    others = []
    for method, style in OTHER_ESTIMATES:
        alt = localization_errors(deployment, method)
        alt_groups = alt.by_hops()
        if alt_groups and len(alt.errors):
            ax.plot(list(alt_groups), [float(np.median(e)) for e in alt_groups.values()], color=style, linewidth=1.2,
                    marker="^", markersize=3.5, zorder=4, label=f"{method} estimate: median")
            others.append(f"{method} max {alt.errors.max():.2f} m")
    figures = _field(_check_map(verdict).get("localization", {}), "figures", {}) or {}
    verified = {int(k): v for k, v in (figures.get("by_hops") or {}).items() if int(k) >= 0}
    if verified:
        vh = sorted(verified)
        ax.plot(vh, [verified[k]["mean_m"] for k in vh], linestyle="none", marker="s", markerfacecolor="none",
                markeredgecolor=unit(HOLE_COLOR), markersize=6, zorder=5, label="verifier: mean by graph hops")
    unknown = int((~known).sum())
    worst = int(np.argmax(loc.errors))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    note = f", {unknown} without hop count" if unknown else ""
    ax.set_title(f"(f) Localization error by hops: {len(loc.errors)} robots{note}\nmax {loc.errors[worst]:.2f} m "
                 f"(robot {loc.ids[worst]}, {loc.hops[worst]} hops), mean {loc.errors.mean():.2f} m"
                 + (f"\n{', '.join(others)}" if others else ""), fontsize=11)
    ax.set_ylim(bottom=0)


def _run_lines(deployment: Deployment, curve: CoverageCurve) -> list[str]:
    placed = [r for r in deployment.robots if r.status == "placed"]
    moved = sum(1 for r in deployment.robots if r.status != "in_ship" and r.host is not None)
    loc = localization_errors(deployment)
    lines = [
        f"status            {deployment.status}"
        + (f" ({deployment.frontier_left} frontierPoints left)" if deployment.frontier_left is not None else ""),
        f"robots placed     {len(placed)} of {sum(s.robots for s in deployment.ships) or len(deployment.robots)}"
        + "".join(f"   {s.name}: {s.dropped} dropped" for s in deployment.ships),
        f"robots moved      {moved}",
    ]
    broken = sum(1 for r in deployment.robots if r.status == "broken")
    if broken:
        lines.append(f"robots broken     {broken}")
    if deployment.mission_time_s is not None:
        lines.append(f"mission time      {deployment.mission_time_s:.0f} s (simulated)")
    if deployment.pings:
        lines.append(f"pings             {deployment.pings.get('total', sum(deployment.pings.values()))}")
    if len(loc.errors):
        lines.append(f"localization      max {loc.errors.max():.2f} m, mean {loc.errors.mean():.2f} m")
    lines.append(f"coverage est. (e) {100 * curve.fraction[-1] if len(curve.fraction) else 0:.2f} % of free lattice points"
                 + (f", {100 * curve.after_breaks:.2f} % by working robots" if curve.broken_at is not None else ""))
    lines.append(f"                  lattice error: cells within {curve.half_diagonal:.2g} m of a sphere boundary")
    return lines


def listed(items: list[str], limit: int) -> str:
    """``items`` joined by commas, the first ``limit`` of them and then "and K more" with the
    exact count of the rest."""
    head = ", ".join(items[:limit])
    return head + (f" and {len(items) - limit} more" if len(items) > limit else "")


def check_lines(verdict) -> list[tuple[str, list[str]]]:
    """Panel (g)'s lines per check of ``verdict`` (object or JSON): ``(first line, detail
    lines)``. The first line is the check's status and its full note; a failed check adds what
    failed: every failing robot id (up to ``MAX_IDS``, then the exact count of the rest), its
    holes (how many fail, their volume, the largest ``MAX_HOLES``, the count of the rest) or
    its failing items."""
    out = []
    for name, c in _check_map(verdict).items():
        status = _field(c, "status", "")
        shown = {"pass": "pass", "fail": "FAIL", "not_applicable": "n/a"}.get(status, status)
        if status == "fail" and _field(c, "enforced", True) is False:
            shown = "fail (reported, not enforced)"
        where = [w if isinstance(w, dict) else getattr(w, "__dict__", {}) for w in (_field(c, "where", []) or [])]
        robots = [str(w["robot"]) for w in where if "robot" in w]
        note = str(_field(c, "note", "") or "")
        if robots:  # the note's own list stops at ten ids; the full list follows
            note = re.sub(r";? ?failing ids [0-9, ]*(\.\.\.)?", "", note).strip()
        details = []
        if status == "fail" and where:
            holes = [w for w in where if "volume_m3" in w]
            if holes:
                failing = [w for w in holes if w.get("fails", w.get("reachable", True))]
                volume = sum(float(w["volume_m3"]) for w in failing)
                details.append(f"{len(failing)} of {len(holes)} holes fail, {volume:,.1f} m^3 in all; largest:")
                biggest = sorted(failing, key=lambda w: -float(w["volume_m3"]))
                for w in biggest[:MAX_HOLES]:
                    c3 = ", ".join(f"{v:.1f}" for v in w["centroid"])
                    details.append(f"  {float(w['volume_m3']):,.1f} m^3 at ({c3})")
                if len(biggest) > MAX_HOLES:
                    details.append(f"  and {len(biggest) - MAX_HOLES} more")
            elif robots:
                details.append(f"failing ids ({len(robots)}): {listed(robots, MAX_IDS)}")
            else:
                details.append(f"{len(where)} failing: " + listed([_describe(w) for w in where], 5))
        out.append((f"verify {name:<12} {shown:<4} {note}".rstrip(), details))
    return out


def _describe(item: dict) -> str:
    keys = [k for k in ("ship", "segment", "problem", "position") if k in item]
    return " ".join(f"{k} {item[k]}" for k in keys) or str(item)


def _summary(ax, deployment: Deployment, scene: Scene, curve: CoverageCurve, verdict) -> None:
    """Panel (g): the run in the left column, the verdict in the right; long lines wrap and
    the font shrinks until every line fits."""
    ax.axis("off")
    fig = ax.figure
    box = ax.get_position()
    width_pt = box.width * fig.get_figwidth() * 72
    height_pt = box.height * fig.get_figheight() * 72
    left = _run_lines(deployment, curve) + physics_lines(deployment, scene)
    checks = check_lines(verdict)
    split = 0.36 if checks else 1.0

    def wrapped(size: float) -> tuple[list[str], list[str]]:
        cols_left = max(20, int(split * width_pt / (CHAR_WIDTH * size)) - 2)
        cols_right = max(20, int((1 - split) * width_pt / (CHAR_WIDTH * size)) - 2)
        a = [w for line in left for w in textwrap.wrap(line, cols_left, subsequent_indent=" " * 18,
                                                          drop_whitespace=False, replace_whitespace=False) or [""]]
        b = []
        for first, details in checks:
            b += textwrap.wrap(first, cols_right, subsequent_indent=" " * 25) or [""]
            for d in details:
                b += textwrap.wrap(d, cols_right, initial_indent=" " * 25, subsequent_indent=" " * 27)
        return a, b

    size, least = SUMMARY_FONT
    a, b = wrapped(size)
    while size > least and max(len(a), len(b)) * LINE_HEIGHT * size > height_pt:
        size = max(least, size - 0.25)
        a, b = wrapped(size)
    ax.text(0.0, 1.0, "\n".join(a), family="monospace", fontsize=size, va="top", ha="left",
            transform=ax.transAxes, linespacing=1.2)
    if checks:
        ax.text(split, 1.0, "\n".join(b), family="monospace", fontsize=size, va="top", ha="left",
                transform=ax.transAxes, linespacing=1.2)
    ax.set_title("(g) Run" + (" and verification" if verdict is not None else ""), fontsize=11, loc="left")


def _holes(verdict, kind: str) -> list[dict]:
    """The verdict's reachable holes of ``kind`` (``holes``, ``los_holes``) as dicts with
    ``centroid`` and, where known, ``bbox_min``, ``bbox_max``, ``volume_m3``; from the verdict
    object or its JSON."""
    if verdict is None:
        return []
    if isinstance(verdict, dict):
        where = verdict.get("checks", {}).get({"holes": "coverage", "los_holes": "los_coverage"}[kind], {})
        return [w for w in where.get("where", []) if "centroid" in w and w.get("reachable", True)]
    holes = getattr(getattr(verdict, kind, None), "holes", None) or []
    return [{"centroid": list(h.centroid), "bbox_min": list(getattr(h, "bbox_min", None) or []) or None,
             "bbox_max": list(getattr(h, "bbox_max", None) or []) or None, "volume_m3": h.volume_m3}
            for h in holes if getattr(h, "reachable", True)]


def _hole_centroids(verdict, kind: str) -> np.ndarray:
    """Centroids of the verdict's reachable holes of ``kind`` (``holes``, ``los_holes``)."""
    return np.array([h["centroid"] for h in _holes(verdict, kind)], dtype=float).reshape(-1, 3)


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Coarsen a triangle mesh for drawing by vertex clustering: vertices in one grid cell
    merge into their mean; collapsed and repeated faces go. ``(n, 3)``, ``(m, 3)`` -> at
    most ``max_faces`` faces (the cell grows until they fit); deterministic."""
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) <= max_faces:
        return vertices, faces
    lo = vertices.min(axis=0)
    size = float(np.max(vertices.max(axis=0) - lo)) / math.sqrt(max_faces / 2)
    while True:
        keys = np.floor((vertices - lo) / size).astype(np.int64)
        _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        cluster = cluster.reshape(-1)
        merged = np.zeros((len(counts), 3))
        np.add.at(merged, cluster, vertices)
        merged /= counts[:, None]
        f = cluster[faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
        f = f[np.sort(first)]
        if len(f) <= max_faces:
            return merged, f
        size *= 1.4
