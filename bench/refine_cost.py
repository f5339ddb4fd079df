"""What the line-of-sight refinement costs: one deployment verified with and without it.

    python bench/refine_cost.py [--scene paper] [--seed 0] [--resolution 1] [--repeats 3]

Runs ``uwcover run SCENE --seed N`` (deploy, verify, repair) once, then verifies its final
deployment ``--repeats`` times each way in this process, alternating: with the refinement
(``verify.refine`` as shipped) and without it (``REFINE_LEVELS = 0``, the voxel centres
alone). Prints each time, the medians and their ratio, and the refinement's figures.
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
    import uwcover_verify.refine as refine
    from uwcover import pipeline

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="paper")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    scene = pipeline.load(ROOT / "scenes" / f"{args.scene}.toml").with_(seed=args.seed)
    dep = pipeline.deploy(scene, resolution=args.resolution).deployment
    times: dict[str, list[float]] = {"centres": [], "refined": []}
    shipped = refine.REFINE_LEVELS
    figures = {}
    for _ in range(args.repeats):
        for name, levels in (("centres", 0), ("refined", shipped)):
            refine.REFINE_LEVELS = levels
            t0 = time.perf_counter()
            v = verify.check(dep, scene, resolution=args.resolution)
            times[name].append(time.perf_counter() - t0)
            figures[name] = v.checks["los_coverage"].figures
    refine.REFINE_LEVELS = shipped
    for name, ts in times.items():
        print(f"{name:8s} " + " ".join(f"{t:.2f}" for t in ts) + f"  median {statistics.median(ts):.2f} s")
    print(f"refined / centres: {statistics.median(times['refined']) / statistics.median(times['centres']):.2f}")
    f = figures["refined"]
    print(f"refined voxels checked {f['refined_voxels_checked']:,}, unseen {f['refined_voxels_unseen']:,}, "
          f"rays {f['rays_cast']:,} (centres alone: {figures['centres']['rays_cast']:,})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
