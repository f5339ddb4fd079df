"""How often the default run is verified, per bundled scene, over seeds (the README's table).

    python bench/passrate.py [--seeds 20] [--resolution 1] [--scenes paper paper-open ...]
                             [--break K] [--literal | --no-repair] [--policy NAME]

For each scene and seed it runs what ``uwcover run SCENE --seed N`` runs (deploy, verify,
repair until the verdict passes or the fleet is spent; ``--literal``: Algorithm 1 alone;
``--no-repair``: the engine's defaults, verified once) and counts the seeds whose geometric
coverage, line-of-sight coverage and downlink checks pass, with the robots placed and moved
(median, max; moved = placed robots that travelled to a host's target, as the paper counts
them) and the wall time. Prints a markdown table.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SCENES = ("paper-open", "paper", "narrow-passage", "rocks", "seabed")


def main() -> None:
    from uwcover import pipeline

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=1.0)
    ap.add_argument("--scenes", nargs="+", default=SCENES)
    ap.add_argument("--break", dest="breaks", type=int, default=None)
    ap.add_argument("--literal", action="store_true")
    ap.add_argument("--no-repair", action="store_true", help="the engine's defaults, verified, not repaired")
    ap.add_argument("--policy", default=None, help="policy.frontier for every run (default: the scene's)")
    args = ap.parse_args()
    print(f"seeds {args.first_seed}..{args.first_seed + args.seeds - 1}, {args.resolution:g} m voxels, "
          f"{'literal Algorithm 1' if args.literal else 'no repair' if args.no_repair else 'default run (verify and repair)'}"
          + (f", --break {args.breaks}" if args.breaks is not None else "")
          + (f", policy {args.policy}" if args.policy is not None else ""))
    print("| scene | seeds | verified | coverage | line of sight | downlink | robots placed: median (max) "
          "| moved: median (max) | fleet | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.scenes:
        base = pipeline.load(ROOT / "scenes" / f"{name}.toml")
        counts = {"passed": 0, "coverage": 0, "los_coverage": 0, "downlink": 0}
        placed, moved, fails = [], [], []
        t0 = time.perf_counter()
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            changes = {"seed": seed}
            if args.breaks is not None:
                changes["breaks"] = args.breaks
            if args.policy is not None:
                changes["policy"] = args.policy
            scene = base.with_(**changes)
            res = pipeline.deploy(scene, repair=not (args.literal or args.no_repair), literal=args.literal,
                                  resolution=args.resolution,
                                  repair_rounds=pipeline.DEFAULT_REPAIR_ROUNDS)
            v = res.verdict
            counts["passed"] += v.passed
            for check in ("coverage", "los_coverage", "downlink"):
                counts[check] += v.checks[check].status == "pass"
            placed.append(sum(r.status == "placed" for r in res.deployment.robots))
            moved.append(sum(r.status == "placed" and r.host is not None for r in res.deployment.robots))
            if not v.passed:
                fails.append(f"{seed}:{','.join(v.failed_checks)}")
        wall = time.perf_counter() - t0
        n = args.seeds
        print(f"| {name} | {n} | {counts['passed']}/{n} | {counts['coverage']}/{n} | {counts['los_coverage']}/{n} | "
              f"{counts['downlink']}/{n} | {statistics.median(placed):g} ({max(placed)}) | "
              f"{statistics.median(moved):g} ({max(moved)}) | {base.robot_count} | "
              f"{wall:.0f} |", flush=True)
        if fails:
            print(f"  failed seeds: {' '.join(fails)}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
