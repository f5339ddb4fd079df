"""Engine wall time against the number of robots, at constant robot density, in one process.

Each size is an open workspace 200 m deep whose square surface grows with the robots (about
1,900 m^2 of surface per robot, so the fleet is about what the site needs), with ships on a
300 m grid at the surface carrying the paper's ``i mod 3`` robots; scenes are built here with
``uwcover.scene.parse_scene`` and seeded. For each size it prints the engine's wall time and
peak memory, then the exponent of a least-squares fit of time against robots dropped over the
sizes from 500 on, of both the wall time and the process's CPU time (on a shared machine the
CPU time is the steadier of the two). The baseline is the same engine on the graph and neighbour search it had
before (``bench/old_engine.py``), run for the smaller sizes in the same process; the script
checks that both give the same deployment before it prints the speed-up.

The scene loader bounds a run's steps by every robot crossing the whole workspace diagonal
(``MAX_RUN_STEPS``), which rejects these scenes from 10,000 robots on at dt = 1 s although
each robot here travels a few hundred metres; the bench raises that bound for its own scenes
so that every size keeps dt = 1 s and the sizes stay comparable.

    python bench/scale.py [--max-robots N] [--old-max N] [--seed S]
"""
from __future__ import annotations

import argparse
import gc
import math
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from memory import peak_rss_mb  # noqa: E402
from old_engine import OldGraph, old_engine  # noqa: E402

import uwcover.scene.load as scene_load  # noqa: E402
from uwcover.scene import parse_scene  # noqa: E402
from uwcover.sim import engine  # noqa: E402

SIZES = (100, 250, 500, 1000, 2000, 5000, 10000, 30000, 100000)
SURFACE_PER_ROBOT = 1900.0  # m^2 of sea surface per robot, 200 m deep
SHIP_SPACING = 300.0        # m between ships on the surface grid
FIT_FROM = 500


def scale_scene(robots: int, seed: int = 0):
    """An open workspace [0, L]^2 x [0, 200] with ``robots`` robots over ships on a grid."""
    side = math.sqrt(robots * SURFACE_PER_ROBOT)
    k = max(1, round(side / SHIP_SPACING))
    per, extra = divmod(robots, k * k)
    ships = [{"name": f"s{i * k + j}", "position": [(i + 0.5) * side / k, (j + 0.5) * side / k, 0.0],
              "robots": per + (1 if i * k + j < extra else 0), "manifest": "paper"}
             for i in range(k) for j in range(k)]
    # Every robot crossing the diagonal at 2 m/s in steps of 1 s: the loader's bound, raised
    # for this scene (its robots travel far less; see the module's docstring).
    crossing = math.sqrt(2 * side * side + 200.0 ** 2) / 2.0
    scene_load.MAX_RUN_STEPS = max(scene_load.MAX_RUN_STEPS, math.ceil(crossing * robots) + 1)
    return parse_scene({
        "name": f"scale-{robots}", "seed": seed, "dt": 1.0,
        "workspace": {"min": [0.0, 0.0, 0.0], "max": [side, side, 200.0]},
        "ships": [s for s in ships if s["robots"] > 0],
        "sensing": {"scheme": "rotation", "steps": 36},
        "noise": {"placement_sigma": 1.0},
        "policy": {"frontier": "first"},
    })


def _old_tag(graph: OldGraph, node: int, tag: int) -> None:
    graph.__dict__.setdefault("_tags", {})[node] = tag


def _old_component_tags(graph: OldGraph, node: int) -> frozenset[int]:
    """The tags of ``node``'s component, by a full search (a removed node is in none)."""
    tags = graph.__dict__.get("_tags", {})
    return frozenset(tags[m] for m in graph.component(node) if m in tags)


@contextmanager
def baseline():
    """:func:`old_engine`, its graph given what the engine now asks of it: the component tags
    (the ships whose first robots share a component, found by a search) and no reach bits
    (``root_bit`` None: every arrival wakes every waiting ship, as the old engine did)."""
    with old_engine(), mock.patch.object(OldGraph, "tag", _old_tag, create=True), \
            mock.patch.object(OldGraph, "component_tags", _old_component_tags, create=True), \
            mock.patch.object(OldGraph, "root_bit", lambda self, root: None, create=True), \
            mock.patch.object(OldGraph, "reach_mask", lambda self, node: 0, create=True):
        yield


def _reset_peak() -> bool:
    """Reset the process's peak resident memory (Linux); False where it cannot be."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def timed_run(scene):
    """``(wall [s], CPU [s] of this process, deployment)`` of one engine run."""
    gc.collect()
    t0, c0 = time.perf_counter(), time.process_time()
    dep = engine.run(scene)
    return time.perf_counter() - t0, time.process_time() - c0, dep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-robots", type=int, default=SIZES[-1], help="largest size to run")
    ap.add_argument("--old-max", type=int, default=500, help="largest size the old baseline runs")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    sizes = [n for n in SIZES if n <= args.max_robots]
    engine.run(scale_scene(20, args.seed))  # imports and caches
    resettable = _reset_peak()
    print(f"{'robots':>7} {'ships':>5} {'dropped':>7} {'status':>13} {'engine_s':>9} {'cpu_s':>8} "
          f"{'old_s':>8} {'speedup':>7} {'peak_MB':>8}")
    fit = []
    for n in sizes:
        scene = scale_scene(n, args.seed)
        _reset_peak()
        new_s, cpu_s, dep = timed_run(scene)
        peak = peak_rss_mb()
        dropped = sum(s.dropped for s in dep.ships)
        old = ""
        if n <= args.old_max:
            with baseline():
                old_s, _, ref = timed_run(scene)
            assert ref.to_json() == dep.to_json(), f"{n} robots: old and new engine disagree"
            old = f"{old_s:>8.2f} {old_s / new_s:>6.1f}x"
        else:
            old = f"{'':>8} {'':>7}"
        if n >= FIT_FROM:
            fit.append((dropped, new_s, cpu_s))
        print(f"{n:>7} {len(scene.ships):>5} {dropped:>7} {dep.status:>13} {new_s:>9.2f} {cpu_s:>8.2f} {old} "
              f"{peak:>8.0f}", flush=True)
    if len(fit) >= 2:
        x = np.log([f[0] for f in fit])
        for k, what in ((1, "time"), (2, "CPU time")):
            slope = np.polyfit(x, np.log([f[k] for f in fit]), 1)[0]
            print(f"{what} ~ robots^{slope:.2f} (least squares over {len(fit)} sizes, "
                  f"{fit[0][0]}..{fit[-1][0]} robots dropped)")
    print("peak_MB: peak resident memory of this process during the size's run"
          + ("" if resettable else " (since the start: this system cannot reset it)"))


if __name__ == "__main__":
    main()
