"""The ``blueprint`` plan of boxes past the single fit's cap, planned in tiles
(``uwcover/algorithm/tiles.py``), and what the engine does with it.

1. Plan time (fitted afresh, not from the cache) and robots of the plan, ``--repeats`` times
   in this process: the 400 x 400 x 200 m box with two ships of 100 of the paper's robots
   (at (60, 60, 0) and (300, 300, 0) m, the paper-open ships' places scaled by two), and,
   with ``--site``, the 1.2 km x 1.2 km x 200 m box of ``bench/verify.py``'s generated site
   (its four ships, here with 200 of the paper's robots each, as 150 run short; the plan
   ignores the rocks). ``--site-only`` plans the site alone.
2. What ``uwcover run`` runs (``uwcover.pipeline.deploy``) on the 400 box's scene (written
   here, seed ``--seed``) with ``policy.frontier = "blueprint"`` and ``"volume_greedy"``,
   verified at ``--resolution`` (2 m, which the verifier accepts for these ranges without
   ``--coarse``) and repaired, as ``uwcover run`` does by default: robots placed, the
   verdict, the wall time; then blueprint's count against volume_greedy's.

``--single`` plans the 400 box by the single fit instead, its cap (``MAX_ROBOTS``) lifted to
the fleet (plan time and robots only, as ``--no-run``): what the tiles are measured against.

Times are medians of the repeats; the machine may be shared, so they are noisy.

    python bench/tiles.py [--repeats 1] [--site | --site-only] [--no-run] [--seed 1] [--resolution 2]
    python bench/tiles.py --single
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from uwcover.algorithm.blueprint import fit_blueprint, in_reach  # noqa: E402
import uwcover.algorithm.blueprint as _bp  # noqa: E402

_bp.TILED = True  # what this benchmark measures: the tiled plan, off by default
from uwcover.algorithm.tiles import tile_count  # noqa: E402
from uwcover.scene.model import paper_robot  # noqa: E402

BOX = ([0.0, 0.0, 0.0], [400.0, 400.0, 200.0], [[60.0, 60.0, 0.0], [300.0, 300.0, 0.0]], 100)
SITE = ([0.0, 0.0, 0.0], [1200.0, 1200.0, 200.0],
        [[300.0, 300.0, 0.0], [900.0, 300.0, 0.0], [300.0, 900.0, 0.0], [900.0, 900.0, 0.0]], 200)
MARGIN = 3.0   # the scenes' default policy.margin [m]


def plan_times(name: str, box, repeats: int) -> None:
    lo, hi, roots, per_ship = box
    radii = [[paper_robot(i).r_dc for i in range(1, per_ship + 1)] for _ in roots]
    print(f"{name}: {len(roots)} ships x {per_ship} paper robots, {tile_count(lo, hi, radii, MARGIN)} tiles",
          flush=True)
    times, robots = [], None
    for k in range(repeats):
        t0 = time.perf_counter()
        plan = fit_blueprint(lo, hi, roots, radii, MARGIN, say=lambda text: print(f"    {text}", flush=True))
        dt = time.perf_counter() - t0
        times.append(dt)
        if plan is None:
            print(f"  run {k + 1}: no plan  {dt:7.1f} s", flush=True)
            continue
        robots = plan.robots
        ok = in_reach(plan.sites, plan.radius, plan.ship, MARGIN, np.asarray(lo), np.asarray(hi))
        print(f"  run {k + 1}: {plan.robots} robots  {dt:7.1f} s  every site in reach: {ok}", flush=True)
    print(f"{name}: plan {robots} robots, median {statistics.median(times):.1f} s over {repeats}", flush=True)


def scene_toml(policy: str, seed: int) -> str:
    lo, hi, roots, per_ship = BOX
    ships = "".join(f'\n[[ships]]\nname = "p{k + 1}"\nposition = {list(r)}\nrobots = {per_ship}\nmanifest = "paper"\n'
                    for k, r in enumerate(roots))
    return (f'name = "box400"\nseed = {seed}\ndt = 1.0\n\n[workspace]\nmin = {lo}\nmax = {hi}\n{ships}\n'
            f'[sensing]\nscheme = "rotation"\nsteps = 36\n\n[noise]\nplacement_sigma = 1.0\n\n'
            f'[policy]\nfrontier = "{policy}"\n')


def engine_run(policy: str, seed: int, resolution: float, folder: Path) -> tuple[int, str, float]:
    """What ``uwcover run SCENE --resolution H`` runs (``uwcover.pipeline.deploy``: the engine,
    the verifier, the repair), on the 400 box's scene written to ``folder``: robots placed,
    the verdict, the wall time [s]."""
    from uwcover import pipeline

    path = folder / f"{policy}.toml"
    path.write_text(scene_toml(policy, seed))
    scene = pipeline.load(path)
    t0 = time.perf_counter()
    result = pipeline.deploy(scene, verify=True, resolution=resolution)
    dt = time.perf_counter() - t0
    v = result.verdict
    return len(result.deployment.placed()), "PASS" if v.passed else "FAIL " + ",".join(v.failed_checks), dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--site", action="store_true", help="plan the 1.2 km site too")
    ap.add_argument("--no-run", action="store_true", help="plan times only, no engine runs")
    ap.add_argument("--site-only", action="store_true", help="plan the 1.2 km site alone")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--resolution", type=float, default=2.0)
    ap.add_argument("--single", action="store_true", help="the 400 box by one fit, its cap lifted; no runs")
    args = ap.parse_args()
    if args.single:
        _bp.TILED, _bp.MAX_ROBOTS = False, len(BOX[2]) * BOX[3]
        plan_times("400 x 400 x 200 m box, one fit", BOX, args.repeats)
        return 0
    if not args.site_only:
        plan_times("400 x 400 x 200 m box", BOX, args.repeats)
    if args.site or args.site_only:
        plan_times("1.2 km site", SITE, args.repeats)
    if args.no_run or args.site_only:
        return 0
    got = {}
    with tempfile.TemporaryDirectory() as tmp:
        for policy in ("blueprint", "volume_greedy"):
            placed, verdict, dt = engine_run(policy, args.seed, args.resolution, Path(tmp))
            got[policy] = placed
            print(f"uwcover run, {policy:<13} seed {args.seed}: {placed} robots placed, verifier {verdict} "
                  f"at {args.resolution:g} m, {dt:.1f} s", flush=True)
    print(f"blueprint / volume_greedy robots: {got['blueprint'] / got['volume_greedy']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
