"""Benchmark of the verifier: the paper scene at h = 1 m (200^3 = 8 million voxels), then a
big generated site.

    python bench/verify.py [--runs N] [--resolution H] [--no-site | --site-only]
    python bench/verify.py --workers 1 2 [--resolution H] [--block-voxels N]

Paper scene: medians over N runs of each stage of geometric plus line-of-sight coverage, and
two baselines run in the same process:

- the Open3D floor: ``test_occlusions`` alone on as many rays as the line-of-sight check
  casts without culling (every voxel-robot pair, robot to voxel centre segments in the same
  scene). The check with culling casts a small part of them; its whole time against the
  floor says whether culling plus bookkeeping beat casting every ray (target <= 1.0x). The
  culled and unculled checks are checked to see the same voxels.
- brute-force geometric coverage (chunked numpy, every voxel against every sphere), against
  the column kernel.

Peak memory: ``ru_maxrss`` of the process (everything, Open3D included) and the tracemalloc
peak of one full ``verify.check`` (numpy's allocations, not Open3D's).

The deployment is the engine's run of ``scenes/paper.toml`` when the engine is importable,
else a fixed robot set drawn from a seeded generator; the output says which.

Big site: an open 1.2 km x 1.2 km x 200 m site with 16 seeded rocks (spheres of 15 to 40 m
on the seabed) and about 2,000 robots of r_dc = 100 m on a 55 m lattice (4 depths), verified
at 2 m (36 M voxels; target under 30 s) and at 1 m (288 M voxels) in slabs (target: peak
memory under 4 GB). Each resolution runs in a child process of its own, which reports its
own peak resident memory (``VmHWM``; ``ru_maxrss`` would count the parent's size at the fork)
and the peak before the check (imports, Open3D, the scene).

The big site's verdict is FAIL, and honestly so: ``los_coverage`` finds one hole of 7 voxels
(56 m^3 at 2 m) in the sheet of water under rock 12 (centre (1033.2, 185.8, 183.1), radius
15.4 m), whose bottom floats 1.54 m above the seabed. The voxel centres there (z = 199) are
seen by low robots far off; the refined points just under the rock (:mod:`verify.refine`)
are not: every robot within its 100 m range sees them through the rock, deep inside the
sphere itself, not a question of its mesh. The lattice fleet is no engine deployment; the
output names each failing check and its largest holes.

``--workers 1 2``: the big site at ``--resolution`` (default 1 m) on a local Dask cluster of
each count of single-threaded workers (``verify.check(..., client=...)``; the cluster's start
is not timed; slabs of ``--block-voxels``, default the verifier's), the time of each, the ratio to the first, and whether the verdict JSON is the
same bytes. Where the time goes: the slabs' wall time and their work summed over the
workers, the joins on the client (within the slabs' wall) and the client's own work before
and after them (setup, components, connectivity: what no worker count shortens); the bytes
one slab's result and the shared inputs take pickled (what crosses the network per slab and
once per worker).
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# This folder on the path for its memory helper, also when this file is imported as the main
# module of a Dask worker process spawned from it (whose path lacks the folder).
sys.path.insert(0, str(Path(__file__).resolve().parent))
from memory import peak_rss_mb  # noqa: E402  (this folder, before it leaves the path)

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


def site(size=(1200.0, 1200.0, 200.0), spacing=55.0, levels=4, r_dc=100.0, rocks=16, seed=5):
    """The big site: (scene, deployment). Robots on a ``spacing`` lattice in x and y at
    ``levels`` depths, lattice points in or within 1 m of a rock left out; four ships."""
    from uwcover.deployment import Deployment, RobotRecord
    from uwcover.scene import parse_scene

    rng = np.random.default_rng(seed)
    x, y, z = size
    stones = []
    for _ in range(rocks):
        r = float(rng.uniform(15, 40))
        c = np.array([rng.uniform(100, x - 100), rng.uniform(100, y - 100), z - rng.uniform(0, 20)])
        stones.append((c, r))
    ships = [(x * a, y * b, 0.0) for a, b in ((0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75))]
    scene = parse_scene(data={
        "name": "big-site", "seed": 1, "workspace": {"min": [0.0, 0.0, 0.0], "max": [x, y, z]},
        "ships": [{"name": f"s{k + 1}", "position": list(p), "robots": 1,
                   "manifest": [{"r_dc": r_dc, "speed": 1.0}]} for k, p in enumerate(ships)],
        "obstacles": [{"type": "sphere", "center": c.tolist(), "radius": r} for c, r in stones]})
    axes = [np.arange(spacing / 2, x, spacing), np.arange(spacing / 2, y, spacing), (np.arange(levels) + 0.5) * z / levels]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    keep = np.ones(len(pts), dtype=bool)
    for c, r in stones:
        keep &= np.linalg.norm(pts - c, axis=1) > r + 1.0
    robots = [RobotRecord(id=k, r_dc=r_dc, position=p.tolist()) for k, p in enumerate(pts[keep])]
    return scene, Deployment(robots=robots)


def site_child(resolution: float, runs: int) -> int:
    """Verify the big site ``runs`` times at ``resolution``; print one JSON line."""
    import uwcover_verify as verify
    import uwcover_verify.geometry  # noqa: F401  (loads Open3D: the baseline below includes it)

    scene, dep = site()
    rss0 = peak_rss_mb()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        v = verify.check(dep, scene, resolution=resolution)
        times.append(time.perf_counter() - t0)
    rss = peak_rss_mb()
    los = v.checks["los_coverage"].figures
    print(json.dumps({"robots": len(dep.robots), "grid": v.inputs["grid_shape"], "blocks": v.blocks,
                      "seconds": times, "rss_before_mb": rss0, "rss_peak_mb": rss,
                      "rays": los["rays_cast"], "timings": v.timings,
                      "verdict": v.summary().splitlines(), "failed": list(v.failed_checks)}))
    return 0


def on_workers(counts: list[int], resolution: float, block_voxels: int | None = None) -> int:
    """The big site on a local cluster of each worker count; see the module docstring."""
    import pickle

    import uwcover_verify as verify
    from uwcover_verify.blocks import DEFAULT_BLOCK_VOXELS, scan_slab, slab_inputs, slabs
    from uwcover_verify.distributed import cluster
    from uwcover_verify.geometry import Obstacles
    from uwcover_verify.grid import make_grid

    scene, dep = site()
    block_voxels = block_voxels or DEFAULT_BLOCK_VOXELS
    print(f"big site at {resolution:g} m on local clusters of {', '.join(map(str, counts))} workers "
          f"(one thread each; slabs of at most {block_voxels:,} voxels; this machine has "
          f"{len(__import__('os').sched_getaffinity(0))} cores)")
    first = base = None
    for n in counts:
        with cluster(n) as client:
            client.wait_for_workers(n)
            t0 = time.perf_counter()
            v = verify.check(dep, scene, resolution=resolution, client=client, block_voxels=block_voxels)
            wall = time.perf_counter() - t0
        text = json.dumps(v.to_json(), indent=1, allow_nan=False)
        first = first or text
        base = base or wall
        t = v.timings
        client_s = wall - t["slabs_wall_s"] + t["joins_s"]
        print(f"  {n} worker{'s' * (n > 1)}: verify.check {wall:.1f} s ({v.blocks} slabs; "
              f"{base / wall:.2f}x as fast as the first); slabs' wall {t['slabs_wall_s']:.1f} s, their work "
              f"{t['slab_work_s']:.1f} s summed; on the client {client_s:.1f} s (joins "
              f"{t['joins_s']:.1f} s, before and after the slabs {wall - t['slabs_wall_s']:.1f} s); "
              f"verdict {'PASS' if v.passed else 'FAIL'}, "
              f"{'the same bytes as the first' if text == first else 'DIFFERENT from the first'}")
    # What crosses the network: the shared inputs once per worker, one result per slab.
    grid = make_grid(scene.workspace.min, scene.workspace.max, resolution)
    placed = dep.placed()
    inputs = slab_inputs(grid, Obstacles.from_scene(scene), np.array([r.position for r in placed]),
                         np.array([r.r_dc for r in placed]),
                         np.array([s.position for s in scene.ships], dtype=float),
                         body_radius=float(scene.sensing.body_radius))
    parts = slabs(grid, block_voxels)
    x0, x1 = parts[len(parts) // 2]
    t0 = time.perf_counter()
    one = scan_slab(inputs, x0, x1)
    slab_s = time.perf_counter() - t0
    # The robot positions travel as packed bits without a body, as the slab's pieces with one.
    positions = one.body_bits if one.body is None else one.body
    print(f"  one slab ({x1 - x0} x layers of {grid.shape[1]} x {grid.shape[2]}): {slab_s:.1f} s in this "
          f"process; its result {len(pickle.dumps(one)) / 2 ** 20:.1f} MB pickled (of which robot "
          f"positions {len(pickle.dumps(positions)) / 2 ** 20:.1f} MB); shared inputs "
          f"{len(pickle.dumps(inputs)) / 2 ** 20:.2f} MB once per worker")
    return 0


def run_site(resolution: float, runs: int) -> dict:
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--site-child", str(resolution),
                           "--runs", str(runs)], capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--resolution", type=float, default=1.0)
    part = ap.add_mutually_exclusive_group()
    part.add_argument("--no-site", action="store_true", help="the paper scene only")
    part.add_argument("--site-only", action="store_true", help="the big site only")
    ap.add_argument("--site-child", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, nargs="+", default=None, metavar="N",
                    help="the big site on local clusters of these worker counts")
    ap.add_argument("--block-voxels", type=int, default=None, metavar="N",
                    help="with --workers: slabs of at most N voxels (default the verifier's)")
    args = ap.parse_args()
    if args.site_child is not None:
        return site_child(args.site_child, args.runs)
    if args.workers:
        return on_workers(args.workers, args.resolution, args.block_voxels)
    if not args.site_only:
        paper(args)
    if not args.no_site:
        big_site(args)
    return 0


def big_site(args) -> None:
    print("big site: 1200 x 1200 x 200 m, 16 rocks, robots of r_dc 100 m on a 55 m lattice at 4 depths")
    for resolution, runs, target in ((2.0, min(3, args.runs), "under 30 s"), (1.0, 1, "peak under 4 GB")):
        r = run_site(resolution, runs)
        med = statistics.median(r["seconds"])
        shape = " x ".join(map(str, r["grid"]))
        voxels = int(np.prod(r["grid"]))
        print(f"  h = {resolution:g} m: {shape} = {voxels:,} voxels in {r['blocks']} slabs, {r['robots']:,} robots; "
              f"verify.check {med:.1f} s (median of {len(r['seconds'])}); {r['rays']:,} rays cast")
        stages = ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f}" for k, v in r["timings"].items())
        print(f"    stages [s]: {stages}")
        print(f"    peak memory {r['rss_peak_mb']:,.0f} MB (peak resident memory of the child process; "
              f"{r['rss_before_mb']:,.0f} MB before the check)")
        print(f"    {r['verdict'][0].strip()}")
        # What fails, and where (the summary's lines of each failing check and of its holes).
        for line in r["verdict"][1:]:
            if " FAIL " in line or line.strip().startswith("largest") or line.startswith(" " * 12):
                print(f"    {line.strip()}")
        met = med < 30 if resolution == 2.0 else r["rss_peak_mb"] < 4096
        print(f"    target ({target}): {'met' if met else 'NOT met'}")


def paper(args) -> None:

    import uwcover_verify as verify
    from uwcover.scene import load_scene
    from uwcover_verify.cover import covered_mask
    from uwcover_verify.geometry import Obstacles
    from uwcover_verify.grid import make_grid
    from uwcover_verify.sight import SIGHT_TFAR, seen_mask

    scene = load_scene(ROOT / "scenes" / "paper.toml")
    dep, source = paper_deployment(scene)
    centers, radii = dep.positions(), dep.radii()
    grid = make_grid(scene.workspace.min, scene.workspace.max, args.resolution)
    print(f"deployment: {source}; {len(radii)} robots placed")
    print(f"grid: {' x '.join(map(str, grid.shape))} = {grid.size:,} voxels at {args.resolution:g} m; "
          f"{len(scene.obstacles)} obstacles; {args.runs} runs, medians")

    times = {k: [] for k in ("free space", "geometric", "line of sight", "geometric + LOS",
                             "line of sight, every ray")}
    rays = every = 0
    for _ in range(args.runs):
        t0 = time.perf_counter()
        obstacles = Obstacles.from_scene(scene)
        free = ~obstacles.solid_grid(grid)
        t1 = time.perf_counter()
        covered = covered_mask(grid, centers, radii)
        t2 = time.perf_counter()
        seen, stats = seen_mask(grid, free, covered, centers, radii, obstacles)
        t3 = time.perf_counter()
        seen_all, stats_all = seen_mask(grid, free, covered, centers, radii, obstacles, cull=False)
        t4 = time.perf_counter()
        times["free space"].append(t1 - t0)
        times["geometric"].append(t2 - t1)
        times["line of sight"].append(t3 - t2)
        times["geometric + LOS"].append(t3 - t0)
        times["line of sight, every ray"].append(t4 - t3)
        rays, every = stats.rays, stats_all.rays
        assert np.array_equal(seen, seen_all), "culled and unculled line of sight disagree"
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"  {k:<24} {v:7.3f} s")
    print(f"  rays cast                {rays:,} with culling, {every:,} without "
          f"({stats.robots_without_rays} robots needed none); same voxels seen (checked)")

    rng = np.random.default_rng(1)
    ray_set = floor_rays(grid, free, centers, radii, max(every, 1), rng)
    floor = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        obstacles.occluded(ray_set, tfar=SIGHT_TFAR)
        floor.append(time.perf_counter() - t0)
    fl = statistics.median(floor)
    ratio = med["line of sight"] / fl
    print(f"Open3D floor: test_occlusions on all {len(ray_set):,} rays: {fl:.3f} s; "
          f"line of sight / floor = {ratio:.2f}x (target <= 1.0x: {'met' if ratio <= 1.0 else 'NOT met'}); "
          f"geometric + LOS / floor = {med['geometric + LOS'] / fl:.2f}x; "
          f"without culling {med['line of sight, every ray'] / fl:.2f}x")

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


if __name__ == "__main__":
    sys.exit(main())
