"""The planned placement of ``uwcover estimate``: robots and time of the greedy alone against
the greedy plus the continuous fit (``uwcover.analysis.fitted``), on one scene's workspace and
fleet with its obstacles removed (as the estimate plans it), each judged by the verifier.

The two are run in turn in one process, ``--repeats`` times; the script prints each run and
the medians, and the ratio of the fitted plan's time to the greedy's. Each plan is judged at
its resolution and at ``--judge`` (1 m by default, the verifier's own default and the grid
the policies are judged on), with the volume of the holes the verifier finds there.

    python bench/planned.py [--scene scenes/paper-open.toml] [--resolution 2] [--judge 1] [--repeats 3]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import uwcover_verify as verify  # noqa: E402
from uwcover.analysis.estimate import open_scene  # noqa: E402
from uwcover.analysis.planned import plan  # noqa: E402
from uwcover.pipeline import load  # noqa: E402


def _verdict(v) -> str:
    if v.passed:
        return "PASS"
    holes = v.checks["coverage"].figures.get("hole_volume_m3") if "coverage" in v.checks else None
    return "FAIL " + ",".join(v.failed_checks) + (f" ({holes:g} m^3 of holes)" if holes is not None else "")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", type=Path, default=ROOT / "scenes" / "paper-open.toml")
    ap.add_argument("--resolution", type=float, default=2.0, help="check grid [m] (default 2)")
    ap.add_argument("--judge", type=float, default=1.0, help="a second verifier grid [m] (default 1)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    scene = open_scene(load(args.scene))
    times: dict[str, list[float]] = {"greedy": [], "greedy + fit": []}
    robots: dict[str, int] = {}
    for k in range(args.repeats):
        for name, fit in (("greedy", False), ("greedy + fit", True)):
            t0 = time.perf_counter()
            p = plan(scene, resolution=args.resolution, fit=fit)
            dt = time.perf_counter() - t0
            v = verify.check(p.deployment, scene, resolution=args.resolution)
            times[name].append(dt)
            robots[name] = p.robots
            line = (f"run {k + 1}  {name:<13} {p.robots:>3} robots  {dt:7.1f} s  verifier "
                    f"{_verdict(v)} at {args.resolution:g} m")
            if args.judge != args.resolution:
                line += f", {_verdict(verify.check(p.deployment, scene, resolution=args.judge))} at {args.judge:g} m"
            print(line, flush=True)
    base = statistics.median(times["greedy"])
    for name in times:
        med = statistics.median(times[name])
        print(f"{name:<13} {robots[name]:>3} robots  median {med:7.1f} s  x{med / base:.1f} the greedy's")
    return 0


if __name__ == "__main__":
    sys.exit(main())
