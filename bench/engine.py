"""Engine wall time on the paper scenes, against a deliberately naive baseline in the same process.

The baseline is the same Algorithm 1 with its array kernels swapped for pure-Python loops over
robots and points (sphere tests point by point, one sonar ray per Open3D call). Both must give
the same deployment, which this script checks before it prints a ratio.

    python bench/engine.py [--repeats N]
"""
from __future__ import annotations

import argparse
import math
import statistics
import time
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np

from uwcover.sim import engine, frontiers
from uwcover.algorithm import frontier
from uwcover.scene import load_scene
from uwcover.sim.sensors import Sensors

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def naive_outside_spheres(points, centers, radii):
    out = []
    for p in points:
        ok = True
        for c, r in zip(centers, radii):
            if math.dist(p, c) < r:
                ok = False
                break
        out.append(ok)
    return np.array(out, dtype=bool)


def naive_sonar(self, position, directions, r_dc):
    return np.array([bool(self.world.segments_clear(position[None], (position + r_dc * d)[None])[0])
                     for d in directions])


@contextmanager
def naive():
    with mock.patch.object(frontier, "outside_spheres", naive_outside_spheres), \
         mock.patch.object(frontiers, "outside_spheres", naive_outside_spheres), \
         mock.patch.object(Sensors, "sonar", naive_sonar):
        yield


def timed(scene, repeats):
    times, dep = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        dep = engine.run(scene)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), dep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'scene':<16} {'engine_s':>9} {'naive_s':>9} {'ratio':>7}  robots  mission_s")
    for name in ("paper", "paper-open", "narrow-passage"):
        scene = load_scene(SCENES / f"{name}.toml")
        engine.run(scene)  # warm caches (meshes, imports)
        fast, dep = timed(scene, args.repeats)
        with naive():
            slow, ref = timed(scene, max(1, args.repeats // 2))
        assert ref.to_json() == dep.to_json(), "naive baseline and engine disagree"
        dropped = sum(s.dropped for s in dep.ships)
        print(f"{name:<16} {fast:>9.3f} {slow:>9.3f} {slow / fast:>6.1f}x  {dropped:>6}  {dep.mission_time_s:>9.0f}")
    print(f"medians of {args.repeats} engine runs and {max(1, args.repeats // 2)} naive runs")


if __name__ == "__main__":
    main()
