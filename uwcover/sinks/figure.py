"""Figures of a deployment (matplotlib, headless Agg), in the style of the paper's Figures 2-3.

One PNG of four panels:

(a) the final configuration: every Sphere^dc as a translucent wireframe, robots as diamonds
    coloured by ship (ship 0 yellow, ship 1 blue), ships as circles, obstacles shaded, and,
    when a verdict is given, its reachable holes and line-of-sight holes (Figure 2);
(b) the paths by ship: an asterisk at every dt step along each robot's route (Figure 3);
(c) the coverage estimate of the free space against robots placed, in arrival order, and the
    verifier's figures at the end when given (the estimate may say 100 % where voxels find
    a hole: the verified figure is the one that counts);
(d) the run's figures and, when given, the verifier's checks.

The coverage estimate is :mod:`uwcover.algorithm.coverage` computed from the deployment record
alone: its lattice over the workspace box, points inside obstacles dropped, and after each
arrival the share of the remaining points inside some Sphere^dc. Same inputs, same PNG bytes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uwcover.deployment import Deployment, RobotRecord
from uwcover.algorithm.coverage import COVERAGE_LATTICE, in_sphere
from uwcover.algorithm.coverage import lattice as coverage_lattice
from uwcover.algorithm.motion import trajectory
from uwcover.geometry.heightfield import load_depth_grid
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.geometry.world import solids_contain
from uwcover.scene.model import Box, Cylinder, Heightfield, Scene, Sphere
from uwcover.sinks.palette import HOLE_COLOR, LOS_HOLE_COLOR, OBSTACLE_COLOR, SHIP_COLORS, ship_color, unit  # noqa: F401

MAX_OBSTACLE_FACES = 3000    # per mesh obstacle drawn; more are merged away
SEABED_GRID = 60             # samples a side of a seabed drawn
FIGSIZE = (14.0, 11.5)       # [in]
DPI = 100                    # -> 1400 x 1150 pixels
SPHERE_WIRE = (16, 9)        # meridians, parallels of a Sphere^dc wireframe
MAX_PATH_MARKERS = 20_000    # asterisks in panel (b); beyond, every k-th step is drawn
SUMMARY_WIDTH = 78           # characters of panel (d) that fit its width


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
    """The coverage curve of ``deployment`` on ``scene``'s free space (see :class:`CoverageCurve`)."""
    points, spacing = lattice(scene, points_on_longest)
    if scene.obstacles:
        points = points[~solids_contain(scene, points)]
    order = arrival_order(deployment)
    # Robots break once the network is built (Section 3.2); replacements are dropped after.
    drops = [r.t_drop for r in order if r.replaces is not None and r.t_drop is not None]
    t_break = min(drops) if drops else math.inf
    broken = {r.id for r in order if r.status == "broken"}
    covered = np.zeros(len(points), dtype=bool)
    fraction = np.zeros(len(order))
    broken_at = restart = None
    for k, r in enumerate(order):
        if broken and broken_at is None and r.t_arrive is not None and r.t_arrive > t_break:
            broken_at = k
            covered = _covered(points, [q for q in order[:k] if q.id not in broken])
            restart = _share(covered)
        covered |= _covered(points, [r])
        fraction[k] = _share(covered)
    after = _share(_covered(points, [q for q in order if q.id not in broken]))
    if broken and broken_at is None:
        broken_at, restart = len(order), after
    return CoverageCurve(robots=np.array([r.id for r in order], dtype=int), fraction=fraction,
                         after_breaks=after, broken_at=broken_at, restart=restart, spacing=spacing,
                         free_points=len(points), cell_volume=float(np.prod(spacing)))


def _share(covered: np.ndarray) -> float:
    return float(covered.mean()) if len(covered) else 0.0


def _covered(points: np.ndarray, robots: list[RobotRecord]) -> np.ndarray:
    covered = np.zeros(len(points), dtype=bool)
    for r in robots:
        covered |= in_sphere(points, r.position, r.r_dc)
    return covered


# -- drawing -------------------------------------------------------------------------------

