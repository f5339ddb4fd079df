"""What the figure costs at scale: a synthetic deployment of N placed robots (default 1,000).

Two ships over a 1,000 m x 1,000 m x 400 m box with three sphere obstacles; the robots fill a
jittered lattice, each hosted by the nearest robot already placed nearer its ship (so hops
grow away from the ships), with a path of two or three waypoints, an estimate off by noise
that grows with the hop count, and a verdict with 40 holes, 30 line-of-sight holes and 150
failing robot ids (so every panel has something to draw). Prints the median of ``--runs``
runs of: the coverage curve, the figure (matplotlib artists) and the PNG (Agg render and
encode), and their sum. The target: under 5 s for 1,000 robots.

    python bench/figure.py [--robots N] [--runs K] [--out FILE.png]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from uwcover.deployment import Deployment, RobotRecord, ShipRecord
from uwcover.scene import parse_scene
from uwcover.sinks.figure import DPI, coverage_curve, figure

SIDE, DEPTH = 1000.0, 400.0


def scene():
    return parse_scene({
        "name": "bench-figure", "seed": 1, "dt": 1.0,
        "workspace": {"min": [0, 0, 0], "max": [SIDE, SIDE, DEPTH]},
        "ships": [{"name": "p1", "position": [150, 150, 0], "robots": 1000},
                  {"name": "p2", "position": [850, 850, 0], "robots": 1000}],
        "obstacles": [{"type": "sphere", "center": [500, 500, 200], "radius": 90},
                      {"type": "sphere", "center": [250, 700, 250], "radius": 60},
                      {"type": "sphere", "center": [750, 300, 150], "radius": 70}],
    })


def deployment(n: int, seed: int = 3) -> Deployment:
    rng = np.random.default_rng(seed)
    k = int(np.ceil((n * SIDE / DEPTH * SIDE / DEPTH) ** (1 / 3)))
    nz = max(1, int(round(k * DEPTH / SIDE)))
    nx = int(np.ceil(np.sqrt(n / nz)))
    g = np.stack(np.meshgrid((np.arange(nx) + 0.5) * SIDE / nx, (np.arange(nx) + 0.5) * SIDE / nx,
                             (np.arange(nz) + 0.5) * DEPTH / nz, indexing="ij"), axis=-1).reshape(-1, 3)
    pos = g[rng.permutation(len(g))[:n]] + rng.normal(0, 5, (n, 3))
    pos = np.clip(pos, [1, 1, 1], [SIDE - 1, SIDE - 1, DEPTH - 1])
    ships = np.array([[150, 150, 0], [850, 850, 0]], dtype=float)
    ship = np.argmin(np.linalg.norm(pos[:, None] - ships[None], axis=2), axis=1)
    order = np.argsort(np.linalg.norm(pos - ships[ship], axis=1), kind="stable")
    robots, hops, placed = [], {}, {0: [], 1: []}
    for t, i in enumerate(order):
        s = int(ship[i])
        if placed[s]:
            prev = np.array([robots[j].position for j in placed[s]])
            host = placed[s][int(np.argmin(np.linalg.norm(prev - pos[i], axis=1)))]
            h = hops[host] + 1
            path = [list(ships[s]), robots[host].position, list(pos[i])]
        else:
            host, h, path = None, 0, []
        err = rng.normal(0, 0.4 * np.sqrt(h + 1), 3)
        rid = len(robots)
        robots.append(RobotRecord(id=rid, r_dc=float(rng.choice([50.0, 75.0, 100.0])), position=list(pos[i]),
                                  estimate=list(pos[i] + err), ship=s, status="placed", path=path, speed=2.0,
                                  t_arrive=float(t), t_drop=float(t), host=host, hops=h, index=len(placed[s]) + 1))
        hops[rid] = h
        placed[s].append(rid)
    return Deployment(robots=robots, seed=seed, status="complete", mission_time_s=float(n),
                      ships=[ShipRecord("p1", list(ships[0]), n, len(placed[0])),
                             ShipRecord("p2", list(ships[1]), n, len(placed[1]))],
                      pings={"total": 10 * n}, frontier_left=0)


def verdict(dep: Deployment, seed: int = 4) -> dict:
    rng = np.random.default_rng(seed)

    def holes(count: int, size: float) -> list[dict]:
        c = rng.uniform([0, 0, 0], [SIDE, SIDE, DEPTH], (count, 3))
        return [{"volume_m3": float(size * (k + 1)), "centroid": list(c[k]), "bbox_min": list(c[k] - 5),
                 "bbox_max": list(c[k] + 5), "reachable": True, "fails": True} for k in range(count)]

    bad = [{"robot": r.id, "position": r.position} for r in dep.robots[::max(1, len(dep.robots) // 150)]][:150]
    return {"passed": False, "checks": {
        "coverage": {"status": "fail", "figures": {"covered_fraction": 0.9991}, "where": holes(40, 3.0),
                     "note": "40 holes"},
        "los_coverage": {"status": "fail", "figures": {"covered_fraction": 0.9962}, "where": holes(30, 8.0),
                         "note": "30 holes"},
        "downlink": {"status": "fail", "where": bad, "note": f"{len(dep.robots) - len(bad)} of "
                     f"{len(dep.robots)} robots reached; failing ids 1, 2, 3 ..."},
        "localization": {"status": "pass", "note": "fine"}}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=1000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--out", type=Path, help="keep the last PNG here")
    args = ap.parse_args()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    sc, dep = scene(), deployment(args.robots)
    ver = verdict(dep)
    times = {"coverage curve": [], "figure": [], "png": []}
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "figure.png"
        for _ in range(args.runs):
            t0 = time.perf_counter()
            curve = coverage_curve(dep, sc)
            t1 = time.perf_counter()
            fig = figure(dep, sc, verdict=ver, curve=curve)
            t2 = time.perf_counter()
            FigureCanvasAgg(fig)
            fig.savefig(out, format="png", dpi=DPI, metadata={"Software": None})
            t3 = time.perf_counter()
            for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2)):
                times[key].append(dt)
        size = out.stat().st_size
    total = sum(statistics.median(v) for v in times.values())
    print(f"figure of {args.robots:,} placed robots, medians of {args.runs} runs:")
    for key, v in times.items():
        print(f"  {key:<15} {statistics.median(v):7.3f} s")
    print(f"  {'total':<15} {total:7.3f} s   (target 5 s: {'met' if total < 5 else 'MISSED'}); PNG {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
