"""What skipping the held samples' rows saves in the plans' fit, against every row computed.

The fit's penalty (``uwcover.algorithm.blueprint._penalty``) computes the coverage term only
for the samples no ball holds by ``HELD_BY``; the rest are zero rows. The baseline is the
penalty as it was, every row computed (``blueprint.penalty_every_row``, its definition).
Both run in this process, alternately, ``--repeats`` times on each case; the script prints the
CPU seconds (``time.process_time``) of each, the median ratio, and whether the two give the
same sites to the bit (they must: the rows skipped are exactly zero). The plans' cache is
off here, so each plan is fitted afresh.

Cases: the blueprint of the paper's box (two ships of 25 at (30, 30, 0) and (150, 150, 0) m),
of the narrow passage's box (one ship of 30), and the estimate's planned placement of
``scenes/paper-open.toml`` (the greedy plus the continuous fit, ``uwcover.analysis.planned``).

    python bench/penalty.py [--repeats 3] [--cases blueprint-paper blueprint-narrow estimate]
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ["UWCOVER_CACHE"] = "off"   # every plan fitted afresh, not read from the cache

import numpy as np  # noqa: E402

import uwcover.algorithm.blueprint as bp  # noqa: E402
from alternate import alternate, medians  # noqa: E402
from uwcover.scene.model import paper_robot  # noqa: E402

ROWS_PENALTY = bp._penalty


def _blueprint(lo, hi, roots, per_ship):
    radii = [[paper_robot(i).r_dc for i in range(1, per_ship + 1)] for _ in range(len(roots))]

    def run():
        plan = bp.fit_blueprint(np.array(lo, float), np.array(hi, float), np.array(roots, float), radii, 3.0)
        return None if plan is None else plan.sites
    return run


def _estimate():
    from uwcover.analysis.estimate import open_scene
    from uwcover.analysis.planned import plan
    from uwcover.pipeline import load

    scene = open_scene(load(ROOT / "scenes" / "paper-open.toml"))

    def run():
        return np.array([r.position for r in plan(scene, resolution=2.0, fit=True).deployment.robots
                         if r.position is not None])
    return run


CASES = {
    "blueprint-paper": _blueprint((0, 0, 0), (200, 200, 200), ((30, 30, 0), (150, 150, 0)), 25),
    "blueprint-narrow": _blueprint((0, 0, 0), (300, 120, 100), ((20, 60, 0),), 30),
    "estimate": _estimate(),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    args = ap.parse_args()
    for name in args.cases:
        got = alternate(bp, "_penalty", {"every row": bp.penalty_every_row, "rows held skipped": ROWS_PENALTY},
                        CASES[name], args.repeats)
        base, new = medians(got, "run")
        outs = [o for g in got.values() for o in g["out"]]
        same = all((a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
                   for a, b in zip(outs, outs[1:]))
        print(f"{name:<17} every row {base:7.2f} s  rows held skipped {new:7.2f} s  "
              f"ratio {base / new:5.2f}  (CPU, median of {args.repeats})  same sites: {same}", flush=True)
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