def figure(deployment: Deployment, scene: Scene, *, verdict=None,
           curve: CoverageCurve | None = None):
    """The four-panel figure as a matplotlib ``Figure`` (not attached to pyplot).

    ``verdict``: the verifier's result, either its object (``checks``, ``holes``) or its JSON
    (a ``dict`` with ``checks``); reachable holes are marked in panel (a).
    """
    from matplotlib.figure import Figure

    curve = coverage_curve(deployment, scene) if curve is None else curve
    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    grid = fig.add_gridspec(2, 2, height_ratios=(1.55, 1.0), hspace=0.18, wspace=0.08,
                            left=0.04, right=0.98, top=0.93, bottom=0.06)
    ax_a = fig.add_subplot(grid[0, 0], projection="3d")
    ax_b = fig.add_subplot(grid[0, 1], projection="3d")
    ax_c = fig.add_subplot(grid[1, 0])
    ax_d = fig.add_subplot(grid[1, 1])
    _configuration(ax_a, deployment, scene, verdict)
    _paths(ax_b, deployment, scene)
    _coverage(ax_c, curve, verified_coverage(verdict))
    _summary(ax_d, deployment, scene, curve, verdict)
    fig.suptitle(f"uwcover: scene {scene.name}, seed {deployment.seed if deployment.seed is not None else scene.seed}, "
                 f"status {deployment.status}", fontsize=13, y=0.985)
    return fig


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
            _seabed(ax, obstacle, scene, alpha)
        else:  # cylinders and mesh files: their mesh, coarsened for the plot
            vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
            if not isinstance(obstacle, Cylinder):
                vertices, faces = decimate(vertices, faces, MAX_OBSTACLE_FACES)
            ax.add_collection3d(Poly3DCollection(vertices[faces], facecolors=unit(OBSTACLE_COLOR),
                                                 edgecolor="none", alpha=alpha, shade=True))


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


def _seabed(ax, obstacle: Heightfield, scene: Scene, alpha: float) -> None:
    # The floor only: the walls and bottom that close it into a solid would hide the rest.
    grid = seabed_grid(obstacle, scene)
    if grid is not None:
        ax.plot_surface(*grid, color=unit(OBSTACLE_COLOR), alpha=alpha, linewidth=0, shade=True)


def _sphere_grid(center, radius: float, meridians: int, parallels: int):
    u = np.linspace(0, 2 * np.pi, meridians + 1)
    v = np.linspace(0, np.pi, parallels)
    return (center[0] + radius * np.outer(np.cos(u), np.sin(v)),
            center[1] + radius * np.outer(np.sin(u), np.sin(v)),
            center[2] + radius * np.outer(np.ones_like(u), np.cos(v)))


def _ships(ax, deployment: Deployment, scene: Scene) -> None:
    ships = [(s.name, s.position) for s in deployment.ships] or [(s.name, s.position) for s in scene.ships]
    for k, (name, pos) in enumerate(ships):
        ax.scatter(*np.reshape(pos, (3, 1)), marker="o", s=140, color=ship_rgb(k), edgecolor="k",
                   linewidth=1.0, depthshade=False, zorder=5, label=f"ship {name}")
        ax.text(pos[0], pos[1], pos[2] - 0.04 * _span(scene), name, fontsize=9, ha="center")


def _span(scene: Scene) -> float:
    return float(np.max(np.array(scene.workspace.max) - np.array(scene.workspace.min)))


def _configuration(ax, deployment: Deployment, scene: Scene, verdict) -> None:
    _frame(ax, scene)
    _obstacles(ax, scene, alpha=0.55)
    robots = [r for r in deployment.robots if r.position is not None and r.status != "in_ship"]
    lo, hi = np.array(scene.workspace.min), np.array(scene.workspace.max)
    for r in robots:
        if r.status != "placed":
            continue
        x, y, z = _sphere_grid(r.position, r.r_dc, *SPHERE_WIRE)
        # Only the part inside the workspace: mplot3d draws past the axes' limits.
        outside = ((x < lo[0]) | (x > hi[0]) | (y < lo[1]) | (y > hi[1]) | (z < lo[2]) | (z > hi[2]))
        x, y, z = (np.where(outside, np.nan, c) for c in (x, y, z))
        ax.plot_wireframe(x, y, z, color=ship_rgb(r.ship), linewidth=0.3, alpha=0.3)
    ships = sorted({r.ship for r in robots}, key=lambda s: -1 if s is None else s)
    for ship in ships:
        mine = np.array([r.position for r in robots if r.ship == ship and r.status == "placed"]).reshape(-1, 3)
        if len(mine):
            name = _ship_name(deployment, ship)
            ax.scatter(*mine.T, marker="D", s=34, color=ship_rgb(ship), edgecolor="k", linewidth=0.6,
                       depthshade=False, zorder=6, label=f"robots of {name} ({len(mine)})")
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
    placed = sum(r.status == "placed" for r in robots)
    ax.set_title(f"(a) Final configuration: {placed} robots, Sphere$^{{dc}}$ wireframes", fontsize=11)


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
    _frame(ax, scene)
    _obstacles(ax, scene, alpha=0.25)
    movers = [r for r in deployment.robots if len(r.path) >= 2 and r.status != "in_ship"]
    tracks = {r.id: step_points(r.path, r.speed, scene.dt) for r in movers}
    total = sum(len(t) for t in tracks.values())
    stride = max(1, math.ceil(total / MAX_PATH_MARKERS))
    for ship in sorted({r.ship for r in movers}, key=lambda s: -1 if s is None else s):
        mine = [r for r in movers if r.ship == ship]
        for r in mine:
            line = np.asarray(r.path + ([r.position] if r.position is not None else []), dtype=float)
            ax.plot(*line.T, color=ship_rgb(ship), linewidth=0.5, alpha=0.6)
        pts = np.concatenate([tracks[r.id][::stride] for r in mine])
        ax.scatter(*pts.T, marker="*", s=16, color=ship_rgb(ship), linewidth=0, depthshade=False,
                   label=f"paths from {_ship_name(deployment, ship)} ({len(mine)} robots)")
    _ships(ax, deployment, scene)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    every = "every dt step" if stride == 1 else f"every {stride} dt steps"
    ax.set_title(f"(b) Paths by ship: asterisks {every} (dt = {scene.dt:g} s)", fontsize=11)


