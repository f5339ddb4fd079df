"""What finding each obstacle's points by a sorted window saves in ``verify.check``.

``uwcover_verify.geometry.Obstacles.contains`` asks each obstacle only of the points in its
box, found in the points sorted by x. The baseline, kept here, tests every point against every
obstacle's box, as before. On each scene's engine run (seed ``--seed``, deployed once), the
verifier is run with each, alternately, ``--repeats`` times: the CPU seconds
(``time.process_time``) of the whole check and of ``contains``, the median ratios, and whether
the verdicts are the same JSON (they must: every obstacle is asked of the same points).

    python bench/contains.py [--repeats 3] [--scenes scenes/kelp.toml scenes/rocks.toml] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import uwcover_verify as verify  # noqa: E402
from alternate import alternate, medians  # noqa: E402
from uwcover import pipeline  # noqa: E402
from uwcover.sim.engine import Engine  # noqa: E402
from uwcover_verify.geometry import Obstacles  # noqa: E402

WINDOWS = Obstacles.contains


def every_box(self, points):
    """``contains`` testing every point against every obstacle's box (the baseline)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(points), dtype=bool)
    for k in range(len(self)):
        out |= self.inside_each(k, points)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", nargs="+", type=Path, default=[ROOT / "scenes" / "kelp.toml", ROOT / "scenes" / "rocks.toml"])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    for path in args.scenes:
        scene = pipeline.load(path).with_(seed=args.seed)
        dep = Engine(scene).run()
        got = alternate(Obstacles, "contains", {"every box": every_box, "windows": WINDOWS},
                        lambda: json.dumps(verify.check(dep, scene, resolution=1.0).to_json(), sort_keys=True),
                        args.repeats)
        (a_c, b_c), (a_x, b_x) = medians(got, "run"), medians(got, "inside")
        verdicts = {v for g in got.values() for v in g["out"]}
        print(f"{path.name} seed {args.seed}: contains {a_x:6.2f} -> {b_x:6.2f} s (x{a_x / max(b_x, 1e-9):.1f}), "
              f"check {a_c:6.1f} -> {b_c:6.1f} s (x{a_c / b_c:.2f}), CPU, median of {args.repeats}; "
              f"same verdict: {len(verdicts) == 1}", flush=True)
        if len(verdicts) != 1:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
