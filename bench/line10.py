"""How far the ``blueprint`` policy departs from Algorithm 1's line 10 on the paper's scene.

Line 10 sends the new robot to a frontierPoint on its host's Boundary^dc (in the engine,
``margin`` inside it along the ray: ``|target - host| = r_dc - margin``). ``blueprint`` sends it
to its planned site, anywhere within that reach; where the plan cannot serve, ``volume_greedy``
decides, whose candidates also lie inside the sphere. For every target a policy hands out
(robots sent by a plain run, before the geofence stops a robot at the box), this prints the
share strictly inside (``|offset| < (r_dc - margin)(1 - 1e-6)``) and the median of
``|offset| / r_dc``, over scenes/paper.toml seeds 1-5; ``volume_greedy`` (its fallback) and
``first`` (the paper's reading, every target at ``(r_dc - margin) / r_dc``) run beside it in the
same process. "from plan": targets the plan gave (the rest are the fallback's).

    python bench/line10.py [--seeds 1 2 3 4 5] [--policies blueprint volume_greedy first]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uwcover.events import TargetChosen  # noqa: E402
from uwcover.scene import load_scene  # noqa: E402
from uwcover.scene.load import override  # noqa: E402
from uwcover.sim.engine import Engine  # noqa: E402

STRICT = 1e-6  # relative: a target this much short of r_dc - margin is "strictly inside"


def targets_of(scene) -> list[tuple[float, float, bool]]:
    """Per robot sent to a policy's target: ``(|offset| [m], host r_dc [m], from the plan)``."""
    last: list = [None, False]
    used: list[tuple[float, float, bool]] = []

    def on_event(e) -> None:
        if type(e) is TargetChosen and last[0] is not None and last[0].host == e.host:
            used.append((float(np.linalg.norm(last[0].offset)), engine.robots[e.host].r_dc, last[1]))

    engine = Engine(scene, on_event)
    policy = engine.policy
    choose = policy.choose
    site = getattr(policy, "site", None)

    def watched_choose(view, ship, r_new):
        last[1] = False
        last[0] = choose(view, ship, r_new)
        return last[0]

    if site is not None:  # Blueprint.choose asks self.site first: watch whether it answered
        def watched_site(view, ship, r_new):
            found = site(view, ship, r_new)
            last[1] = found is not None
            return found
        policy.site = watched_site
    policy.choose = watched_choose
    engine.run()
    return used


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--policies", nargs="+", default=["blueprint", "volume_greedy", "first"])
    args = ap.parse_args(argv)
    base = load_scene(ROOT / "scenes/paper.toml")
    margin = base.policy.margin
    print(f"scenes/paper.toml, seeds {args.seeds}, margin {margin} m")
    print(f"{'policy':<13} {'targets':>7} {'inside':>7} {'share inside':>12} {'median |offset|/r_dc':>21}"
          f" {'from plan':>9} {'plan inside':>11} {'wall [s]':>8}")
    for name in args.policies:
        t0 = time.perf_counter()
        rows = []
        for seed in args.seeds:
            rows += targets_of(override(base, {"seed": seed, "policy.frontier": name}))
        d = np.array([r[0] for r in rows])
        r = np.array([r[1] for r in rows])
        inside = d < (r - margin) * (1 - STRICT)
        plan = np.array([row[2] for row in rows], dtype=bool)
        print(f"{name:<13} {len(d):>7} {int(inside.sum()):>7} {inside.mean():>12.3f} "
              f"{float(np.median(d / r)):>21.3f} {int(plan.sum()):>9} {int((inside & plan).sum()):>11}"
              f" {time.perf_counter() - t0:>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