def verified_coverage(verdict) -> dict[str, float]:
    """The verifier's covered share of the free space per check (``coverage``,
    ``los_coverage``), from the verdict object or its JSON; empty without a verdict."""
    out = {}
    for name, c in (_check_map(verdict) or {}).items():
        figures = c.get("figures", {}) if isinstance(c, dict) else getattr(c, "figures", {})
        if name in ("coverage", "los_coverage") and "covered_fraction" in figures:
            out[name] = float(figures["covered_fraction"])
    return out


def _check_map(verdict) -> dict:
    if verdict is None:
        return {}
    return verdict.get("checks", {}) if isinstance(verdict, dict) else getattr(verdict, "checks", {})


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
    ax.plot(x, y, color="k", linewidth=1.2, marker="o", markersize=3.5, label="coverage estimate (lattice)")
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
    ax.set_title(f"(c) Coverage estimate of the free space (lattice {curve.free_points} points, "
                 f"cells {spacing} m)", fontsize=11)


def _summary(ax, deployment: Deployment, scene: Scene, curve: CoverageCurve, verdict) -> None:
    ax.axis("off")
    placed = [r for r in deployment.robots if r.status == "placed"]
    moved = sum(1 for r in deployment.robots if r.status != "in_ship" and r.host is not None)
    errors = [np.linalg.norm(np.subtract(r.estimate, r.position)) for r in placed
              if r.estimate is not None and r.position is not None]
    lines = [
        f"status            {deployment.status}"
        + (f" ({deployment.frontier_left} frontierPoints left)" if deployment.frontier_left is not None else ""),
        f"robots placed     {len(placed)} of {sum(s.robots for s in deployment.ships) or len(deployment.robots)}"
        + "".join(f"   {s.name}: {s.dropped} dropped" for s in deployment.ships),
        f"robots moved      {moved}",
    ]
    if deployment.mission_time_s is not None:
        lines.append(f"mission time      {deployment.mission_time_s:.0f} s (simulated)")
    if deployment.pings:
        lines.append(f"pings             {deployment.pings.get('total', sum(deployment.pings.values()))}")
    if errors:
        lines.append(f"localization      max {max(errors):.2f} m, mean {np.mean(errors):.2f} m")
    lines.append(f"coverage est. (c) {100 * curve.fraction[-1] if len(curve.fraction) else 0:.2f} % of free lattice points"
                 + (f", {100 * curve.after_breaks:.2f} % by working robots" if curve.broken_at is not None else ""))
    lines.append(f"                  lattice error: cells within {curve.half_diagonal:.2g} m of a sphere boundary")
    for name, status, note in _checks(verdict):
        line = f"verify {name:<12} {status:<4} {note}"
        lines.append(line if len(line) <= SUMMARY_WIDTH else line[:SUMMARY_WIDTH - 3] + "...")
    ax.text(0.0, 1.0, "\n".join(lines), family="monospace", fontsize=9, va="top", ha="left",
            transform=ax.transAxes)
    ax.set_title("(d) Run" + (" and verification" if verdict is not None else ""), fontsize=11, loc="left")


def _checks(verdict) -> list[tuple[str, str, str]]:
    out = []
    for name, c in _check_map(verdict).items():
        status = c.get("status", "") if isinstance(c, dict) else getattr(c, "status", "")
        note = c.get("note", "") if isinstance(c, dict) else getattr(c, "note", "")
        out.append((str(name), {"pass": "pass", "fail": "FAIL", "not_applicable": "n/a"}.get(status, status),
                    str(note)))
    return out


def _hole_centroids(verdict, kind: str) -> np.ndarray:
    """Centroids of the verdict's reachable holes of ``kind`` (``holes``, ``los_holes``),
    from the verdict object or its JSON."""
    if isinstance(verdict, dict):
        where = verdict.get("checks", {}).get({"holes": "coverage", "los_holes": "los_coverage"}[kind], {})
        return np.array([w["centroid"] for w in where.get("where", []) if w.get("reachable", True)],
                        dtype=float).reshape(-1, 3)
    holes = getattr(getattr(verdict, kind, None), "holes", None) or []
    return np.array([h.centroid for h in holes if getattr(h, "reachable", True)], dtype=float).reshape(-1, 3)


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
