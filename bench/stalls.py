"""How runs of the engine end, over many seeds (no verifier): a stall is a run that stops with
frontierPoints no ship can reach.

    python bench/stalls.py [--seeds 100] [--scene paper-open] [--policy first] [--sigma 1.0]

Prints the count of each status and the robots placed (median, max).
"""
from __future__ import annotations

import argparse
import collections
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    from uwcover.pipeline import load
    from uwcover.sim.engine import run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--scene", default="paper-open")
    ap.add_argument("--policy", default=None)
    ap.add_argument("--sigma", type=float, default=None, help="noise.placement_sigma [m]")
    args = ap.parse_args()
    base = load(ROOT / "scenes" / f"{args.scene}.toml")
    changes = {}
    if args.policy:
        changes["policy"] = args.policy
    if args.sigma is not None:
        changes["placement_sigma"] = args.sigma
    statuses, placed = collections.Counter(), []
    for seed in range(args.seeds):
        dep = run(base.with_(seed=seed, **changes))
        statuses[dep.status] += 1
        placed.append(len(dep.placed()))
    print(f"{args.scene}, seeds 0..{args.seeds - 1}, {changes or 'scene defaults'}: "
          + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
          + f"; robots placed median {statistics.median(placed):g}, max {max(placed)}")


if __name__ == "__main__":
    main()
