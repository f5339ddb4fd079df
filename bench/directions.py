"""Holes and robots against the sonar's direction set (issue 9): the README's table.

    PYTHONPATH=. python bench/directions.py [--seeds 10] [--resolution 1] [--steps 18 36 54 72]
                                            [--no-repair-column] [--workers 0] [--out FILE.parquet]

Every combination of scene (``scenes/paper.toml``, ``scenes/paper-open.toml``), direction
scheme (``rotation`` with ``steps`` S, Q = S x S before duplicates are removed;
``fibonacci`` with ``q`` = S * S points), S in ``--steps``, noise (``on``: the scene's
``[noise]``, placement sigma 1 m and the USBL sigmas; ``off``: every sigma 0) and seed
(the scene's seed + 0 .. seeds - 1) is one sweep task (:mod:`uwcover.sweep.task`, run by
:func:`uwcover.sweep.execute.run_tasks`: in this process, or on ``--workers N`` local Dask
workers; same rows either way). Each task runs the engine **without repair** and the
independent verifier at ``--resolution`` [m] voxels: geometric and line-of-sight hole
volume [m^3] and robots placed are what the direction set leaves. A second task per
combination runs with repair on (verify, send robots to the holes, verify again) for the
robots that closes the holes; ``--no-repair-column`` skips it.

Prints one Markdown table: medians over the seeds (and the seeds count), the largest hole
of any seed, how many seeds had any hole, and how many distinct outcomes the seeds gave
(with noise off and the scene's ``first`` policy nothing is random: one). Deterministic: every task is seeded.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SCENES = ("paper", "paper-open")
NOISE_OFF = {"placement_sigma": 0.0, "bearing_sigma_deg": 0.0, "range_sigma": 0.0, "depth_sigma": 0.0}


def direction_set(scheme: str, steps: int) -> dict:
    """The sweep settings of one direction set: rotation S x S, or Fibonacci with as many points."""
    return {"scheme": "rotation", "steps": steps} if scheme == "rotation" else {"scheme": "fibonacci", "q": steps * steps}


def plan(seeds: int, steps: list[int], resolution: float, repair_column: bool) -> list[dict]:
    """The tasks, in table order (scene, scheme, S, noise, repair, seed)."""
    from uwcover.pipeline import load
    from uwcover.sweep.task import task_key

    tasks = []
    for name in SCENES:
        path = ROOT / "scenes" / f"{name}.toml"
        scene = load(path)
        for scheme in ("rotation", "fibonacci"):
            for s in steps:
                for noise in ("on", "off"):
                    for repair in ((False, True) if repair_column else (False,)):
                        for k in range(seeds):
                            t = {"label": path.name, "scene_file": str(path), "scene_sha256": scene.sha256,
                                 "seed": scene.seed + k, "verify": True, "repair": repair,
                                 "resolution": float(resolution), **direction_set(scheme, s),
                                 **(NOISE_OFF if noise == "off" else {})}
                            t["key"] = task_key(t)
                            tasks.append((dict(scene=name, scheme=scheme, steps=s, noise=noise, repair=repair), t))
    return tasks


def distinct_directions(scheme: str, steps: int) -> int:
    """Distinct unit vectors of the set (the rotation scheme repeats the poles and theta/pi-theta)."""
    from uwcover.algorithm.directions import directions
    from uwcover.scene import Sensing

    s = direction_set(scheme, steps)
    return len(directions(Sensing(scheme=s["scheme"], steps=s.get("steps", 36), q=s.get("q", 1296))))


def fmt(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 10 else f"{x:.3g}"


def table(groups: dict, seeds: int, repair_column: bool) -> list[str]:
    head = ["scene", "scheme", "Q", "distinct directions", "noise", "seeds", "robots placed",
            "holes [m^3]", "max", "seeds with holes", "line-of-sight holes [m^3]", "max", "seeds with LOS holes", "distinct outcomes"]
    if repair_column:
        head += ["robots placed, repair on", "verified, repair on"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (scene, scheme, s, noise), by_repair in groups.items():
        rows = by_repair[False]
        placed = [r["robots_placed"] for r in rows]
        holes = [r["hole_volume_m3"] for r in rows]
        los = [r["los_hole_volume_m3"] for r in rows]
        q = f"{s} x {s}" if scheme == "rotation" else f"{s * s}"
        cells = [scene, scheme, q, str(distinct_directions(scheme, s)), noise, str(len(rows)),
                 f"{np.median(placed):g}", fmt(float(np.median(holes))), fmt(max(holes)),
                 f"{sum(h > 0 for h in holes)}/{len(rows)}", fmt(float(np.median(los))), fmt(max(los)),
                 f"{sum(h > 0 for h in los)}/{len(rows)}",
                 str(len({(r["robots_placed"], r["hole_volume_m3"], r["los_hole_volume_m3"], r["mission_time_s"])
                          for r in rows}))]
        if repair_column:
            fixed = by_repair[True]
            cells += [f"{np.median([r['robots_placed'] for r in fixed]):g}",
                      f"{sum(bool(r['passed']) for r in fixed)}/{len(fixed)}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    from uwcover.sweep.execute import Progress, executor, run_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--resolution", type=float, default=1.0, help="verifier voxel size [m]")
    ap.add_argument("--steps", type=int, nargs="+", default=[18, 36, 54, 72])
    ap.add_argument("--no-repair-column", action="store_true")
    ap.add_argument("--workers", type=int, default=0, help="local Dask workers; 0 runs in this process")
    ap.add_argument("--out", type=Path, help="also write every row to this Parquet file (uwcover sweep's format)")
    args = ap.parse_args(argv)
    repair_column = not args.no_repair_column
    planned = plan(args.seeds, args.steps, args.resolution, repair_column)
    where = executor(args.workers, None, default_local=False)
    try:
        rows = run_tasks([t for _, t in planned], where, progress=Progress(len(planned), "directions"))
    finally:
        where.close()
    bad = [r for r in rows if r.get("error")]
    if bad:
        print(f"{len(bad)} tasks failed, e.g. {bad[0]['scene_file']} seed {bad[0]['seed']}: {bad[0]['error']}",
              file=sys.stderr)
        return 1
    if args.out:
        from uwcover.sweep.store import ResultStore

        store = ResultStore(args.out)
        store.write(rows)
        store.finish()
    groups: dict = {}
    for (what, _), row in zip(planned, rows, strict=True):
        key = (what["scene"], what["scheme"], what["steps"], what["noise"])
        groups.setdefault(key, {}).setdefault(what["repair"], []).append(row)
    cmd = (f"PYTHONPATH=. python bench/directions.py --seeds {args.seeds} --resolution {args.resolution:g} "
           f"--steps {' '.join(map(str, args.steps))}" + ("" if repair_column else " --no-repair-column"))
    first = {name: min(t["seed"] for w, t in planned if w["scene"] == name) for name in SCENES}
    print(f"Command: `{cmd}`  ")
    print(f"Engine without repair, verifier at {args.resolution:g} m voxels; medians over seeds "
          + ", ".join(f"{n} {first[n]}..{first[n] + args.seeds - 1}" for n in SCENES)
          + "; noise on = the scene's [noise] (placement 1 m, USBL bearing 0.1 deg, range 0.1 m, depth 0.05 m), "
          "off = all 0. Q: rotation steps x steps (duplicates removed: distinct directions), Fibonacci "
          "steps^2 points; wall probes on (the default) in both." + (
              " Repair on: verify and send robots to the holes until verified (at most 10 rounds)."
              if repair_column else ""))
    print()
    print("\n".join(table(groups, args.seeds, repair_column)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
