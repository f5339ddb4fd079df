"""What asking the planned repair's candidates in blocks saves, against one candidate at a time.

The planned repair (``uwcover/sim/repairs.py``, ``_Plan.pick``) tries candidate targets best
score first and keeps the one that serves the most pending points robustly (seen from the
landing point and from six points a margin off). It now asks the candidates in growing blocks,
each block's sight lines in two calls of the line-of-sight test. The baseline, kept in this
script, asks one candidate at a time, as before: a few calls a candidate, each with a fixed
cost. Both run in this process, alternately, ``--repeats`` times, on the default run of each
scene (``uwcover run SCENE``: deploy, verify at 1 m, repair). The script prints the CPU seconds
(``time.process_time``) spent inside ``pick`` and in the whole run, the median ratios, and
whether the two give the same deployment (they must: the answers are taken in the same order).

    python bench/robust.py [--repeats 3] [--scenes scenes/kelp.toml scenes/paper.toml] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from alternate import alternate, medians  # noqa: E402
from uwcover import pipeline  # noqa: E402
from uwcover.sim import repairs  # noqa: E402

BLOCKS = repairs._Plan.pick


def one_at_a_time(self, live, host, score, pts, avail, weight, r_new, hosts, clear):
    """``_Plan.pick`` asking each candidate alone (the baseline)."""
    order = np.lexsort((live, -score[live]))
    best, best_n = None, 0
    for j in order[:repairs.PLAN_TRIES]:
        i, k = live[j], int(host[j])
        if score[i] <= best_n:
            break
        off = self.cand[i] - hosts[k].est
        served = self._robust((hosts[k].pos + off)[None], pts, avail, r_new, clear)[0]
        got = float(weight[served].sum())
        if got > best_n:
            best, best_n = (k, off, pts[served[0]], got, int(i)), got
        if not len(served):
            self.dead[i] = True
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", nargs="+", type=Path, default=[ROOT / "scenes" / "kelp.toml", ROOT / "scenes" / "paper.toml"])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    for path in args.scenes:
        scene = pipeline.load(path).with_(seed=args.seed)
        got = alternate(repairs._Plan, "pick", {"one at a time": one_at_a_time, "in blocks": BLOCKS},
                        lambda: json.dumps(pipeline.deploy(scene).deployment.to_json(), sort_keys=True),
                        args.repeats)
        (a_r, b_r), (a_s, b_s) = medians(got, "run"), medians(got, "inside")
        same = len({d for g in got.values() for d in g["out"]}) == 1
        print(f"{path.name} seed {args.seed}: pick {a_s:6.2f} -> {b_s:6.2f} s (x{a_s / max(b_s, 1e-9):.1f}), "
              f"run {a_r:6.1f} -> {b_r:6.1f} s (x{a_r / b_r:.2f}), CPU, median of {args.repeats}; "
              f"same deployment: {same}", flush=True)
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
