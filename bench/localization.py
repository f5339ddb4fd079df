"""Localization error of the three estimates (literal, chain, cooperative), over seeds.

    python bench/localization.py [--seeds 20] [--first-seed 0] [--scene paper] [--repair]
                                 [--elevation-sigma DEG]

For each seed it runs the engine on the scene (``--repair``: what ``uwcover run`` runs, deploy,
verify and repair, which places more robots) and compares every placed robot's estimates with
its true position (``--elevation-sigma``: the USBL also reports the elevation angle, with this
noise [deg], ``noise.elevation_sigma_deg``). Hops are the record's ``hops``: the directed hops of the path the robot
travelled from its ship's first robot, the length of its chain. Prints, per method, the robots,
the max error (with its seed and robot) and the RMS over all robots of all seeds, then the
median and max per hop count, as markdown tables.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    from uwcover import pipeline
    from uwcover.deployment import ESTIMATE_METHODS
    from uwcover.sim.engine import run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--scene", default="paper")
    ap.add_argument("--repair", action="store_true", help="deploy, verify and repair (uwcover run)")
    ap.add_argument("--elevation-sigma", type=float, metavar="DEG",
                    help="the USBL also reports the elevation angle, with this noise [deg]")
    args = ap.parse_args()
    base = pipeline.load(ROOT / "scenes" / f"{args.scene}.toml")
    if args.elevation_sigma is not None:
        base = base.with_(**{"noise.elevation_sigma_deg": args.elevation_sigma})
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    rows = {m: [] for m in ESTIMATE_METHODS}  # (seed, robot, hops, error [m])
    t0 = time.perf_counter()
    for seed in seeds:
        scene = base.with_(seed=seed)
        if args.repair:
            dep = pipeline.deploy(scene, repair=True, resolution=1.0,
                                  repair_rounds=pipeline.DEFAULT_REPAIR_ROUNDS).deployment
        else:
            dep = run(scene)
        for r in dep.placed():
            for m, est in (r.estimates or {}).items():
                err = float(np.linalg.norm(np.subtract(est, r.position)))
                rows[m].append((seed, r.id, -1 if r.hops is None else r.hops, err))
    wall = time.perf_counter() - t0
    usbl = "bearing only (the paper's USBL)" if args.elevation_sigma is None else \
        f"bearing and elevation ({args.elevation_sigma:g} deg)"
    print(f"{args.scene}, seeds {seeds[0]}..{seeds[-1]}, "
          f"{'deploy, verify and repair' if args.repair else 'engine only (Algorithm 1)'}, {usbl}; {wall:.0f} s")
    print()
    print("| method | robots | max error [m] (seed, robot) | RMS [m] |")
    print("|---|---|---|---|")
    for m, rs in rows.items():
        if not rs:
            continue
        e = np.array([x[3] for x in rs])
        w = rs[int(np.argmax(e))]
        print(f"| {m} | {len(e)} | {e.max():.3f} ({w[0]}, {w[1]}) | {np.sqrt(np.mean(e ** 2)):.3f} |")
    print()
    print("worst five: " + "; ".join(
        f"{m} " + ", ".join(f"{e:.2f} m (seed {s}, robot {r}, hop {h})"
                            for s, r, h, e in sorted(rs, key=lambda x: -x[3])[:5])
        for m, rs in rows.items() if rs))
    hops = sorted({x[2] for rs in rows.values() for x in rs})
    print()
    print("| method | " + " | ".join(f"hop {h}" for h in hops) + " |")
    print("|---|" + "---|" * len(hops))
    for m, rs in rows.items():
        if not rs:
            continue
        cells = []
        for h in hops:
            e = np.array([x[3] for x in rs if x[2] == h])
            cells.append(f"{np.median(e):.2f} / {e.max():.2f}" if len(e) else "-")
        print(f"| {m} | " + " | ".join(cells) + " |")
    print()
    print("per hop: median / max error [m]; robots per hop: "
          + ", ".join(f"{h}: {sum(1 for x in rows['chain'] if x[2] == h)}" for h in hops))


if __name__ == "__main__":
    main()
