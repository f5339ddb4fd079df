"""Cost of the body's flood on leaves (``verify.passage.slab_body``) on a slab of a scene:
wall time (median of ``--runs``) and distance queries, with the leaves one level coarser than
the body test's (the default) and of the body test's own size, in the same process.

    python bench/passage.py [scenes/seabed.toml] [--x0 100 --x1 120] [--resolution 1] [--runs 3]
"""
from __future__ import annotations

import argparse
import statistics
import time

from uwcover.scene import load_scene
from uwcover_verify import passage
from uwcover_verify.geometry import Obstacles
from uwcover_verify.grid import make_grid
from uwcover_verify.reach import BODY_LEVELS, erosion_radius


def run(win, obstacles, free, t, levels: int, runs: int) -> tuple[float, int, int]:
    """Median seconds, distance queries and pieces of ``slab_body`` with leaves of ``levels``."""
    saved = passage.PIECE_LEVELS, passage.LEAVES
    passage.PIECE_LEVELS, passage.LEAVES = levels, 2 ** levels
    asked = [0]
    clearance = passage.clearance

    def counted(obs, pts, cap, surface=True):
        asked[0] += len(pts)
        return clearance(obs, pts, cap, surface)

    passage.clearance = counted
    try:
        times = []
        for _ in range(runs):
            asked[0] = 0
            start = time.perf_counter()
            body, _ = passage.slab_body(win, obstacles, free, t)
            times.append(time.perf_counter() - start)
        return statistics.median(times), asked[0], body.n
    finally:
        passage.PIECE_LEVELS, passage.LEAVES = saved
        passage.clearance = clearance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default="scenes/seabed.toml")
    ap.add_argument("--x0", type=int, default=100)
    ap.add_argument("--x1", type=int, default=120)
    ap.add_argument("--resolution", type=float, default=1.0)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    scene = load_scene(a.scene)
    obstacles = Obstacles.from_scene(scene)
    grid = make_grid(scene.workspace.min, scene.workspace.max, a.resolution)
    win = grid.window(a.x0, a.x1)
    free = ~obstacles.solid_grid(win)
    t = erosion_radius(scene.sensing.body_radius, grid.spacing)
    print(f"{a.scene}: x layers {a.x0}..{a.x1} of {grid.shape[0]} at {a.resolution:g} m, "
          f"{int(free.sum()):,} free voxels, body {scene.sensing.body_radius:g} m")
    base = None
    for levels in (BODY_LEVELS - 1, BODY_LEVELS):
        s, q, n = run(win, obstacles, free, t, levels, a.runs)
        base = base or s
        print(f"  leaves of {levels} halvings ({2 ** levels}^3 a voxel): {s:.2f} s ({s / base:.2f}x), "
              f"{q:,} distance queries (leaves' only), {n:,} pieces")


if __name__ == "__main__":
    main()
