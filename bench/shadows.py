"""Robots the default run needs among obstacles, by placement policy (docs/shadows.md).

    python bench/shadows.py [--scene scenes/paper.toml] [--seeds 5] [--first-seed 0]
                            [--resolution 1] [--check 0.5] [--policies volume_greedy shadow_greedy]
                            [--no-repair]

For each policy and seed it runs what ``uwcover run SCENE --seed N --policy P`` runs (deploy,
verify at ``--resolution``, repair until verified or the fleet is spent), then verifies the
final deployment again at ``--check`` (0 skips it). Prints one line a run (robots placed and
moved, moved = placed robots that travelled to a host's target, as the paper counts them;
robots the repair sent; the verdicts; wall time) and per policy the medians and how many
seeds were verified at each resolution. Policies run in turn for each seed, in one process.
``--no-repair``: the engine alone, verified once; each line then also gives the line-of-sight
holes the fleet left (their count and volume), which the repair would have to serve.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    import uwcover_verify as verify
    from uwcover import pipeline

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", type=Path, default=ROOT / "scenes" / "paper.toml")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=1.0, help="the run's verifier grid [m] (default 1)")
    ap.add_argument("--check", type=float, default=0.5, help="verify the result again at this grid [m]; 0: no")
    ap.add_argument("--coarse", action="store_true", help="accept voxels coarser than a quarter of r_dc")
    ap.add_argument("--policies", nargs="+", default=["volume_greedy", "shadow_greedy"])
    ap.add_argument("--no-repair", action="store_true", help="the engine alone, verified once")
    args = ap.parse_args()
    base = pipeline.load(args.scene)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(f"{args.scene.name}: seeds {seeds.start}..{seeds.stop - 1}, default run verified at "
          f"{args.resolution:g} m" + (f", then checked at {args.check:g} m" if args.check else ""), flush=True)
    rows: dict[str, list[tuple[int, int, int, bool, bool | None]]] = {p: [] for p in args.policies}
    for seed in seeds:
        for name in args.policies:
            scene = base.with_(seed=seed, policy=name)
            t0 = time.perf_counter()
            res = pipeline.deploy(scene, resolution=args.resolution, coarse=args.coarse,
                                  repair=not args.no_repair)
            robots = res.deployment.robots
            placed = sum(r.status == "placed" for r in robots)
            moved = sum(r.status == "placed" and r.host is not None for r in robots)
            repair = sum(r.robots_sent for r in res.rounds)
            fine = None
            if args.check:
                fine = bool(verify.check(res.deployment, scene, resolution=args.check, coarse=args.coarse).passed)
            rows[name].append((placed, moved, repair, bool(res.passed), fine))
            los = res.verdict.los_holes if res.verdict is not None else None
            left = "" if los is None or not args.no_repair else (
                f"  line-of-sight holes {len(los.holes):>2} ({sum(h.volume_m3 for h in los.holes):,.0f} m^3)")
            print(f"seed {seed:>3}  {name:<14} placed {placed:>3}  moved {moved:>3}  repair sent {repair:>3}{left}  "
                  f"{args.resolution:g} m {'PASS' if res.passed else 'FAIL'}"
                  + ("" if fine is None else f"  {args.check:g} m {'PASS' if fine else 'FAIL'}")
                  + f"  {time.perf_counter() - t0:6.1f} s", flush=True)
    n = len(seeds)
    for name, got in rows.items():
        placed, moved, repair, ok, fine = zip(*got)
        print(f"{name:<14} median placed {statistics.median(placed):g}  moved {statistics.median(moved):g} "
              f"(max {max(moved)})  repair sent {statistics.median(repair):g}  verified {sum(ok)}/{n} at "
              f"{args.resolution:g} m" + ("" if fine[0] is None else f", {sum(fine)}/{n} at {args.check:g} m"),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
