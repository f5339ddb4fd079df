"""Benchmark of the verifier on the paper scene at h = 1 m (200^3 = 8 million voxels).

    python bench/verify.py [--runs N] [--resolution H]

Prints medians over N runs of each stage of geometric plus line-of-sight coverage, and two
baselines run in the same process:

- the Open3D floor: ``test_occlusions`` alone on as many rays as the sight check cast (robot
  to voxel centre segments in the same scene), so the ratio says what the bookkeeping costs;
- brute-force geometric coverage (chunked numpy, every voxel against every sphere), against
  the column kernel.

Peak memory: ``ru_maxrss`` of the process (everything, Open3D included) and the tracemalloc
peak of one full ``verify.check`` (numpy's allocations, not Open3D's).

The deployment is the engine's run of ``scenes/paper.toml`` when the engine is importable,
else a fixed robot set drawn from a seeded generator; the output says which.
"""
from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# This script is called verify.py: keep its folder off the path so ``import verify`` finds the
# package, not this file.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]


def paper_deployment(scene):
    """(deployment, source): the engine's run, or a fixed seeded robot set."""
    try:
        from uwcover.sim.engine import run
    except ImportError:
        run = None
    if run is not None:
        return run(scene), "engine run of scenes/paper.toml (seed from the scene)"
    from uwcover.deployment import Deployment, RobotRecord
    from uwcover.geometry.world import solids_contain

    rng = np.random.default_rng(20210511)
    robots = []
    while len(robots) < 50:
        p = rng.uniform(0, 200, 3)
        if not solids_contain(scene, p[None])[0]:
            robots.append(RobotRecord(id=len(robots), r_dc=(50.0, 75.0, 100.0)[(len(robots) + 1) % 3 - 1],
                                      position=p.tolist()))
    return Deployment(robots=robots), "fixed robot set (50 robots, seeded generator; no engine)"


def brute_cover(grid, centers, radii, chunk=1_000_000):
    """Every voxel centre against every sphere, in chunks: ``grid.shape`` bool."""
    n = grid.size
    out = np.zeros(n, dtype=bool)
    ax = [grid.axis(a) for a in range(3)]
    nx, ny, nz = grid.shape
    for s in range(0, n, chunk):
        idx = np.arange(s, min(n, s + chunk))
        i, rest = np.divmod(idx, ny * nz)
        j, k = np.divmod(rest, nz)
        p = np.stack([ax[0][i], ax[1][j], ax[2][k]], axis=1)
        hit = np.zeros(len(idx), dtype=bool)
        for c, r in zip(centers, radii):
            d = p - c
            hit |= d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] <= r * r
        out[s:s + len(idx)] = hit
    return out.reshape(grid.shape)


def floor_rays(grid, free, centers, radii, count, rng):
    """``count`` segments from robots to free voxel centres within their range, as rays."""
    rays = np.empty((count, 6), dtype=np.float32)
    idx = np.argwhere(free)
    filled = 0
    while filled < count:
        k = rng.integers(len(centers))
        pick = idx[rng.integers(len(idx), size=min(4 * (count - filled), 4_000_000))]
        p = grid.centres(pick)
        p = p[np.sum((p - centers[k]) ** 2, axis=1) <= radii[k] ** 2][: count - filled]
        rays[filled:filled + len(p), :3] = centers[k] - grid.lo  # the verifier's local frame
        rays[filled:filled + len(p), 3:] = p - centers[k]
        filled += len(p)
    return rays


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--resolution", type=float, default=1.0)
    args = ap.parse_args()

    import verify
    from uwcover.scene import load_scene
    from verify.cover import covered_mask
    from verify.geometry import Obstacles
    from verify.grid import make_grid
    from verify.sight import SIGHT_TFAR, seen_mask

    scene = load_scene(ROOT / "scenes" / "paper.toml")
    dep, source = paper_deployment(scene)
    centers, radii = dep.positions(), dep.radii()
    grid = make_grid(scene.workspace.min, scene.workspace.max, args.resolution)
    print(f"deployment: {source}; {len(radii)} robots placed")
    print(f"grid: {' x '.join(map(str, grid.shape))} = {grid.size:,} voxels at {args.resolution:g} m; "
          f"{len(scene.obstacles)} obstacles; {args.runs} runs, medians")

    times = {k: [] for k in ("free space", "geometric", "line of sight", "geometric + LOS")}
    rays = 0
    for _ in range(args.runs):
        t0 = time.perf_counter()
        obstacles = Obstacles.from_scene(scene)
        free = ~obstacles.solid_grid(grid)
        t1 = time.perf_counter()
        covered = covered_mask(grid, centers, radii)
        t2 = time.perf_counter()
        seen, stats = seen_mask(grid, free, covered, centers, radii, obstacles)
        t3 = time.perf_counter()
        times["free space"].append(t1 - t0)
        times["geometric"].append(t2 - t1)
        times["line of sight"].append(t3 - t2)
        times["geometric + LOS"].append(t3 - t0)
        rays = stats.rays
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"  {k:<18} {v:7.3f} s")
    print(f"  rays cast          {rays:,} ({stats.robots_without_rays} robots needed none)")

    rng = np.random.default_rng(1)
    ray_set = floor_rays(grid, free, centers, radii, max(rays, 1), rng)
    floor = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        obstacles.occluded(ray_set, tfar=SIGHT_TFAR)
        floor.append(time.perf_counter() - t0)
    fl = statistics.median(floor)
    print(f"Open3D floor: test_occlusions on {len(ray_set):,} rays: {fl:.3f} s; "
          f"line of sight / floor = {med['line of sight'] / fl:.2f}, "
          f"geometric + LOS / floor = {med['geometric + LOS'] / fl:.2f}")

    brute = []
    for _ in range(max(1, min(3, args.runs))):
        t0 = time.perf_counter()
        ref = brute_cover(grid, centers, radii)
        brute.append(time.perf_counter() - t0)
    assert np.array_equal(ref, covered), "column kernel and brute force disagree"
    bt = statistics.median(brute)
    print(f"brute-force geometric coverage (chunked numpy): {bt:.3f} s; "
          f"kernel speed-up {bt / med['geometric']:.1f}x (same voxels, checked equal)")

    full = []
    for k in range(args.runs):
        if k == 0:
            tracemalloc.start()
        t0 = time.perf_counter()
        v = verify.check(dep, scene, resolution=args.resolution)
        full.append(time.perf_counter() - t0)
        if k == 0:
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
    print(f"full verify.check (all checks): {statistics.median(full):.3f} s median "
          f"(first run traced by tracemalloc: {full[0]:.3f} s); verdict {'PASS' if v.passed else 'FAIL'} "
          f"({', '.join(v.failed_checks) or 'none failed'})")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory: ru_maxrss {rss:,.0f} MB (whole process); tracemalloc peak of one check "
          f"{peak / 2 ** 20:,.0f} MB")
    target = med["geometric + LOS"] < 5.0 and rss < 2048
    print(f"target (geometric + LOS < 5 s, peak < 2 GB): {'met' if target else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
