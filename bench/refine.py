"""Does the verdict hold under refinement? Default runs verified at h, then at h/2.

    python bench/refine.py [--scenes paper rocks harbour kelp] [--seeds 5] [--first-seed 0]
                           [--resolution 1] [--policy NAME] [--keep DIR]

For each scene and seed it runs what ``uwcover run SCENE --seed N`` runs (deploy, verify at
``h`` and repair until the verdict passes or the fleet is spent), then verifies the final
deployment again at ``h / 2``, and prints per run the line-of-sight hole volume at ``h`` and
at ``h / 2``, the voxels the refinement near surfaces found unseen (``verify.refine``), and
whether the two verdicts agree. Ends with the count of runs whose verdicts agree. ``--keep
DIR`` writes the final deployment of each run whose verdicts disagree to
``DIR/SCENE-SEED.json``, to be verified again (``uwcover verify``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    import uwcover_verify as verify
    from uwcover import pipeline

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["paper", "rocks", "harbour", "kelp"])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=1.0)
    ap.add_argument("--policy", default=None)
    ap.add_argument("--keep", type=Path, default=None)
    args = ap.parse_args()
    h = args.resolution
    print(f"default runs at {h:g} m, verified again at {h / 2:g} m"
          + (f", policy {args.policy}" if args.policy else ""))
    print("| scene | seed | verdict at h | LOS holes at h [m^3] | refined unseen at h | verdict at h/2 "
          "| LOS holes at h/2 [m^3] | agree | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    agree = total = 0
    for name in args.scenes:
        base = pipeline.load(ROOT / "scenes" / f"{name}.toml")
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            t0 = time.perf_counter()
            scene = base.with_(seed=seed, **({"policy": args.policy} if args.policy else {}))
            res = pipeline.deploy(scene, resolution=h)
            a = res.verdict
            b = verify.check(res.deployment, scene, resolution=h / 2)
            la = a.checks["los_coverage"].figures
            lb = b.checks["los_coverage"].figures
            same = a.passed == b.passed
            if not same and args.keep is not None:
                from uwcover import deployment as records

                args.keep.mkdir(parents=True, exist_ok=True)
                records.write(res.deployment, args.keep / f"{name}-{seed}.json")
            agree += same
            total += 1
            print(f"| {name} | {seed} | {'PASS' if a.passed else 'FAIL'} | {la['reachable_hole_volume_m3']:,.1f} "
                  f"| {la.get('refined_voxels_unseen', 0)} | {'PASS' if b.passed else 'FAIL'} "
                  f"| {lb['reachable_hole_volume_m3']:,.1f} | {'yes' if same else 'NO'} "
                  f"| {time.perf_counter() - t0:.0f} |", flush=True)
    print(f"\n{agree} of {total} runs: the verdict at {h:g} m and at {h / 2:g} m agree")
    return 0 if agree == total else 1


if __name__ == "__main__":
    sys.exit(main())
