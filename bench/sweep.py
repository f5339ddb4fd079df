"""Sweep wall time: 32 paper-open tasks on a local Dask cluster of 1 and of 2 workers, and
the same 32 runs as 32 separate CLI processes (``python -m uwcover run ...``), in one run.

Each task deploys and verifies (the CLI's defaults: 1 m voxels, no repair). The sweep times
include starting the cluster; the task phase (workers started and warm) is printed too.
The sweeps' rows are checked against the CLI's verdicts (robots placed, pass/fail).

    python bench/sweep.py [--tasks 32] [--resolution 1] [--repeats 1]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# This folder has a verify.py of its own: keep it off the path the workers inherit, or
# their `import verify` finds it instead of the verifier.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from uwcover.pipeline import load  # noqa: E402
from uwcover.sweep.execute import local_cluster, run_tasks  # noqa: E402
from uwcover.sweep.task import task_key  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "paper-open.toml"


def tasks(n: int, resolution: float) -> list[dict]:
    scene = load(SCENE)
    out = []
    for seed in range(n):
        t = {"label": SCENE.name, "scene_file": str(SCENE), "scene_sha256": scene.sha256,
             "seed": seed, "resolution": resolution}
        t["key"] = task_key(t)
        out.append(t)
    return out


def _warm() -> None:
    import uwcover.pipeline  # noqa: F401
    import uwcover_verify  # noqa: F401


def sweep(todo: list[dict], workers: int) -> tuple[float, float, list[dict]]:
    t0 = time.perf_counter()
    where = local_cluster(workers)
    try:
        where.client.wait_for_workers(workers)
        where.client.run(_warm)
        t1 = time.perf_counter()
        rows = run_tasks(todo, where)
        t2 = time.perf_counter()
    finally:
        where.close()
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows if r["error"]]
    return t2 - t0, t2 - t1, rows


def _no_repair_flag() -> list[str]:
    """The sweep's tasks do not repair; ask ``uwcover run`` for the same where repair is its
    default."""
    from uwcover.cli import parser

    run = parser()._subparsers._group_actions[0].choices["run"]
    return ["--no-repair"] if any("--no-repair" in a.option_strings for a in run._actions) else []


def cli_loop(todo: list[dict], resolution: float) -> tuple[float, list[dict]]:
    got = []
    flags = _no_repair_flag()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for t in todo:
            out = Path(tmp) / str(t["seed"])
            proc = subprocess.run([sys.executable, "-m", "uwcover", "run", str(SCENE), "--seed", str(t["seed"]),
                                   "--resolution", str(resolution), "--out", str(out),
                                   "--no-record", "--no-plot", *flags], capture_output=True, text=True)
            assert proc.returncode in (0, 1), proc.stderr
            got.append(json.loads((out / "verdict.json").read_text()))
        wall = time.perf_counter() - t0
    return wall, got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=32)
    ap.add_argument("--resolution", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    todo = tasks(args.tasks, args.resolution)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"{args.tasks} paper-open tasks, verifier at {args.resolution:g} m, {cores} cores, "
          f"{args.repeats} repeat(s), medians")
    one, one_tasks, two, two_tasks, loop = [], [], [], [], []
    for _ in range(args.repeats):
        w, p, rows1 = sweep(todo, 1)
        one.append(w), one_tasks.append(p)
        w, p, rows2 = sweep(todo, 2)
        two.append(w), two_tasks.append(p)
        w, verdicts = cli_loop(todo, args.resolution)
        loop.append(w)
        for a, b, v in zip(rows1, rows2, verdicts):
            assert a["robots_placed"] == b["robots_placed"] == v["inputs"]["robots_placed"]
            assert a["passed"] == b["passed"] == v["passed"]
    med = statistics.median
    print(f"sweep, 1 worker         {med(one):7.2f} s   (task phase {med(one_tasks):6.2f} s)")
    print(f"sweep, 2 workers        {med(two):7.2f} s   (task phase {med(two_tasks):6.2f} s)")
    print(f"{args.tasks} CLI processes       {med(loop):7.2f} s")
    print(f"2 workers vs 1          {med(one) / med(two):5.2f}x   (task phase {med(one_tasks) / med(two_tasks):.2f}x)")
    print(f"2 workers vs CLI loop   {med(loop) / med(two):5.2f}x")
    print(f"1 worker  vs CLI loop   {med(loop) / med(one):5.2f}x")


if __name__ == "__main__":
    main()
